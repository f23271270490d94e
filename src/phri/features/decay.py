"""Exponential-decay extrapolation from three nested trailing means (the context features' ``trend`` layout).

A signal approaching a steady value as ``F* + u exp(-t/tau)`` has the trailing mean over its newest ``h``
seconds ``M_h = F* + u f_h(tau)``, ``f_h(tau) = (exp(h/tau) - 1) / (h/tau)``. The ratio
``R = (M_a - M_b) / (M_b - M_c)`` of three nested means depends on ``tau`` alone and increases with it, so a
table on a log grid of ``tau`` inverts it; then ``u = (M_a - M_b) / (f_a - f_b)`` and ``F* = M_a - u f_a``.
See :mod:`phri.features.context` and docs/features.md.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["LOG_TAU", "decay_features", "decay_tables", "triples"]

#: The decay-time grid of the extrapolation, ln(s): 3 ms ... 316 s, log-spaced.
LOG_TAU = np.linspace(np.log(10 ** -2.5), np.log(10 ** 2.5), 400)


def triples(n_horizons: int) -> list[tuple[int, int, int]]:
    """The consecutive horizon triples of the extrapolation (the shortest horizon, 5 ms, left out: too noisy)."""
    return [(k, k + 1, k + 2) for k in range(1, n_horizons - 2)]


def decay_tables(horizons: np.ndarray, sample_rate_hz: float) -> np.ndarray:
    """``R(tau)`` on :data:`LOG_TAU` for each triple, ``(n_triples, grid)``, increasing in ``tau`` (tested)."""
    tau = np.exp(LOG_TAU)
    h = horizons / float(sample_rate_hz)
    f = [np.expm1(hk / tau) / (hk / tau) for hk in h]
    rows = [(f[a] - f[b]) / (f[b] - f[c]) for a, b, c in triples(h.size)]
    return np.array(rows).reshape(len(rows), LOG_TAU.size)


@njit(cache=True, nogil=True, inline="always")
def _clip(x, lo, hi):  # pragma: no cover - compiled
    return min(max(x, lo), hi)


@njit(cache=True, nogil=True, inline="always")
def _f(h, tau):  # pragma: no cover - compiled
    x = h / tau
    return 1.0 + 0.5 * x if x < 1e-9 else math.expm1(min(x, 700.0)) / x


@njit(cache=True, nogil=True)
def _log_tau(table, grid, r):  # pragma: no cover - compiled
    """Invert the increasing ``table`` (``R`` on ``grid`` of log tau) at ``r``, clipped to its range, linearly."""
    G = table.size
    if r <= table[0]:
        return grid[0]
    if r >= table[G - 1]:
        return grid[G - 1]
    lo, hi = 0, G - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if table[mid] <= r:
            lo = mid
        else:
            hi = mid
    w = (r - table[lo]) / (table[hi] - table[lo])
    return grid[lo] + w * (grid[hi] - grid[lo])


@njit(cache=True, nogil=True)
def decay_features(m_a, m_b, m_c, h_a, h_b, table, grid, floor, out, o):  # pragma: no cover - compiled
    """``out[o:o + 4]`` = R (clipped to +-2), ln tau, excess ``u / (|F*| + floor)`` (-2 ... 5), ``F* / (|M_c| + floor)`` (+-5)."""
    num = m_a - m_b
    den = m_b - m_c
    r = num / den if abs(den) > 1e-12 else 0.0
    tau = np.exp(_log_tau(table, grid, r))
    fa = _f(h_a, tau)
    u = num / (fa - _f(h_b, tau))
    steady = m_a - u * fa
    out[o] = _clip(r, -2.0, 2.0)
    out[o + 1] = np.log(tau)
    out[o + 2] = _clip(u / (abs(steady) + floor), -2.0, 5.0)
    out[o + 3] = _clip(steady / (abs(m_c) + floor), -5.0, 5.0)
