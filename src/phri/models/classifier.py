"""scikit-learn estimators around phri's networks: LSTM, LSTM-FCN and the raw-signal LSTM baseline.

``X`` is a batch of windows ``(n_windows, n_channels, n_timesteps)`` (phri's
shape convention, :mod:`phri.recording`); a 2-D feature matrix
``(n_windows, n_features)`` is taken as one time step, ``(n, n_features, 1)``.
Labels may be any sortable values (ints, strings); ``classes_`` holds them in
sorted order and ``predict_proba`` columns follow it.

``fit`` learns a per-channel standardisation (mean and standard deviation over
all training windows and steps), builds the network for the window shape and
trains it with :func:`phri.models.training.train_network`. Fitting is seeded by
``random_state`` and, on CPU, bit-for-bit repeatable; it runs on CUDA when
``device="auto"`` finds one and never needs it.
"""

from __future__ import annotations

import dataclasses
import numbers
from typing import Any

import numpy as np
import torch
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils import check_random_state
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import validate_data
from torch import nn

from phri.errors import PhriInputError, check_fitted
from phri.models._numeric import EPS, WINDOW_NORMALIZATIONS, channel_mean_std, softmax, window_normalize
from phri.models.lstm import LSTMNetwork
from phri.models.lstm_fcn import LSTMFCNNetwork
from phri.models.training import (TrainingConfig, flush_denormals, fold_training, resolve_device, seeded_torch,
                                  train_network)

__all__ = [
    "ClassifierNetwork",
    "LSTMClassifier",
    "LSTMFCNClassifier",
    "NeuralClassifier",
    "Preprocess",
    "RawLSTMClassifier",
]

class Preprocess(nn.Module):
    """Optional per-window normalisation, then the per-channel standardisation fitted in ``fit``.

    ``window_normalization``: ``"none"``; ``"center"`` subtracts each window's
    per-channel mean; ``"zscore"`` also divides by each window's per-channel
    standard deviation (+1e-8). The torch twin of :func:`phri.models._numeric.standardize`.
    """

    def __init__(self, mean: np.ndarray, scale: np.ndarray, window_normalization: str = "none"):
        super().__init__()
        self.window_normalization = window_normalization
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32).reshape(1, -1, 1))
        self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float32).reshape(1, -1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:          # (batch, channels, timesteps)
        if self.window_normalization != "none":
            x = x - x.mean(dim=2, keepdim=True)
            if self.window_normalization == "zscore":
                x = x / (x.std(dim=2, keepdim=True, unbiased=False) + EPS)
        return (x - self.mean) / self.scale


class ClassifierNetwork(nn.Module):
    """Preprocessing and a network in one module: raw windows in, class logits out."""

    def __init__(self, preprocess: Preprocess, network: nn.Module):
        super().__init__()
        self.preprocess = preprocess
        self.network = network

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.network(self.preprocess(x))                   # (batch, n_classes)


def _as_windows(estimator: BaseEstimator, X: Any, y: Any = None, *, reset: bool) -> Any:
    """scikit-learn's input validation (dense, finite, numeric, >= 1 window and channel), then 2-D -> one step."""
    if reset:
        X, y = validate_data(estimator, X, y, allow_nd=True, dtype=np.float32)
    else:
        X = validate_data(estimator, X, reset=False, allow_nd=True, dtype=np.float32)
    if X.ndim == 2:
        X = X[:, :, None]   # a feature matrix: one time step holding the whole vector
    if X.ndim != 3 or X.shape[2] == 0:
        raise PhriInputError("X.shape", X.shape, "(n_windows, n_channels, n_timesteps), or a 2-D feature matrix")
    X = np.ascontiguousarray(X)
    return (X, y) if reset else X


class NeuralClassifier(ClassifierMixin, BaseEstimator):
    """Shared fit/predict machinery of phri's torch classifiers; subclasses define ``__init__``,
    ``_build_network`` and ``_network_from_kwargs``.

    A subclass's ``__init__`` stores its own keyword parameters plus ``training`` (a
    :class:`~phri.models.TrainingConfig`, or ``None`` for the class's :attr:`default_training`) and
    ``random_state``: every training setting (iterations, learning rate, batch, optimizer, clipping,
    early stopping, device, threads, progress) lives in that one config.

    This is the contract the model file stores (:mod:`phri.models.export`): a fitted
    estimator has ``network_`` (a :class:`ClassifierNetwork`), ``_network_kwargs_`` (JSON-ready
    arguments that rebuild the network), ``classes_``, ``n_channels_in_`` and ``n_timesteps_in_``.
    A new registered model kind that subclasses it is savable, exportable to ONNX and runs on
    the online classifier's torch path with no other change.
    """

    window_normalization = "none"
    #: The training settings when ``training`` is None (a subclass sets its own).
    default_training = TrainingConfig()

    def _build_network(self, n_channels: int, n_timesteps: int, n_classes: int) -> tuple[nn.Module, dict[str, Any]]:
        raise NotImplementedError

    def _network_from_kwargs(self, kwargs: dict[str, Any]) -> nn.Module:
        raise NotImplementedError

    @classmethod
    def build(cls, **params: Any) -> NeuralClassifier:
        """A new estimator from its own parameters and any training settings by name, those over
        :attr:`default_training` (``LSTMClassifier.build(hidden_size=8, n_iterations=60)``)."""
        import inspect

        own = {p for p in inspect.signature(cls.__init__).parameters if p != "self"}
        return cls(**fold_training(params, cls.default_training, own=own))

    @property
    def training_config(self) -> TrainingConfig:
        """The training settings in force: ``training``, or the class's :attr:`default_training`."""
        if self.training is None:
            return self.default_training
        if not isinstance(self.training, TrainingConfig):
            raise PhriInputError("training", self.training, "a phri.models.TrainingConfig, or None for the defaults")
        return self.training

    def fit(self, X: Any, y: Any) -> NeuralClassifier:
        """Learn the standardisation, build the network for ``X``'s shape and train it; returns ``self``."""
        X, y = _as_windows(self, X, y, reset=True)
        check_classification_targets(y)
        if self.window_normalization not in WINDOW_NORMALIZATIONS:
            raise PhriInputError("window_normalization", self.window_normalization, f"one of {WINDOW_NORMALIZATIONS}")
        self.classes_, codes = np.unique(y, return_inverse=True)
        if self.classes_.size < 2:
            raise PhriInputError("y", self.classes_.tolist(), "labels of at least two classes, not one class")
        _, self.n_channels_in_, self.n_timesteps_in_ = X.shape   # n_features_in_ (= channels) set by validate_data
        mean, scale = channel_mean_std(window_normalize(X, self.window_normalization))
        scale[scale < 1e-12] = 1.0                                  # a constant channel passes through centred
        training = self.training_config
        device = resolve_device(training.device)
        seed = int(check_random_state(self.random_state).randint(np.iinfo(np.int32).max))
        config = dataclasses.replace(training, seed=seed).resolved(X.shape[0], X.shape[2])   # "auto" set for X
        with seeded_torch(seed, n_threads=config.n_threads, device=device):
            network, self._network_kwargs_ = self._build_network(self.n_channels_in_, self.n_timesteps_in_,
                                                                 self.classes_.size)
            model = ClassifierNetwork(Preprocess(mean, scale, self.window_normalization), network)
            result = train_network(model, X, codes, config, device=device)
        self.network_ = model.eval()
        self.device_ = str(device)
        self.training_ = result
        self.batch_size_, self.learning_rate_ = config.batch_size, config.learning_rate   # "auto" resolved
        self.n_iter_ = result.n_iterations
        self.loss_curve_ = result.loss_curve
        self.fit_time_s_ = result.duration_s
        return self

    def _check_predict_input(self, X: Any) -> np.ndarray:
        check_fitted(self, "network_")
        X = _as_windows(self, X, reset=False)
        if X.shape[2] != self.n_timesteps_in_:
            raise PhriInputError("X.shape", X.shape, f"windows of shape (n, {self.n_channels_in_}, {self.n_timesteps_in_}) "
                                 "as in fit")
        return X

    def logits(self, X: Any, *, batch_size: int = 8192) -> np.ndarray:
        """Class logits (pre-softmax network output), shape (n_windows, n_classes), columns as ``classes_``."""
        X = self._check_predict_input(X)
        device = next(self.network_.parameters()).device
        out = []
        with torch.inference_mode(), flush_denormals():
            for start in range(0, X.shape[0], batch_size):
                out.append(self.network_(torch.from_numpy(X[start:start + batch_size]).to(device)).cpu().numpy())
        return np.concatenate(out).astype(np.float64)

    def predict_proba(self, X: Any) -> np.ndarray:
        """Class probabilities (softmax of the logits), shape (n_windows, n_classes), columns as ``classes_``."""
        return softmax(self.logits(X))

    def predict(self, X: Any) -> np.ndarray:
        """The most probable class label of each window."""
        logits = self.logits(X)
        return self.classes_[np.argmax(logits, axis=1)]

    # pickling: the network travels as CPU tensors and is rebuilt, so a CUDA-trained model loads anywhere
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        net = state.pop("network_", None)
        if net is not None:
            state["_network_state_"] = {k: v.detach().cpu() for k, v in net.state_dict().items()}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        weights = state.pop("_network_state_", None)
        self.__dict__.update(state)
        if weights is not None:
            self.network_ = self._rebuild_network(weights)

    def _rebuild_network(self, weights: dict[str, torch.Tensor]) -> ClassifierNetwork:
        preprocess = Preprocess(weights["preprocess.mean"].numpy().ravel(), weights["preprocess.scale"].numpy().ravel(),
                                self.window_normalization)
        model = ClassifierNetwork(preprocess, self._network_from_kwargs(self._network_kwargs_))
        model.load_state_dict(weights)
        device = torch.device(self.device_ if self.device_ == "cpu" or torch.cuda.is_available() else "cpu")
        return model.to(device).eval()

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = True
        tags.non_deterministic = False
        return tags


class LSTMClassifier(NeuralClassifier):
    """The paper's LSTM classifier (Figure 6): one LSTM layer and two dense layers, on feature sequences.

    ``X`` is ``(n_windows, n_features, n_frames)``: ``n_frames`` steps of
    ``n_features`` inputs (``n_frames=1``, or a 2-D matrix, is one step holding
    the whole feature vector). ``training`` (a :class:`~phri.models.TrainingConfig`;
    default ``TrainingConfig()``) is the paper's schedule (cross-entropy, lr 1e-2 with
    time-based decay 1e-4, 2,000 iterations) with our choices where it is silent
    (Adam, mini-batches of 256, gradient-norm clipping at 1). Its ``batch_size="auto"``,
    ``learning_rate="auto"`` are exactly that on a paper-size set, and smaller batches
    at a proportionally smaller rate on small sets or long windows (``batch_size_``,
    ``learning_rate_`` after ``fit``); see :mod:`phri.models.training`.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.models import TrainingConfig
    >>> rng = np.random.default_rng(0)
    >>> X = np.concatenate([rng.normal(-1, 0.3, (40, 3, 1)), rng.normal(1, 0.3, (40, 3, 1))])
    >>> y = np.array(["idle"] * 40 + ["grind"] * 40)
    >>> clf = LSTMClassifier(hidden_size=8, dense_size=8, training=TrainingConfig(n_iterations=60)).fit(X, y)
    >>> clf.classes_.tolist(), clf.score(X, y)
    (['grind', 'idle'], 1.0)
    >>> clf.predict_proba(X[:2]).shape
    (2, 2)
    """

    def __init__(self, *, hidden_size: int = 64, dense_size: int = 32, dropout: float = 0.0,
                 training: TrainingConfig | None = None, random_state: int | None = 0):
        self.hidden_size = hidden_size
        self.dense_size = dense_size
        self.dropout = dropout
        self.training = training
        self.random_state = random_state

    def _build_network(self, n_channels: int, n_timesteps: int, n_classes: int) -> tuple[nn.Module, dict[str, Any]]:
        kwargs = {"n_inputs": n_channels, "n_classes": n_classes, "hidden_size": int(self.hidden_size),
                  "dense_size": int(self.dense_size), "dropout": float(self.dropout)}
        return self._network_from_kwargs(kwargs), kwargs

    def _network_from_kwargs(self, kwargs: dict[str, Any]) -> nn.Module:
        return LSTMNetwork(**kwargs)


class RawLSTMClassifier(LSTMClassifier):
    """The Table 5 baseline: the same LSTM on raw force windows, no feature extraction.

    ``X`` is raw windows ``(n_windows, n_channels, n_timesteps)``. Each LSTM step
    reads ``samples_per_step`` consecutive samples of every channel (default 1:
    ``n_timesteps`` steps of ``n_channels`` inputs; ``k`` > 1: ``n_timesteps // k``
    steps of ``n_channels * k`` inputs, every sample still seen, see
    :func:`phri.models.lstm.group_steps`). The other addition to
    :class:`LSTMClassifier` is an optional per-window normalisation
    (``window_normalization``), off by default so that the force level, which
    carries much of the information, stays in; the per-channel standardisation
    fitted in ``fit`` applies either way.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.models import TrainingConfig
    >>> t = np.arange(20) / 1000.0
    >>> sine = np.sin(2 * np.pi * 100 * t)[None, None, :] * np.ones((30, 1, 1))
    >>> flat = np.zeros((30, 1, 20)) + np.random.default_rng(1).normal(0, 0.1, (30, 1, 20))
    >>> clf = RawLSTMClassifier(hidden_size=8, dense_size=8, training=TrainingConfig(n_iterations=60, batch_size=32)).fit(
    ...     np.concatenate([sine, flat]), [1] * 30 + [0] * 30)
    >>> clf.predict(sine[:3]).tolist()
    [1, 1, 1]
    """

    def __init__(self, *, hidden_size: int = 64, dense_size: int = 32, dropout: float = 0.0, samples_per_step: int = 1,
                 window_normalization: str = "none", training: TrainingConfig | None = None,
                 random_state: int | None = 0):
        super().__init__(hidden_size=hidden_size, dense_size=dense_size, dropout=dropout, training=training,
                         random_state=random_state)
        self.samples_per_step = samples_per_step
        self.window_normalization = window_normalization

    def _build_network(self, n_channels: int, n_timesteps: int, n_classes: int) -> tuple[nn.Module, dict[str, Any]]:
        k = self.samples_per_step
        if isinstance(k, bool) or not isinstance(k, numbers.Integral) or not 1 <= k <= n_timesteps:
            raise PhriInputError("samples_per_step", k, f"a whole number from 1 to the window's {n_timesteps} samples")
        kwargs = {"n_inputs": n_channels * int(k), "n_classes": n_classes, "hidden_size": int(self.hidden_size),
                  "dense_size": int(self.dense_size), "dropout": float(self.dropout), "samples_per_step": int(k)}
        return self._network_from_kwargs(kwargs), kwargs


class LSTMFCNClassifier(NeuralClassifier):
    """LSTM-FCN (Karim et al. 2018; Chen et al. Figure 7): attention LSTM + dropout beside three conv blocks.

    Defaults follow Karim et al.: 8 LSTM units, dropout 0.8, dimension shuffle,
    attention, conv blocks of 128/256/128 filters with kernels 8/5/3; the
    training schedule is the paper's, as for :class:`LSTMClassifier`.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.models import TrainingConfig
    >>> rng = np.random.default_rng(0)
    >>> X = np.concatenate([rng.normal(-1, 0.3, (30, 4, 1)), rng.normal(1, 0.3, (30, 4, 1))])
    >>> clf = LSTMFCNClassifier(filters=(8, 8, 8), training=TrainingConfig(n_iterations=40)).fit(X, [0] * 30 + [1] * 30)
    >>> clf.score(X, [0] * 30 + [1] * 30)
    1.0
    """

    def __init__(self, *, hidden_size: int = 8, dropout: float = 0.8, filters: tuple[int, ...] = (128, 256, 128),
                 kernels: tuple[int, ...] = (8, 5, 3), attention: bool = True, dimension_shuffle: bool = True,
                 training: TrainingConfig | None = None, random_state: int | None = 0):
        self.hidden_size = hidden_size
        self.dropout = dropout
        self.filters = filters
        self.kernels = kernels
        self.attention = attention
        self.dimension_shuffle = dimension_shuffle
        self.training = training
        self.random_state = random_state

    def _build_network(self, n_channels: int, n_timesteps: int, n_classes: int) -> tuple[nn.Module, dict[str, Any]]:
        filters, kernels = tuple(int(f) for f in self.filters), tuple(int(k) for k in self.kernels)
        if len(filters) != len(kernels) or not filters:
            raise PhriInputError("kernels", self.kernels, f"one kernel size per conv block ({len(filters)})")
        kwargs = {"n_channels": n_channels, "n_timesteps": n_timesteps, "n_classes": n_classes,
                  "hidden_size": int(self.hidden_size), "dropout": float(self.dropout), "filters": filters,
                  "kernels": kernels, "attention": bool(self.attention),
                  "dimension_shuffle": bool(self.dimension_shuffle)}
        return self._network_from_kwargs(kwargs), kwargs

    def _network_from_kwargs(self, kwargs: dict[str, Any]) -> nn.Module:
        return LSTMFCNNetwork(**{**kwargs, "filters": tuple(kwargs["filters"]), "kernels": tuple(kwargs["kernels"])})
