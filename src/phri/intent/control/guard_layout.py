"""The guard's layout: its modes, the indices of its parameter array (``A_*``, built by :func:`guard_args`) and of its
memory (``M_*``), the light fallback's states, and the per-episode settings (:func:`with_hand_monitor`).

The compiled tick, :func:`phri.intent.control.guard.guarded_estimate`, reads both arrays by these indices; its
module re-exports every name here. What each parameter and memory entry does: :mod:`phri.intent.control.guard`.
"""

from __future__ import annotations

import numpy as np

from phri.intent.config import GuardConfig
from phri.intent.control import release_detector as rd
from phri.intent.control.release_detector import probe_args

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


#: every public name of the layout (the modes, the ``A_*`` and ``M_*`` indices, the constants, the two functions)
__all__ = sorted(n for n in dir() if (n.isupper() and not n.startswith("_")) or n in ("guard_args", "with_hand_monitor"))
