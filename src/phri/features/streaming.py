"""The 16 features over a sliding window, updated sample by sample (for the online classifier).

:class:`StreamingFeatures` keeps the last ``n_timesteps`` samples of one channel
and running sums from which every feature of :mod:`phri.features.matrix` is
read in O(1) - equal to the batch value on the same window to ~1e-12 relative
(tested to 1e-9). River's contract: :meth:`~StreamingFeatures.update` changes
the state in place, :meth:`~StreamingFeatures.values` has no side effects.

Per sample (after the window has filled), in compiled code:

* shifted power sums ``S_p = sum (x - K)^p``, ``p = 1..4``, with a reference
  ``K`` near the window mean, so that the central moments do not cancel
  catastrophically when the force mean is far larger than its spread;
  ``sum |x|``, ``sum sqrt|x|``, ``sum x^2``;
* time-weighted sums ``sum t (x - K)``, ``sum t^2 (x - K)`` with centred time,
  updated for the one-sample shift in O(1), and the same per sub-window;
* a monotone deque for ``max |x|`` (amortised O(1));
* a run length of equal samples, so constant windows take the batch's exact
  edge values.

The sums are recomputed from the buffer about a new ``K`` (O(n_timesteps)) every
``n_timesteps`` samples, and sooner when a cheap O(1) bound says the rounding of
the add/remove updates could show: the mean has moved more than two standard
deviations from ``K``, or a sample added since is larger than ``sqrt(7 N)``
window standard deviations (so its rounding would reach ~1e-11 of the fourth
moment), or ``max|x|`` since then dwarfs the window's ``sum |x|`` or
``sum x^2`` (a large force followed by a near-zero one). Each trigger needs the
spread to have fallen or the mean to have moved since the last recomputation,
so the cost stays O(1) amortised on force signals (measured in
``benchmarks/bench_features.py``).

One instance follows one channel; run one per channel for several. Values are
defined only once ``n_timesteps`` samples have arrived.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from phri.errors import PhriInputError
from phri.features._streaming_kernel import (
    _N_FLOAT,
    _N_INT,
    _SEEN,
    _push_block,
    _push_one,
    _push_rows,
    _values,
    _values_at,
)
from phri.features.contact_dynamics import N_SUBWINDOWS, subwindow_bounds
from phri.features.matrix import FEATURE_NAMES, check_feature_names

__all__ = ["StreamingFeatures"]


def _sum_sq_centred(n: int) -> float:
    t = np.arange(n, dtype=np.float64) - (n - 1) / 2.0
    return float(t @ t)


class StreamingFeatures:
    """Features of the last ``n_timesteps`` samples of one channel, updated per sample.

    Parameters
    ----------
    n_timesteps : int
        Window length in samples (e.g. 140 for 20 ms at 7 kHz).
    sample_rate_hz : float
        Sample rate, for the contact features (per second); required (it comes from the data).
    features : names among :data:`~phri.features.matrix.FEATURE_NAMES` (default all 16).
    n_subwindows : int
        Sub-windows of ``slope_range``.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.features import extract_features
    >>> x = np.random.default_rng(0).normal(20.0, 1.0, 500)
    >>> sf = StreamingFeatures(35, sample_rate_hz=7000.0)
    >>> sf.update_many(x[:-1]); sf.update(x[-1])
    >>> batch = extract_features(x[None, None, -35:], channels="fz_n", sample_rate_hz=7000.0).X[0]
    >>> bool(np.allclose(sf.values(), batch, rtol=1e-9, atol=0))
    True
    """

    def __init__(self, n_timesteps: int, *, sample_rate_hz: float | None = None,
                 features: Sequence[str] | None = None, n_subwindows: int = N_SUBWINDOWS):
        if isinstance(n_timesteps, bool) or not isinstance(n_timesteps, (int, np.integer)) or n_timesteps < 1:
            raise PhriInputError("n_timesteps", n_timesteps, "a positive whole number of samples")
        if isinstance(sample_rate_hz, bool) or not isinstance(sample_rate_hz, (int, float)) or not sample_rate_hz > 0:
            raise PhriInputError("sample_rate_hz", sample_rate_hz, "a positive number of samples per second")
        if isinstance(n_subwindows, bool) or not isinstance(n_subwindows, (int, np.integer)) or n_subwindows < 1:
            raise PhriInputError("n_subwindows", n_subwindows, "a positive whole number")
        self.n_timesteps = int(n_timesteps)
        self.sample_rate_hz = float(sample_rate_hz)
        self.n_subwindows = int(n_subwindows)
        self.names = check_feature_names(features)
        self._pick = np.array([FEATURE_NAMES.index(n) for n in self.names], dtype=np.int64)
        T = self.n_timesteps
        bounds = subwindow_bounds(T, self.n_subwindows).astype(np.int64)
        n_sub = bounds.size - 1
        t = np.arange(T, dtype=np.float64) - (T - 1) / 2.0
        p = t * t - (t @ t) / T
        sub_denoms = [_sum_sq_centred(int(b - a)) for a, b in zip(bounds[:-1], bounds[1:])]
        self._denoms = np.array([t @ t, p @ p, (t @ t) / T, *sub_denoms])
        self._ints_head = np.concatenate([np.zeros(_N_INT, dtype=np.int64), [T, n_sub], bounds])
        self._F = np.zeros(_N_FLOAT + 2 * T + 2 * n_sub + self._denoms.size)  # f | buffer | deque values | sub sums | denoms
        self._I = np.zeros(self._ints_head.size + T, dtype=np.int64)        # state | T, n_sub | bounds | deque indices
        self._out = np.empty(len(FEATURE_NAMES))
        self.reset()

    def reset(self) -> None:
        """Forget every sample."""
        self._F[:] = 0.0
        self._F[self._F.size - self._denoms.size:] = self._denoms
        self._I[:] = 0
        self._I[:self._ints_head.size] = self._ints_head

    @property
    def n_seen(self) -> int:
        """Samples received since the start (or the last :meth:`reset`)."""
        return int(self._I[_SEEN])

    @property
    def is_ready(self) -> bool:
        """Whether a full window has arrived, so that :meth:`values` is defined."""
        return self._I[_SEEN] >= self.n_timesteps

    def update(self, x: float) -> None:
        """Append one sample (finite, in the channel's unit)."""
        if not _push_one(float(x), self._F, self._I):
            raise PhriInputError("x", x, "a finite sample")

    def update_many(self, xs: np.ndarray) -> None:
        """Append a block of samples, oldest first (the same result as one :meth:`update` each)."""
        xs = np.asarray(xs)
        if xs.ndim != 1 or not np.issubdtype(xs.dtype, np.number):
            raise PhriInputError("xs", f"array of shape {xs.shape} and dtype {xs.dtype}", "a 1-D array of samples")
        bad = _push_block(xs, self._F, self._I)
        if bad >= 0:
            raise PhriInputError("x", float(xs[bad]), f"a finite sample (sample {bad} of the block; the samples before it were kept)")

    def update_range(self, samples_t: np.ndarray, channel: int, start: int, stop: int) -> None:
        """:meth:`update_many` of ``samples_t[channel, start:stop]`` (``samples_t`` ``(n_channels, n)``); allocates
        nothing (the online classifier's path)."""
        bad = _push_rows(samples_t, channel, start, stop, self._F, self._I)
        if bad >= 0:
            raise PhriInputError("x", float(samples_t[channel, bad]), f"a finite sample (sample {bad} of the block; "
                                 "the samples before it were kept)")

    def all_values_into(self, out: np.ndarray, k: int = 0) -> None:
        """All 16 features (:data:`~phri.features.matrix.FEATURE_NAMES` order, not :attr:`names`) into
        ``out[16 k:16 (k + 1)]``; allocates nothing."""
        if self._I[_SEEN] < self.n_timesteps:
            raise PhriInputError("n_seen", self.n_seen, f"at least n_timesteps = {self.n_timesteps} samples before features are defined")
        _values_at(self._F, self._I, self.sample_rate_hz, out, k)

    def values(self) -> np.ndarray:
        """The features of the current window, in :attr:`names` order (a new array; no side effects)."""
        if self._I[_SEEN] < self.n_timesteps:
            raise PhriInputError("n_seen", self.n_seen, f"at least n_timesteps = {self.n_timesteps} samples before features are defined")
        out = np.empty(len(FEATURE_NAMES))
        _values(self._F, self._I, self.sample_rate_hz, out)
        return out if self._pick.size == out.size else out[self._pick]

    def as_dict(self) -> dict[str, float]:
        """:meth:`values` keyed by feature name."""
        return dict(zip(self.names, self.values().tolist()))

    def __repr__(self) -> str:
        return (f"StreamingFeatures({self.n_timesteps} samples at {self.sample_rate_hz:g} Hz, {len(self.names)} features, "
                f"{self.n_seen} seen)")
