"""Frozen configs of the intention scenario (SI units in every name).

Load one from TOML/JSON with :func:`phri.config.load_config` (``IntentConfig``
takes nested tables ``[robot]``, ``[admittance]``, ...). Each field states its
range with :func:`phri.config.bounds`.

Units of the paper's ``M_d = 0.1``, ``C_d = 1``: Liu & Hao give no units. Read
as SI (kg, N*s/m) a 24 N push would drive the slide at 24 m/s, which no
hand-guided slide does; we read them per centimetre, ``M_d = 0.1 N*s^2/cm =
10 kg`` and ``C_d = 1 N*s/cm = 100 N*s/m``, which keeps the ratio, the 0.1 s
time constant ``M_d / C_d``. ``docs/intent.md`` reports the SI and per-mm
readings measured once.

Examples
--------
>>> cfg = IntentConfig()
>>> round(cfg.admittance.mass_kg / cfg.admittance.damping_ns_per_m, 3)
0.1
>>> cfg.control_rate_hz, cfg.collection.sample_rate_hz
(1000.0, 50.0)
"""

from __future__ import annotations

import dataclasses
from dataclasses import field

from phri.config import bounds
from phri.errors import PhriInputError
from phri.human import HumanImpedanceConfig
from phri.intent.plant.person import RealisticDraw
from phri.intent.plant.sensor import SensorDraw

__all__ = ["SlideConfig", "AdmittanceConfig", "SensorConfig", "NetworkConfig", "CollectionConfig",
           "ArmConfig", "LimbModel", "KalmanConfig", "GuardConfig", "ScenarioConfig", "PassivityConfig",
           "RealisticDraw", "SensorDraw", "IntentConfig"]


@dataclasses.dataclass(frozen=True)
class SlideConfig:
    """One-axis slide (Eq. 1 in one dimension) and its velocity-tracking inner loop (Eq. 3-4)."""

    mass_kg: float = field(default=4.0, metadata=bounds(0.1, 1e3, "carriage, handle and reflected rotor inertia of a 400 W ball-screw slide"))
    viscous_ns_per_m: float = field(default=8.0, metadata=bounds(0.0, 1e4, "ball-screw and guide viscous friction"))
    coulomb_n: float = field(default=5.0, metadata=bounds(0.0, 1e3, "guide and seal Coulomb friction"))
    stiction_n: float = field(default=7.0, metadata=bounds(0.0, 1e3, "break-away force (Stribeck peak), >= coulomb_n"))
    stribeck_m_per_s: float = field(default=0.01, metadata=bounds(1e-5, 1.0, "Stribeck velocity"))
    smoothing_m_per_s: float = field(default=0.01, metadata=bounds(1e-4, 1.0, "tanh width of the friction sign; explicit 1 kHz integration stays stable above ~4e-3"))
    loop_gain_ns_per_m: float = field(default=800.0, metadata=bounds(0.0, 1e6, "K of Eq. 3: velocity loop ~32 Hz with 4 kg, a servo drive's range"))
    position_gain_per_s: float = field(default=20.0, metadata=bounds(0.0, 1e4, "gamma of Eq. 4"))
    model_error: float = field(default=0.25, metadata=bounds(0.0, 0.9, "initial relative error of the controller's mass/friction estimates"))
    adaptation_rate: float = field(default=0.5, metadata=bounds(0.0, 1e3, "Gamma of Eq. 4 (scaled per parameter by its nominal value)"))
    stroke_m: float = field(default=0.4, metadata=bounds(0.01, 10.0, "half-stroke of the slide; end stops beyond"))

    def check(self) -> None:
        if self.stiction_n < self.coulomb_n:
            raise PhriInputError("stiction_n", self.stiction_n, f">= coulomb_n ({self.coulomb_n})")


@dataclasses.dataclass(frozen=True)
class AdmittanceConfig:
    """Adaptive impedance control (Eq. 6-7): ``M_d xr'' + C_d (xr' - Omega) = f - f_d``."""

    mass_kg: float = field(default=10.0, metadata=bounds(1e-3, 1e4, "paper M_d = 0.1, read as N*s^2/cm"))
    damping_ns_per_m: float = field(default=100.0, metadata=bounds(1e-3, 1e5, "paper C_d = 1, read as N*s/cm"))
    desired_force_n: float = field(default=0.0, metadata=bounds(-1e3, 1e3, "f_d: a follower wants no force"))
    update_rate: float = field(default=5e-4, metadata=bounds(0.0, 1.0, "eta of Eq. 7 per 1 ms step; integral corner 1000*eta rad/s = 0.5 rad/s"))
    update_damping_ns_per_m: float = field(default=100.0, metadata=bounds(1e-3, 1e5, "b of Eq. 7, = C_d so Omega is a velocity"))
    omega_leak_s: float = field(default=0.0, metadata=bounds(0.0, 1e4, "time constant of a leak on Omega; 0 = none (the paper's Eq. 7)"))
    variable_span: float = field(default=0.5, metadata=bounds(0.0, 0.99, "variable admittance: relative damping change (Lecours et al. 2012)"))
    variable_power_m2_per_s3: float = field(default=0.05, metadata=bounds(1e-6, 1e3, "variable admittance: v a at which the change is 76 % of the span"))


@dataclasses.dataclass(frozen=True)
class SensorConfig:
    """Force sensor (ATI-class) and encoder."""

    force_noise_n: float = field(default=0.1, metadata=bounds(0.0, 100.0, "white noise RMS per 1 kHz sample (ATI Mini/SH25 class)"))
    force_cutoff_hz: float = field(default=0.0, metadata=bounds(0.0, 500.0, "first-order low-pass on the force; 0 = off"))
    reference_time_constant_s: float = field(default=0.003, metadata=bounds(1e-4, 1.0, "smoothing of the network's velocity command (gives xd'')"))


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    """The RBF network and how its training data are labelled."""

    n_centers: int = field(default=0, metadata=bounds(0, 500, "hidden nodes; 0 = choose K by the Wmv elbow"))
    max_centers: int = field(default=30, metadata=bounds(1, 500, "largest K enumerated for the Wmv elbow"))
    sigma_rule: str = field(default="dmax", metadata={"choices": ("dmax", "nearest"), "doc": "width rule"})
    solver: str = field(default="gd", metadata={"choices": ("gd", "lstsq"), "doc": "Eq. 10 by gradient descent or closed form"})
    max_iter: int = field(default=20000, metadata=bounds(1, 10**7, "gradient-descent iterations"))
    clip_inputs: bool = field(default=False, metadata={"doc": "clamp inputs to the training range (the former default: it freezes the output at the edge of the data)"})
    linear_tail: bool = field(default=True, metadata={"doc": "a linear map under the Gaussians that extrapolates outside the data (no freeze, no fall to the bias)"})
    acceleration_feedforward: bool = field(default=False, metadata={"doc": "feed the network command's derivative forward in Eq. 3 (unstable)"})
    fallback_support: float = field(default=0.0, metadata=bounds(0.0, 1.0, "below this network support the command blends to adaptive impedance; 0 = off (the paper)"))
    label: str = field(default="robot", metadata={"choices": ("robot", "intended"), "doc": "robot: the paper's matched robot velocity; intended: the simulation's truth"})


@dataclasses.dataclass(frozen=True)
class CollectionConfig:
    """Data collection (paper section 4.2: 10 s runs, 3 repeats, 50 Hz) and testing."""

    run_s: float = field(default=10.0, metadata=bounds(1.0, 600.0, "one collection run"))
    n_runs: int = field(default=3, metadata=bounds(1, 100, "the paper repeats 3 times"))
    sample_rate_hz: float = field(default=50.0, metadata=bounds(1.0, 1000.0, "training-data sampling"))
    speeds_m_per_s: tuple[float, ...] = field(default=(0.1, 0.2, 0.3, 0.4), metadata=bounds(0.0, 5.0, "peak speeds of the sine/cosine profiles"))
    amplitude_m: float = field(default=0.25, metadata=bounds(0.01, 5.0, "position amplitude, covers the workspace"))
    test_s: float = field(default=20.0, metadata=bounds(1.0, 3600.0, "each test motion"))
    test_speed_m_per_s: float = field(default=0.2, metadata=bounds(0.0, 5.0, "RMS speed of random smooth test motions (peak capped at the fastest training speed)"))
    fast_speed_m_per_s: float = field(default=0.7, metadata=bounds(0.0, 10.0, "fast random operation (fragile item)"))
    break_force_n: float = field(default=10.0, metadata=bounds(0.0, 1e4, "egg-roll crush force (thin wafers crack at ~5-15 N)"))
    second_round: bool = field(default=True, metadata={"doc": "collect a second round under the network's control"})


@dataclasses.dataclass(frozen=True)
class ArmConfig:
    """Planar two-link arm (beyond the paper)."""

    link_lengths_m: tuple[float, ...] = field(default=(0.4, 0.35), metadata=bounds(0.01, 5.0, "upper and fore link"))
    link_masses_kg: tuple[float, ...] = field(default=(3.0, 2.0), metadata=bounds(0.01, 100.0, "uniform rods"))
    joint_viscous_nms_per_rad: float = field(default=0.5, metadata=bounds(0.0, 100.0, "joint viscous friction"))
    joint_coulomb_nm: float = field(default=0.8, metadata=bounds(0.0, 100.0, "joint Coulomb friction"))
    joint_gain_nms_per_rad: float = field(default=40.0, metadata=bounds(0.0, 1e5, "joint velocity-loop gain"))
    dls_damping_m: float = field(default=0.04, metadata=bounds(0.0, 1.0, "max damping of the damped least squares"))
    dls_threshold: float = field(default=0.02, metadata=bounds(0.0, 1.0, "manipulability below which damping is applied (m^2)"))
    centre_m: tuple[float, ...] = field(default=(0.3, 0.35), metadata=bounds(-5.0, 5.0, "centre of the task workspace"))
    amplitude_m: float = field(default=0.15, metadata=bounds(0.0, 2.0, "task workspace half-size"))

    def check(self) -> None:
        for name in ("link_lengths_m", "link_masses_kg", "centre_m"):
            if len(getattr(self, name)) != 2:
                raise PhriInputError(name, getattr(self, name), "two values")


@dataclasses.dataclass(frozen=True)
class LimbModel:
    """Nominal limb impedance of the estimator (SI); the simulated people vary far around it (:mod:`phri.human`)."""

    mass_kg: float = field(default=2.0, metadata=bounds(0.0, 100.0, "endpoint mass, literature 1-3 kg"))
    damping_ns_per_m: float = field(default=20.0, metadata=bounds(0.0, 1e4, "endpoint damping, literature 5-40 N*s/m"))
    stiffness_n_per_m: float = field(default=800.0, metadata=bounds(1.0, 1e5, "endpoint stiffness, literature 100-1,500 N/m"))


@dataclasses.dataclass(frozen=True)
class KalmanConfig:
    """The filter's noise model (the only tuned numbers; tuned on seeds that are not scored)."""

    limb: LimbModel = field(default_factory=LimbModel)
    jerk_psd: float = field(default=1e4, metadata=bounds(1e-6, 1e12, "white-jerk spectral density q (m^2/s^5): how fast intentions change"))
    force_noise_n: float = field(default=0.3, metadata=bounds(1e-6, 1e3, "measurement noise RMS (N): sensor noise, tremor and model error"))
    velocity_decay_s: float = field(default=0.0, metadata=bounds(0.0, 1e4, "the intended velocity decays to rest with this time constant unless the force says otherwise; 0 = never"))
    acceleration_decay_s: float = field(default=0.05, metadata=bounds(0.0, 1e4, "the same for the intended acceleration (a Singer model; free in the test families, it shortens a release runaway); 0 = never"))
    model_masses_kg: tuple[float, ...] = field(default=(), metadata=bounds(0.0, 100.0, "a bank of filters, one per assumed limb mass, the best-explaining in command (phri.intent.control.multiple_model); empty = one filter on limb.mass_kg"))
    model_nis_time_s: float = field(default=0.1, metadata=bounds(1e-3, 100.0, "averaging of each model's NIS for the choice"))
    model_switch_ratio: float = field(default=0.5, metadata=bounds(1e-3, 1.0, "a model takes over below this fraction of the commanding model's NIS"))
    identify_handle: bool = field(default=False, metadata={"doc": "identify the handle's mass beyond the force sensor before each episode, from an unheld commissioning run (phri.intent.control.handle), and give the filter the hand's force"})
    noise_state: bool = field(default=False, metadata={"doc": "a fourth state for the force sensor's coloured noise, its first-order model estimated at rest in the commissioning run (phri.intent.control.sensor_noise)"})
    handle_mass_kg: float = field(default=0.0, metadata=bounds(0.0, 100.0, "a known handle mass beyond the force sensor (used when identify_handle is off); the filter adds it times the low-passed robot acceleration to the measured force; 0 = none"))
    handle_cutoff_hz: float = field(default=1.0, metadata=bounds(0.0, 1e4, "first-order low-pass on the acceleration that multiplies the handle's mass (the measured one unfiltered destabilises a stiff grip); 0 = off"))
    handle_acceleration: str = field(default="measured", metadata={"choices": ("measured", "commanded", "model"), "doc": "how the handle's inertia is given back to the hand: measured = its mass times the encoder's acceleration (twice differenced), low-passed at handle_cutoff_hz, added to the measured force; commanded = the same with the robot's last commanded acceleration; model = in the filter's measurement model (the intention's mass term is the limb mass less the handle's, the robot's stays the limb mass; kalman.filter_step), no low-pass"})
    arm_handle: bool = field(default=False, metadata={"doc": "on the 2-D arm too, add the identified handle's inertia (low-passed as on the slide) back to each axis's measured force"})
    handle_off_limb: bool = field(default=False, metadata={"doc": "the filter's limb mass less the identified handle mass (the compensated handle's inertia no longer loads the sensor)"})
    handle_filter_order: int = field(default=1, metadata=bounds(1, 2, "first-order stages (each at handle_cutoff_hz) of the handle's acceleration low-pass"))
    handle_keep_kg: float = field(default=0.0, metadata=bounds(0.0, 100.0, "with > 0, the identified handle mass above this is given back in phase: that excess times the robot's last commanded acceleration low-passed at handle_excess_cutoff_hz, added to the measured force, and the filter's limb mass less it; the handle's first handle_keep_kg as handle_acceleration says (the fourteenth pass, variant handle-excess); 0 = off, the whole handle one way"))
    handle_excess_cutoff_hz: float = field(default=10.0, metadata=bounds(1e-3, 1e4, "first-order low-pass on the commanded acceleration that multiplies the handle's excess over handle_keep_kg"))
    handle_excess_order: int = field(default=1, metadata=bounds(1, 2, "first-order stages (each at handle_excess_cutoff_hz) of the excess's commanded-acceleration low-pass"))
    handle_excess_soft: bool = field(default=False, metadata={"doc": "give the excess's inertia term c back as c * min(|c| / force_noise_n, 1): below the force noise the filter assumes, only in proportion (a soft dead zone), so that a small ring at the contact's resonance is not fed back while a hard acceleration is (variant handle-excess-soft)"})
    acceleration_cutoff_hz: float = field(default=0.0, metadata=bounds(0.0, 1e4, "first-order low-pass on the differenced robot acceleration the filter uses; 0 = off"))


@dataclasses.dataclass(frozen=True)
class GuardConfig:
    """Release detector, hold and divergence fallback of the intention filter (SI units)."""

    still_band_n: float = field(default=0.04, metadata=bounds(0.0, 100.0, "force 'still' band; 2 x the 20 Hz noise of a 0.1 N sensor"))
    dwell_s: float = field(default=0.0, metadata=bounds(0.0, 10.0, "force still this long -> the hand has let go; 0 = off (the default: it brakes a hand that follows well, measured)"))
    hold_decel_m_per_s2: float = field(default=10.0, metadata=bounds(0.01, 1e3, "deceleration to rest after a release"))
    hold_jerk_m_per_s3: float = field(default=200.0, metadata=bounds(0.01, 1e6, "after a force-only detection the braking ramps up at this jerk"))
    engage_n: float = field(default=0.5, metadata=bounds(0.0, 100.0, "force (from the tared offset) that engages again"))
    tare_s: float = field(default=0.3, metadata=bounds(1e-3, 100.0, "time constant of the offset taring while holding"))
    nis_window_s: float = field(default=0.05, metadata=bounds(1e-3, 10.0, "averaging of the normalised innovation"))
    divergence_force_n: float = field(default=8.0, metadata=bounds(0.0, 1e5, "force that means the loop is failing (the filter keeps it below 2 N in every test family)"))
    nis_limit: float = field(default=50.0, metadata=bounds(1.0, 1e9, "mean NIS above this -> safe mode"))
    safe_mass_kg: float = field(default=10.0, metadata=bounds(1e-3, 1e4, "safe-mode admittance mass (the paper's M_d per cm: stable wherever Eq. 6-7 is)"))
    safe_damping_ns_per_m: float = field(default=100.0, metadata=bounds(1e-3, 1e5, "safe-mode admittance damping (the paper's C_d per cm)"))
    safe_s: float = field(default=1.0, metadata=bounds(0.0, 100.0, "time in safe mode before the filter restarts"))
    divergence_mass_factor: float = field(default=1.0, metadata=bounds(0.0, 1.0, "after each divergence the filter restarts with its limb mass times this (a divergence of the filter's tracking loop says the mass term feeds a contact resonance back); 1 = unchanged"))
    restart_calm_n: float = field(default=0.0, metadata=bounds(0.0, 1e5, "the filter restarts from the safe mode only once the 20 Hz force is within this of the offset (a restart into a loaded hand re-triggers at once); 0 = no condition"))
    latch_divergences: int = field(default=2, metadata=bounds(0, 10**6, "this many divergences latch the fallback for the rest of the run (guard mode LATCHED); 0 = never (the filter restarts after every safe_s)"))
    latch_repeat_divergences: int = field(default=0, metadata=bounds(0, 10**6, "this many divergences latch the fallback already when none of them alternated from tick to tick (the mass step down did not help: a person the filter cannot hold, not a stiff grip on a light handle nor a heavy rigid limb); 0 = off (latch_divergences alone)"))
    misfit_nis: float = field(default=0.0, metadata=bounds(0.0, 1e9, "a divergence after a retry (the filter restarted with its mass stepped) latches already when no divergence alternated from tick to tick and the retry's mean NIS since its restart exceeded this: its innovations stayed far above what the model predicts, so the model does not explain this person's force (a mass still too large for a stiff grip is explained until its oscillation grows); 0 = off"))
    safe_relative_hz: float = field(default=0.0, metadata=bounds(0.0, 1e3, "the safe mode's damping (not the latched fallback's) acts on the robot's velocity less that velocity's own first-order low-pass at this (Hz), started at the velocity at the divergence: a damper in series with a spring (a Maxwell element, passive), which damps the contact's oscillation and not the hand's motion below it (the sixteenth pass, variant safe-maxwell); 0 = off, the damping against the ground"))
    safe_relative_kind: bool = field(default=False, metadata={"doc": "with safe_relative_hz, the relative damping only while no divergence so far alternated from tick to tick (a heavy rigid limb needs the damping against the ground to come to rest for its retry; variant safe-maxwell-kind)"})
    safe_floor_damping_ns_per_m: float = field(default=0.0, metadata=bounds(0.0, 1e5, "with safe_relative_hz, a damping against the ground beside it (N*s/m), so that the safe mode still comes to rest"))
    acceleration_limit_m_per_s2: float = field(default=0.0, metadata=bounds(0.0, 1e6, "a divergence also when the robot's measured acceleration, low-passed at 20 Hz, passes this: an acceleration no hand intends (voluntary arm movements peak near 10-30 m/s^2), which a loop oscillation through a lagged hand reaches (the nineteenth pass, variant accel-trigger); 0 = off"))
    hand_force_n: float = field(default=0.0, metadata=bounds(0.0, 1e6, "a divergence also when the hand's force, the sensor's plus the identified handle mass times the measured acceleration (unfiltered: a measurement, not in the loop), low-passed at 20 Hz, passes this: at a loop oscillation of a few hertz the handle's inertia carries most of the hand's force past the sensor (the eighteenth pass, variant hand-trigger); 0 = off"))
    band_oscillation_rms_n: float = field(default=0.0, metadata=bounds(0.0, 1e6, "a divergence also when the measured force's contact band (band_low_hz-band_high_hz: the difference of two first-order low-passes), its RMS over band_window_s, passes this: a stiff grip's contact oscillation (20-45 Hz) seen before the 20 Hz force trigger, which it may pass late or never (the fifteenth pass, variant band-trigger); 0 = off"))
    band_low_hz: float = field(default=15.0, metadata=bounds(0.1, 1e3, "the contact band's lower edge (Hz): above the tremor's 8-12 Hz and the intention's < 5 Hz"))
    band_high_hz: float = field(default=60.0, metadata=bounds(0.1, 1e3, "the contact band's upper edge (Hz): below a heavy rigid limb's tick-to-tick alternation"))
    band_window_s: float = field(default=0.05, metadata=bounds(1e-3, 10.0, "the first-order window of the band's mean square (s)"))
    latched_mass_kg: float = field(default=0.0, metadata=bounds(0.0, 1e4, "the latched fallback's admittance mass; 0 = safe_mass_kg"))
    latched_damping_ns_per_m: float = field(default=0.0, metadata=bounds(0.0, 1e5, "the latched fallback's admittance damping; 0 = safe_damping_ns_per_m"))
    light_mass_kg: float = field(default=0.0, metadata=bounds(0.0, 1e4, "the fallbacks' admittance mass while no divergence has stepped the filter's mass up (no heavy limb rigidly on the handle); 0 = off"))
    light_damping_ns_per_m: float = field(default=0.0, metadata=bounds(0.0, 1e5, "the light fallback's admittance damping"))
    light_latched_only: bool = field(default=False, metadata={"doc": "the light fallback in the latched mode only; between the filter's retries the safe mode stays heavy"})
    light_relax_s: float = field(default=0.0, metadata=bounds(0.0, 1e4, "with > 0 the latched fallback renders the heavy admittance first and relaxes to the light one only once the heavy loop has been calm this long (the 20 Hz RMS of the force's tick-to-tick change below light_oscillation_rms_n); the light loop's checks then run from the relaxation on; 0 = light at once"))
    light_ramp_s: float = field(default=0.0, metadata=bounds(0.0, 1e4, "with light_relax_s, the relaxation ramps the admittance from the heavy to the light one over this long (geometrically in mass and damping), the oscillation check watching throughout: a loop that turns unstable on the way does so at its margin, slowly; 0 = a step"))
    light_oscillation_rms_n: float = field(default=1.5, metadata=bounds(0.0, 1e4, "in the light fallback, a 20 Hz RMS of the force's tick-to-tick change above this is its own loop oscillating: the heavy fallback from then on (0.96 N at most in the screening episodes without an oscillation); 0 = off"))
    divergence_step_up: float = field(default=1.0, metadata=bounds(1.0, 100.0, "a divergence whose force alternates from tick to tick (the filter's mass term below the mass rigidly on the handle: a heavy rigid limb) multiplies the mass by this instead of divergence_mass_factor; 1 = never up"))
    oscillation_rms_n: float = field(default=0.0, metadata=bounds(0.0, 1e4, "a divergence also when the 20 Hz RMS of the force's tick-to-tick change exceeds this (a sustained contact oscillation below the force trigger; white sensor noise of sigma gives 1.4 sigma); 0 = off"))
    running_tare_s: float = field(default=0.0, metadata=bounds(0.0, 1e5, "while engaged, the offset follows the force with this time constant (a person guiding a transparent robot pushes nothing on average, a drifting sensor bias does); 0 = off"))
    probe_speed_m_per_s: float = field(default=0.0, metadata=bounds(0.0, 100.0, "the release probe (phri.intent.control.release_detector): while the filter is engaged, the robot moves faster than this and the force is quiet, brake and read what answers; 0 = off"))
    probe_band_n: float = field(default=0.3, metadata=bounds(0.0, 100.0, "the probe's quiet test: the 20 Hz force within this of where the quiet run began"))
    probe_dwell_s: float = field(default=0.01, metadata=bounds(0.0, 10.0, "... for this long"))
    probe_s: float = field(default=0.025, metadata=bounds(1e-3, 10.0, "how long the probe brakes before it decides 'released' (15 ms released a held soft-contact hand whose answer was still 0.1 N after 12 ms: docs/intent.md)"))
    probe_engage_n: float = field(default=0.3, metadata=bounds(0.0, 100.0, "the compensated force's answer to the probe's braking that says a hand holds"))
    probe_jerk_m_per_s3: float = field(default=200.0, metadata=bounds(0.01, 1e6, "the probe's braking ramps up at this jerk"))
    probe_refractory_s: float = field(default=0.02, metadata=bounds(0.0, 100.0, "no probe this long after a probe a hand answered (or the filter's start); 0.1 s let a release come inside it (docs/intent.md)"))
    probe_release_engage_n: float = field(default=1.0, metadata=bounds(0.0, 100.0, "after the probe decided 'released', the compensated force this far from its level engages again (the coloured noise, 0.05-0.2 N RMS, stays below it; a hand that takes the handle or pushes on the stop passes it within tens of ms)"))
    probe_coast_m_per_s2: float = field(default=0.0, metadata=bounds(0.0, 1e4, "probe only while the filter's intended acceleration is below this (the intention coasts: after a release no force drives it, and it decays within acceleration_decay_s); 0 = any"))
    probe_engage_quantile: float = field(default=0.0, metadata=bounds(0.0, 1.0, "with > 0, the held answer's threshold is, per episode, this quantile of what the sensor's own noise gives a probe in the commissioning run at rest (release_detector.answer_threshold_n) instead of probe_engage_n; 0 = probe_engage_n"))
    probe_resume: bool = field(default=False, metadata={"doc": "after a probe a hand answered, the filter goes on from its intention at the probe's start carried over the probe; off (the default: it loads the hand more, measured): from the braked state"})


@dataclasses.dataclass(frozen=True)
class ScenarioConfig:
    """Test conditions beyond the nominal loop (the safety scenarios); the defaults change nothing."""

    force_delay_s: float = field(default=0.0, metadata=bounds(0.0, 1.0, "extra force-sensor delay beyond the 1 ms tick"))
    force_offset_n: float = field(default=0.0, metadata=bounds(-1e3, 1e3, "untared force offset"))
    release_s: float = field(default=-1.0, metadata=bounds(-1.0, 1e5, "the hand lets go at this time; < 0 = never"))
    grip_switch: bool = field(default=False, metadata={"doc": "the handle has an enabling switch that reports the release"})
    grip_switch_delay_s: float = field(default=0.0, metadata=bounds(0.0, 10.0, "the switch reports the release this late "
                                                                           "(a detector's delay; phri.intent.experiments.ceilings)"))
    max_velocity_m_per_s: float = field(default=0.0, metadata=bounds(0.0, 100.0, "drive velocity limit on the reference; 0 = none"))
    max_acceleration_m_per_s2: float = field(default=0.0, metadata=bounds(0.0, 1e4, "drive acceleration limit on the reference; 0 = none"))
    max_force_n: float = field(default=0.0, metadata=bounds(0.0, 1e5, "actuator force saturation; 0 = none"))
    actuator_time_constant_s: float = field(default=0.0, metadata=bounds(0.0, 1.0, "first-order actuator lag; 0 = none"))


@dataclasses.dataclass(frozen=True)
class PassivityConfig:
    """The energy tank of the passivity layer (SI units)."""

    enabled: bool = field(default=False, metadata={"doc": "apply the layer to this outer loop's reference"})
    initial_j: float = field(default=1.0, metadata=bounds(0.0, 1e3, "tank at the start (J)"))
    max_j: float = field(default=2.0, metadata=bounds(1e-6, 1e3, "tank upper bound (J), Ferraguti et al. 2015"))
    low_j: float = field(default=0.2, metadata=bounds(1e-9, 1e3, "below this the reference blends to the passive admittance"))
    mass_kg: float = field(default=5.0, metadata=bounds(1e-3, 1e4, "the passive admittance's mass"))
    damping_ns_per_m: float = field(default=50.0, metadata=bounds(1e-3, 1e5, "the passive admittance's damping"))
    controller: bool = field(default=True, metadata={"doc": "the passivity controller after the blend (issue 19, seventh "
                                                      "pass); off: the layer of the first to sixth passes"})
    controller_damping_ns_per_m: float = field(default=200.0, metadata=bounds(1e-3, 1e6, "the passivity controller's "
                                               "lightest damper: a deficit is dissipated along the force through at most 1 / this; "
                                               "2 k T / pi for the stiffest grip (15 kN/m) behind a 20 ms loop"))


@dataclasses.dataclass(frozen=True)
class IntentConfig:
    """Everything one intention experiment needs; embedded in every output file.

    Examples
    --------
    >>> import dataclasses
    >>> cfg = dataclasses.replace(IntentConfig(), network=NetworkConfig(solver="lstsq"))
    >>> cfg.network.solver, cfg.slide.mass_kg
    ('lstsq', 4.0)
    """

    control_rate_hz: float = field(default=1000.0, metadata=bounds(100.0, 1e5, "the paper's 1 kHz loop"))
    slide: SlideConfig = field(default_factory=SlideConfig)
    admittance: AdmittanceConfig = field(default_factory=AdmittanceConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    collection: CollectionConfig = field(default_factory=CollectionConfig)
    human: HumanImpedanceConfig = field(default_factory=HumanImpedanceConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    kalman: KalmanConfig = field(default_factory=KalmanConfig)
    guard: GuardConfig = field(default_factory=GuardConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    passivity: PassivityConfig = field(default_factory=PassivityConfig)
    population: str = field(default="nominal", metadata={"choices": ("nominal", "realistic"), "doc": "the people of the episodes: Eq. 5 rigid on the handle (the paper's), or docs/intent-population.md"})
    realistic: RealisticDraw = field(default_factory=RealisticDraw)
    realistic_sensor: SensorDraw = field(default_factory=SensorDraw)

    def check(self) -> None:
        ratio = self.control_rate_hz / self.collection.sample_rate_hz
        if abs(ratio - round(ratio)) > 1e-9:
            raise PhriInputError("collection.sample_rate_hz", self.collection.sample_rate_hz,
                                 f"a divisor of control_rate_hz ({self.control_rate_hz})")
