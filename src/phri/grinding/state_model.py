"""The grinding state classifier as one estimator: windows -> features -> network, saved as one file.

:class:`StateModel` chains :class:`~phri.features.FrameFeatures` (the selected
features of each of ``n_frames`` frames of a window) and a classifier of
:mod:`phri.models` (``"lstm"``, ``"lstm-fcn"``), or feeds raw windows to the
raw-signal LSTM (``"raw-lstm"``, the Table 5 baseline). It keeps what the
online classifier needs to use it on a live stream: window length, sample rate,
channel names, feature settings and label names, and writes all of it into one
model file (:meth:`StateModel.save`, :func:`load_state_model`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from phri.errors import PhriInputError
from phri.features import PAPER_SELECTION, FrameFeatures
from phri.models import LSTMClassifier, LSTMFCNClassifier, RawLSTMClassifier, load_model, samples_per_step, save_model
from phri.windows import WindowSet, window_length

__all__ = ["StateModel", "load_state_model", "MODEL_KINDS"]

MODEL_KINDS = {"lstm": LSTMClassifier, "lstm-fcn": LSTMFCNClassifier, "raw-lstm": RawLSTMClassifier}
KIND = "phri.grinding.state_model"


class StateModel(ClassifierMixin, BaseEstimator):
    """Grinding state recognition from force windows ``(n_windows, n_channels, n_timesteps)``.

    Parameters
    ----------
    model : ``"lstm"`` (the paper's), ``"lstm-fcn"`` or ``"raw-lstm"`` (no feature extraction).
    features : feature names (default the paper's selection: mean, variance, average amplitude,
        SD and the three contact-dynamics features); ignored by ``"raw-lstm"``.
    channels : the channel(s) the features are computed on (default the normal force ``fz_n``);
        ``"raw-lstm"`` reads these channels' raw samples.
    n_frames : frames per window, each a step of the LSTM (1: one step holding the whole vector).
    raw_step_ms : ``"raw-lstm"`` only: signal per LSTM step (default 1 ms, 7 samples at 7 kHz;
        0: one sample a step). Every sample is read either way (:func:`phri.models.group_steps`);
        ``model_params["samples_per_step"]`` overrides it.
    window_ms, sample_rate_hz, channel_names : the windows' geometry, recorded for online use.
    model_params : keyword arguments of the classifier (e.g. ``{"n_iterations": 500}``).
    random_state : seed of the network's initialisation and training.

    Examples
    --------
    >>> from phri.grinding import simulate, window_dataset
    >>> ws = window_dataset(simulate(n_episodes=3, seed=0), 5, n_windows=500)
    >>> m = StateModel(model_params={"n_iterations": 30, "hidden_size": 8, "dense_size": 8}).fit_windows(ws)
    >>> m.predict(ws.X[:3]).shape, m.label_names_[4]
    ((3,), 'collaborative')
    """

    def __init__(self, *, model: str = "lstm", features: Sequence[str] | None = PAPER_SELECTION,
                 channels: str | Sequence[str] = "fz_n", n_frames: int = 1, raw_step_ms: float = 1.0,
                 window_ms: float | None = None,
                 sample_rate_hz: float = 7000.0, channel_names: Sequence[str] | None = None,
                 model_params: dict[str, Any] | None = None, random_state: int | None = 0):
        self.model = model
        self.features = features
        self.channels = channels
        self.n_frames = n_frames
        self.raw_step_ms = raw_step_ms
        self.window_ms = window_ms
        self.sample_rate_hz = sample_rate_hz
        self.channel_names = channel_names
        self.model_params = model_params
        self.random_state = random_state

    # -- pieces ---------------------------------------------------------------------------
    def _classifier(self):
        if self.model not in MODEL_KINDS:
            raise PhriInputError("model", self.model, f"one of {sorted(MODEL_KINDS)}")
        params = dict(self.model_params or {})
        params.setdefault("random_state", self.random_state)
        if self.model == "raw-lstm":
            params.setdefault("samples_per_step", samples_per_step(self.raw_step_ms, self.sample_rate_hz))
        return MODEL_KINDS[self.model](**params)

    def _channel_index(self, n_channels: int) -> list[int]:
        names = list(self.channel_names) if self.channel_names is not None else None
        wanted = [self.channels] if isinstance(self.channels, str) else list(self.channels)
        if names is None:
            from phri.recording import WRENCH_CHANNELS

            names = list(WRENCH_CHANNELS) if n_channels == 6 else [str(i) for i in range(n_channels)]
        missing = [c for c in wanted if c not in names]
        if missing:
            raise PhriInputError("channels", missing, f"channels of the windows {names}")
        return [names.index(c) for c in wanted]

    def _inputs(self, X: np.ndarray) -> np.ndarray:
        """Windows -> the classifier's input (features per frame, or the raw selected channels)."""
        if self.model == "raw-lstm":
            return np.ascontiguousarray(X[:, self.channel_index_, :], dtype=np.float32)
        return self.features_.transform(X)

    # -- estimator ------------------------------------------------------------------------------
    def fit(self, X, y) -> StateModel:
        """Fit features and network on windows ``X`` with labels ``y``; returns ``self``."""
        X = np.asarray(X)
        if X.ndim != 3:
            raise PhriInputError("X", f"array of shape {X.shape}", "windows (n_windows, n_channels, n_timesteps)")
        self.channel_index_ = self._channel_index(X.shape[1])
        self.n_timesteps_in_ = X.shape[2]
        if self.model != "raw-lstm":
            names = list(self.channel_names) if self.channel_names is not None else None
            self.features_ = FrameFeatures(features=None if self.features is None else list(self.features),
                                           channels=self.channels, channel_names=names,
                                           sample_rate_hz=self.sample_rate_hz, n_frames=self.n_frames).fit(X)
        self.classifier_ = self._classifier().fit(self._inputs(X), np.asarray(y))
        self.classes_ = self.classifier_.classes_
        if not hasattr(self, "label_names_"):
            self.label_names_ = tuple(str(c) for c in self.classes_)
        return self

    def fit_windows(self, windows: WindowSet) -> StateModel:
        """Fit on a :class:`~phri.windows.WindowSet`, taking its geometry and label names."""
        self.set_params(window_ms=windows.window_ms, sample_rate_hz=windows.sample_rate_hz,
                        channel_names=tuple(windows.channels))
        if windows.label_names is not None:
            self.label_names_ = tuple(windows.label_names)
        return self.fit(windows.X, windows.y)

    def _check(self, X) -> np.ndarray:
        check_is_fitted(self, "classifier_")
        X = np.asarray(X)
        if X.ndim != 3 or X.shape[2] != self.n_timesteps_in_:
            raise PhriInputError("X", f"array of shape {X.shape}", f"windows of {self.n_timesteps_in_} samples as in fit")
        return X

    def predict_proba(self, X) -> np.ndarray:
        return self.classifier_.predict_proba(self._inputs(self._check(X)))

    def predict(self, X) -> np.ndarray:
        return self.classifier_.predict(self._inputs(self._check(X)))

    @property
    def n_features_(self) -> int:
        return len(self.features_.get_feature_names_out()) if self.model != "raw-lstm" else 0

    # -- file -----------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike, *, overwrite: bool = False, extra: dict[str, Any] | None = None) -> Path:
        """Write network, features, windowing and label names to one file (see :mod:`phri.models.export`)."""
        check_is_fitted(self, "classifier_")
        params = self.get_params(deep=False)
        params["features"] = None if params["features"] is None else list(params["features"])
        params["channel_names"] = None if params["channel_names"] is None else list(params["channel_names"])
        info = {"kind": KIND, "params": params, "label_names": list(self.label_names_),
                "n_timesteps": int(self.n_timesteps_in_), "window_samples": int(self.n_timesteps_in_)}
        if self.window_ms is not None:
            info["window_samples"] = window_length(self.window_ms, self.sample_rate_hz)
        info.update(extra or {})
        return save_model(self.classifier_, path, extra=info, overwrite=overwrite)


def load_state_model(path: str | os.PathLike) -> StateModel:
    """Read a :class:`StateModel` written by :meth:`StateModel.save`."""
    file = load_model(path)
    if file.extra.get("kind") != KIND:
        raise PhriInputError("path", str(path), f"a grinding state model file (kind {KIND!r})")
    params = dict(file.extra["params"])
    if isinstance(params.get("channels"), list):
        params["channels"] = tuple(params["channels"])
    model = StateModel(**params)
    probe = np.zeros((1, len(params["channel_names"] or [0] * 6), file.extra["n_timesteps"]))
    model.channel_index_ = model._channel_index(probe.shape[1])
    model.n_timesteps_in_ = file.extra["n_timesteps"]
    if model.model != "raw-lstm":
        model.features_ = FrameFeatures(features=params["features"], channels=model.channels,
                                        channel_names=params["channel_names"], sample_rate_hz=model.sample_rate_hz,
                                        n_frames=model.n_frames).fit(probe)
    model.classifier_ = file.estimator
    model.classes_ = file.estimator.classes_
    model.label_names_ = tuple(file.extra["label_names"])
    model.file_extra_ = file.extra
    return model
