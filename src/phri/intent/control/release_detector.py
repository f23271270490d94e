"""A release detector without a grip switch: the robot's own braking as the probe (issue 19, release).

After the hand lets go the force sensor still reads the handle's inertia, coloured noise and a drifting bias, and a
force-only test cannot tell that from a hand that moves with the robot within the ~28 ms a 10 mm stop allows
(``docs/intent.md``). What only a held handle has is something *behind* it: the hand's contact and the limb's
1-3 kg. So the guard probes (``GuardConfig.probe_*``; off by default, ``probe_speed_m_per_s`` = 0):

* *when*: the filter is engaged, the force is quiet (its 20 Hz low-pass within ``probe_band_n`` of where the quiet
  run began, for ``probe_dwell_s``: a hand that pushes is there), the robot moves faster than
  ``probe_speed_m_per_s``, the last probe a hand answered is ``probe_refractory_s`` ago and, with
  ``probe_coast_m_per_s2``, the filter's intended acceleration is below that (it coasts, as after a release);
* *how*: the guard enters its hold and brakes at ``probe_jerk_m_per_s3``. A held handle answers: the robot slows
  under the hand, and the contact's stiffness and damping and the limb's mass turn that into force. A released one
  answers only with its own inertia, which the test takes off with the identified handle mass
  (:mod:`~phri.intent.control.handle`) times the braking command lagged as the slide follows it
  (:data:`PROBE_LAG_S`), less what the loop's own low-passed handle term already adds back;
* *held*: the compensated force, low-passed at :data:`PROBE_CUTOFF_HZ`, moves ``probe_engage_n`` (or, with
  ``probe_engage_quantile``, the episode's own threshold, :func:`answer_threshold_n`) from the 20 Hz force at the
  probe's start within ``probe_s``: the filter goes on from the braked state (as after the force-only hold), or
  with ``probe_resume`` from its own intention at the probe's start carried over the probe (:func:`probe_resume`);
* *released*: no answer within ``probe_s``, or the braking reached rest unanswered: the robot brakes at once at
  ``hold_decel_m_per_s2`` and holds. It engages again when the compensated force moves ``probe_release_engage_n``
  from its level at the decision (a level that follows the force at ``tare_s`` once the robot has been at rest for
  :data:`SETTLE_S`, so that the bias's drift does not engage it): a hand takes the handle again, or a held hand the
  probe missed pushes against the stop. The offset is not tared: a false release would take a hand's steady push
  for the bias.

The braking is the start of the stop itself, so a released handle waits out no separate probe; a held hand feels a
velocity dip of ``probe_jerk * t^2 / 2`` until it answers (about 60 mm/s at 200 m/s^3 after the full 25 ms).

The parameters follow the guard's (:func:`probe_args`, indexed by the ``A_*`` constants here, appended to
:func:`~phri.intent.control.guard.guard_args`; per episode :func:`probe_episode_args`); the memory follows the
guard's sixteen entries (the ``M_*`` constants here). The compiled parts (:func:`probe_due`, :func:`probe_start`,
:func:`probe_hold_step`, :func:`probe_resume`) are inlined into :func:`~phri.intent.control.guard.guarded_estimate`.
The 2-D arm is not probed (:func:`without_probe`).

Examples
--------
>>> from phri.intent.config import GuardConfig
>>> pa = probe_args(GuardConfig(), 1e-3)
>>> bool(pa[0] == 0.0), pa.shape          # off by default: probe_speed_m_per_s = 0
(True, (14,))
"""

from __future__ import annotations

import numba
import numpy as np

from phri.intent.control.commissioning import REST_S
from phri.intent.plant.sensor import unheld_excitation

__all__ = ["FIRST_ARG", "FIRST_MEMORY", "N_PROBE_ARGS", "N_PROBE_MEMORY", "PROBE_CUTOFF_HZ", "PROBE_LAG_S", "PROBING",
           "RELEASED", "SETTLE_S", "answer_threshold_n", "probe_args", "probe_due", "probe_episode_args", "probe_hold_step",
           "probe_resume", "probe_start", "with_handle_mass", "without_probe"]

#: the probe's parameters come after the guard's own 29 (``guard.N_ARGS`` checks it)
FIRST_ARG = 30
A_SPEED = FIRST_ARG + 0          #: probe_speed_m_per_s (0: no probe)
A_BAND = FIRST_ARG + 1           #: probe_band_n
A_DWELL_TICKS = FIRST_ARG + 2    #: probe_dwell_s in ticks
A_TICKS = FIRST_ARG + 3          #: probe_s in ticks
A_ENGAGE = FIRST_ARG + 4         #: probe_engage_n
A_JERK = FIRST_ARG + 5           #: probe_jerk_m_per_s3
A_REFRACTORY_TICKS = FIRST_ARG + 6   #: probe_refractory_s in ticks
A_HANDLE_MASS = FIRST_ARG + 7    #: the identified handle mass (kg; set per episode after the commissioning run)
A_LAG_ALPHA = FIRST_ARG + 8      #: first-order step of the inner loop's lag (:data:`PROBE_LAG_S`)
A_LP_ALPHA = FIRST_ARG + 9       #: first-order step of the test's low-pass (:data:`PROBE_CUTOFF_HZ`)
A_LOOP_ALPHA = FIRST_ARG + 10    #: the loop's own handle compensation's low-pass step (0: the loop gives none back)
A_RESUME = FIRST_ARG + 11        #: probe_resume (1: after an answered probe the filter goes on from its intention)
A_RELEASE_ENGAGE = FIRST_ARG + 12    #: probe_release_engage_n
A_COAST = FIRST_ARG + 13         #: probe_coast_m_per_s2 (0: no condition)
N_PROBE_ARGS = 14

#: the probe's memory comes after the guard's sixteen entries
FIRST_MEMORY = 16
M_PHASE = FIRST_MEMORY + 0       #: 0 (none), :data:`PROBING` or :data:`RELEASED`
M_TICKS = FIRST_MEMORY + 1       #: ticks in the probe, at rest after a release, or since the last probe
M_QUIET_TICKS = FIRST_MEMORY + 2   #: ticks of the present quiet run
M_QUIET_REF = FIRST_MEMORY + 3     #: the 20 Hz force where the quiet run began
M_ACC = FIRST_MEMORY + 4         #: the braking command lagged as the inner loop follows it (m/s^2)
M_LP = FIRST_MEMORY + 5          #: the compensated force, low-passed (N)
M_ACC_LOOP = FIRST_MEMORY + 6    #: the lagged braking command through the loop's own handle low-pass (m/s^2)
M_X0 = FIRST_MEMORY + 7          #: the filter's intention at the probe's start: position (m) ...
M_V0 = FIRST_MEMORY + 8          #: ... velocity (m/s) ...
M_A0 = FIRST_MEMORY + 9          #: ... and acceleration (m/s^2)
M_TICKS_ANSWERED = FIRST_MEMORY + 10   #: how long the last probe a hand answered braked (ticks)
N_PROBE_MEMORY = 11

PROBING, RELEASED = 1.0, 2.0
#: the inner loop follows a commanded acceleration about this late (s; assumed for the slide's position loop, not
#: identified: a mismatch shows as a compensation error of the handle mass times the braking's jerk times it)
PROBE_LAG_S = 0.002
#: the held test's low-pass (Hz): the white noise (0.05-0.15 N a sample) averaged, the answer of a soft contact
#: (rising over 5-15 ms) kept
PROBE_CUTOFF_HZ = 100.0
#: after a detected release the level the force is compared with follows the bias's drift only this long after the
#: robot came to rest (s): the handle's inertia under the braking step has settled
SETTLE_S = 0.05


def probe_args(config, dt_s: float) -> np.ndarray:
    """The probe's parameters (:data:`N_PROBE_ARGS`,) from a :class:`~phri.intent.config.GuardConfig`."""
    c = config
    pa = np.zeros(N_PROBE_ARGS)
    pa[:7] = (c.probe_speed_m_per_s, c.probe_band_n, round(c.probe_dwell_s / dt_s), round(c.probe_s / dt_s),
              c.probe_engage_n, c.probe_jerk_m_per_s3, round(c.probe_refractory_s / dt_s))
    pa[8] = 1.0 - np.exp(-dt_s / PROBE_LAG_S)
    pa[9] = 1.0 - np.exp(-2.0 * np.pi * PROBE_CUTOFF_HZ * dt_s)
    pa[11], pa[12], pa[13] = float(c.probe_resume), c.probe_release_engage_n, c.probe_coast_m_per_s2
    return pa


def with_handle_mass(ga: np.ndarray, handle_mass_kg: float, loop_alpha: float = 0.0, *,
                     engage_n: float | None = None) -> np.ndarray:
    """A copy of the guard's parameters ``ga`` with the identified handle mass (kg) the probe compensates, and
    ``loop_alpha``, the first-order step of the low-passed acceleration with which the loop already gives that mass
    back to the force the guard reads (0: it does not); ``engage_n`` (N), if given, replaces ``probe_engage_n``
    (:func:`answer_threshold_n`)."""
    out = ga.copy()
    out[A_HANDLE_MASS], out[A_LOOP_ALPHA] = handle_mass_kg, loop_alpha
    if engage_n is not None:
        out[A_ENGAGE] = engage_n
    return out


def probe_episode_args(config, ga: np.ndarray, sensor, handle_mass_kg: float, loop_alpha: float, dt_s: float) -> np.ndarray:
    """The guard's parameters ``ga`` for one episode (:func:`with_handle_mass`): the identified handle mass, the loop's
    own handle low-pass, and with ``config.probe_engage_quantile`` (a :class:`~phri.intent.config.GuardConfig`) the
    answer's threshold from the commissioning run's rest of ``sensor`` (:func:`answer_threshold_n`)."""
    engage_n = None
    if config.probe_engage_quantile > 0.0:
        f, _ = unheld_excitation(sensor, dt_s, rest_s=REST_S)
        engage_n = answer_threshold_n(f[: int(round(REST_S / dt_s))], dt_s, config.probe_s, config.probe_engage_quantile)
    return with_handle_mass(ga, handle_mass_kg, loop_alpha, engage_n=engage_n)


def answer_threshold_n(f_rest_n: np.ndarray, dt_s: float, probe_s: float, quantile: float) -> float:
    """The answer a released handle's noise alone gives a probe, at ``quantile``: from a stretch of the sensor at
    rest with nobody holding the handle (the commissioning run's, :mod:`~phri.intent.control.commissioning`), each
    tick a probe start, the test's low-pass run from the 20 Hz force there over ``probe_s``; the quantile of the
    largest departure (N). A threshold there says "held" for a released handle in ``1 - quantile`` of the probes.

    >>> f = np.random.default_rng(0).normal(0.0, 0.1, 2000)
    >>> 0.05 < answer_threshold_n(f, 1e-3, 0.025, 0.99) < 0.3
    True
    """
    f = np.asarray(f_rest_n, dtype=float)
    a20, a100 = 1.0 - np.exp(-2.0 * np.pi * 20.0 * dt_s), 1.0 - np.exp(-2.0 * np.pi * PROBE_CUTOFF_HZ * dt_s)
    lp20 = np.empty_like(f)
    y = f[0]
    for k, fk in enumerate(f):                       # the guard's 20 Hz force, causal
        y += a20 * (fk - y)
        lp20[k] = y
    m = max(int(round(probe_s / dt_s)), 1)
    starts = np.arange(int(round(0.1 / dt_s)), f.size - m)      # after the low-pass has settled
    y = lp20[starts].copy()
    worst = np.zeros(starts.size)
    for j in range(1, m + 1):                         # the test's low-pass from each start, all starts at once
        y += a100 * (f[starts + j] - y)
        worst = np.maximum(worst, np.abs(y - lp20[starts]))
    return float(np.quantile(worst, quantile))


def without_probe(ga: np.ndarray) -> np.ndarray:
    """A copy of the guard's parameters ``ga`` with the probe off (the 2-D arm: its axes are not probed)."""
    out = ga.copy()
    out[A_SPEED] = 0.0
    return out


@numba.njit(cache=True, inline="always")
def probe_due(g, v, a_intended, force_lp, ga):
    """While the filter is engaged: count the quiet run and the ticks since the last probe; True when one starts
    (``a_intended`` the filter's intended acceleration, for ``probe_coast_m_per_s2``)."""
    if ga.shape[0] <= A_SPEED or ga[A_SPEED] <= 0.0 or g.shape[0] < FIRST_MEMORY + N_PROBE_MEMORY:
        return False
    g[M_TICKS] += 1.0
    if abs(force_lp - g[M_QUIET_REF]) < ga[A_BAND]:
        g[M_QUIET_TICKS] += 1.0
    else:
        g[M_QUIET_TICKS], g[M_QUIET_REF] = 0.0, force_lp
    coasting = ga[A_COAST] <= 0.0 or abs(a_intended) < ga[A_COAST]
    return (g[M_QUIET_TICKS] >= ga[A_DWELL_TICKS] and abs(v) >= ga[A_SPEED] and g[M_TICKS] >= ga[A_REFRACTORY_TICKS]
            and coasting)


@numba.njit(cache=True, inline="always")
def probe_start(s, g, force_lp, ga):
    """The probe begins (the guard has just entered its hold): the test's reference, the 20 Hz force with the
    handle's inertia at the present acceleration taken off."""
    g[M_PHASE], g[M_TICKS], g[M_QUIET_TICKS] = PROBING, 0.0, 0.0
    g[M_ACC] = g[M_ACC_LOOP] = s[2]
    g[M_X0], g[M_V0], g[M_A0] = s[0], s[1], s[2]
    g[M_LP] = g[M_QUIET_REF] = force_lp


@numba.njit(cache=True, inline="always")
def probe_resume(s, g, dt):
    """A hand answered the probe: the filter goes on from its intention at the probe's start, carried over the probe
    at constant acceleration (the hand wants what it wanted; the braked state is the probe's, not the hand's)."""
    t = g[M_TICKS_ANSWERED] * dt
    s[0] = g[M_X0] + t * g[M_V0] + 0.5 * t * t * g[M_A0]
    s[1], s[2] = g[M_V0] + t * g[M_A0], g[M_A0]


@numba.njit(cache=True, inline="always")
def probe_hold_step(s, g, f, vh, dt, ga, decel, tare_alpha):
    """One tick of the hold while probing or after a detected release: ``(acc, engaged)``; writes ``g``.

    ``vh`` the hold's velocity, ``decel`` the release's deceleration, ``tare_alpha`` the step at which the level read at rest follows the bias's drift. Both phases
    read the force with the handle's inertia under the braking taken off (lagged as the slide follows it) and
    low-passed; the offset is not tared (a false release must not take a hand's steady push for the bias).
    """
    target = -decel if vh > 0.0 else (decel if vh < 0.0 else 0.0)
    if g[M_PHASE] == PROBING and vh == 0.0:                         # the probe braked to rest unanswered
        g[M_PHASE], g[M_TICKS] = RELEASED, 0.0
    probing = g[M_PHASE] == PROBING
    if probing:
        step = ga[A_JERK] * dt
        acc = s[2] + min(max(target - s[2], -step), step)
    else:
        acc = target                                                 # released: brake at once and hold
    g[M_ACC] += ga[A_LAG_ALPHA] * (acc - g[M_ACC])                  # what the slide's acceleration follows
    g[M_ACC_LOOP] += ga[A_LOOP_ALPHA] * (g[M_ACC] - g[M_ACC_LOOP])     # ... and the loop's handle term already adds
    g[M_LP] += ga[A_LP_ALPHA] * (f + ga[A_HANDLE_MASS] * (g[M_ACC] - g[M_ACC_LOOP]) - g[M_LP])
    if probing:
        g[M_TICKS] += 1.0
        if abs(g[M_LP] - g[M_QUIET_REF]) > ga[A_ENGAGE]:            # something behind the handle answers
            g[M_PHASE], g[M_TICKS_ANSWERED], g[M_TICKS] = 0.0, g[M_TICKS], 0.0
            return acc, True
        if g[M_TICKS] >= ga[A_TICKS]:                                # nothing answered: released
            g[M_PHASE], g[M_TICKS] = RELEASED, 0.0
            return target, False
        return acc, False
    if abs(g[M_LP] - g[M_QUIET_REF]) > ga[A_RELEASE_ENGAGE]:         # a hand takes the handle (or pushes on the
        g[M_PHASE], g[M_TICKS] = 0.0, 0.0                             # stop: the probe missed it)
        return acc, True
    if vh == 0.0:
        g[M_TICKS] += 1.0
    if g[M_TICKS] >= round(SETTLE_S / dt):                            # at rest: the level follows the bias's drift
        g[M_QUIET_REF] += tare_alpha * (g[M_LP] - g[M_QUIET_REF])
    return acc, False
