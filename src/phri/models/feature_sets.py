"""The registry of feature sets: what a model kind reads from a window, declared once.

A :class:`FeatureSet` turns a :class:`~phri.models.StateModel`'s windows
``(n, channels, timesteps)`` into its network's input ``(n, n_inputs, n_steps)``:
``build(model)`` returns an unfitted transformer (scikit-learn's ``fit`` /
``transform``), and ``streaming(model)``, when the set has one, an O(1)-per-sample
twin for the online classifier (``push(samples_t)``, ``values()``, ``reset()``)
that gives the same input for the newest window. A model kind names its set in
:attr:`phri.models.ModelKind.reads`. Built in: ``"features"`` (the selected
features of each frame, :class:`~phri.features.FrameFeatures`; streaming when
``n_frames == 1``), ``"raw"`` (the chosen channels' samples, :class:`RawChannels`) and
``"context"`` (causal multi-scale context, :mod:`phri.features.context`; streaming always).

Examples
--------
>>> feature_sets()
('features', 'raw', 'context')
>>> import numpy as np
>>> RawChannels(index=[2]).fit(np.zeros((1, 6, 4))).transform(np.ones((3, 6, 4))).shape
(3, 1, 4)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numba import njit
from sklearn.base import BaseEstimator, TransformerMixin

from phri._registry import Registry
from phri.errors import PhriInputError

__all__ = ["FeatureSet", "RawChannels", "StreamContext", "StreamFeatures", "feature_set", "feature_sets",
           "predict_at_instants", "register_feature_set", "registered_feature_set"]


@dataclasses.dataclass(frozen=True)
class FeatureSet:
    """One way of turning windows into a network's input.

    Attributes
    ----------
    name : what :attr:`phri.models.ModelKind.reads` names
    build : ``build(model) -> transformer``: unfitted, fitted on the training windows in ``StateModel.fit``
        (and on a probe window when a model file is loaded), ``transform(X) -> (n, n_inputs, n_steps)``
    streaming : ``streaming(model) -> streamer or None``: the online twin updated in O(1) per
        sample, or ``None`` where this model's settings have none (then the online
        classifier transforms the ring buffer's window)
    description : one line for the docs
    at_instants : ``at_instants(model, samples, ends) -> (len(ends), n_inputs, n_steps)``: the network's
        inputs at the instants ``ends`` of one continuous stream ``samples`` ``(n, channels)``, as the
        window ending at each would give, without materialising the windows (sets whose window is long:
        ``"context"``); ``None``: cut the windows
    """

    name: str
    build: Callable[[Any], Any]
    streaming: Callable[[Any], Any] | None = None
    description: str = ""
    at_instants: Callable[[Any, Any, Any], Any] | None = None


_SETS: Registry[FeatureSet] = Registry("feature set", field="reads")


def register_feature_set(fs: FeatureSet, *, replace: bool = False) -> FeatureSet:
    """Add ``fs`` to the registry (``replace=True`` to redefine a name); returns it."""
    return _SETS.register(fs.name, fs, replace=replace)


def registered_feature_set(fs: FeatureSet):
    """Register ``fs`` for the duration of a ``with`` block (tests, notebooks)."""
    return _SETS.registered(fs.name, fs)


def feature_set(name: str) -> FeatureSet:
    """The registered feature set ``name``; a clear error naming the registered ones otherwise."""
    return _SETS.get(name)


def feature_sets() -> tuple[str, ...]:
    return _SETS.names()


class RawChannels(TransformerMixin, BaseEstimator):
    """Windows -> the samples of the channels at ``index``, float32 C-ordered ``(n, len(index), timesteps)``."""

    def __init__(self, *, index: Sequence[int] = (0,)):
        self.index = index

    def fit(self, X, y=None) -> RawChannels:
        self.index_ = [int(i) for i in self.index]
        self.n_channels_in_ = int(np.shape(X)[1])
        return self

    def transform(self, X) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(X)[:, self.index_, :], dtype=np.float32)


class StreamFeatures:
    """The frame features of the newest window from :class:`~phri.features.StreamingFeatures` (``n_frames == 1``)."""

    def __init__(self, model):
        from phri.features import FEATURE_NAMES, StreamingFeatures

        ff = model.features_
        names = [str(n) for n in ff.get_feature_names_out()]
        wanted = [model.channel_names_[i] for i in model.channel_index_]
        self.channels = np.array(model.channel_index_, dtype=np.int64)
        self.streams = [StreamingFeatures(model.n_timesteps_in_, sample_rate_hz=float(model.sample_rate_hz),
                                          n_subwindows=int(ff.n_subwindows)) for _ in wanted]
        pick = []
        for name in names:  # "mean" (one channel) or "fz_n:mean"
            channel, _, feature = name.rpartition(":")
            k = wanted.index(channel) if channel else 0
            pick.append(k * len(FEATURE_NAMES) + FEATURE_NAMES.index(feature))
        self.pick = np.array(pick, dtype=np.int64)
        self.n_features = self.pick.size
        self._all = np.empty(len(self.streams) * len(FEATURE_NAMES))  # every feature of every channel

    def reset(self) -> None:
        for s in self.streams:
            s.reset()

    def push(self, samples_t: np.ndarray) -> None:
        """``samples_t``: ``(n_channels, n)``, every channel of the stream."""
        self.push_range(samples_t, 0, samples_t.shape[1])

    def push_range(self, samples_t: np.ndarray, start: int, stop: int) -> None:
        """:meth:`push` of ``samples_t[:, start:stop]``; allocates nothing."""
        k = 0
        while k < len(self.streams):  # (not zip: an iterator object per call)
            self.streams[k].update_range(samples_t, self.channels[k], start, stop)
            k += 1

    def values_into(self, out: np.ndarray) -> np.ndarray:
        """:meth:`values` into ``out`` ``(n_features,)`` float64 (flat); allocates nothing."""
        k = 0
        while k < len(self.streams):
            self.streams[k].all_values_into(self._all, k)
            k += 1
        _take(self._all, self.pick, out)
        return out

    def values(self) -> np.ndarray:
        """The network's input of the newest window, ``(n_features, 1)``."""
        if len(self.streams) == 1:
            return self.streams[0].values()[self.pick][:, None]
        return np.concatenate([s.values() for s in self.streams])[self.pick][:, None]


@njit(cache=True, nogil=True)
def _take(values, pick, out):  # pragma: no cover - compiled
    for i in range(pick.size):
        out[i] = values[pick[i]]


def _no_feature_params(model, name: str) -> None:
    if model.feature_params:
        raise PhriInputError("feature_params", model.feature_params, f"none for the {name!r} feature set (it takes no settings)")


def _frame_features(model):
    from phri.features import FrameFeatures

    _no_feature_params(model, "features")

    return FrameFeatures(features=None if model.features is None else list(model.features), channels=model.channels,
                         channel_names=None if model.channel_names is None else list(model.channel_names),
                         sample_rate_hz=model.sample_rate_hz, n_frames=model.n_frames)


register_feature_set(FeatureSet(
    name="features", build=_frame_features,
    streaming=lambda model: StreamFeatures(model) if model.n_frames == 1 else None,
    description="the selected features of each of n_frames frames (13 time-domain + 3 contact-dynamics)"))
register_feature_set(FeatureSet(
    name="raw", build=lambda model: _no_feature_params(model, "raw") or RawChannels(index=list(model.channel_index_)),
    description="the raw samples of the chosen channels"))


class StreamContext:
    """The context features at the newest sample from :class:`~phri.features.context.ContextStream`."""

    def __init__(self, model):
        from phri.features.context import ContextStream

        self.stream = ContextStream(model.features_)
        self.reset = self.stream.reset
        self.push = self.stream.push
        self.push_range = self.stream.push_range
        self.n_features = len(model.features_.feature_names_out_)

    def values(self) -> np.ndarray:
        """The network's input at the newest sample, ``(n_features, 1)``."""
        return self.stream.values()[:, None]

    def values_into(self, out: np.ndarray) -> np.ndarray:
        """:meth:`values` into ``out`` ``(n_features,)`` float64 (flat); allocates nothing."""
        return self.stream.values_into(out)


def _context_features(model):
    from phri.features.context import ContextFeatures

    context_ms = model.window_ms if model.window_ms is not None else 1e3 * model.n_timesteps_in_ / model.sample_rate_hz
    params = dict(model.feature_params or {})
    if unknown := sorted(set(params) - {"layout", "ladder_ms"}):
        raise PhriInputError("feature_params", unknown, "the context feature set's settings: 'layout', 'ladder_ms'")
    return ContextFeatures(**params, channel_names=list(model.channel_names_), sample_rate_hz=float(model.sample_rate_hz),
                           channels=[model.channel_names_[i] for i in model.channel_index_], context_ms=context_ms,
                           features=() if model.features is None else list(model.features))


def _context_at_instants(model, samples, ends):
    from phri.features.context import causal_context

    return causal_context(samples, ends, model.features_)[:, :, None]


def predict_at_instants(model, samples: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """A fitted model's decisions at the instants ``ends`` of the stream ``samples`` ``(n, model's channels)``
    (the windows ending there: :attr:`FeatureSet.at_instants` where the set has it, else cut)."""
    at = feature_set(model.kind.reads).at_instants
    if at is not None:
        return model.classifier_.predict(at(model, samples, np.asarray(ends)))
    T = int(model.n_timesteps_in_)
    return model.predict(np.stack([np.asarray(samples)[e - T + 1:e + 1].T for e in ends]).astype(np.float32))


register_feature_set(FeatureSet(
    name="context", build=_context_features, streaming=StreamContext, at_instants=_context_at_instants,
    description="causal multi-scale context at the newest sample: level and spread over 5 ms ... the window, "
                "and the newest level relative to each (phri.features.context)"))
