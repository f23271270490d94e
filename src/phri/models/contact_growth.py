"""A second onset statistic beside the contact detector's CUSUM: a GLR matched to a push's growing first milliseconds.

Physics. A hand's push starts as a minimum-jerk movement (``phri.grinding``'s person): its force rises as
``F(t) = F_max (10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / T``, so at first like ``t^3``, and the residual the
push moves (:mod:`phri.models.contact_detector`) as ``d(t) = F(t) v`` along the push's direction ``v`` in the five
person-sensitive components. The CUSUM sums ``d^T C^-1 d - drift``: the whitened statistic grows as ``F^2`` (``t^6``),
and its first milliseconds, below the drift, count against it; at the labels' 1 N a fast push has not summed to the
threshold yet. The generalised likelihood ratio (Willsky & Jones 1976) for a signal of known shape ``g`` and unknown
amplitude and direction in Gaussian noise of covariance ``C`` over a window of ``W`` samples is

    ``T = (sum_i g_i d_i)^T C^-1 (sum_i g_i d_i) / sum_i g_i^2``,

the energy of the window's residual projected on the growing shape ``g_i = (i / W)^3`` (the onset at the window's
start): it weighs each sample by how much of the push it can carry, so the newest, largest ones count most and the
noise before the push does not subtract. ``T`` is ``chi^2_5`` for white noise; the residual is low-passed (its
samples correlated), so the threshold is calibrated on the training stream's robot-only grinding
(:func:`phri.models.contact_calibration.calibrate_growth`), not taken from the table.

The state ``ring`` (``W + 1``, 5): the window of residuals, and in its last row the write position and the count.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from phri._linalg import quadratic_form
from phri.models.contact_detector_config import _N

__all__ = ["growth_shape", "new_ring", "statistic"]


def growth_shape(window_n: int) -> np.ndarray:
    """The matched shape ``g_i = (i / W)^3``, ``i = 1..W``, over ``sqrt(sum g^2)`` (unit norm).

    >>> g = growth_shape(4); g.round(3).tolist(), round(float(g @ g), 6)
    ([0.014, 0.114, 0.386, 0.915], 1.0)
    """
    g = (np.arange(1, window_n + 1, dtype=np.float64) / window_n) ** 3
    return g / np.sqrt(g @ g)


def new_ring(window_n: int) -> np.ndarray:
    """An empty window of ``window_n`` residuals (and the row of its position and count)."""
    return np.zeros((window_n + 1, _N))


@njit(cache=True, nogil=True)
def statistic(ring, g, d, Ci, s):  # pragma: no cover - compiled
    """The residual ``d`` (5,) into the window ``ring``; returns ``T`` (0 until the window is full). ``s`` (5,):
    scratch."""
    w = g.size
    pos, count = int(ring[w, 0]), ring[w, 1]
    for j in range(_N):
        ring[pos, j] = d[j]
    pos = (pos + 1) % w
    ring[w, 0], ring[w, 1] = pos, min(count + 1.0, w)
    if count + 1.0 < w:
        return 0.0
    for j in range(_N):
        s[j] = 0.0
    for i in range(w):          # the oldest sample (at pos) gets g[0], the newest g[w - 1]
        r = (pos + i) % w
        for j in range(_N):
            s[j] += g[i] * ring[r, j]
    return quadratic_form(Ci, s)


@njit(cache=True, nogil=True)
def clear(ring):  # pragma: no cover - compiled
    """Forget the window (the gate is on: the pass's ratios are being learnt, its residuals are not a push's)."""
    w = ring.shape[0] - 1
    ring[w, 0], ring[w, 1] = 0.0, 0.0
