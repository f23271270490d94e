"""phri's recommended intention estimator: the Kalman filter on a 1 kg limb, inside its guard and the passivity layer,
the guard restarting the filter with half the mass after a divergence.

Why 1 kg, and not the 2 kg of today's filter: the filter's mass term ``M x''`` must stand for the mass that
moves *rigidly* with the handle at the loop's bandwidth. Held through a soft hand-handle contact (the realistic
population, ``docs/intent-population.md``) that is little more than the handle: a 2 kg term then feeds the
contact's resonance back positively and the loop oscillates at 50-60 Hz (issue 19). Held rigidly (the nominal
population, Eq. 5 with 1-3 kg on the handle) too small a term leaves the limb's own resonance
``sqrt(G_H / M_H)`` undamped behind the loop's delay (0.4 kg: the guard falls back almost all the time). The
lower edge of the literature's endpoint-mass range, 1 kg (Tsuji et al. 1995), holds both; the masses tried,
each once on the tuning seeds, are in ``docs/intent.md``. No per-person tuning: the same numbers for everyone.

The same mechanism sets the guard (issue 19, second pass): a person with a stiff grip (5-13 kN/m) on a light
handle (0.2 kg) has less mass rigidly on the handle than 1 kg, and the ``M x''`` term feeds the contact resonance
back (a 30-40 Hz oscillation; the filter holds these people at 0.5 kg). So a divergence restarts the filter with
half the mass (``divergence_mass_factor = 0.5``) after 0.3 s in the safe mode, once the force is calm (below 6 N,
3/4 of the trigger: a restart into a loaded hand re-triggers at once); a third divergence latches the safe mode.
A person the 1 kg filter holds (every nominal person) never sees the step. Chosen on the screening seeds
(:mod:`phri.intent.experiments.tuning`), never on the scored ones. :func:`first_recommended_config` is the first
pass's method (the second divergence latched the safe mode), kept as a row.

Third pass (issue 19, (b)): the worst-episode lags of 11-13 ms were the handle's inertia. The sensor reads the
hand's force minus the force that accelerates the 0.2-0.6 kg handle beyond it; a filter that zeroes the *measured*
force leaves the hand carrying the handle, and a compliant limb gives way under it. So the handle's mass is
identified once, unheld (:mod:`~phri.intent.control.handle`), and the filter reads the hand's force (the measured
force plus that mass times the robot's acceleration, low-passed at 1 Hz so that it stays off the contact
resonance). Measured and not taken (``docs/intent.md``): a fourth filter state for the coloured noise, its model
estimated at rest (``handle-noise``: no change), and a running tare of the drifting bias (``handle-tare``: 4-12 %
less force on the realistic people, but a release without the grip switch runs 3x further on the nominal ones).
A heavy rigid person (5-8 kg on the handle) makes the 1 kg filter's loop alternate from tick to tick, the
opposite sign of error to the stiff grip's 30-60 Hz oscillation: such a divergence doubles the mass instead
(``GuardConfig.divergence_step_up = 2``); on the screened and scored populations it never fires.
:func:`second_recommended_config` is the second pass's method, kept as a row.

Fourth pass (issue 19, (a)): the back-and-forth miss was one stiff-grip episode (scored seed 5) whose loop oscillates
at 30-45 Hz from the start until the guard trips at 0.87 s; the mass step down to 0.5 kg is right (the same person is
held at 0.18-0.42 N afterwards), but the safe mode's heavy admittance (10 kg, 100 N*s/m, the paper's M_d per cm)
loaded the moving hand with 10-17 N for the 0.9 s it took to become calm enough for the restart: most of the
episode's excess force. The safe mode now renders 4 kg and 40 N*s/m (``safe-medium``), chosen on the screening
seeds against 2 kg, 20 N*s/m (``safe-light``: as good on the realistic people, but a heavy rigid person's first
safe mode never calms and latches, 96 % of one episode) and the old one; the loop beyond the filter (10 ms actuator
lag, 5 ms delay) is held with half the force. Also measured and not taken (``oscillation``): a divergence when the
20 Hz RMS of the force's tick-to-tick change passes :data:`OSCILLATION_RMS_N` (it catches the contact oscillation
early and lets the arm take the handle compensation, but a heavy rigid person's normal force passes it: 99.9 % in
the safe mode). :func:`third_recommended_config` is the third pass's method, kept as a row.

Fifth pass (issue 19, a person it was not built on): a person the filter cannot hold at all (a massless hand behind
a 40 ms activation lag, ``SpringHand``; a two-segment arm behind a 100-150 ms tracking loop, ``TwoSegmentArm``;
both in the tests) trips the guard again and again until it latches, and the 4 kg, 40 N*s/m fallback then loads
the moving hand with 5-6 N where a light admittance needs 0.3 N. So the latched fallback (``LATCHED``) renders the
light admittance the evaluation retunes on its tuning seeds (:data:`TUNED_FALLBACK`, 0.5 kg, 2 N*s/m;
``GuardConfig.light_mass_kg``, ``light_latched_only``), behind the passivity layer, whose observer restarts at the
latch; the heavy one only where the light one cannot hold: a heavy limb rigidly on the handle (5-8 kg) makes the
light admittance's loop alternate from tick to tick and diverge in every episode, the passivity layer
notwithstanding. So the heavy one is rendered for the rest of the run once a divergence of the filter has
alternated from tick to tick, or once the light fallback's own force alternates or oscillates (variant
``latch-kind``). The same light fallback also between the filter's retries (``fallback-kind``) is better on
both test people (0.67 against 1.23 N on ``SpringHand``) and was the first choice, but on its first score it
latched one stiff-grip fast-operation episode in the heavy mode (the light admittance alternated with the hand
loaded at 2 m/s, and the restart after it ran into the alternation): ``docs/intent.md``, "Fifth pass".
:func:`fourth_recommended_config` is the fourth pass's method, kept as a row.

Sixth pass (issue 19, the peak at the latch): where the loop itself is one the filter cannot hold (a +3 ms force
delay, a 10 ms actuator lag), the light admittance cannot hold it either; latched into it at once, with the hand
still loaded from the filter's divergence, its loop rings up to hundreds of newtons (1,300 N on the nominal people,
two of four screening episodes diverging with the +3 ms delay) within tens of milliseconds, before its oscillation
check hands over. So the latched fallback now renders the heavy admittance first; once the heavy loop has not
oscillated for :data:`LIGHT_RELAX_S` (the 20 Hz RMS of the force's tick-to-tick change below
``light_oscillation_rms_n``) it ramps to the light one over :data:`LIGHT_RAMP_S`, geometrically in mass and damping,
the oscillation check watching from the ramp's first tick (``GuardConfig.light_relax_s``, ``light_ramp_s``;
variant ``latch-ramp``): a loop that turns unstable on the way does so near its margin, slowly, and goes back to
the heavy admittance for good at a few newtons. ``latch-relax`` (the same without the ramp, a step to the light
admittance) was measured and not taken. :func:`fifth_recommended_config` is the fifth pass's method, kept as a row.

Seventh pass (issue 19, the passivity layer's debt): the layer blended towards its passive admittance but let the
observed energy run below zero, without bound (-24 J on ``SpringHand``, -1.5 J in the safety
scenario with the actuator limits on fast operation); it now ends in a passivity controller (Hannaford & Ryu
2002) that cuts a command the tank cannot pay for and dissipates an observed deficit along the force
(``PassivityConfig.controller``; variant :data:`SEVENTH_VARIANT`). The earlier passes' rows keep the layer
without it; :func:`sixth_recommended_config` is the sixth pass's method, kept as a row.

Twelfth pass (issue 19, where the force goes on a person the filter cannot hold; measured, not taken): on
``SpringHand`` and ``TwoSegmentArm`` the force is spent before the light admittance is reached, in the safe mode
between the filter's retries and in the latched fallback's heavy window and ramp
(:mod:`~phri.intent.experiments.fallback_phases`); both diverge twice without alternating before the third
divergence latches. Variant ``latch-repeat`` latches at the second such divergence
(``GuardConfig.latch_repeat_divergences``): it passed the screen (no screening episode changed; the two people
1.816 -> 0.548 N and 1.275 -> 0.884 N), but on its score one stiff-grip fast-operation episode (a 0.25 kg handle)
that the third try at a quarter of the mass holds latched instead (fallback 6.1 %, worst lag 10.7 ms: two
targets missed). So the repeated divergence's kind does not tell "the mass is still too large" from "the filter
cannot hold this person"; ``docs/intent.md``, "Twelfth pass".

Thirteenth pass (issue 19, what the innovations say; measured, screened, scored once, not taken): before the first
divergence the filter explains the force of a person it cannot hold as well as a realistic one's (mean NIS 0.2-1.9
on both, per stint, :mod:`~phri.intent.experiments.innovation_evidence`), so nothing warns of it; restarted at half
the mass, the people written outside phri are not explained (mean NIS 8.6-63 until the next divergence) where the
realistic screening retries that diverge again are (0.01-2.35). Variant ``latch-misfit`` latches at a retry's
divergence when its mean NIS exceeded :data:`LATCH_MISFIT_NIS` and none alternated (``GuardConfig.misfit_nis``): it
passed the screen (the two people 1.816 -> 0.548 N and 1.275 -> 0.884 N, no screening episode changed), but on its
score the stiff-grip fast-operation episode that the twelfth pass's ``latch-repeat`` lost is lost again: its retry
diverged 6 ms after the restart, with a mean NIS of 8.3 over those six ticks (the restart's own transient, not
evidence about the model); ``docs/intent.md``, "Thirteenth pass".

The passivity layer (:mod:`~phri.intent.control.passivity`) bounds the energy the loop can give the person,
whatever the person; the guard (:mod:`~phri.intent.control.guard`) handles release and divergence.

Examples
--------
>>> from phri.intent.config import IntentConfig
>>> cfg = recommended_config(IntentConfig())
>>> cfg.kalman.limb.mass_kg, cfg.passivity.enabled, cfg.guard.divergence_mass_factor, cfg.kalman.identify_handle
(1.0, True, 0.5, True)
>>> cfg.guard.running_tare_s, cfg.kalman.handle_cutoff_hz, cfg.guard.divergence_step_up
(0.0, 1.0, 2.0)
>>> cfg.guard.safe_mass_kg, cfg.guard.safe_damping_ns_per_m, cfg.guard.oscillation_rms_n, cfg.kalman.arm_handle
(4.0, 40.0, 0.0, False)
>>> cfg.guard.light_mass_kg, cfg.guard.light_damping_ns_per_m, cfg.guard.light_oscillation_rms_n
(0.5, 2.0, 1.5)
>>> cfg.guard.light_latched_only, cfg.guard.light_relax_s, cfg.guard.light_ramp_s
(True, 0.3, 0.5)
>>> cfg.passivity.controller, sixth_recommended_config(IntentConfig()).passivity.controller
(True, False)
"""

from __future__ import annotations

import dataclasses as dc

from phri.intent.config import IntentConfig

__all__ = ["FIFTH_RECOMMENDED", "FIFTH_VARIANT", "LATCH_MISFIT_NIS", "LATCH_REPEAT_DIVERGENCES", "LIGHT_RAMP_S", "LIGHT_RELAX_S", "SEVENTH_VARIANT", "SIXTH_RECOMMENDED", "SIXTH_VARIANT", "FIRST_RECOMMENDED", "FOURTH_RECOMMENDED", "TUNED_FALLBACK", "OSCILLATION_RMS_N", "RECOMMENDED", "RECOMMENDED_LIMB_MASS_KG", "RELEASE_PROBE", "SECOND_RECOMMENDED", "THIRD_RECOMMENDED",
           "fifth_recommended_config", "first_recommended_config", "sixth_recommended_config", "fourth_recommended_config", "recommended_config", "second_recommended_config", "third_recommended_config",
           "variant_config"]

#: its row name in every table
RECOMMENDED = ("intention filter, recommended (1 kg limb, handle identified, mass step up or down on divergence, latched "
               "fallback heavy then ramped light once calm, guard, passivity layer and controller)")
#: the sixth pass's recommended method (the passivity layer without its controller), kept as a row
SIXTH_RECOMMENDED = ("intention filter, sixth pass (1 kg limb, handle identified, mass step up or down on divergence, "
                     "latched fallback heavy then ramped light once calm, guard, passivity layer)")
#: the fourth pass's recommended method (every fallback at 4 kg, 40 N*s/m), kept as a row
FOURTH_RECOMMENDED = ("intention filter, fourth pass (1 kg limb, handle identified, mass step up or down on divergence, "
                      "4 kg safe mode, guard, passivity layer)")
#: the fifth pass's recommended method (the latched fallback light at once), kept as a row
FIFTH_RECOMMENDED = ("intention filter, fifth pass (1 kg limb, handle identified, mass step up or down on divergence, "
                     "light latched fallback at once, guard, passivity layer)")
#: the variant of :func:`variant_config` that is the fifth pass's method
FIFTH_VARIANT = "latch-kind"
#: the variant that is the sixth pass's method
SIXTH_VARIANT = "latch-ramp"
#: the variant that is the seventh pass's (the recommended) method
SEVENTH_VARIANT = "passivity-controller"
#: the third pass's recommended method (the safe mode's heavy admittance), kept as a row
THIRD_RECOMMENDED = "intention filter, third pass (1 kg limb, handle identified, mass step up or down on divergence, guard, passivity layer)"
#: the second pass's recommended method (the handle's inertia left to the hand), kept as a row
SECOND_RECOMMENDED = "intention filter, second pass (1 kg limb, mass step on divergence, guard, passivity layer)"
#: the first pass's recommended method, kept as a row
FIRST_RECOMMENDED = "intention filter, first recommended (1 kg limb, guard latching, passivity layer)"
#: the oscillation trigger measured (variant ``oscillation``; N, 20 Hz RMS of the force's tick-to-tick change): half
#: above the largest value of the screening episodes without an oscillation (0.96 N on the slide, both populations, every family)
OSCILLATION_RMS_N = 1.5
#: the retuned admittance (M_d kg, C_d N*s/m) that ``phri intent evaluate`` chooses on its tuning seeds, on both
#: populations: the fallback of variants ``fallback-tuned``, ``latch-tuned`` and ``fallback-latch-tuned``
TUNED_FALLBACK = (0.5, 2.0)
#: how long the heavy latched fallback must be calm before it relaxes to the light admittance (s; variant
#: ``latch-relax``): the safe mode's 0.3 s, the time the person's ringing after the filter's oscillation takes to decay
LIGHT_RELAX_S = 0.3
#: ... and how long it then ramps from the heavy admittance to the light one (s; variant ``latch-ramp``)
LIGHT_RAMP_S = 0.5
#: the release probe's settings of variant ``release-probe`` (``GuardConfig.probe_*``): probe above 5 cm/s after 10 ms
#: of quiet force (0.3 N band), 25 ms of braking at 200 m/s^3 (a soft contact's answer needs 20-25 ms, measured),
#: 0.3 N of compensated answer says held, no new probe for 20 ms after one a hand answered
RELEASE_PROBE = {"probe_speed_m_per_s": 0.05, "probe_band_n": 0.3, "probe_dwell_s": 0.01, "probe_s": 0.025,
                 "probe_engage_n": 0.3, "probe_jerk_m_per_s3": 200.0, "probe_refractory_s": 0.02}
#: with variant ``latch-repeat`` this many divergences latch when none alternated (the third otherwise): after a
#: first divergence the filter restarts with half the mass; a second one of the same kind says the mass was not the
#: cause (the twelfth pass, docs/intent.md: the people written outside phri spend their force before the latch)
LATCH_REPEAT_DIVERGENCES = 2
#: with variant ``latch-misfit`` a divergence after a retry latches when the retry's mean NIS exceeded this (and none
#: alternated): measured on the screening seeds (docs/intent.md, "Thirteenth pass"), a retry at half the mass that
#: diverges has a mean NIS of 0.01-2.35 on the realistic population (the drive limits bind; the third try then
#: holds) and 8.6-63 on the people written outside phri; 5 lies between (a consistent filter's NIS averages 1)
LATCH_MISFIT_NIS = 5.0
#: with variant ``handle-excess`` the handle's mass above this is given back in phase (``KalmanConfig.handle_keep_kg``):
#: above the heaviest handle (0.25 kg) on which a stiff grip was seen to make the loop oscillate (second and fourth
#: passes), so no person's apparent rigid mass is made lighter than a handle the guard already meets
HANDLE_KEEP_KG = 0.3
#: ... at the robot's commanded acceleration low-passed at this (Hz): the one of the fourth pass's ten compensations
#: that removed fragile breaks (there given the whole handle)
HANDLE_EXCESS_CUTOFF_HZ = 10.0
#: with variant ``band-trigger`` a divergence also when the force's 15-60 Hz contact band passes this RMS (N;
#: ``GuardConfig.band_oscillation_rms_n``): 1.7 times the largest of the screening episodes without a contact
#: oscillation (0.89 N), where the oscillations the 20 Hz trigger trips on reach 4-6 N first (the fifteenth pass)
BAND_OSCILLATION_RMS_N = 1.5
#: with variant ``hand-trigger`` a divergence also when the hand's force (the handle's whole inertia added back)
#: passes this at 20 Hz (N; ``GuardConfig.hand_force_n``): twice the fragile item's 10 N, above the hand forces of the
#: screening episodes that break it through the handle's inertia (10-15 N), below the stiff grips' untripped
#: oscillations (18-26 N) and SpringHand's on a heavy handle (45 N; the eighteenth pass)
HAND_FORCE_N = 20.0
#: with variant ``accel-trigger`` a divergence also when the robot's acceleration passes this at 20 Hz (m/s^2;
#: ``GuardConfig.acceleration_limit_m_per_s2``): above the hardest intended accelerations of the population (20-29
#: m/s^2) and voluntary arm movements (10-30 m/s^2), below SpringHand's loop oscillation (~90 m/s^2; the nineteenth pass)
ACCELERATION_LIMIT_M_PER_S2 = 50.0
#: the filter's nominal limb mass: the lower edge of the literature range (1-3 kg)
RECOMMENDED_LIMB_MASS_KG = 1.0


def first_recommended_config(config: IntentConfig) -> IntentConfig:
    """``config`` with the filter mass of 1 kg and the passivity layer on (without the seventh pass's controller, as
    in the first to sixth passes), today's guard (run it in mode ``KALMAN``)."""
    k = config.kalman
    return dc.replace(config, kalman=dc.replace(k, limb=dc.replace(k.limb, mass_kg=RECOMMENDED_LIMB_MASS_KG)),
                      passivity=dc.replace(config.passivity, enabled=True, controller=False))


def second_recommended_config(config: IntentConfig) -> IntentConfig:
    """:func:`first_recommended_config` with the guard's mass step (variant ``mass-step-short`` of :func:`variant_config`)."""
    return variant_config(first_recommended_config(config), "mass-step-short")


def third_recommended_config(config: IntentConfig) -> IntentConfig:
    """:func:`second_recommended_config` with the handle identified and its inertia taken off the hand, and the mass
    stepped up after a divergence that alternates from tick to tick (variant ``handle-up``)."""
    return variant_config(first_recommended_config(config), "handle-up")


def fourth_recommended_config(config: IntentConfig) -> IntentConfig:
    """:func:`third_recommended_config` with the safe mode's admittance at 4 kg, 40 N*s/m (variant ``safe-medium``)."""
    return variant_config(first_recommended_config(config), "safe-medium")


def fifth_recommended_config(config: IntentConfig) -> IntentConfig:
    """The fifth pass: :func:`fourth_recommended_config` with its latched fallback at the light admittance unless a
    heavy rigid limb or the light loop's own oscillation calls for the 4 kg one (variant :data:`FIFTH_VARIANT`)."""
    return variant_config(first_recommended_config(config), FIFTH_VARIANT)


def sixth_recommended_config(config: IntentConfig) -> IntentConfig:
    """The sixth pass: :func:`fifth_recommended_config` whose latched fallback renders the heavy admittance first
    and, once the heavy loop has been calm for :data:`LIGHT_RELAX_S`, ramps to the light one over
    :data:`LIGHT_RAMP_S` (variant :data:`SIXTH_VARIANT`)."""
    return variant_config(first_recommended_config(config), SIXTH_VARIANT)


def recommended_config(config: IntentConfig) -> IntentConfig:
    """The seventh pass: :func:`sixth_recommended_config` with the passivity layer's controller
    (:mod:`~phri.intent.control.passivity`; variant :data:`SEVENTH_VARIANT`)."""
    return variant_config(first_recommended_config(config), SEVENTH_VARIANT)


def _excess(cutoff_hz: float = HANDLE_EXCESS_CUTOFF_HZ, order: int = 1, soft: bool = True) -> dict:
    return {"handle_keep_kg": HANDLE_KEEP_KG, "handle_excess_cutoff_hz": cutoff_hz, "handle_excess_order": order,
            "handle_excess_soft": soft}


#: the variants that are another variant with the settings of one config section changed:
#: name -> (that variant, the section, its settings)
_SETTINGS = {
    "latch-repeat": ("passivity-controller", "guard", {"latch_repeat_divergences": LATCH_REPEAT_DIVERGENCES}),
    "latch-misfit": ("passivity-controller", "guard", {"misfit_nis": LATCH_MISFIT_NIS}),
    "release-probe": ("passivity-controller", "guard", RELEASE_PROBE),
    "arm-handle-now": ("passivity-controller", "kalman", {"arm_handle": True}),
    "handle-excess": ("passivity-controller", "kalman", _excess(soft=False)),
    "handle-excess-soft": ("passivity-controller", "kalman", _excess()),
    "handle-excess-2": ("passivity-controller", "kalman", _excess(order=2)),
    "handle-excess-5": ("passivity-controller", "kalman", _excess(cutoff_hz=5.0)),
    "band-trigger": ("passivity-controller", "guard", {"band_oscillation_rms_n": BAND_OSCILLATION_RMS_N}),
    "band-excess": ("handle-excess-5", "guard", {"band_oscillation_rms_n": BAND_OSCILLATION_RMS_N}),
    "hand-trigger": ("passivity-controller", "guard", {"hand_force_n": HAND_FORCE_N}),
    "accel-trigger": ("passivity-controller", "guard", {"acceleration_limit_m_per_s2": ACCELERATION_LIMIT_M_PER_S2}),
}


def variant_config(config: IntentConfig, variant: str) -> IntentConfig:
    """``config`` (the first recommended one) changed as one screened alternative (``phri.intent.experiments.tuning``).

    ``recommended``: unchanged. ``recover``: the guard never latches its safe mode (``latch_divergences = 0``):
    after every ``safe_s`` the filter restarts, the passivity layer doing the stabilising. ``recover-calm``: the
    same, restarting only once the force is calm (below half the divergence trigger). ``mass-step``: as
    ``recover-calm`` and each divergence halves the filter's limb mass; the third latches.
    ``mass-step-short``: as ``mass-step`` with 0.3 s in the safe mode and a restart below 3/4 of the trigger
    (the second pass's method). ``handle``: as ``mass-step-short``, and the handle's mass beyond the force sensor
    is identified before each episode (:mod:`~phri.intent.control.handle`) and its inertia, at the robot's
    acceleration low-passed at 1 Hz, added to the measured force. ``handle-noise``: as
    ``handle``, and the filter carries the sensor's coloured noise as a fourth state, its model estimated at rest
    in the same commissioning run (:mod:`~phri.intent.control.sensor_noise`). ``handle-tare``: as ``handle``, and
    while engaged the guard's offset follows the force with a 1 s time constant (``GuardConfig.running_tare_s``).
    ``handle-up``: as ``handle``, and a divergence whose force alternates from tick to tick doubles the mass
    instead of halving it (``GuardConfig.divergence_step_up``: a heavy rigid limb; the third pass's method).
    ``safe-medium``, ``safe-light``: as ``handle-up`` with the safe mode's admittance at 4 kg, 40 N*s/m (the
    recommended method) or at 2 kg, 20 N*s/m. ``oscillation``: as ``safe-light``, and a force whose 20 Hz RMS
    tick-to-tick change passes :data:`OSCILLATION_RMS_N` is a divergence too (``GuardConfig.oscillation_rms_n``),
    and the arm gives each axis the handle's inertia back as the slide does (``KalmanConfig.arm_handle``).
    ``arm-handle``: as ``handle-up``, with the arm's handle compensation alone. ``fallback-tuned``: as
    ``safe-medium`` with the safe mode (and so the latched fallback) rendering :data:`TUNED_FALLBACK`, the light
    admittance; ``latch-tuned``: as ``safe-medium`` (the filter retried behind the 4 kg, 40 N*s/m safe mode) and the
    latched fallback at :data:`TUNED_FALLBACK`; ``fallback-latch-tuned``: as ``fallback-tuned``, latching at the
    second divergence instead of the third. ``fallback-kind``: as ``safe-medium``, the fallbacks rendering
    :data:`TUNED_FALLBACK` until a divergence steps the filter's mass up (``GuardConfig.light_mass_kg``: a heavy
    rigid limb keeps the 4 kg one). ``latch-kind``: as ``fallback-kind`` in the latched fallback only (the fifth
    pass). ``latch-relax``: as ``latch-kind``, the latched fallback heavy until its loop has been calm for
    :data:`LIGHT_RELAX_S`, then the light admittance (a step); ``latch-ramp``: the same, ramped over
    :data:`LIGHT_RAMP_S` (the sixth pass); ``latch-ramp-now``: the ramp as soon as the heavy loop's force has one
    calm tick (no calm wait). ``passivity-controller``: as ``latch-ramp``, the passivity layer with its controller
    (``PassivityConfig.controller``; the seventh pass). ``release-probe``: as ``passivity-controller``, with the
    release probe of :mod:`~phri.intent.control.release_detector` at :data:`RELEASE_PROBE` (issue 19, release
    without a grip switch; measured, not taken). ``arm-handle-now``: as ``passivity-controller`` (the recommended
    method), with the arm's handle compensation (``KalmanConfig.arm_handle``; the eleventh pass; measured, not taken).
    ``latch-repeat``: as ``passivity-controller``, the :data:`LATCH_REPEAT_DIVERGENCES`-th divergence latches already
    when none alternated from tick to tick (``GuardConfig.latch_repeat_divergences``; the twelfth pass; screened,
    scored once, not taken). ``latch-misfit``: as ``passivity-controller``, a divergence after a retry latches
    already when none alternated and the retry's mean NIS since its restart exceeded :data:`LATCH_MISFIT_NIS`
    (``GuardConfig.misfit_nis``; the thirteenth pass). ``handle-excess``: as ``passivity-controller``, the handle's
    mass above :data:`HANDLE_KEEP_KG` given back in phase, at the commanded acceleration low-passed at
    :data:`HANDLE_EXCESS_CUTOFF_HZ`, and the filter's limb mass less it (``KalmanConfig.handle_keep_kg``; the
    fourteenth pass). ``handle-excess-soft``: the same, the excess's inertia term ``c`` given back as
    ``c min(|c| / r, 1)``, ``r`` the filter's force noise (``KalmanConfig.handle_excess_soft``);
    ``handle-excess-2``: that, its low-pass two stages at 10 Hz (``handle_excess_order``); ``handle-excess-5``: one
    stage at 5 Hz (the fourteenth pass's third round). ``band-trigger``: as ``passivity-controller``, a divergence
    also when the force's contact band (15-60 Hz) passes :data:`BAND_OSCILLATION_RMS_N` RMS
    (``GuardConfig.band_oscillation_rms_n``; the fifteenth pass); ``band-excess``: that and ``handle-excess-5``.
    ``safe-maxwell``: as ``passivity-controller``, the safe mode's damping relative to the velocity's own 2 Hz
    low-pass, a tenth of it against the ground (``GuardConfig.safe_relative_hz``; the sixteenth pass);
    ``safe-maxwell-kind``: the same only until a divergence alternated (``GuardConfig.safe_relative_kind``).
    ``hand-trigger``: as ``passivity-controller``, a divergence also when the hand's force passes
    :data:`HAND_FORCE_N` (``GuardConfig.hand_force_n``; the eighteenth pass). ``accel-trigger``: as
    ``passivity-controller``, a divergence also when the robot's acceleration passes
    :data:`ACCELERATION_LIMIT_M_PER_S2` (``GuardConfig.acceleration_limit_m_per_s2``; the nineteenth pass).
    """
    g = config.guard
    if variant == "recommended":
        return config
    if variant == "passivity-controller":
        config = variant_config(config, "latch-ramp")
        return dc.replace(config, passivity=dc.replace(config.passivity, controller=True))
    if variant in _SETTINGS:                         # another variant with settings of one section changed
        base, section, settings = _SETTINGS[variant]
        config = variant_config(config, base)
        return dc.replace(config, **{section: dc.replace(getattr(config, section), **settings)})
    if variant in ("safe-maxwell", "safe-maxwell-kind"):
        config = variant_config(config, "passivity-controller")
        return dc.replace(config, guard=dc.replace(config.guard, safe_relative_hz=2.0,
                                                   safe_floor_damping_ns_per_m=0.1 * config.guard.safe_damping_ns_per_m,
                                                   safe_relative_kind=variant == "safe-maxwell-kind"))
    if variant == "recover":
        return dc.replace(config, guard=dc.replace(g, latch_divergences=0))
    if variant == "recover-calm":
        return dc.replace(config, guard=dc.replace(g, latch_divergences=0, restart_calm_n=0.5 * g.divergence_force_n))
    if variant == "mass-step":
        return dc.replace(config, guard=dc.replace(g, divergence_mass_factor=0.5, latch_divergences=3,
                                                   restart_calm_n=0.5 * g.divergence_force_n))
    if variant == "arm-handle":
        config = variant_config(config, "handle-up")
        return dc.replace(config, kalman=dc.replace(config.kalman, arm_handle=True))
    if variant == "oscillation":
        config = variant_config(config, "safe-light")
        return dc.replace(config, guard=dc.replace(config.guard, oscillation_rms_n=OSCILLATION_RMS_N),
                          kalman=dc.replace(config.kalman, arm_handle=True))
    if variant in ("latch-relax", "latch-ramp", "latch-ramp-now"):
        config = variant_config(config, "latch-kind")
        return dc.replace(config, guard=dc.replace(config.guard, light_relax_s=1e-3 if variant == "latch-ramp-now" else LIGHT_RELAX_S,
                                                   light_ramp_s=0.0 if variant == "latch-relax" else LIGHT_RAMP_S))
    if variant in ("fallback-tuned", "latch-tuned", "fallback-latch-tuned", "fallback-kind", "latch-kind"):
        config = variant_config(config, "safe-medium")
        m, c = TUNED_FALLBACK
        g = config.guard
        if variant in ("fallback-kind", "latch-kind"):   # light unless a heavy limb or its own failure is seen
            return dc.replace(config, guard=dc.replace(g, light_mass_kg=m, light_damping_ns_per_m=c,
                                                       light_latched_only=variant == "latch-kind"))
        if variant == "latch-tuned":                 # retries behind the 4 kg safe mode, latched into the light one
            return dc.replace(config, guard=dc.replace(g, latched_mass_kg=m, latched_damping_ns_per_m=c))
        return dc.replace(config, guard=dc.replace(g, safe_mass_kg=m, safe_damping_ns_per_m=c,
                                                   latch_divergences=2 if variant == "fallback-latch-tuned" else g.latch_divergences))
    if variant in ("safe-medium", "safe-light"):
        light = variant == "safe-light"
        config = variant_config(config, "handle-up")
        return dc.replace(config, guard=dc.replace(config.guard, safe_mass_kg=2.0 if light else 4.0,
                                                   safe_damping_ns_per_m=20.0 if light else 40.0))
    if variant in ("mass-step-short", "handle", "handle-noise", "handle-tare", "handle-up"):
        config = dc.replace(config, guard=dc.replace(g, divergence_mass_factor=0.5, latch_divergences=3, safe_s=0.3,
                                                     restart_calm_n=0.75 * g.divergence_force_n))
        if variant != "mass-step-short":
            config = dc.replace(config, kalman=dc.replace(config.kalman, identify_handle=True, handle_cutoff_hz=1.0,
                                                          noise_state=variant == "handle-noise"))
        if variant == "handle-tare":
            config = dc.replace(config, guard=dc.replace(config.guard, running_tare_s=1.0))
        if variant == "handle-up":
            config = dc.replace(config, guard=dc.replace(config.guard, divergence_step_up=2.0))
        return config
    raise ValueError(f"variant: got {variant!r}, expected one of {', '.join(VARIANT_NAMES)}")


#: the variants :func:`variant_config` knows
VARIANT_NAMES = ("recommended", "recover", "recover-calm", "mass-step", "mass-step-short", "handle", "handle-noise", "handle-tare",
                 "handle-up", "safe-medium", "safe-light", "oscillation", "arm-handle", "fallback-tuned", "latch-tuned",
                 "fallback-latch-tuned", "fallback-kind", "latch-kind", "latch-relax", "latch-ramp", "latch-ramp-now",
                 "passivity-controller", "release-probe", "arm-handle-now", "latch-repeat", "latch-misfit",
                 "handle-excess", "handle-excess-soft", "handle-excess-2", "handle-excess-5", "band-trigger",
                 "band-excess", "safe-maxwell", "safe-maxwell-kind", "hand-trigger", "accel-trigger")
