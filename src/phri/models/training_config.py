"""How a neural model is trained, as settings: :class:`TrainingConfig` and its ``"auto"`` batch and rate.

The defaults and why they are what they are (the paper's schedule, the auto batch and learning rate) are
written in :mod:`phri.models.training`, the loop that reads them. This module imports no torch, so a
config is made, validated and stored (a model file, a results.json) without the training machinery.
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np

from phri.config import _check_value, bounds
from phri.errors import PhriInputError

__all__ = [
    "AUTO",
    "OPTIMIZERS",
    "TRAINING_ALIASES",
    "TRAINING_FIELDS",
    "TrainingConfig",
    "auto_batch_size",
    "auto_learning_rate",
    "fold_training",
]

OPTIMIZERS = ("adam", "sgd")


AUTO = "auto"
PAPER_BATCH_SIZE = 256       # our reading of the paper's unnamed batch size
PAPER_LEARNING_RATE = 1e-2   # the paper's, at PAPER_BATCH_SIZE
MIN_AUTO_BATCH = 32
SAMPLES_PER_BATCH = 16_384   # batch x window length a default step may hold
STEPS_PER_EPOCH = 8          # a default batch is at most this fraction (1/8) of the training set


def auto_batch_size(n_windows: int, n_timesteps: int) -> int:
    """The default mini-batch for ``n_windows`` training windows of ``n_timesteps`` samples (module docstring).

    >>> auto_batch_size(10_725, 1), auto_batch_size(10_725, 35), auto_batch_size(200, 427), auto_batch_size(20, 5)
    (256, 256, 32, 20)
    >>> auto_batch_size(10_725, 280), auto_batch_size(1_000, 7)
    (58, 125)
    """
    by_set = max(MIN_AUTO_BATCH, -(-n_windows // STEPS_PER_EPOCH))
    by_length = max(MIN_AUTO_BATCH, SAMPLES_PER_BATCH // max(n_timesteps, 1))
    return max(1, min(PAPER_BATCH_SIZE, by_set, by_length, n_windows))


def auto_learning_rate(batch_size: int, n_windows: int) -> float:
    """The default learning rate for mini-batches of ``batch_size`` drawn from ``n_windows`` training windows.

    The paper's 1e-2 from batch 256 up, and for a full batch (every window in every step: no sampling noise);
    below 256, in proportion to the batch, as its gradient is noisier.

    >>> auto_learning_rate(256, 10_725), auto_learning_rate(32, 200), auto_learning_rate(1024, 10_725)
    (0.01, 0.00125, 0.01)
    >>> auto_learning_rate(150, 150)
    0.01
    """
    if batch_size >= n_windows:
        return PAPER_LEARNING_RATE
    return PAPER_LEARNING_RATE * min(batch_size, PAPER_BATCH_SIZE) / PAPER_BATCH_SIZE


@dataclasses.dataclass(frozen=True)
class TrainingConfig:
    """How a network is trained: the one set of training settings every neural model kind takes (``training=``).

    The defaults are the neural classifiers' (module docstring): the paper's schedule (2,000 iterations, lr
    1e-2 with time-based decay 1e-4), Adam, gradients clipped at norm 1, and ``"auto"`` batch size and learning
    rate, which are the paper's 256 and 1e-2 on a paper-size set and smaller on small sets and long windows
    (:meth:`resolved`). ``device``, ``n_threads`` and ``progress`` say where and how visibly it runs. ``seed``
    orders the mini-batches and draws the validation part when :func:`train_network` is called directly; an
    estimator draws it from its own ``random_state``.

    Examples
    --------
    >>> from phri.models.training import learning_rate_at
    >>> cfg = TrainingConfig()
    >>> cfg.n_iterations, cfg.learning_rate, cfg.lr_decay, cfg.batch_size
    (2000, 'auto', 0.0001, 'auto')
    >>> paper = cfg.resolved(n_windows=10_725, n_timesteps=1)
    >>> paper.batch_size, paper.learning_rate, round(learning_rate_at(1999, paper), 6)
    (256, 0.01, 0.008334)
    >>> TrainingConfig(n_iterations=0).check()
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: training: n_iterations: got 0, expected a value in [1, None]
    """

    n_iterations: int = dataclasses.field(default=2000, metadata=bounds(1, None, "paper: 2,000 iterations"))
    learning_rate: float | str = AUTO    # a positive number, or "auto": the paper's 1e-2 scaled to the batch
    lr_decay: float = dataclasses.field(default=1e-4, metadata=bounds(0.0, None, "paper: reduction speed 1e-4"))
    batch_size: int | str | None = AUTO  # windows a step; "auto" (auto_batch_size); None: the whole set every step
    optimizer: str = dataclasses.field(default="adam", metadata={"choices": OPTIMIZERS})
    clip_grad_norm: float | None = 1.0   # rescale gradients whose global L2 norm exceeds this (None: never)
    early_stopping: bool = False
    validation_fraction: float = dataclasses.field(default=0.1, metadata=bounds(0.0, 0.9))
    n_iter_no_change: int = dataclasses.field(default=200, metadata=bounds(1, None, "iterations"))
    eval_every: int = dataclasses.field(default=10, metadata=bounds(1, None, "iterations"))
    device: str = "auto"                 # "auto" (CUDA when available), "cpu" or "cuda[:index]"
    n_threads: int | None = None         # torch threads while training (None: the caller's setting)
    progress: bool = False               # a progress bar / progress lines while training
    seed: int = 0

    def check(self) -> None:
        """Refuse settings :func:`train_network` cannot use, naming the field (also run by ``validate_config``)."""
        for f in dataclasses.fields(self):
            if f.metadata.get("low") is not None or f.metadata.get("choices"):
                _check_value(f.name, getattr(self, f.name), f, "training")
        b, lr = self.batch_size, self.learning_rate
        if b is not None and b != AUTO and (isinstance(b, bool) or not isinstance(b, numbers.Integral) or b < 1):
            raise PhriInputError("batch_size", b,
                                 "a positive whole number, 'auto' (the estimators' default), or None for full batch")
        if lr != AUTO and (isinstance(lr, bool) or not isinstance(lr, numbers.Real) or not 0.0 < float(lr) < np.inf):
            raise PhriInputError("learning_rate", lr, "a positive number, or 'auto'")
        if self.early_stopping and not 0.0 < self.validation_fraction < 1.0:
            raise PhriInputError("validation_fraction", self.validation_fraction, "a fraction in (0, 1)")
        if self.n_threads is not None and (isinstance(self.n_threads, bool) or
                                           not isinstance(self.n_threads, numbers.Integral) or self.n_threads < 1):
            raise PhriInputError("n_threads", self.n_threads, "a positive whole number, or None")

    def resolved(self, n_windows: int, n_timesteps: int) -> TrainingConfig:
        """This config with ``"auto"`` batch size and learning rate set for ``n_windows`` training windows of
        ``n_timesteps`` steps (the part early stopping holds out for validation excluded)."""
        self.check()
        held_out = round(self.validation_fraction * n_windows) if self.early_stopping else 0
        n_train = max(n_windows - held_out, 1)
        batch = auto_batch_size(n_train, n_timesteps) if self.batch_size == AUTO else self.batch_size
        lr = self.learning_rate
        if lr == AUTO:
            lr = auto_learning_rate(max(min(n_train if batch is None else int(batch), n_train), 1), n_train)
        return dataclasses.replace(self, batch_size=batch, learning_rate=lr)


#: The training settings' names (``TrainingConfig`` fields), and the spellings that mean one of them.
TRAINING_FIELDS = frozenset(f.name for f in dataclasses.fields(TrainingConfig))
TRAINING_ALIASES = {"verbose": "progress"}


def fold_training(params: Mapping[str, Any], default: TrainingConfig | None, *,
                  own: frozenset[str] | set[str] = frozenset()) -> dict[str, Any]:
    """``params`` with the flat training settings in it (``n_iterations``, ``batch_size``, ``verbose``, ...)
    folded into one ``training=`` :class:`TrainingConfig` over ``default`` (or over ``params["training"]``);
    names in ``own`` are the estimator's own parameters and stay as they are.

    This is how the pipeline's ``model_params``, the table sweeps' shared settings and model files written
    before ``training=`` existed reach an estimator.

    >>> out = fold_training({"hidden_size": 8, "n_iterations": 30, "verbose": True}, TrainingConfig(lr_decay=0.0))
    >>> out["hidden_size"], out["training"].n_iterations, out["training"].progress, out["training"].lr_decay
    (8, 30, True, 0.0)
    """
    rest = dict(params)
    flat = {TRAINING_ALIASES.get(k, k): rest.pop(k) for k in list(rest)
            if k not in own and TRAINING_ALIASES.get(k, k) in TRAINING_FIELDS}
    base = rest.get("training")
    if isinstance(base, Mapping):
        base = TrainingConfig(**base)
    if base is not None and not isinstance(base, TrainingConfig):
        raise PhriInputError("training", base, "a phri.models.TrainingConfig, a mapping of its fields, or None")
    if flat:
        rest["training"] = dataclasses.replace(base or default or TrainingConfig(), **flat)
    elif base is not None:
        rest["training"] = base
    return rest
