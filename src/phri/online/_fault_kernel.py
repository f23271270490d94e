"""The fault monitor's per-block rules, compiled: one pass over a block's samples (see :mod:`phri.online.faults`).

One loop instead of some thirty numpy calls: a 7-sample block costs a few microseconds, not the ~100 of
numpy's per-call overhead. It allocates nothing: the per-sample outputs go into the monitor's buffers and the
stream's state lives in two small arrays the kernel updates in place (the layout below).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["block_verdict", "F_LAST_TIME", "F_LAST_RECEIVE", "F_FROZEN_SINCE", "F_OFFSET", "N_FLOAT_STATE",
           "I_LAST_SEQ", "I_HAS_SEQ", "I_CLEAN", "I_CLEAN_HARD", "I_CLEAN_LATE", "N_INT_STATE", "C_STALE_S",
           "C_HOST_STALE", "C_MAX_AGE_S", "C_DRIFT", "C_FROZEN_S", "C_RECOVERY", "C_LATE_NEEDED", "N_CONFIG"]

# float state (NaN: none yet): newest finite sample time, host time of the previous block, time of the first
# sample of the current bit-identical run, offset host - sensor clock of fresh data
F_LAST_TIME, F_LAST_RECEIVE, F_FROZEN_SINCE, F_OFFSET = 0, 1, 2, 3
N_FLOAT_STATE = 4
# int state: newest sequence number (and whether there is one), clean samples in a row, clean since the last
# fault other than late arrival, clean since the last late arrival
I_LAST_SEQ, I_HAS_SEQ, I_CLEAN, I_CLEAN_HARD, I_CLEAN_LATE = 0, 1, 2, 3, 4
N_INT_STATE = 5
# the thresholds, as one float array
C_STALE_S, C_HOST_STALE, C_MAX_AGE_S, C_DRIFT, C_FROZEN_S, C_RECOVERY, C_LATE_NEEDED = 0, 1, 2, 3, 4, 5, 6
N_CONFIG = 7

# codes, most severe first (phri.online.faults._CODES): 1 non_finite, 2 sensor_status, 3 saturated, 4 frozen,
# 5 out_of_order, 6 sequence_gap, 7 stale (sample time), 8 old_data, 9 stale (host arrival); 8 and up are soft


@njit(cache=True, nogil=True)
def block_verdict(t, w, seq, status, receive, ranges, last_values, fstate, istate, cfg, code, healthy,
                  counts):  # pragma: no cover - compiled
    """Per sample of the block (``n = t.size`` samples; ``w``, ``seq``, ``status`` may hold more rows): the
    fault code into ``code[:n]``, healthy? into ``healthy[:n]``, the count of each code into ``counts`` (10,);
    ``last_values`` (the newest sample), ``fstate`` and ``istate`` advance to the state after the block."""
    n = t.shape[0]
    c = w.shape[1]
    stale_s, max_age_s, drift, frozen_s = cfg[C_STALE_S], cfg[C_MAX_AGE_S], cfg[C_DRIFT], cfg[C_FROZEN_S]
    host_stale = cfg[C_HOST_STALE] > 0.5
    recovery, late_needed = cfg[C_RECOVERY], cfg[C_LATE_NEEDED]
    last_receive, offset = fstate[F_LAST_RECEIVE], fstate[F_OFFSET]
    clean, clean_hard, clean_late = istate[I_CLEAN], istate[I_CLEAN_HARD], istate[I_CLEAN_LATE]
    for k in range(counts.shape[0]):
        counts[k] = 0
    # the offset of fresh data after this block: its newest finite sample, the minimum rising at most at the drift
    age_on = host_stale and max_age_s > 0
    new_offset = offset
    if age_on:
        newest = np.nan
        for i in range(n - 1, -1, -1):
            if np.isfinite(t[i]):
                newest = t[i]
                break
        if np.isfinite(newest):
            o = receive - newest
            if np.isnan(offset) or np.isnan(last_receive):
                new_offset = o
            else:
                new_offset = min(o, offset + drift * max(receive - last_receive, 0.0))
    late = host_stale and not np.isnan(last_receive) and n > 0 and receive - last_receive > stale_s
    prev_t = fstate[F_LAST_TIME]
    prev_seq = istate[I_LAST_SEQ] if istate[I_HAS_SEQ] else seq[0] - 1
    since = fstate[F_FROZEN_SINCE]
    for i in range(n):
        k = 0
        if i == 0 and late:
            k = 9
        if age_on and not np.isnan(new_offset) and (receive - t[i]) - new_offset > max_age_s:
            k = 8
        dt = t[i] - prev_t
        if dt > stale_s:
            k = 7
        step = seq[i] - prev_seq
        if step > 1:
            k = 6
        if step < 1 or dt <= 0:
            k = 5
        moved = False
        sat = False
        finite = np.isfinite(t[i])
        for j in range(c):
            v = w[i, j]
            if i == 0:
                moved = moved or not (v == last_values[j])
            else:
                moved = moved or not (v == w[i - 1, j])
            if abs(v) >= ranges[j]:
                sat = True
            if not np.isfinite(v):
                finite = False
        if moved:
            since = t[i]
        elif frozen_s > 0 and t[i] - since > frozen_s:
            k = 4
        if sat:
            k = 3
        if status[i] != 0:
            k = 2
        if not finite:
            k = 1
        code[i] = k
        counts[k] += 1
        if k == 0:
            clean += 1
            clean_hard += 1
            clean_late += 1
        elif k >= 8:
            clean = 0
            clean_hard += 1
            clean_late = 0
        else:
            clean = 0
            clean_hard = 0
            clean_late += 1
        healthy[i] = clean_hard >= recovery and clean_late >= late_needed
        if np.isfinite(t[i]):
            prev_t = t[i]
        prev_seq = seq[i]
    if n > 0:
        for j in range(c):
            last_values[j] = w[n - 1, j]
        istate[I_LAST_SEQ] = seq[n - 1]
        istate[I_HAS_SEQ] = 1
        fstate[F_LAST_RECEIVE] = receive
    istate[I_CLEAN], istate[I_CLEAN_HARD], istate[I_CLEAN_LATE] = clean, clean_hard, min(clean_late, 10**9)
    fstate[F_FROZEN_SINCE] = since
    fstate[F_OFFSET] = new_offset
    fstate[F_LAST_TIME] = prev_t
