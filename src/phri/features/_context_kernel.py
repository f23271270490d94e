"""The compiled kernels of the causal context (:mod:`phri.features.context`): double-double running sums.

Per chosen channel and horizon, the sum and the sum of squares of the newest ``N_h`` samples, each held as a
double-double (hi, lo: an error-free two-sum carries each addition's rounding), and one ``_values`` kernel that
turns them into the features of both layouts for all three forms: the batch windows (``_window_features``),
one pass over a stream at chosen instants (``_features_at``) and the streaming twin (``_push`` per sample).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from phri._kernel_types import any_layout_kernel
from phri.features.decay import decay_features

_I1, _F1, _F2 = types.int64[::1], types.float64[::1], types.float64[:, ::1]


@njit(cache=True, nogil=True, inline="always")
def _add(s, k, x):  # pragma: no cover - compiled
    """s[k] + s[k+1] (hi, lo) += x, with the rounding of hi + x carried into lo (Knuth's two-sum)."""
    hi = s[k]
    t = hi + x
    bp = t - hi
    s[k + 1] += (hi - (t - bp)) + (x - bp)
    s[k] = t


@njit(cache=True, nogil=True)
def _moments(sums, N, mean, std):  # pragma: no cover - compiled
    """Mean and SD per (channel, horizon) from the double-double sums ``(nc, n_h, 4)`` (S1 hi, lo, S2 hi, lo)."""
    for j in range(sums.shape[0]):
        for h in range(N.size):
            n = float(N[h])
            s = sums[j, h]
            hi1 = s[0] + s[1]
            lo1 = s[1] - (hi1 - s[0])                   # renormalised: hi1 = round(S1)
            m = hi1 / n
            var = ((s[2] - hi1 * m) + (s[3] - lo1 * m)) / n
            mean[j, h] = m + lo1 / n
            std[j, h] = np.sqrt(var) if var > 0.0 else 0.0


@njit(cache=True, nogil=True)
def _values(sums, N, hs, trend, group, tables, grid, out):  # pragma: no cover - compiled
    """Every channel's features from its running sums into ``out`` (the layout of ``context_feature_names``)."""
    nc, nh = sums.shape[0], N.size
    mean = np.empty((nc, nh))
    std = np.empty((nc, nh))
    _moments(sums, N, mean, std)
    L = nh - 1
    ref = np.zeros(nc)
    if trend:
        for g in range(nc):
            acc = 0.0
            for j in range(nc):
                if group[j] == g:
                    acc += mean[j, L] * mean[j, L] + std[j, L] * std[j, L]
            for j in range(nc):
                if group[j] == g:
                    ref[j] = np.sqrt(acc) + 1e-9
    o = 0
    for j in range(nc):
        m, sd = mean[j], std[j]
        if not trend:
            for h in range(nh):
                out[o + h] = m[h]
                out[o + nh + h] = sd[h]
            o += 2 * nh
        for h in range(1, nh):
            out[o + h - 1] = (m[0] - m[h]) / (abs(m[h]) + sd[h] + 1e-9)
            out[o + nh - 1 + h - 1] = sd[0] / (sd[h] + 1e-9)
        o += 2 * (nh - 1)
        if not trend:
            continue
        for a in range(1, nh):
            for b in range(a + 1, nh):
                out[o] = (m[a] - m[b]) / (abs(m[b]) + sd[b] + 1e-9)
                o += 1
        for h in range(nh):
            out[o + h] = m[h] / ref[j]
            out[o + nh + h] = sd[h] / ref[j]
        o += 2 * nh
        for k in range(tables.shape[0]):            # 1 % of the group's scale: no division by ~0
            decay_features(m[k + 1], m[k + 2], m[k + 3], hs[k + 1], hs[k + 2], tables[k], grid, 0.01 * ref[j], out, o)
            o += 4


@njit(cache=True, nogil=True)
def _push(x_t, start, stop, cidx, buf, sums, N, ist):  # pragma: no cover - compiled
    """Append samples ``x_t[:, start:stop]`` (``x_t`` ``(n_all_channels, n)``): running sums per (horizon,
    channel); ring ``buf`` ``(W, C)``."""
    W = buf.shape[0]
    for i in range(start, stop):
        pos = ist[0]
        seen = ist[1]
        for j in range(cidx.size):
            x = np.float64(x_t[cidx[j], i])
            for h in range(N.size):
                s = sums[j, h]
                _add(s, 0, x)
                _add(s, 2, x * x)                      # a float32 squared is exact in float64
                if seen >= N[h]:
                    old = buf[(pos - N[h] + W) % W, j]
                    _add(s, 0, -old)
                    _add(s, 2, -old * old)
            buf[pos, j] = x
        ist[0] = pos + 1 if pos + 1 < W else 0
        ist[1] = seen + 1


def _window_features_py(X, cidx, N, hs, trend, group, tables, grid, out):  # pragma: no cover - compiled
    """Batch: direct double-double sums over the newest ``N_h`` samples of each window ``X`` ``(n, C, T)``, float32
    or float64 in any layout (one compile per dtype: :mod:`phri._kernel_types`)."""
    T = X.shape[2]
    sums = np.zeros((cidx.size, N.size, 4))
    for w in range(X.shape[0]):
        sums[:] = 0.0
        for j in range(cidx.size):
            for h in range(N.size):
                s = sums[j, h]
                for t in range(T - N[h], T):
                    x = np.float64(X[w, cidx[j], t])
                    _add(s, 0, x)
                    _add(s, 2, x * x)
        _values(sums, N, hs, trend, group, tables, grid, out[w])



_window_features = any_layout_kernel(_window_features_py, 3, (_I1, _I1, _F1, types.boolean, _I1, _F2, _F1, _F2),
                                     nogil=True)

@njit(cache=True, nogil=True)
def _features_at(x_t, cidx, N, hs, trend, group, tables, grid, ends, out):  # pragma: no cover - compiled
    """One streaming pass over ``x_t`` ``(C_all, n)``; the features at each instant of sorted ``ends``."""
    W = N[N.size - 1]
    buf = np.zeros((W, cidx.size))
    sums = np.zeros((cidx.size, N.size, 4))
    ist = np.zeros(2, np.int64)
    done = np.int64(0)     # not the literal 0: _push would compile once more for it
    for k in range(ends.size):
        e = ends[k] + 1
        _push(x_t, done, e, cidx, buf, sums, N, ist)
        done = e
        _values(sums, N, hs, trend, group, tables, grid, out[k])
