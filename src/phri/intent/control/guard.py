"""Safety around the intention filter: a release detector with a hold, offset taring, and a divergence fallback.

:func:`guarded_estimate` is one 1 kHz tick of the filter of :mod:`phri.intent.control.kalman` inside three modes
(the first entry of the guard memory ``g``):

* ``ENGAGED`` (0): the robot tracks the filter's estimate of the intention.
* ``HOLD`` (1): the hand has let go. Entered when the grip signal (an enabling switch on the handle, where
  the robot has one) drops (from the safe mode as well), or, from the force alone, when the force has been *still* for ``dwell_s``: its
  20 Hz low-pass stays within ``still_band_n`` of its value where the still run began. A hand always moves the force
  (voluntary changes, tremor); a released handle leaves the sensor's offset and noise only. The robot
  decelerates at ``hold_decel_m_per_s2`` and holds still where it was; after a grip-switch release the
  force offset is tared meanwhile (``g[3]``, subtracted from then on). A (raw) force ``engage_n`` away from
  the force read when the hold began engages again, the filter going on from the hold's state. After a grip-switch release the
  robot brakes at once; after a force-only detection the braking ramps up at ``hold_jerk_m_per_s3`` so
  that a hand that still holds feels no step.
* ``SAFE`` (2): the divergence monitor. When the filter's normalised innovation squared, averaged
  over ``nis_window_s``, exceeds ``nis_limit``, or the 20 Hz force exceeds ``divergence_force_n`` (the
  limb is far from the model, or the loop oscillates) the reference comes from a heavily damped
  admittance (``safe_mass_kg``, ``safe_damping_ns_per_m``) for ``safe_s``; then the filter restarts at
  the robot's state. The ``latch_divergences``-th divergence (default the second) latches the fallback for the
  rest of the run; with 0 it never latches. With ``restart_calm_n`` the restart also waits until the 20 Hz force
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
  watching from its first tick (``g[15]`` = -1 from the relaxation on): a loop the light admittance cannot hold
  either (a delayed sensor, a slow actuator), latched into it at once with the hand still loaded, rings up to
  hundreds of newtons before the checks can hand over; ramped, it turns unstable near its margin, slowly.
* ``LATCHED`` (3): the latched fallback, entered instead of ``SAFE`` by the ``latch_divergences``-th divergence: an
  admittance (``latched_mass_kg``, ``latched_damping_ns_per_m``; 0 = the safe mode's) for good, the filter never
  retried (a grip-switch release still brakes and holds). The mode is its own number, so a run says when the
  guard gave up on the filter.

Guard memory ``g`` (9,), (10,) or (:data:`N_MEMORY`,): mode, still-tick count, 20 Hz force, tared offset, the force where the still run (or the hold) began, mean NIS,
safe-mode ticks, hold/safe velocity, number of divergences (with a tenth entry, the last NIS; with all sixteen,
the log of the mass factor so far, the last two forces and the 20 Hz means of the squared one- and two-tick
force differences: a divergence whose force alternates from tick to tick steps the mass up by
``divergence_step_up``, any other one down by ``divergence_mass_factor``; and 1 once a heavy limb was seen, -1 once
the latched fallback relaxed to the light admittance).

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

__all__ = ["ENGAGED", "HOLD", "LATCHED", "LIGHT_RING_S", "LIGHT_SETTLE_S", "N_MEMORY", "SAFE", "GuardConfig", "guard_args", "guarded_estimate"]

ENGAGED, HOLD, SAFE, LATCHED = 0, 1, 2, 3
#: the light fallback judges whether its own loop alternates only this long after a divergence (s): six time
#: constants of the 20 Hz means, so that the filter's oscillation has left them
LIGHT_SETTLE_S = 0.05
#: ... and whether it oscillates only this long after (s): the person's own ringing after the filter's oscillation
#: decays over 0.1-0.3 s (``TwoSegmentArm``'s grasp; measured) and is no failure of the light loop
LIGHT_RING_S = 0.3
#: the full guard memory: with it the mass steps by the divergence's kind (``divergence_step_up``) and the light
#: fallback knows a heavy limb (its last entry)
N_MEMORY = 16


def guard_args(config: GuardConfig, dt_s: float = 1e-3) -> np.ndarray:
    """The guard's parameters as the compiled loops take them."""
    c = config
    return np.array([c.still_band_n, round(c.dwell_s / dt_s), c.hold_decel_m_per_s2, c.engage_n,
                     1.0 - np.exp(-dt_s / c.tare_s), 1.0 - np.exp(-dt_s / c.nis_window_s), c.nis_limit,
                     c.safe_mass_kg, c.safe_damping_ns_per_m, round(c.safe_s / dt_s),
                     1.0 - np.exp(-2 * np.pi * 20.0 * dt_s), c.hold_jerk_m_per_s3,
                     c.divergence_force_n, float(c.latch_divergences), c.divergence_mass_factor, c.restart_calm_n,
                     dt_s / c.running_tare_s if c.running_tare_s > 0 else 0.0, c.divergence_step_up,
                     c.oscillation_rms_n**2, c.latched_mass_kg or c.safe_mass_kg,
                     c.latched_damping_ns_per_m or c.safe_damping_ns_per_m, c.light_mass_kg, c.light_damping_ns_per_m,
                     c.light_oscillation_rms_n**2, round(LIGHT_SETTLE_S / dt_s), round(LIGHT_RING_S / dt_s),
                     float(c.light_latched_only), round(c.light_relax_s / dt_s),
                     round(c.light_ramp_s / dt_s)])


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


@numba.njit(cache=True)
def guarded_estimate(s, P, g, f, x, v, a, grip, dt, kf, ga):
    """One tick: the reference ``(x_d, v_d, a_d)`` for the robot; updates ``s``, ``P`` and ``g`` in place.

    ``f`` measured force (N), ``x, v, a`` the robot's state, ``grip`` 1 while the handle's enabling
    switch is held (1 where there is none). ``kf`` = :func:`~phri.intent.control.kalman.kalman_args`, ``ga`` =
    :func:`guard_args`.
    """
    g[2] += ga[10] * (f - g[2])
    if g.shape[0] >= N_MEMORY:                      # how fast the force moves: one- and two-tick differences
        g[13] += ga[10] * ((f - g[11]) ** 2 - g[13])
        g[14] += ga[10] * ((f - g[12]) ** 2 - g[14])
        g[12], g[11] = g[11], f
    mode = g[0]
    if mode == ENGAGED:
        if ga[16] > 0.0:                            # the running tare: a steady force is the sensor's drift
            g[3] += ga[16] * (f - g[3])
        if g.shape[0] >= N_MEMORY:                  # the mass after the divergences so far (g[10]: its log factor)
            mass = kf[0] * np.exp(g[10])
        else:
            mass = kf[0] if ga[14] >= 1.0 else kf[0] * ga[14] ** g[8]
        nis = filter_step(s, P, f - g[3], x, v, a, dt, mass, kf)
        g[5] += ga[5] * (nis - g[5])
        if g.shape[0] > 9:
            g[9] = nis
        if abs(g[2] - g[4]) < ga[0]:               # still: within the band of where this still run began
            g[1] += 1.0
        else:
            g[1], g[4] = 0.0, g[2]
        if grip <= 0.0 or (ga[1] > 0 and g[1] >= ga[1]):
            # hold where the robot is; the force at this moment is what "nobody pushes" reads
            g[0], g[7], g[4] = HOLD, v, g[2]
            s[0], s[1] = x, v
            if grip <= 0.0:
                g[3] = g[2]
        elif g[5] > ga[6] or abs(g[2] - g[3]) > ga[12] or (ga[18] > 0.0 and g.shape[0] >= N_MEMORY and g[13] > ga[18]):
            g[0], g[6], g[7] = SAFE, 0.0, v
            g[5] = 0.0
            g[8] += 1.0
            if ga[13] > 0.0 and g[8] >= ga[13]:     # latch_divergences divergences: the fallback for good
                g[0] = LATCHED
            if g.shape[0] >= N_MEMORY:
                # a force alternating tick to tick (two-tick differences far below one-tick ones) says the mass
                # term is too small for what moves rigidly with the handle; a slower oscillation, too large
                alternating = g[14] < 0.5 * g[13]          # above about 380 Hz at 1 kHz (white noise: 1)
                if alternating:
                    g[15] = 1.0                         # a heavy limb rigidly on the handle: the heavy fallback
                if alternating and ga[17] > 1.0:
                    g[10] += np.log(ga[17])
                elif ga[14] < 1.0:
                    g[10] += np.log(max(ga[14], 1e-12))
        else:
            return s[0], s[1], s[2]
    if g[0] >= SAFE and grip <= 0.0:                # the switch says the hand is gone, in the fallback too:
        g[0], g[7], g[4], g[3] = HOLD, v, g[2], g[2]  # brake and hold (the safe mode must not outlive the hand)
        s[0], s[1], s[2] = x, v, 0.0
    if g[0] == HOLD:
        if grip <= 0.0:                             # the switch says nobody holds: tare the offset
            g[3] += ga[4] * (f - g[3])
        vh = g[7]
        # brake from the present acceleration towards -decel at a limited jerk: no step in the force on a
        # hand that still holds (it is felt within milliseconds and engages again)
        target = -ga[2] if vh > 0.0 else (ga[2] if vh < 0.0 else 0.0)
        step = ga[11] * dt if grip > 0.0 else np.inf      # the switch says the hand is gone: brake at once
        acc = s[2] + min(max(target - s[2], -step), step)
        vn = vh + dt * acc
        if vh != 0.0 and vn * vh <= 0.0:            # at rest: hold still
            vn, acc = 0.0, 0.0
        g[7] = vn
        s[0] += dt * vn
        s[1], s[2] = vn, acc
        if grip > 0.0 and abs(f - g[4]) > ga[3]:
            g[0], g[1] = ENGAGED, 0.0                 # the filter goes on from the hold's state and covariance
        return s[0], vn, acc
    # SAFE or LATCHED: an admittance from the robot's velocity, bumpless (the latched one never restarts the filter)
    latched = g[0] == LATCHED
    m_s, c_s = (ga[19], ga[20]) if latched else (ga[7], ga[8])
    if ga[21] > 0.0 and g.shape[0] >= N_MEMORY and g[15] <= 0.0 and (latched or ga[26] <= 0.0):   # (no sign yet that it fails)
        if latched and ga[27] > 0.0 and g[15] == 0.0:
            # heavy first: the light admittance only once the heavy loop has not oscillated for light_relax_s (the
            # 20 Hz RMS of the force's tick-to-tick change below light_oscillation_rms_n; g[6] counts the calm ticks;
            # the force a heavy admittance loads a moving hand with is no oscillation: the light one relieves it);
            # g[15] = -1 from then on, g[6] the ticks in the light loop
            if g[13] >= ga[23]:
                g[6] = -1.0
            elif g[6] >= ga[27]:
                g[15], g[6] = -1.0, -1.0
        if g[15] <= 0.0 and not (latched and ga[27] > 0.0 and g[15] == 0.0):
            # after a calm heavy loop the person's ringing has decayed: the checks from the relaxation's first tick
            settle, ring = (0.0, 0.0) if g[15] < 0.0 else (ga[24], ga[25])
            alternates = g[6] >= settle and g[13] > ga[12] * ga[12] and g[14] < 0.5 * g[13]
            oscillates = g[6] >= ring and ga[23] > 0.0 and g[13] > ga[23]
            if alternates or oscillates:
                g[15] = 1.0                                              # the light loop alternates or oscillates
            elif g[15] < 0.0 and ga[28] > 0.0 and g[6] < ga[28]:        # the ramp from the heavy admittance
                w = max(g[6], 0.0) / ga[28]
                m_s, c_s = m_s * (ga[21] / m_s) ** w, c_s * (ga[22] / c_s) ** w
            else:
                m_s, c_s = ga[21], ga[22]
    vs, acc, _ = admittance_step(g[7], 0.0, f - g[3], dt, m_s, c_s, 0.0, 0.0, 1.0, 0.0)
    g[7] = vs
    s[0] = x + dt * vs
    g[6] += 1.0
    calm = ga[15] <= 0.0 or abs(g[2] - g[3]) < ga[15]
    if calm and ga[15] > 0.0 and g.shape[0] >= N_MEMORY:      # an alternating force averages to nothing at 20 Hz:
        calm = g[13] < ga[15] * ga[15]                         # its tick-to-tick change must be calm as well
    if not latched and g[6] >= ga[9] and calm:
        g[0], g[1] = ENGAGED, 0.0
        _restart(s, P, x, vs, kf)
    return s[0], vs, acc
