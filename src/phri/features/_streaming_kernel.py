"""The compiled kernels of :class:`~phri.features.streaming.StreamingFeatures`: one channel's window state.

The state is packed in two arrays (``F`` float64, ``I`` int64; :func:`_unpack` gives views of its parts):
the ring buffer of the window, shifted power sums about a reference ``K``, time-weighted sums (also per
sub-window), a monotone deque for ``max |x|``, the run length of equal samples. ``_push`` appends one sample
in O(1) and recomputes the sums about a new ``K`` when :func:`_needs_recentre` says the rounding could show;
``_values`` reads the 16 features. Why and when it recentres: :mod:`phri.features.streaming`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from phri.features.time_domain import finish_time_domain


# Layout of the float state vector.
_K, _S1, _S2, _S3, _S4, _SABS, _SSQRT, _SSQ, _ST, _STT, _LAST, _E, _A = range(13)
_N_FLOAT = 13
# Layout of the int state vector.
_HEAD, _SEEN, _SINCE, _RUN, _DQ_FRONT, _DQ_COUNT = range(6)
_N_INT = 6


@njit(cache=True, nogil=True, inline="always")
def _wrap(i, T):  # pragma: no cover - compiled
    """``i % T`` for ``0 <= i < 2 T`` (cheaper than a division on the per-sample path)."""
    return i - T if i >= T else i


@njit(cache=True, nogil=True)
def _recentre(buf, f, sub, bounds, ist):  # pragma: no cover - compiled
    T = buf.size
    head = ist[_HEAD]
    total = 0.0
    for i in range(T):
        total += buf[(head + i) % T]
    K = total / T
    h = (T - 1) / 2.0
    s1 = s2 = s3 = s4 = sa = sq = ss = st = stt = emax = amax = 0.0
    for i in range(T):
        v = buf[(head + i) % T]
        e = v - K
        e2 = e * e
        emax = max(emax, e2)
        amax = max(amax, abs(v))
        t = i - h
        s1 += e
        s2 += e2
        s3 += e2 * e
        s4 += e2 * e2
        a = abs(v)
        sa += a
        sq += np.sqrt(a)
        ss += v * v
        st += t * e
        stt += t * t * e
    f[_K] = K
    f[_S1] = s1
    f[_S2] = s2
    f[_S3] = s3
    f[_S4] = s4
    f[_SABS] = sa
    f[_SSQRT] = sq
    f[_SSQ] = ss
    f[_ST] = st
    f[_STT] = stt
    f[_E] = emax
    f[_A] = amax
    for k in range(bounds.size - 1):
        a0, b0 = bounds[k], bounds[k + 1]
        hk = (b0 - a0 - 1) / 2.0
        s1k = 0.0
        stk = 0.0
        for i in range(a0, b0):
            e = buf[(head + i) % T] - K
            s1k += e
            stk += (i - a0 - hk) * e
        sub[k, 0] = s1k
        sub[k, 1] = stk
    ist[_SINCE] = 0


@njit(cache=True, nogil=True)
def _needs_recentre(f, ist, T):  # pragma: no cover - compiled
    """Whether the rounding of the add/remove updates could reach ~1e-11 of a feature (see the module docstring)."""
    if ist[_SINCE] >= T:
        return True
    if ist[_RUN] >= T:  # a constant window is read exactly, whatever the sums hold
        return False
    d = f[_S1] / T
    m2 = f[_S2] / T - d * d
    tiny = (1e-10 * f[_A]) ** 2
    if m2 > tiny:
        # Mean far from K (cancellation), or a sample since K was set far larger than today's spread.
        if d * d > 4.0 * m2 or f[_E] > 7.0 * T * m2:
            return True
    elif d * d > tiny:
        return True
    # Positive sums holding the rounding of samples far larger than the current window's.
    return f[_A] * f[_A] > 50.0 * f[_SSQ] or f[_A] > 50.0 * f[_SABS]


@njit(cache=True, nogil=True)
def _unpack(F, I):  # pragma: no cover - compiled
    """Views of the packed state (two arrays, so that a call from Python passes few arguments)."""
    T = I[_N_INT]
    n_sub = I[_N_INT + 1]
    b0 = _N_INT + 2
    bounds = I[b0:b0 + n_sub + 1]
    dq_idx = I[b0 + n_sub + 1:b0 + n_sub + 1 + T]
    f = F[:_N_FLOAT]
    buf = F[_N_FLOAT:_N_FLOAT + T]
    dq_val = F[_N_FLOAT + T:_N_FLOAT + 2 * T]
    sub = F[_N_FLOAT + 2 * T:_N_FLOAT + 2 * T + 2 * n_sub].reshape((n_sub, 2))
    denoms = F[_N_FLOAT + 2 * T + 2 * n_sub:_N_FLOAT + 2 * T + 3 * n_sub + 3]
    return T, buf, f, sub, bounds, I[:_N_INT], dq_val, dq_idx, denoms


@njit(cache=True, nogil=True)
def _push_block(xs, F, I):  # pragma: no cover - compiled
    """Append the samples ``xs``; returns the index of the first non-finite one, or -1."""
    T, buf, f, sub, bounds, ist, dq_val, dq_idx, _ = _unpack(F, I)
    for j in range(xs.size):
        if not _push(np.float64(xs[j]), T, buf, f, sub, bounds, ist, dq_val, dq_idx):
            return j
    return -1


@njit(cache=True, nogil=True)
def _push_rows(x_t, channel, start, stop, F, I):  # pragma: no cover - compiled
    """Append ``x_t[channel, start:stop]``; returns the index of the first non-finite one, or -1."""
    T, buf, f, sub, bounds, ist, dq_val, dq_idx, _ = _unpack(F, I)
    for j in range(start, stop):
        if not _push(np.float64(x_t[channel, j]), T, buf, f, sub, bounds, ist, dq_val, dq_idx):
            return j
    return -1


@njit(cache=True, nogil=True)
def _values_at(F, I, fs, out, k):  # pragma: no cover - compiled
    """All 16 features into ``out[16 k:16 (k + 1)]``."""
    _values(F, I, fs, out[16 * k:16 * (k + 1)])


@njit(cache=True, nogil=True)
def _push_one(x, F, I):  # pragma: no cover - compiled
    T, buf, f, sub, bounds, ist, dq_val, dq_idx, _ = _unpack(F, I)
    return _push(x, T, buf, f, sub, bounds, ist, dq_val, dq_idx)


@njit(cache=True, nogil=True)
def _push(x, T, buf, f, sub, bounds, ist, dq_val, dq_idx):  # pragma: no cover - compiled
    """Append one sample; False (and nothing changed) when it is not finite."""
    h = (T - 1) / 2.0
    if not np.isfinite(x):
        return False
    seen = ist[_SEEN]
    a = abs(x)
    # Run length of equal samples (constant-window detection).
    if seen > 0 and x == f[_LAST]:
        ist[_RUN] += 1
    else:
        ist[_RUN] = 1
    f[_LAST] = x
    # Monotone deque of |x| for the sliding maximum.
    cnt = ist[_DQ_COUNT]
    front = ist[_DQ_FRONT]
    while cnt > 0 and dq_val[_wrap(front + cnt - 1, T)] <= a:
        cnt -= 1
    while cnt > 0 and dq_idx[front] <= seen - T:
        front = _wrap(front + 1, T)
        cnt -= 1
    dq_val[_wrap(front + cnt, T)] = a
    dq_idx[_wrap(front + cnt, T)] = seen
    cnt += 1
    ist[_DQ_COUNT] = cnt
    ist[_DQ_FRONT] = front
    if seen < T:
        buf[seen] = x
        ist[_SEEN] = seen + 1
        if seen + 1 == T:
            _recentre(buf, f, sub, bounds, ist)
        return True
    head = ist[_HEAD]
    K = f[_K]
    for k in range(bounds.size - 1):
        a0, b0 = bounds[k], bounds[k + 1]
        hk = (b0 - a0 - 1) / 2.0
        e_l = buf[_wrap(head + a0, T)] - K
        e_n = (x if b0 == T else buf[_wrap(head + b0, T)]) - K
        s1k = sub[k, 0] - e_l
        stk = sub[k, 1] + hk * e_l - s1k  # drop the oldest at t = -hk, then shift t -> t - 1
        sub[k, 0] = s1k + e_n
        sub[k, 1] = stk + hk * e_n
    old = buf[head]
    e_o = old - K
    e_n = x - K
    s1 = f[_S1] - e_o
    st = f[_ST] + h * e_o
    stt = f[_STT] - h * h * e_o
    stt = stt - 2.0 * st + s1
    st = st - s1
    f[_S1] = s1 + e_n
    f[_ST] = st + h * e_n
    f[_STT] = stt + h * h * e_n
    e_o2 = e_o * e_o
    e_n2 = e_n * e_n
    f[_S2] += e_n2 - e_o2
    f[_S3] += e_n2 * e_n - e_o2 * e_o
    f[_S4] += e_n2 * e_n2 - e_o2 * e_o2
    f[_SABS] += a - abs(old)
    f[_SSQRT] += np.sqrt(a) - np.sqrt(abs(old))
    f[_SSQ] += x * x - old * old
    buf[head] = x
    ist[_HEAD] = _wrap(head + 1, T)
    ist[_SEEN] = seen + 1
    ist[_SINCE] += 1
    f[_E] = max(f[_E], e_n2)
    f[_A] = max(f[_A], a)
    if _needs_recentre(f, ist, T):
        _recentre(buf, f, sub, bounds, ist)
    return True


@njit(cache=True, nogil=True)
def _values(F, I, fs, out):  # pragma: no cover - compiled
    """All 16 features of the current window into ``out``; ``denoms`` = [sum t^2, sum p^2, mean t^2, sub sum t^2...]."""
    T, _, f, sub, _, ist, dq_val, _, denoms = _unpack(F, I)
    n = float(T)
    constant = ist[_RUN] >= T
    d = f[_S1] / n
    q2 = f[_S2] / n
    q3 = f[_S3] / n
    q4 = f[_S4] / n
    if constant:  # exact values: the running sums may still hold rounding of samples that have left
        c = f[_LAST]
        finish_time_domain(n, c, 0.0, 0.0, 0.0, n * abs(c), n * np.sqrt(abs(c)), n * c * c, abs(c), out)
        out[13] = 0.0
        out[14] = 0.0
        out[15] = 0.0
        return
    mean = f[_K] + d
    m2 = max(q2 - d * d, 0.0)
    m3 = q3 - 3.0 * d * q2 + 2.0 * d ** 3
    m4 = q4 - 4.0 * d * q3 + 6.0 * d * d * q2 - 3.0 * d ** 4
    finish_time_domain(n, mean, m2, m3, m4, f[_SABS], f[_SSQRT], f[_SSQ], dq_val[ist[_DQ_FRONT]], out)
    out[13] = f[_ST] / denoms[0] * fs if denoms[0] > 0 else 0.0
    out[14] = 2.0 * abs(f[_STT] - denoms[2] * f[_S1]) / denoms[1] * fs * fs if T >= 3 and denoms[1] > 0 else 0.0
    lo = np.inf
    hi = -np.inf
    for k in range(sub.shape[0]):
        s = sub[k, 1] / denoms[3 + k] * fs if denoms[3 + k] > 0 else 0.0
        lo = min(lo, s)
        hi = max(hi, s)
    out[15] = hi - lo
