"""The training loop shared by phri's neural classifiers (Chen et al. 2022, "Experimental validation").

The paper trains with cross-entropy, a learning rate of 1e-2 with a
"reduction speed" of 1e-4, for 2,000 iterations. We read that as Keras's
time-based decay, the schedule the paper's tooling applies per optimizer update::

    lr_t = lr_0 / (1 + decay * t),   t = 0, 1, ..., n_iterations - 1

**An iteration is one optimizer step on one mini-batch**, the unit ``t`` counts
in that schedule (so "2,000 iterations" and "decay 1e-4" are read in the same
unit, and lr falls to lr_0 / 1.2 by the end). The paper names neither the
batch size nor the optimizer; the defaults are mini-batches of 256 windows
(2,000 steps are ``2000 * 256 / n_train`` epochs: about 48 on the paper's
10,725 training windows) and Adam, with the gradient norm clipped at 1 by the
estimators (an LSTM at lr 1e-2 otherwise diverges now and then).
``batch_size=None`` trains on the whole training set in every step, where an
iteration is also an epoch, the other reading of "2,000 iterations".

**The estimators' defaults are ``batch_size="auto"`` and ``learning_rate="auto"``**
(:func:`auto_batch_size`, :func:`auto_learning_rate`), so that small sets and
long windows train stably and in bounded time, and the paper-size problem keeps
the paper's schedule exactly:

* batch: 256 windows, but no more than an eighth of the training set and no
  more than 16,384 window samples a step (``16384 // n_timesteps``), and never
  below 32 windows unless the set is smaller: a set of more than 32 windows gets
  mini-batches, not one full batch a step (LSTM-FCN on 200 windows x 427 samples
  took 3.7 s a step full-batch), and a long window's step, whose cost grows as
  batch x length, stays bounded;
* learning rate: the paper's 1e-2 at batch 256 (and above, and for a full batch),
  scaled in proportion to smaller batches (1.25e-3 at 32): a smaller batch's
  gradient is noisier. LSTM-FCN on 200 simulated 61 ms windows (6 x 427), 120
  steps of 32, two seeds: at 1e-2 the loss rose on the way (0.59 -> 0.69 and
  0.63 -> 0.75 between tenths) and ended at 0.52 / 0.57, held-out accuracy
  70 / 66 %; at 3.5e-3 0.44 / 0.48, 70 / 68 %; at 1.25e-3 0.42 / 0.41, 72 / 80 %
  (``python benchmarks/bench_models.py --stability``; the per-step time on a long
  series is in the same script's output).

On the paper's 10,725 training windows of 1 to 35 steps this is batch 256 at
lr 1e-2, unchanged; a number given for either is used as given.

Early stopping, when asked, holds out a stratified ``validation_fraction`` of
the *training* windows given to :func:`train_network` (never the test set),
scores it every ``eval_every`` iterations, stops after ``n_iter_no_change``
iterations without a lower validation loss, and restores the best weights.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Iterator

import numpy as np
import torch
from torch import nn

from phri.config import validate_config
from phri.errors import PhriInputError
from phri.models.training_config import (AUTO, OPTIMIZERS, PAPER_BATCH_SIZE, PAPER_LEARNING_RATE,  # noqa: F401
                                         TRAINING_ALIASES, TRAINING_FIELDS, TrainingConfig, auto_batch_size,
                                         auto_learning_rate, fold_training)

__all__ = [
    "AUTO",
    "TRAINING_FIELDS",
    "TrainingConfig",
    "TrainingResult",
    "auto_batch_size",
    "auto_learning_rate",
    "flush_denormals",
    "fold_training",
    "learning_rate_at",
    "resolve_device",
    "seeded_torch",
    "train_network",
]

@dataclasses.dataclass(frozen=True, eq=False)
class TrainingResult:
    """What a training run did: per-iteration loss, validation scores, where it stopped, how long it took."""

    loss_curve: np.ndarray            # (n_iterations_run,) training cross-entropy of each step's batch
    lr_curve: np.ndarray              # (n_iterations_run,) learning rate each step was taken with
    validation_iterations: np.ndarray  # iterations (1-based) at which the validation part was scored
    validation_loss: np.ndarray
    validation_accuracy: np.ndarray
    best_iteration: int | None        # the restored weights' iteration, when early stopping
    n_iterations: int                 # iterations actually run
    stopped_early: bool
    duration_s: float
    device: str


def learning_rate_at(iteration: int, config: TrainingConfig) -> float:
    """Time-based decay: the learning rate of 0-based ``iteration`` (of a config whose rate is a number:
    :meth:`TrainingConfig.resolved` sets an ``"auto"`` one for a training set)."""
    if config.learning_rate == AUTO:
        raise PhriInputError("learning_rate", AUTO, "a number: resolve 'auto' for a training set first "
                             "(TrainingConfig.resolved)")
    return config.learning_rate / (1.0 + config.lr_decay * iteration)


def resolve_device(device: str) -> torch.device:
    """``"auto"`` is CUDA when available, else CPU; ``"cpu"``/``"cuda[:k]"`` are taken as given."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if not isinstance(device, str) or not (device == "cpu" or device.startswith("cuda")):
        raise PhriInputError("device", device, "'auto', 'cpu' or 'cuda[:index]'")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise PhriInputError("device", device, "'auto' or 'cpu' (CUDA is not available here)")
    return torch.device(device)


def _denormals_flushed() -> bool:
    """True when the CPU flushes subnormal floats to zero (there is no getter in torch, so ask the hardware)."""
    return float(torch.tensor([1e-39]) * torch.tensor([1.0])) == 0.0


@contextlib.contextmanager
def flush_denormals() -> Iterator[None]:
    """Flush subnormal floats to zero on the CPU inside the block, restoring the caller's mode afterwards.

    A recurrent network's gradients shrink step by step back through a long
    window; past ~100 steps many fall below float32's normal range (1.2e-38),
    where x86 arithmetic on subnormals is tens of times slower. A raw-signal LSTM
    over a 40 ms window (280 steps) trains 9x faster with them flushed
    (``benchmarks/bench_models.py`` measures the ratio); the values lost are
    below 1.2e-38 and change no weight update that matters.
    """
    before = _denormals_flushed()
    supported = torch.set_flush_denormal(True)
    try:
        yield
    finally:
        if supported:
            torch.set_flush_denormal(before)


@contextlib.contextmanager
def seeded_torch(seed: int, *, n_threads: int | None = None, device: torch.device | None = None) -> Iterator[None]:
    """Seed torch's RNGs, ask for deterministic algorithms, set the thread count and flush subnormals
    (:func:`flush_denormals`), restoring all afterwards.

    The caller's global RNG state is untouched (``torch.random.fork_rng``), so
    fitting a model does not change what other code draws.
    """
    cuda = device is not None and device.type == "cuda"
    devices = [device.index or 0] if cuda else []
    old_det, old_warn = torch.are_deterministic_algorithms_enabled(), torch.is_deterministic_algorithms_warn_only_enabled()
    old_cudnn = torch.backends.cudnn.deterministic
    old_threads = torch.get_num_threads()
    with torch.random.fork_rng(devices=devices), flush_denormals():
        torch.manual_seed(seed)
        torch.use_deterministic_algorithms(True, warn_only=True)
        torch.backends.cudnn.deterministic = True
        if n_threads is not None:
            torch.set_num_threads(n_threads)
        try:
            yield
        finally:
            torch.use_deterministic_algorithms(old_det, warn_only=old_warn)
            torch.backends.cudnn.deterministic = old_cudnn
            torch.set_num_threads(old_threads)


def _validation_split(y: np.ndarray, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Stratified (per class) train/validation indices; a class with one window stays in training."""
    rng = np.random.default_rng(seed)
    train, val = [], []
    for cls in np.unique(y):
        idx = rng.permutation(np.flatnonzero(y == cls))
        n_val = round(fraction * idx.size) if idx.size > 1 else 0
        n_val = min(n_val, idx.size - 1)
        val.append(idx[:n_val])
        train.append(idx[n_val:])
    train_idx, val_idx = np.sort(np.concatenate(train)), np.sort(np.concatenate(val))
    if val_idx.size == 0:
        raise PhriInputError("validation_fraction", fraction, "a fraction that leaves at least one validation window")
    return train_idx, val_idx


def _scores(network: nn.Module, X: torch.Tensor, y: torch.Tensor, chunk: int = 8192) -> tuple[float, float]:
    """Mean cross-entropy and accuracy of ``network`` in eval mode."""
    network.eval()
    total_loss, correct = 0.0, 0
    with torch.no_grad():
        for start in range(0, X.shape[0], chunk):
            logits = network(X[start:start + chunk])
            total_loss += float(nn.functional.cross_entropy(logits, y[start:start + chunk], reduction="sum"))
            correct += int((logits.argmax(dim=1) == y[start:start + chunk]).sum())
    network.train()
    return total_loss / X.shape[0], correct / X.shape[0]


def _progress(enabled: bool, total: int):
    if not enabled:
        return contextlib.nullcontext(None)
    from phri._progress import progress

    return progress("training", total)


def train_network(network: nn.Module, X: np.ndarray, y: np.ndarray, config: TrainingConfig, *,
                  device: torch.device | str = "cpu") -> TrainingResult:
    """Train ``network`` in place on windows ``X`` (n, channels, timesteps) and class codes ``y`` (0..k-1).

    ``X`` is already preprocessed (standardised). Call inside :func:`seeded_torch`
    for a reproducible run; the mini-batch order and the validation split are
    drawn from ``config.seed`` either way.
    """
    validate_config(config, where="training")
    config = config.resolved(len(y), np.shape(X)[2] if np.ndim(X) == 3 else 1)   # "auto" batch and rate
    device = torch.device(device)
    started = time.perf_counter()
    y = np.asarray(y, dtype=np.int64)
    if config.early_stopping:
        train_idx, val_idx = _validation_split(y, config.validation_fraction, config.seed)
    else:
        train_idx, val_idx = np.arange(y.size), np.arange(0)
    X_train = torch.as_tensor(np.ascontiguousarray(X[train_idx]), dtype=torch.float32, device=device)
    y_train = torch.as_tensor(y[train_idx], device=device)
    X_val = torch.as_tensor(np.ascontiguousarray(X[val_idx]), dtype=torch.float32, device=device)
    y_val = torch.as_tensor(y[val_idx], device=device)

    network.to(device).train()
    if config.optimizer == "adam":
        opt: torch.optim.Optimizer = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
    else:
        opt = torch.optim.SGD(network.parameters(), lr=config.learning_rate)
    schedule = torch.optim.lr_scheduler.LambdaLR(opt, lambda t: 1.0 / (1.0 + config.lr_decay * t))

    n_train = X_train.shape[0]
    batch = n_train if config.batch_size is None else min(config.batch_size, n_train)
    order_gen = torch.Generator().manual_seed(config.seed)
    order, cursor = torch.arange(n_train), n_train  # a fresh permutation is drawn when ``order`` is used up

    losses: list[float] = []
    lrs: list[float] = []
    val_its: list[int] = []
    val_losses: list[float] = []
    val_accs: list[float] = []
    best_loss, best_it, best_state = np.inf, None, None
    stopped_early = False
    with _progress(config.progress, config.n_iterations) as advance:
        for it in range(1, config.n_iterations + 1):
            if batch == n_train:
                xb, yb = X_train, y_train
            else:
                if cursor + batch > n_train:
                    order, cursor = torch.randperm(n_train, generator=order_gen), 0
                idx = order[cursor:cursor + batch].to(device)
                cursor += batch
                xb, yb = X_train[idx], y_train[idx]
            lrs.append(opt.param_groups[0]["lr"])
            opt.zero_grad(set_to_none=True)
            loss = nn.functional.cross_entropy(network(xb), yb)
            loss.backward()
            if config.clip_grad_norm is not None:
                nn.utils.clip_grad_norm_(network.parameters(), config.clip_grad_norm)
            opt.step()
            schedule.step()
            losses.append(float(loss.detach()))
            if advance is not None:
                advance(1, info=f"loss {losses[-1]:.4f}")
            if config.early_stopping and (it % config.eval_every == 0 or it == config.n_iterations):
                v_loss, v_acc = _scores(network, X_val, y_val)
                val_its.append(it)
                val_losses.append(v_loss)
                val_accs.append(v_acc)
                if v_loss < best_loss:
                    best_loss, best_it = v_loss, it
                    best_state = {k: v.detach().clone() for k, v in network.state_dict().items()}
                elif it - best_it >= config.n_iter_no_change:
                    stopped_early = True
                    break
    if best_state is not None:
        network.load_state_dict(best_state)
    network.eval()
    return TrainingResult(loss_curve=np.asarray(losses), lr_curve=np.asarray(lrs),
                          validation_iterations=np.asarray(val_its, dtype=int),
                          validation_loss=np.asarray(val_losses), validation_accuracy=np.asarray(val_accs),
                          best_iteration=best_it, n_iterations=len(losses), stopped_early=stopped_early,
                          duration_s=time.perf_counter() - started, device=str(device))
