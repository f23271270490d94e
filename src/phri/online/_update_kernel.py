"""The online classifier's per-block bookkeeping, compiled and allocation-free (see :mod:`phri.online.classifier`).

Everything :meth:`~phri.online.classifier.OnlineClassifier.update_into` does to a block besides the fault
rules (:mod:`phri.online._fault_kernel`), the features and the network: the samples rounded to float32 with
a non-finite value held at the channel's last finite one, the decision points, the clean run behind each,
and the label of a decision. State lives in the classifier's int64 array ``cst`` (the layout below).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from phri.models.release_arbiter import arbitrate
from phri.models.release_observer import C_WINDOW, N_CFG, judge
from phri.models.release_observer import N_STATE as N_OBSERVED

# cst: samples seen, clean samples since the newest unhealthy one, newest sequence number, the newest sample
# healthy?, decisions, fault decisions, model-output faults, the chosen class, the detector's gate (tool quiet)
N_SEEN, SINCE_FAULT, SEQUENCE, HEALTHY, N_DECISIONS, N_FAULT_DECISIONS, N_MODEL_FAULTS, CHOSEN, QUIET = range(9)
N_STATE = 9
#: ``choose``'s release observer switched off (a model file without its setting): settings and state
OBSERVER_OFF, OBSERVED_OFF = np.zeros(N_CFG), np.zeros(N_OBSERVED)


@njit(cache=True, nogil=True)
def prepare(samples, cols, n, last, w_monitor, w32, det_cols, w_det):  # pragma: no cover - compiled
    """Rows ``:n`` of ``samples`` (the block's columns ``cols`` in the model's order) into ``w_monitor`` (float64,
    as they came: the fault rules judge them), ``w32`` (float32, a non-finite value held at the channel's last
    finite one: never a NaN in the window) and ``w_det`` (``w32``'s columns ``det_cols``, float64: the contact
    detector's input); ``last`` (the newest finite value per channel) advances."""
    for i in range(n):
        for j in range(cols.size):
            v = samples[i, cols[j]]
            w_monitor[i, j] = v
            x = np.float32(v)
            if not np.isfinite(x):
                x = last[j] if i == 0 else w32[i - 1, j]
            w32[i, j] = x
        for m in range(det_cols.size):
            w_det[i, m] = np.float64(w32[i, det_cols[m]])
    if n > 0:
        for j in range(cols.size):
            last[j] = w32[n - 1, j]


@njit(cache=True, nogil=True)
def decision_points(healthy, n, hop, cst, points, since):  # pragma: no cover - compiled
    """The samples of the block that get a decision into ``points`` (every hop boundary, and the first
    unhealthy sample after a healthy one: a fault is reported at once), the clean samples ending at each
    into ``since``; returns how many. Advances ``cst``'s sample count, clean run and health."""
    start = cst[N_SEEN]
    first = (-start - 1) % hop              # offset of the first hop boundary in this block
    onset = -1
    for i in range(n):
        if not healthy[i]:
            before = cst[HEALTHY] == 1 if i == 0 else healthy[i - 1]
            if before:
                onset = i
            break
    count = 0
    run = cst[SINCE_FAULT]                  # clean samples up to (not including) sample i
    i_next = first
    for i in range(n):
        run = run + 1 if healthy[i] else 0
        if i == i_next or i == onset:
            points[count] = i
            since[count] = run
            count += 1
        if i == i_next:
            i_next += hop
    cst[SINCE_FAULT] = run
    cst[N_SEEN] = start + n
    cst[HEALTHY] = 1 if healthy[n - 1] else 0
    return count


@njit(cache=True, nogil=True)
def choose(p, detector, primed, contact, human, quiet, idle, cst, arbiter, observer, observed):  # pragma: no cover
    """The class of a decision with probabilities ``p`` into ``cst[CHOSEN]`` (-1: ``p`` not finite); with the
    contact ``detector``: collaborative (``human``) exactly while it says ``contact``, otherwise the model's
    most probable other class (:func:`phri.models.contact_detector.fused_label`), and its gate into
    ``cst[QUIET]``: idle or cutting in (``quiet``) without a contact, unless the model ranks ``human`` above that
    phase (a push the detector has not entered yet: where it unloads the sensor, the runner-up phase reads idle, and
    that gate would hold the detector off through the push); with a contact, only the model's own confident
    idle (the tool off the part) - under a push the runner-up phase means nothing, and a held contact must not
    gate itself. The detector ends a held contact on that gate only once it has lasted its ``lift_s`` (the tool
    lifted off, a new pass): under a push the model's idle is a flicker, not evidence against the push
    (:class:`~phri.models.contact_detector_config.ContactDetectorConfig`). ``arbiter`` (release, stable, margin):
    the release/stable arbiter on the model's phase (:func:`phri.models.release_arbiter.arbitrate`; margin 0: off);
    then, where that phase is release or stable, the release observer's side where it is confident (``observer``
    its settings, ``observed`` its state: :func:`phri.models.release_observer.judge`; ``observer[C_WINDOW]`` 0: off).
    A detector not ``primed`` yet (it has not measured a pass's ratios: ``ContactDetectorConfig.prime_on_gate``)
    claims nothing: the person where the model ranks them above its phase (after the arbiter and the observer),
    else that phase, and the gate is the phase's alone (the person first or not), so that the detector learns the
    pass's start it waits for."""
    for k in range(p.size):
        if not np.isfinite(p[k]):
            cst[CHOSEN] = -1
            return
    best, phase = -1.0, np.int64(0)    # not the literal 0: arbitrate would compile once more for it
    for k in range(p.size):
        if (not detector or k != human) and p[k] > best:  # without a detector: the most probable class
            best, phase = p[k], k
    if arbiter[2] > 0.0:
        phase = arbitrate(p, cst[CHOSEN], phase, int(arbiter[0]), int(arbiter[1]), arbiter[2])
    if observer[C_WINDOW] > 0.0 and (phase == arbiter[0] or phase == arbiter[1]):
        side = judge(observed, observer, phase)
        if side >= 0:
            phase = side
    if not detector:
        cst[CHOSEN] = phase
        return
    if not primed:      # the model decides, the person among its classes; the gate its phase's alone
        cst[QUIET] = 1 if quiet[phase] else 0
        cst[CHOSEN] = human if human >= 0 and p[human] > p[phase] else phase
        return
    cst[CHOSEN] = human if contact else phase
    if contact:
        cst[QUIET] = 1 if idle >= 0 and p[idle] > 0.5 else 0
    else:   # the runner-up phase gates only where the model itself does not rank the person first
        cst[QUIET] = 1 if quiet[phase] and (human < 0 or p[human] <= p[phase]) else 0


@njit(cache=True, nogil=True)
def newest_finite(t, newest):  # pragma: no cover - compiled
    """The newest finite time of ``t`` into ``newest[0]`` (unchanged where none is)."""
    for i in range(t.size - 1, -1, -1):
        if np.isfinite(t[i]):
            newest[0] = t[i]
            return


@njit(cache=True, nogil=True)
def copy_row(values, codes, probabilities, count, to_values, to_codes, to_probabilities):  # pragma: no cover - compiled
    """The newest written row (``count[0] - 1``) into row 0 of the ``to_`` arrays."""
    row = count[0] - 1
    to_values[0, :] = values[row, :]
    to_codes[0, :] = codes[row, :]
    to_probabilities[0, :] = probabilities[row, :]
