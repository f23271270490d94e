"""scikit-learn transformers from window batches to features.

* :class:`WindowFeatures`: ``(n_windows, n_channels, n_timesteps)`` ->
  ``(n_windows, n_features)``, the flat matrix for a forest or a selector;
* :class:`FrameFeatures`: each window cut into ``n_frames`` equal frames, the
  features of every frame -> ``(n_windows, n_features, n_frames)``, i.e. a
  feature *sequence* in phri's ``(n, channels, timesteps)`` convention that an
  LSTM reads one frame per step. ``n_frames=1`` is one step holding the whole
  window's feature vector.

Both are stateless (``fit`` only validates and records the input shape) and
follow scikit-learn's contract: keyword parameters stored unchanged, learned
attributes ending in ``_``, usable in a :class:`~sklearn.pipeline.Pipeline`,
clonable and picklable.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from phri.errors import PhriInputError
from phri.features.contact_dynamics import N_SUBWINDOWS
from phri.features.matrix import extract_features

__all__ = ["WindowFeatures", "FrameFeatures"]


def _check_windows(X, where: str) -> np.ndarray:
    X = np.asarray(X)
    if X.ndim != 3 or X.shape[0] < 1 or X.shape[2] < 1 or not np.issubdtype(X.dtype, np.number):
        raise PhriInputError("X", f"array of shape {X.shape} and dtype {X.dtype}",
                             "windows of shape (n_windows, n_channels, n_timesteps)", where=where)
    return X


class WindowsTransformer(TransformerMixin, BaseEstimator):
    """A stateless transformer of windows ``(n, channels, T)`` with named outputs (``feature_names_out_``)."""

    def get_feature_names_out(self, input_features=None) -> np.ndarray:
        """The feature names (``"mean"``, or ``"fx_n:mean"`` for several channels)."""
        check_is_fitted(self, "feature_names_out_")
        return self.feature_names_out_.copy()

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        return tags


class _WindowTransformer(WindowsTransformer):
    """Shared parameters and validation of the two window transformers."""

    def __init__(self, *, features: Sequence[str] | None = None, channels: str | int | Sequence[str | int] | None = None,
                 channel_names: Sequence[str] | None = None, sample_rate_hz: float | None = None,
                 n_subwindows: int = N_SUBWINDOWS):
        self.features = features
        self.channels = channels
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.n_subwindows = n_subwindows

    def _extract(self, X: np.ndarray):
        return extract_features(X, channels=self.channels, features=self.features, sample_rate_hz=self.sample_rate_hz,
                                channel_names=self.channel_names, n_subwindows=self.n_subwindows)

    def _fit_shape(self, X) -> np.ndarray:
        X = _check_windows(X, f"{type(self).__name__}.fit")
        probe = self._extract(X[:1, :, : self._frame_length(X.shape[2])])
        self.n_channels_in_ = X.shape[1]
        self.n_timesteps_in_ = X.shape[2]
        self.feature_names_out_ = np.array(probe.names, dtype=object)
        return X

    def _check_transform(self, X) -> np.ndarray:
        check_is_fitted(self, "feature_names_out_")
        X = _check_windows(X, f"{type(self).__name__}.transform")
        if X.shape[1] != self.n_channels_in_:
            raise PhriInputError("X", f"{X.shape[1]} channels", f"{self.n_channels_in_} channels, as in fit",
                                 where=f"{type(self).__name__}.transform")
        return X

    def _frame_length(self, n_timesteps: int) -> int:
        return n_timesteps


class WindowFeatures(_WindowTransformer):
    """Windows ``(n_windows, n_channels, n_timesteps)`` -> features ``(n_windows, n_features)``.

    Parameters
    ----------
    features : names among :data:`~phri.features.FEATURE_NAMES` (default all 16, paper order), or
        ``channel:feature`` pairs (:func:`~phri.features.parse_feature_names`).
    channels : channel name(s), index(es) or ``"all"`` (default: every channel).
    channel_names : the input's channel names (required for several channels: names come from the data).
    sample_rate_hz : the windows' rate, for the contact features (required).
    n_subwindows : sub-windows of ``slope_range``.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.recording import WRENCH_CHANNELS
    >>> X = np.random.default_rng(0).normal(10.0, 1.0, (4, 6, 35))
    >>> wf = WindowFeatures(features=["mean", "std", "slope"], channels="fz_n", channel_names=WRENCH_CHANNELS,
    ...                     sample_rate_hz=7000.0).fit(X)
    >>> wf.transform(X).shape, list(wf.get_feature_names_out())
    ((4, 3), ['mean', 'std', 'slope'])
    >>> WindowFeatures(features=["mean"], channel_names=WRENCH_CHANNELS, sample_rate_hz=7000.0).fit(X).transform(X).shape
    (4, 6)
    """

    def fit(self, X, y=None):
        """Validate the parameters and record the input shape; returns ``self``."""
        self._fit_shape(X)
        return self

    def transform(self, X) -> np.ndarray:
        """The features of each window, float64 ``(n_windows, n_features)``."""
        return self._extract(self._check_transform(X)).X


class FrameFeatures(_WindowTransformer):
    """Windows cut into ``n_frames`` frames, features per frame -> ``(n_windows, n_features, n_frames)``.

    Each window of ``T`` samples gives ``n_frames`` equal frames of ``T // n_frames``
    samples in time order; when ``T`` is not a multiple, the oldest
    ``T % n_frames`` samples are dropped (the newest data matter most online).
    Frame ``j`` of the output is ``WindowFeatures`` on frame ``j``; with
    ``n_frames=1`` the output is the whole window's vector as a single step.

    Parameters
    ----------
    n_frames : int
        Frames per window (1 to ``n_timesteps``).
    features, channels, channel_names, sample_rate_hz, n_subwindows
        As :class:`WindowFeatures` (``slope_range`` uses sub-windows of each frame).

    Examples
    --------
    >>> import numpy as np
    >>> X = np.random.default_rng(0).normal(10.0, 1.0, (4, 1, 70))
    >>> FrameFeatures(n_frames=5, channels="fz_n", sample_rate_hz=7000.0).fit_transform(X).shape   # 5 frames of 14
    (4, 16, 5)
    >>> FrameFeatures(n_frames=1, channels="fz_n", sample_rate_hz=7000.0).fit_transform(X).shape
    (4, 16, 1)
    """

    def __init__(self, *, n_frames: int = 1, features: Sequence[str] | None = None,
                 channels: str | int | Sequence[str | int] | None = None, channel_names: Sequence[str] | None = None,
                 sample_rate_hz: float | None = None, n_subwindows: int = N_SUBWINDOWS):
        super().__init__(features=features, channels=channels, channel_names=channel_names,
                         sample_rate_hz=sample_rate_hz, n_subwindows=n_subwindows)
        self.n_frames = n_frames

    def _frame_length(self, n_timesteps: int) -> int:
        n = self.n_frames
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= n_timesteps:
            raise PhriInputError("n_frames", n, f"a whole number from 1 to n_timesteps = {n_timesteps}")
        return n_timesteps // n

    def fit(self, X, y=None):
        """Validate the parameters and record the input shape; returns ``self``."""
        self._fit_shape(X)
        return self

    def transform(self, X) -> np.ndarray:
        """Per-frame features, float64 ``(n_windows, n_features, n_frames)``."""
        X = self._check_transform(X)
        n_windows, n_channels, T = X.shape
        L = self._frame_length(T)
        frames = X[:, :, T - L * self.n_frames:].reshape(n_windows, n_channels, self.n_frames, L)
        frames = frames.transpose(0, 2, 1, 3).reshape(n_windows * self.n_frames, n_channels, L)  # (n * frames, C, L)
        F = self._extract(frames).X                                                            # (n * frames, F)
        return F.reshape(n_windows, self.n_frames, -1).transpose(0, 2, 1).copy()               # (n, F, frames)
