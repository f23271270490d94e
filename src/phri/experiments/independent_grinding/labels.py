"""Labels from this model's own physics, by the state definitions of ``docs/grinding-simulator.md`` ("Labels").

Causal: every signal is a trailing mean over one wheel revolution (it cancels the runout and the blade pulses,
an integer number per revolution) of present and past samples. Per sample, in priority order:

1. ``collaborative`` from the person's ``|F_h| > 1 N`` until ``< 0.5 N``;
2. unlabelled while the robot retracts with the tool still in contact;
3. ``idle`` without contact (the tool's mean compression ``delta <= 0``);
4. the process, a state machine on the compression rate ``delta'`` and the excess ``e = F_c / F* - 1`` of the
   mean contact force over the pass's own steady force at the wheel's present wear
   (:func:`~phri.experiments.independent_grinding.process.steady_force_n`):
   ``cutting_in`` entered only at contact from idle and held while ``delta' > 0.10`` of the plunge rate;
   then ``deformation_release`` while ``e`` stays above 0.10 (entered again from stable cutting only when
   ``e > 0.12``), else ``stable_cutting``. The machine runs under a push too, so after it the process resumes
   where its own hysteresis left it.
5. runs of one label shorter than 10 ms become unlabelled.
"""

from __future__ import annotations

import numpy as np

from phri.experiments.independent_grinding.params import PassParams
from phri.experiments.independent_grinding.process import PassPhysics, steady_force_n

__all__ = ["LABEL_NAMES", "label_pass", "trailing_mean"]

LABEL_NAMES = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")
IDLE, CUTTING_IN, RELEASE, STABLE, COLLABORATIVE = range(5)
_ENTER, _EXIT = 0.12, 0.10
_HAND_ON_N, _HAND_OFF_N = 1.0, 0.5
_MIN_RUN_S = 0.010


def trailing_mean(x: np.ndarray, n: int) -> np.ndarray:
    """The mean of the newest ``n`` samples up to each sample (fewer at the start): causal."""
    c = np.concatenate([[0.0], np.cumsum(x)])
    idx = np.arange(1, x.size + 1)
    lo = np.maximum(idx - n, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def _drop_short_runs(labels: np.ndarray, min_len: int) -> np.ndarray:
    out = labels.copy()
    edges = np.flatnonzero(np.diff(labels)) + 1
    starts, ends = np.r_[0, edges], np.r_[edges, labels.size]
    for s, e in zip(starts, ends):
        if e - s < min_len:
            out[s:e] = -1
    return out


def label_pass(p: PassParams, x: PassPhysics, *, step: int, rate_hz: float, min_run_s: float = _MIN_RUN_S) -> np.ndarray:
    """Per-sample labels of the sensor's samples (every ``step``-th physics sample), ``-1`` for unlabelled.

    Steps 1-4 use present and past samples only; step 5 (``min_run_s``, 0 to skip it) needs a run's end.
    """
    rev = max(int(round(rate_hz * 60.0 / p.spindle_rpm)), 1)
    force = trailing_mean(x.contact_n[::step], rev)
    delta = trailing_mean(x.interference_m[::step], rev)
    rate = np.diff(delta, prepend=delta[0]) * rate_hz          # backward difference: causal
    excess = force / steady_force_n(p, x.wear_m[::step]) - 1
    hand = np.hypot(x.hand_normal_n[::step], x.hand_lateral_n[::step])
    retracting = x.time_s[::step] >= p.retract_start_s
    out = np.empty(delta.size, dtype=np.int64)
    process, person = IDLE, False
    plunge_rate = p.plunge_m_per_s
    for i in range(delta.size):
        person = hand[i] > (_HAND_OFF_N if person else _HAND_ON_N)
        if delta[i] <= 0:
            process = IDLE
        elif process == IDLE:
            process = CUTTING_IN
        elif process == CUTTING_IN and rate[i] < _EXIT * plunge_rate:
            process = RELEASE if excess[i] > _EXIT else STABLE
        elif process == RELEASE and excess[i] < _EXIT:
            process = STABLE
        elif process == STABLE and excess[i] > _ENTER:
            process = RELEASE
        if person:
            out[i] = COLLABORATIVE
        elif retracting[i] and delta[i] > 0:
            out[i] = -1
        else:
            out[i] = process
    return _drop_short_runs(out, int(round(min_run_s * rate_hz)))
