"""Safety around the intention filter: a release detector with a hold, offset taring, and a divergence fallback.

:func:`guarded_estimate` is one 1 kHz tick of the filter of :mod:`phri.intent.control.kalman` inside three modes
(the first entry of the guard memory ``g``):

* ``ENGAGED`` (0): the robot tracks the filter's estimate of the intention.
* ``HOLD`` (1): the hand has let go. Entered when the grip signal (an enabling switch on the handle, where
  the robot has one) drops (from the safe mode as well), or, from the force alone, when the force has been *still* for ``dwell_s``: its
  20 Hz low-pass stays within ``still_band_n`` of its value where the still run began. A hand always moves the force
  (voluntary changes, tremor); a released handle leaves the sensor's offset and noise only. The robot
  decelerates at ``hold_decel_m_per_s2`` and holds still where it was; after a grip-switch release the
  force offset is tared meanwhile (``g[M_OFFSET]``, subtracted from then on). A (raw) force ``engage_n`` away from
  the force read when the hold began engages again, the filter going on from the hold's state. After a grip-switch release the
  robot brakes at once; after a force-only detection the braking ramps up at ``hold_jerk_m_per_s3`` so
  that a hand that still holds feels no step.
* With ``probe_speed_m_per_s`` > 0 (off by default) the release probe of
  :mod:`~phri.intent.control.release_detector` decides a release without a grip switch: while engaged, a quiet
  force on a moving robot enters the hold, which brakes gently and reads what answers; no answer, and the hold
  brakes at once and stays (its memory follows the sixteen entries below).
* ``SAFE`` (2): the divergence monitor. When the filter's normalised innovation squared, averaged
  over ``nis_window_s``, exceeds ``nis_limit``, or the 20 Hz force exceeds ``divergence_force_n`` (the
  limb is far from the model, or the loop oscillates) the reference comes from a heavily damped
  admittance (``safe_mass_kg``, ``safe_damping_ns_per_m``) for ``safe_s``; then the filter restarts at
  the robot's state. The ``latch_divergences``-th divergence (default the second) latches the fallback for the
  rest of the run; with 0 it never latches (with ``latch_repeat_divergences``, that many divergences latch already
  when none of them alternated from tick to tick; with ``misfit_nis``, a divergence after a retry latches already
  when none alternated and the retry's mean NIS, since its restart, exceeded ``misfit_nis``). With
  ``band_oscillation_rms_n`` a divergence also when the force's contact band (``band_low_hz``-``band_high_hz``, the
  difference of two first-order low-passes), its RMS over ``band_window_s``, passes it: a stiff grip's contact
  oscillation, which the 20 Hz force may show late or never (measured, off: a heavy rigid limb's held loop passes
  it too); with ``hand_force_n`` (and the handle given per episode, :func:`with_hand_monitor`) also when the hand's
  force, the sensor's with the handle's whole inertia added back, passes it at 20 Hz (measured, off: a hard
  deceleration with a heavy handle trips it). With ``restart_calm_n`` the restart also waits until the 20 Hz force
  is within that of the offset (and, with the full memory, the 20 Hz RMS of its tick-to-tick change below it: a
  force alternating from tick to tick averages to nothing in the 20 Hz mean). With ``divergence_mass_factor`` < 1 each divergence restarts the filter with a
  smaller limb mass (times the factor per divergence): the filter's ``M x''`` term stands for the mass that moves
  rigidly with the handle, and a divergence of the tracking loop is the sign that it exceeds that mass (a stiff
  grip on a light handle: the term feeds the contact resonance back).
* With ``light_mass_kg`` > 0 both fallbacks render the light admittance (``light_mass_kg``,
  ``light_damping_ns_per_m``) instead (with the full memory; with ``light_latched_only`` the latched one alone, the
  safe mode between the filter's retries staying heavy):
  a person with no more mass rigidly on the handle than the filter's (a soft grip, a delayed or massless hand) is
  followed by the light admittance; a heavy rigid limb makes the light admittance's loop alternate from tick to
  tick and diverge. So the heavy one is rendered, for the rest of the run, once a divergence of the filter has
  alternated from tick to tick, or once the light fallback's own loop fails: after :data:`LIGHT_SETTLE_S` in the
  fallback, the 20 Hz RMS of the force's one-tick change above ``divergence_force_n`` with the two-tick change
  below half of it (an alternation), or after :data:`LIGHT_RING_S` that RMS above ``light_oscillation_rms_n``
  (an oscillation). With ``light_relax_s`` (the latched fallback) the heavy admittance comes first: the light one
  only once the heavy loop has not oscillated for that long (the 20 Hz RMS of the tick-to-tick change below
  ``light_oscillation_rms_n``), ramped over ``light_ramp_s`` (geometrically in mass and damping), both checks
  watching from its first tick (``g[M_LIGHT]`` = :data:`LIGHT_RELAXED` from the relaxation on): a loop the light admittance cannot hold
  either (a delayed sensor, a slow actuator), latched into it at once with the hand still loaded, rings up to
  hundreds of newtons before the checks can hand over; ramped, it turns unstable near its margin, slowly.
* ``LATCHED`` (3): the latched fallback, entered instead of ``SAFE`` by the ``latch_divergences``-th divergence: an
  admittance (``latched_mass_kg``, ``latched_damping_ns_per_m``; 0 = the safe mode's) for good, the filter never
  retried (a grip-switch release still brakes and holds). The mode is its own number, so a run says when the
  guard gave up on the filter.

Guard memory ``g`` (9,), (10,) or (:data:`N_MEMORY`,), indexed by the ``M_*`` constants: mode, still-tick count,
20 Hz force, tared offset, the force where the still run (or the hold) began, mean NIS, fallback ticks, hold/fallback
velocity, number of divergences (with a tenth entry, the last NIS; with all sixteen, the log of the mass factor so
far, the last two forces and the 20 Hz means of the squared one- and two-tick force differences: a divergence whose
force alternates from tick to tick steps the mass up by ``divergence_step_up``, any other one down by
``divergence_mass_factor``; and what the light fallback knows, :data:`LIGHT_OPEN`, :data:`LIGHT_FAILED` once a heavy
limb was seen or the light loop failed, :data:`LIGHT_RELAXED` once the latched fallback relaxed to the light
admittance; after the probe's entries, the NIS summed over the filter's present stint and its ticks, then the
contact band's two low-passes and its mean square, the safe mode's low-passed velocity, and the hand-force
trigger's acceleration low-pass and 20 Hz hand force). The
parameters (:func:`guard_args`) are indexed by the ``A_*`` constants. The tick is
:func:`guarded_estimate`; the hold, a divergence and the fallback are its small compiled parts (``_hold_step``,
``_diverged``, ``_fallback_step`` with ``_fallback_admittance``, the heavy or light choice), inlined into it.

Examples
--------
>>> import numpy as np
>>> from phri.intent.control.kalman import KalmanConfig, kalman_args
>>> s, P, g = np.zeros(3), np.diag([1e-4, 1e-2, 1.0]), np.zeros(9)
>>> kf, ga = kalman_args(KalmanConfig()), guard_args(GuardConfig())
>>> for _ in range(1500):                 # the grip switch released; nothing left but a 0.5 N offset
...     ref = guarded_estimate(s, P, g, 0.5, 0.0, 0.0, 0.0, 0.0, 1e-3, kf, ga)
>>> int(g[0]), round(float(g[3]), 2)       # HOLD, and the offset tared
(1, 0.5)
"""

from __future__ import annotations

import numba
import numpy as np

from phri.intent.control.admittance import admittance_step
from phri.intent.config import GuardConfig
from phri.intent.control.kalman import filter_step
from phri.intent.control import release_detector as rd
from phri.intent.control.release_detector import probe_due, probe_hold_step, probe_resume, probe_start
from phri.intent.control import guard_layout as _layout
from phri.intent.control.guard_layout import (  # noqa: F401 (the layout's names are this module's too)
    A_ACC_LIMIT, A_BAND_HI_ALPHA, A_BAND_LO_ALPHA, A_BAND_MS_ALPHA, A_BAND_SQ, A_DIVERGENCE_FORCE, A_DWELL_TICKS,
    A_ENGAGE, A_HAND_ALPHA, A_HAND_FORCE, A_HAND_MASS, A_HOLD_DECEL, A_HOLD_JERK, A_LATCHED_DAMPING,
    A_LATCHED_MASS, A_LATCH_AFTER, A_LATCH_REPEAT, A_LIGHT_DAMPING, A_LIGHT_LATCHED_ONLY, A_LIGHT_MASS,
    A_LIGHT_OSCILLATION_SQ, A_LIGHT_RAMP_TICKS, A_LIGHT_RELAX_TICKS, A_LIGHT_RING_TICKS, A_LIGHT_SETTLE_TICKS,
    A_LP20_ALPHA, A_MASS_FACTOR, A_MISFIT_NIS, A_NIS_ALPHA, A_NIS_LIMIT, A_OSCILLATION_SQ, A_RESTART_CALM,
    A_RUNNING_TARE, A_SAFE_DAMPING, A_SAFE_FLOOR, A_SAFE_MASS, A_SAFE_REL_ALPHA, A_SAFE_REL_KIND, A_SAFE_TICKS,
    A_STEP_UP, A_STILL_BAND, A_TARE_ALPHA, ENGAGED, HOLD, LATCHED, LIGHT_FAILED, LIGHT_OPEN, LIGHT_RELAXED,
    M_ACC_LP, M_BAND_HI, M_BAND_LO, M_BAND_MS, M_D1_SQ, M_D2_SQ, M_DIVERGENCES, M_FORCE_1, M_FORCE_2, M_FORCE_LP,
    M_FORCE_REF, M_HAND_ALP, M_HAND_LP, M_LIGHT, M_LOG_MASS, M_MODE, M_NIS, M_NIS_MEAN, M_OFFSET, M_SAFE_VREF,
    M_STILL_TICKS, M_STINT_NIS, M_STINT_TICKS, M_TICKS, M_VELOCITY, N_MEMORY, SAFE, guard_args, with_hand_monitor)


__all__ = ["GuardConfig", "guard_args", "guarded_estimate", "with_hand_monitor"]
__all__ += [n for n in _layout.__all__ if n not in __all__]


def __getattr__(name: str):
    """The layout's other names (``A_*``, ``M_*``) as this module's, for the measurements that read the guard's
    arrays by index (``phri.intent.experiments.fallback_phases``, ``innovation_evidence``)."""
    try:
        return getattr(_layout, name)
    except AttributeError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None


@numba.njit(cache=True, inline="always")
def _restart(s, P, x, v, kf):
    s[0], s[1], s[2] = x, v, 0.0
    n = s.shape[0]
    for i in range(n):
        for j in range(n):
            P[i, j] = 0.0
    P[0, 0], P[1, 1], P[2, 2] = 1e-4, 1e-2, 1.0
    if n > 3:                                    # the coloured noise: keep its estimate, its stationary variance
        P[3, 3] = kf[8] / (1.0 - kf[7] * kf[7]) if kf[7] < 1.0 else kf[8]


@numba.njit(cache=True, inline="always")
def _fallback_admittance(g, ga, latched):
    """The fallback's admittance ``(mass, damping)`` this tick: the heavy one, or the light one where it holds.

    The light one (``A_LIGHT_MASS`` > 0, the full memory; the latched fallback only with ``A_LIGHT_LATCHED_ONLY``)
    until ``g[M_LIGHT]`` says it fails. With a heavy window (``A_LIGHT_RELAX_TICKS``) the latched one renders the
    heavy admittance until that loop has been calm for the window (the 20 Hz RMS of the force's tick-to-tick
    change below ``light_oscillation_rms_n``; ``g[M_TICKS]`` counts the calm ticks; the force a heavy admittance
    loads a moving hand with is no oscillation: the light one relieves it), then ramps to the light one.
    """
    m_s, c_s = (ga[A_LATCHED_MASS], ga[A_LATCHED_DAMPING]) if latched else (ga[A_SAFE_MASS], ga[A_SAFE_DAMPING])
    if not (ga[A_LIGHT_MASS] > 0.0 and g.shape[0] >= N_MEMORY and g[M_LIGHT] <= 0.0
            and (latched or ga[A_LIGHT_LATCHED_ONLY] <= 0.0)):           # no light admittance, or a sign it fails
        return m_s, c_s
    if latched and ga[A_LIGHT_RELAX_TICKS] > 0.0 and g[M_LIGHT] == LIGHT_OPEN:        # the heavy window
        if g[M_D1_SQ] >= ga[A_LIGHT_OSCILLATION_SQ]:
            g[M_TICKS] = -1.0
        elif g[M_TICKS] >= ga[A_LIGHT_RELAX_TICKS]:
            g[M_LIGHT], g[M_TICKS] = LIGHT_RELAXED, -1.0                # from here g[M_TICKS]: ticks in the light loop
        if g[M_LIGHT] == LIGHT_OPEN:
            return m_s, c_s
    # after a calm heavy loop the person's ringing has decayed: the checks from the relaxation's first tick
    settle, ring = (0.0, 0.0) if g[M_LIGHT] < 0.0 else (ga[A_LIGHT_SETTLE_TICKS], ga[A_LIGHT_RING_TICKS])
    alternates = g[M_TICKS] >= settle and g[M_D1_SQ] > ga[A_DIVERGENCE_FORCE] * ga[A_DIVERGENCE_FORCE] and g[M_D2_SQ] < 0.5 * g[M_D1_SQ]
    oscillates = g[M_TICKS] >= ring and ga[A_LIGHT_OSCILLATION_SQ] > 0.0 and g[M_D1_SQ] > ga[A_LIGHT_OSCILLATION_SQ]
    if alternates or oscillates:
        g[M_LIGHT] = LIGHT_FAILED                                          # the light loop alternates or oscillates
        return m_s, c_s
    if g[M_LIGHT] < 0.0 and ga[A_LIGHT_RAMP_TICKS] > 0.0 and g[M_TICKS] < ga[A_LIGHT_RAMP_TICKS]:   # the ramp
        w = max(g[M_TICKS], 0.0) / ga[A_LIGHT_RAMP_TICKS]
        return m_s * (ga[A_LIGHT_MASS] / m_s) ** w, c_s * (ga[A_LIGHT_DAMPING] / c_s) ** w
    return ga[A_LIGHT_MASS], ga[A_LIGHT_DAMPING]


@numba.njit(cache=True, inline="always")
def _fallback_step(s, P, g, f, x, v, dt, kf, ga):
    """One tick of the safe mode or the latched fallback: an admittance from the robot's velocity, bumpless; the
    safe mode restarts the filter after ``safe_s`` once calm, the latched one never."""
    latched = g[M_MODE] == LATCHED
    m_s, c_s = _fallback_admittance(g, ga, latched)
    if (not latched and ga.shape[0] > A_SAFE_REL_KIND and ga[A_SAFE_REL_ALPHA] > 0.0 and g.shape[0] >= N_MEMORY
            and (ga[A_SAFE_REL_KIND] <= 0.0 or g[M_LIGHT] != LIGHT_FAILED)):
        # a Maxwell element: the damping relative to the velocity's own low-pass, a little against the ground
        g[M_SAFE_VREF] += ga[A_SAFE_REL_ALPHA] * (g[M_VELOCITY] - g[M_SAFE_VREF])
        vs, acc, _ = admittance_step(g[M_VELOCITY], g[M_SAFE_VREF], f - g[M_OFFSET], dt, m_s, c_s,
                                     ga[A_SAFE_FLOOR] * g[M_VELOCITY], 0.0, 1.0, 0.0)
    else:
        vs, acc, _ = admittance_step(g[M_VELOCITY], 0.0, f - g[M_OFFSET], dt, m_s, c_s, 0.0, 0.0, 1.0, 0.0)
    g[M_VELOCITY] = vs
    s[0] = x + dt * vs
    g[M_TICKS] += 1.0
    calm = ga[A_RESTART_CALM] <= 0.0 or abs(g[M_FORCE_LP] - g[M_OFFSET]) < ga[A_RESTART_CALM]
    if calm and ga[A_RESTART_CALM] > 0.0 and g.shape[0] >= N_MEMORY:   # an alternating force averages to nothing at
        calm = g[M_D1_SQ] < ga[A_RESTART_CALM] * ga[A_RESTART_CALM]    # 20 Hz: its tick-to-tick change must be calm too
    if not latched and g[M_TICKS] >= ga[A_SAFE_TICKS] and calm:
        g[M_MODE], g[M_STILL_TICKS] = ENGAGED, 0.0
        _restart(s, P, x, vs, kf)
        if g.shape[0] >= N_MEMORY:                  # a new stint of the filter
            g[M_STINT_NIS], g[M_STINT_TICKS] = 0.0, 0.0
    return s[0], vs, acc


@numba.njit(cache=True)
def guarded_estimate(s, P, g, f, x, v, a, grip, dt, kf, ga):
    """One tick: the reference ``(x_d, v_d, a_d)`` for the robot; updates ``s``, ``P`` and ``g`` in place.

    ``f`` measured force (N), ``x, v, a`` the robot's state, ``grip`` 1 while the handle's enabling
    switch is held (1 where there is none). ``kf`` = :func:`~phri.intent.control.kalman.kalman_args`, ``ga`` =
    :func:`guard_args`.
    """
    g[M_FORCE_LP] += ga[A_LP20_ALPHA] * (f - g[M_FORCE_LP])
    full = g.shape[0] >= N_MEMORY
    if full:                                        # how fast the force moves: one- and two-tick differences
        g[M_D1_SQ] += ga[A_LP20_ALPHA] * ((f - g[M_FORCE_1]) ** 2 - g[M_D1_SQ])
        g[M_D2_SQ] += ga[A_LP20_ALPHA] * ((f - g[M_FORCE_2]) ** 2 - g[M_D2_SQ])
        g[M_FORCE_2], g[M_FORCE_1] = g[M_FORCE_1], f
    hand = full and ga.shape[0] > A_HAND_ALPHA and ga[A_HAND_FORCE] > 0.0 and ga[A_HAND_MASS] > 0.0
    if hand:                                        # the hand's force: the handle's whole inertia added back
        g[M_HAND_ALP] += ga[A_HAND_ALPHA] * (a - g[M_HAND_ALP])
        g[M_HAND_LP] += ga[A_LP20_ALPHA] * (f + ga[A_HAND_MASS] * (a - g[M_HAND_ALP]) - g[M_HAND_LP])
    accel = full and ga.shape[0] > A_ACC_LIMIT and ga[A_ACC_LIMIT] > 0.0
    if accel:                                       # an acceleration no hand intends
        g[M_ACC_LP] += ga[A_LP20_ALPHA] * (a - g[M_ACC_LP])
    band = full and ga.shape[0] > A_BAND_SQ and ga[A_BAND_SQ] > 0.0
    if band:                                        # the contact band: a stiff grip's 20-45 Hz oscillation
        g[M_BAND_LO] += ga[A_BAND_LO_ALPHA] * (f - g[M_BAND_LO])
        g[M_BAND_HI] += ga[A_BAND_HI_ALPHA] * (f - g[M_BAND_HI])
        g[M_BAND_MS] += ga[A_BAND_MS_ALPHA] * ((g[M_BAND_HI] - g[M_BAND_LO]) ** 2 - g[M_BAND_MS])
    if g[M_MODE] == ENGAGED:
        if ga[A_RUNNING_TARE] > 0.0:                # the running tare: a steady force is the sensor's drift
            g[M_OFFSET] += ga[A_RUNNING_TARE] * (f - g[M_OFFSET])
        if full:                                    # the mass after the divergences so far
            mass = kf[0] * np.exp(g[M_LOG_MASS])
        else:
            mass = kf[0] if ga[A_MASS_FACTOR] >= 1.0 else kf[0] * ga[A_MASS_FACTOR] ** g[M_DIVERGENCES]
        nis = filter_step(s, P, f - g[M_OFFSET], x, v, a, dt, mass, kf)
        g[M_NIS_MEAN] += ga[A_NIS_ALPHA] * (nis - g[M_NIS_MEAN])
        if g.shape[0] > M_NIS:
            g[M_NIS] = nis
        if full:
            g[M_STINT_NIS] += nis
            g[M_STINT_TICKS] += 1.0
        if abs(g[M_FORCE_LP] - g[M_FORCE_REF]) < ga[A_STILL_BAND]:   # still: within the band of where this run began
            g[M_STILL_TICKS] += 1.0
        else:
            g[M_STILL_TICKS], g[M_FORCE_REF] = 0.0, g[M_FORCE_LP]
        probe = probe_due(g, v, s[2], g[M_FORCE_LP], ga)         # the release probe (off: never)
        if grip <= 0.0 or (ga[A_DWELL_TICKS] > 0 and g[M_STILL_TICKS] >= ga[A_DWELL_TICKS]) or probe:
            # hold where the robot is; the force at this moment is what "nobody pushes" reads
            g[M_MODE], g[M_VELOCITY], g[M_FORCE_REF] = HOLD, v, g[M_FORCE_LP]
            s[0], s[1] = x, v
            if grip <= 0.0:
                g[M_OFFSET] = g[M_FORCE_LP]
            elif probe:
                probe_start(s, g, g[M_FORCE_LP], ga)
        elif (g[M_NIS_MEAN] > ga[A_NIS_LIMIT] or abs(g[M_FORCE_LP] - g[M_OFFSET]) > ga[A_DIVERGENCE_FORCE]
              or (ga[A_OSCILLATION_SQ] > 0.0 and full and g[M_D1_SQ] > ga[A_OSCILLATION_SQ])
              or (band and g[M_BAND_MS] > ga[A_BAND_SQ])
              or (hand and abs(g[M_HAND_LP] - g[M_OFFSET]) > ga[A_HAND_FORCE])
              or (accel and abs(g[M_ACC_LP]) > ga[A_ACC_LIMIT])):
            _diverged(g, v, ga, full)
        else:
            return s[0], s[1], s[2]
    if g[M_MODE] >= SAFE and grip <= 0.0:           # the switch says the hand is gone, in the fallback too:
        g[M_MODE], g[M_VELOCITY], g[M_FORCE_REF], g[M_OFFSET] = HOLD, v, g[M_FORCE_LP], g[M_FORCE_LP]   # brake and hold
        s[0], s[1], s[2] = x, v, 0.0                 # (the safe mode must not outlive the hand)
    if g[M_MODE] == HOLD:
        return _hold_step(s, g, f, grip, dt, ga)
    return _fallback_step(s, P, g, f, x, v, dt, kf, ga)


@numba.njit(cache=True, inline="always")
def _diverged(g, v, ga, full):
    """A divergence: the safe mode (the ``latch_divergences``-th: the latched fallback; with
    ``latch_repeat_divergences``, that many already when none alternated; with ``misfit_nis``, a retry's divergence
    when none alternated and the retry's mean NIS exceeded it), the filter's mass stepped."""
    g[M_MODE], g[M_TICKS], g[M_VELOCITY] = SAFE, 0.0, v
    g[M_NIS_MEAN] = 0.0
    if full:
        g[M_SAFE_VREF] = v                                   # the safe mode's relative damping starts at the motion
    g[M_DIVERGENCES] += 1.0
    if full:
        # a force alternating tick to tick (two-tick differences far below one-tick ones) says the mass term is too
        # small for what moves rigidly with the handle; a slower oscillation, too large
        alternating = g[M_D2_SQ] < 0.5 * g[M_D1_SQ]          # above about 380 Hz at 1 kHz (white noise: 1)
        if alternating:
            g[M_LIGHT] = LIGHT_FAILED                         # a heavy limb rigidly on the handle: the heavy fallback
        if alternating and ga[A_STEP_UP] > 1.0:
            g[M_LOG_MASS] += np.log(ga[A_STEP_UP])
        elif ga[A_MASS_FACTOR] < 1.0:
            g[M_LOG_MASS] += np.log(max(ga[A_MASS_FACTOR], 1e-12))
    if ga[A_LATCH_AFTER] > 0.0 and g[M_DIVERGENCES] >= ga[A_LATCH_AFTER]:   # latch_divergences: the fallback for good
        g[M_MODE] = LATCHED
    # the same kind again (no alternation so far): the mass step down did not help, the filter cannot hold this person
    if full and ga[A_LATCH_REPEAT] > 0.0 and g[M_DIVERGENCES] >= ga[A_LATCH_REPEAT] and g[M_LIGHT] != LIGHT_FAILED:
        g[M_MODE] = LATCHED
    # a retry (the mass stepped) whose innovations stayed far above what the model predicts, none alternating: the
    # model does not explain this person's force (a mass still too large is explained until its oscillation grows)
    if (full and ga.shape[0] > A_MISFIT_NIS and ga[A_MISFIT_NIS] > 0.0 and g[M_DIVERGENCES] >= 2.0
            and g[M_LIGHT] != LIGHT_FAILED and g[M_STINT_TICKS] > 0.0
            and g[M_STINT_NIS] > ga[A_MISFIT_NIS] * g[M_STINT_TICKS]):
        g[M_MODE] = LATCHED


@numba.njit(cache=True, inline="always")
def _hold_step(s, g, f, grip, dt, ga):
    """One tick of the hold: brake to rest and hold still; a force ``engage_n`` away engages again."""
    if grip <= 0.0:                                 # the switch says nobody holds: tare the offset
        g[M_OFFSET] += ga[A_TARE_ALPHA] * (f - g[M_OFFSET])
    vh = g[M_VELOCITY]
    probed = g.shape[0] >= N_MEMORY and g[rd.M_PHASE] > 0.0
    engaged = False
    if probed and grip <= 0.0:                      # the switch decides
        g[rd.M_PHASE], probed = 0.0, False
    answered = probed and g[rd.M_PHASE] == rd.PROBING
    if probed:                                      # the release probe's braking, or its detected release
        acc, engaged = probe_hold_step(s, g, f, vh, dt, ga, ga[A_HOLD_DECEL], ga[A_TARE_ALPHA])
    else:
        # brake from the present acceleration towards -decel at a limited jerk: no step in the force on a hand that
        # still holds (it is felt within milliseconds and engages again)
        target = -ga[A_HOLD_DECEL] if vh > 0.0 else (ga[A_HOLD_DECEL] if vh < 0.0 else 0.0)
        step = ga[A_HOLD_JERK] * dt if grip > 0.0 else np.inf      # the switch says the hand is gone: brake at once
        acc = s[2] + min(max(target - s[2], -step), step)
    vn = vh + dt * acc
    if vh != 0.0 and vn * vh <= 0.0:                # at rest: hold still
        vn, acc = 0.0, 0.0
    g[M_VELOCITY] = vn
    s[0] += dt * vn
    s[1], s[2] = vn, acc
    if engaged or (not probed and grip > 0.0 and abs(f - g[M_FORCE_REF]) > ga[A_ENGAGE]):
        g[M_MODE], g[M_STILL_TICKS] = ENGAGED, 0.0    # the filter goes on from the hold's state and covariance
        if engaged and answered and ga[rd.A_RESUME] > 0.0:
            probe_resume(s, g, dt)                    # ... or, after a probe a hand answered, from its intention
    return s[0], vn, acc
