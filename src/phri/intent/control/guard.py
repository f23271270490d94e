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
from phri.intent.control.release_detector import probe_args, probe_due, probe_hold_step, probe_resume, probe_start

__all__ = ["ENGAGED", "HOLD", "LATCHED", "LIGHT_RING_S", "LIGHT_SETTLE_S", "N_ALL_ARGS", "N_MEMORY", "SAFE", "GuardConfig", "guard_args",
           "guarded_estimate", "with_hand_monitor"]

ENGAGED, HOLD, SAFE, LATCHED = 0, 1, 2, 3
#: the light fallback judges whether its own loop alternates only this long after a divergence (s): six time
#: constants of the 20 Hz means, so that the filter's oscillation has left them
LIGHT_SETTLE_S = 0.05
#: ... and whether it oscillates only this long after (s): the person's own ringing after the filter's oscillation
#: decays over 0.1-0.3 s (``TwoSegmentArm``'s grasp; measured) and is no failure of the light loop
LIGHT_RING_S = 0.3
#: the full guard memory: with it the mass steps by the divergence's kind (``divergence_step_up``), the light
#: fallback knows a heavy limb, the release probe (:mod:`~phri.intent.control.release_detector`) has its entries,
#: the filter's present stint its NIS sum (``misfit_nis``), the contact band its filters (``band_oscillation_rms_n``)
#: the safe mode its relative damping's reference (``safe_relative_hz``) and the hand-force trigger its filters
N_MEMORY = rd.FIRST_MEMORY + rd.N_PROBE_MEMORY + 9

# The guard's parameters (:func:`guard_args`), by index in the array the compiled loops take.
A_STILL_BAND = 0          #: still_band_n
A_DWELL_TICKS = 1         #: dwell_s in ticks (0: no force-only release detector)
A_HOLD_DECEL = 2          #: hold_decel_m_per_s2
A_ENGAGE = 3              #: engage_n
A_TARE_ALPHA = 4          #: the offset tare's first-order step
A_NIS_ALPHA = 5           #: the NIS mean's first-order step
A_NIS_LIMIT = 6           #: nis_limit
A_SAFE_MASS = 7           #: the safe mode's admittance: mass (kg)
A_SAFE_DAMPING = 8        #: ... and damping (N*s/m)
A_SAFE_TICKS = 9          #: safe_s in ticks
A_LP20_ALPHA = 10         #: the 20 Hz low-pass's step
A_HOLD_JERK = 11          #: hold_jerk_m_per_s3
A_DIVERGENCE_FORCE = 12   #: divergence_force_n
A_LATCH_AFTER = 13        #: latch_divergences (0: never latch)
A_MASS_FACTOR = 14        #: divergence_mass_factor
A_RESTART_CALM = 15       #: restart_calm_n (0: restart at once)
A_RUNNING_TARE = 16       #: the running tare's step (0: none)
A_STEP_UP = 17            #: divergence_step_up
A_OSCILLATION_SQ = 18     #: oscillation_rms_n squared (0: no oscillation trigger)
A_LATCHED_MASS = 19       #: the latched fallback's heavy admittance: mass (kg)
A_LATCHED_DAMPING = 20    #: ... and damping (N*s/m)
A_LIGHT_MASS = 21         #: the light admittance: mass (kg; 0: none)
A_LIGHT_DAMPING = 22      #: ... and damping (N*s/m)
A_LIGHT_OSCILLATION_SQ = 23   #: light_oscillation_rms_n squared
A_LIGHT_SETTLE_TICKS = 24     #: :data:`LIGHT_SETTLE_S` in ticks
A_LIGHT_RING_TICKS = 25       #: :data:`LIGHT_RING_S` in ticks
A_LIGHT_LATCHED_ONLY = 26     #: light_latched_only (1: the safe mode between retries stays heavy)
A_LIGHT_RELAX_TICKS = 27      #: light_relax_s in ticks (0: the latched fallback light at once)
A_LIGHT_RAMP_TICKS = 28       #: light_ramp_s in ticks (0: a step to the light admittance)
A_LATCH_REPEAT = 29       #: latch_repeat_divergences (0: off)
N_ARGS = 30
assert N_ARGS == rd.FIRST_ARG          # the release probe's parameters follow (release_detector.A_*)
A_MISFIT_NIS = N_ARGS + rd.N_PROBE_ARGS   #: misfit_nis (0: off), after the probe's parameters
A_BAND_SQ = A_MISFIT_NIS + 1       #: band_oscillation_rms_n squared (0: no contact-band trigger)
A_BAND_LO_ALPHA = A_BAND_SQ + 1    #: the band's lower low-pass step (band_low_hz)
A_BAND_HI_ALPHA = A_BAND_SQ + 2    #: ... its upper one (band_high_hz)
A_BAND_MS_ALPHA = A_BAND_SQ + 3    #: ... and its mean square's (band_window_s)
A_SAFE_REL_ALPHA = A_BAND_SQ + 4   #: safe_relative_hz's low-pass step (0: the safe mode damps against the ground)
A_SAFE_FLOOR = A_BAND_SQ + 5       #: safe_floor_damping_ns_per_m
A_SAFE_REL_KIND = A_BAND_SQ + 6    #: safe_relative_kind (1: the relative damping only until a divergence alternated)
A_HAND_FORCE = A_BAND_SQ + 7       #: hand_force_n (0: off)
A_HAND_MASS = A_BAND_SQ + 8        #: the identified handle mass the hand-force trigger adds back (set per episode)
A_HAND_ALPHA = A_BAND_SQ + 9       #: the loop's own handle low-pass step, whose part of the inertia ``f`` already carries
A_ACC_LIMIT = A_BAND_SQ + 10       #: acceleration_limit_m_per_s2 (0: off)
N_ALL_ARGS = A_BAND_SQ + 11

# The guard memory ``g``, by index.
M_MODE = 0                #: ENGAGED, HOLD, SAFE or LATCHED
M_STILL_TICKS = 1         #: ticks of the present still run
M_FORCE_LP = 2            #: the 20 Hz force
M_OFFSET = 3              #: the tared offset
M_FORCE_REF = 4           #: the 20 Hz force where the still run (or the hold) began
M_NIS_MEAN = 5            #: the mean NIS
M_TICKS = 6               #: ticks in the fallback (in the latched one's heavy window: its calm ticks, -1 on a ripple)
M_VELOCITY = 7            #: the hold's or the fallback's velocity
M_DIVERGENCES = 8         #: divergences so far
M_NIS = 9                 #: the last NIS (with 10 entries or more)
M_LOG_MASS = 10           #: the log of the mass factor so far (with all :data:`N_MEMORY`)
M_FORCE_1 = 11            #: the last force
M_FORCE_2 = 12            #: the force before it
M_D1_SQ = 13              #: the 20 Hz mean of the squared one-tick force difference
M_D2_SQ = 14              #: ... of the squared two-tick difference
M_LIGHT = 15              #: what the light fallback knows: :data:`LIGHT_OPEN`, :data:`LIGHT_FAILED` or :data:`LIGHT_RELAXED`
M_STINT_NIS = rd.FIRST_MEMORY + rd.N_PROBE_MEMORY   #: the NIS summed over the filter's present stint (since its (re)start)
M_STINT_TICKS = M_STINT_NIS + 1                   #: ... and its ticks
M_BAND_LO = M_STINT_NIS + 2       #: the force low-passed at band_low_hz (``band_oscillation_rms_n``)
M_BAND_HI = M_STINT_NIS + 3       #: ... at band_high_hz
M_BAND_MS = M_STINT_NIS + 4       #: the mean square of their difference, the contact band
M_SAFE_VREF = M_STINT_NIS + 5     #: the safe mode's velocity low-passed at safe_relative_hz (what its damping is relative to)
M_HAND_ALP = M_STINT_NIS + 6      #: the measured acceleration low-passed as the loop's handle compensation (hand_force_n)
M_HAND_LP = M_STINT_NIS + 7       #: the hand's force, low-passed at 20 Hz
M_ACC_LP = M_STINT_NIS + 8        #: the robot's measured acceleration, low-passed at 20 Hz (acceleration_limit_m_per_s2)
#: values of ``g[M_LIGHT]``: no sign yet (the latched fallback's heavy window first, where it has one) ...
LIGHT_OPEN = 0.0
#: ... a heavy limb was seen or the light loop alternated or oscillated: the heavy admittance for good ...
LIGHT_FAILED = 1.0
#: ... the latched fallback's heavy loop was calm: it relaxed (ramps) to the light admittance
LIGHT_RELAXED = -1.0


def guard_args(config: GuardConfig, dt_s: float = 1e-3) -> np.ndarray:
    """The guard's parameters as the compiled loops take them (indexed by the ``A_*`` constants)."""
    c = config
    ga = np.empty(N_ALL_ARGS)
    ga[A_STILL_BAND], ga[A_DWELL_TICKS], ga[A_HOLD_DECEL], ga[A_ENGAGE] = c.still_band_n, round(c.dwell_s / dt_s), c.hold_decel_m_per_s2, c.engage_n
    ga[A_TARE_ALPHA], ga[A_NIS_ALPHA] = 1.0 - np.exp(-dt_s / c.tare_s), 1.0 - np.exp(-dt_s / c.nis_window_s)
    ga[A_NIS_LIMIT], ga[A_SAFE_MASS], ga[A_SAFE_DAMPING] = c.nis_limit, c.safe_mass_kg, c.safe_damping_ns_per_m
    ga[A_SAFE_TICKS], ga[A_LP20_ALPHA] = round(c.safe_s / dt_s), 1.0 - np.exp(-2 * np.pi * 20.0 * dt_s)
    ga[A_HOLD_JERK], ga[A_DIVERGENCE_FORCE], ga[A_LATCH_AFTER] = c.hold_jerk_m_per_s3, c.divergence_force_n, float(c.latch_divergences)
    ga[A_MASS_FACTOR], ga[A_RESTART_CALM] = c.divergence_mass_factor, c.restart_calm_n
    ga[A_RUNNING_TARE] = dt_s / c.running_tare_s if c.running_tare_s > 0 else 0.0
    ga[A_STEP_UP], ga[A_OSCILLATION_SQ] = c.divergence_step_up, c.oscillation_rms_n**2
    ga[A_LATCHED_MASS] = c.latched_mass_kg or c.safe_mass_kg
    ga[A_LATCHED_DAMPING] = c.latched_damping_ns_per_m or c.safe_damping_ns_per_m
    ga[A_LIGHT_MASS], ga[A_LIGHT_DAMPING], ga[A_LIGHT_OSCILLATION_SQ] = c.light_mass_kg, c.light_damping_ns_per_m, c.light_oscillation_rms_n**2
    ga[A_LIGHT_SETTLE_TICKS], ga[A_LIGHT_RING_TICKS] = round(LIGHT_SETTLE_S / dt_s), round(LIGHT_RING_S / dt_s)
    ga[A_LIGHT_LATCHED_ONLY], ga[A_LIGHT_RELAX_TICKS] = float(c.light_latched_only), round(c.light_relax_s / dt_s)
    ga[A_LIGHT_RAMP_TICKS], ga[A_LATCH_REPEAT] = round(c.light_ramp_s / dt_s), float(c.latch_repeat_divergences)
    ga[N_ARGS:A_MISFIT_NIS] = probe_args(c, dt_s)
    ga[A_MISFIT_NIS] = c.misfit_nis
    ga[A_BAND_SQ] = c.band_oscillation_rms_n**2
    ga[A_BAND_LO_ALPHA], ga[A_BAND_HI_ALPHA] = (1.0 - np.exp(-2 * np.pi * hz * dt_s) for hz in (c.band_low_hz, c.band_high_hz))
    ga[A_BAND_MS_ALPHA] = 1.0 - np.exp(-dt_s / c.band_window_s)
    ga[A_SAFE_REL_ALPHA] = 1.0 - np.exp(-2 * np.pi * c.safe_relative_hz * dt_s) if c.safe_relative_hz > 0 else 0.0
    ga[A_SAFE_FLOOR], ga[A_SAFE_REL_KIND] = c.safe_floor_damping_ns_per_m, float(c.safe_relative_kind)
    ga[A_HAND_FORCE], ga[A_HAND_MASS], ga[A_HAND_ALPHA] = c.hand_force_n, 0.0, 0.0     # the handle: per episode
    ga[A_ACC_LIMIT] = c.acceleration_limit_m_per_s2
    return ga


def with_hand_monitor(ga: np.ndarray, handle_mass_kg: float, handle_alpha: float) -> np.ndarray:
    """``ga`` with the hand-force trigger (``hand_force_n``) given the identified handle and the loop's own handle
    low-pass step (``0``: the force the guard reads carries none of the handle's inertia); off or no handle: ``ga``."""
    if ga[A_HAND_FORCE] <= 0.0 or handle_mass_kg <= 0.0:
        return ga
    out = ga.copy()
    out[A_HAND_MASS], out[A_HAND_ALPHA] = handle_mass_kg, handle_alpha
    return out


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
