"""One pass's physical parameters, drawn from the literature's ranges (SI units throughout).

Written without reading ``phri.grinding``: every range here comes from the sources named beside it, not from
phri's own simulator. Sources:

* **[P]** Chen et al. 2022 (Front. Neurorobot. 16:971205): a flexible bladed tool at 2,000 rpm on a Yaskawa
  robot, a 6-axis sensor between the flange and the tool, a person pushing at the tool's clamp.
* **[M]** Malkin & Guo, *Grinding Technology* (2nd ed., 2008), ch. 5-6: normal force per unit width
  ``F'_n = F'_0 (h_eq / h_0)^eps`` of the equivalent chip thickness ``h_eq = a v_w / v_s`` (Snoeys & Peters'
  form; ``eps`` 0.5-0.9), force ratio ``F_t / F_n`` 0.2-0.5, grinding ratio, geometric contact length.
* **[R]** Abele, Weigold & Rothenbücher 2007 (CIRP Ann. 56:373): an industrial robot's Cartesian stiffness at
  the flange, of the order of 1 N/um; Pan & Zhang 2008 (Robot. CIM 24:1): low robot damping, compliance
  dominates robotic grinding.
* **[H]** ISO 1940-1 balance grade G6.3 for a grinding disc: ``e omega = 6.3 mm/s``, 0.1-1 N of unbalance on a
  0.3 kg disc at 2,000 rpm; runout of a flap disc on an angle grinder 5-30 um.
* **[Z]** Zajac 1989 (Crit. Rev. Biomed. Eng. 17:359): muscle activation / deactivation time constants
  (10-50 ms / 30-120 ms incl. the twitch); Elble & Koller, *Tremor* (1990): physiological tremor 8-12 Hz,
  a few per cent of the force; Tsumugiwa et al. 2002 (ICRA) and Rahman et al. 1999: human arm endpoint
  stiffness 200-2,000 N/m, damping 5-30 N s/m; ISO/TS 15066: guiding forces well under 140 N.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["PassParams", "Push", "draw_pass"]


@dataclasses.dataclass(frozen=True)
class Push:
    """One push of the person at the handle: times in s from the pass's start, forces in N."""

    start_s: float
    hold_s: float              # the neural drive's duration; the force then decays with tau_off_s
    peak_n: float
    tau_on_s: float
    tau_off_s: float
    polar_rad: float           # angle of the push from the surface normal (into the part)
    azimuth_rad: float         # direction of its lateral part in the sensor's x-y plane
    tremor_hz: float
    tremor_fraction: float
    wander_fraction: float
    wander_hz: float


@dataclasses.dataclass(frozen=True)
class PassParams:
    """The physics of one pass (SI units; see the module's sources).

    Examples
    --------
    >>> p = draw_pass(np.random.default_rng(0))
    >>> 1800 <= p.spindle_rpm <= 2200 and 1 <= len(p.pushes) <= 3
    True
    >>> p.pass_s > p.retract_start_s > p.plunge_end_s > p.plunge_start_s > 0
    True
    """

    # timeline
    plunge_start_s: float
    plunge_end_s: float
    retract_start_s: float
    pass_s: float
    gap_m: float                       # commanded start height above the surface
    depth_cmd_m: float                 # commanded depth below the untouched surface
    plunge_m_per_s: float
    retract_m_per_s: float
    # wheel and process [P, M]
    spindle_rpm: float
    wheel_diameter_m: float
    n_blades: int
    traverse_m_per_s: float
    width_m: float
    specific_force_n_per_m: float      # F'_0 at h_eq = 1 um
    chip_exponent: float               # eps
    force_ratio: float                 # F_t / F_n
    contact_stiffness_n_per_m15: float # K_e of F = K_e delta^1.5 (the flexible tool, [P] Eq. 3 with alpha = 1.5)
    contact_length_m: float
    grinding_ratio: float
    runout_m: float
    unbalance_n: float
    blade_ripple: float                # depth of the blade-passing force pulses (fraction of the force)
    blade_decay: float                 # a pulse's decay time, as a fraction of the blade period
    grit_noise: float                  # RMS of the grit-scale force noise (fraction)
    # structure [R]
    robot_stiffness_n_per_m: float
    flange_mass_kg: float
    robot_damping_ratio: float
    link_stiffness_n_per_m: float      # sensor + spindle mount between flange and tool
    tool_mass_kg: float
    link_damping_ratio: float
    tool_length_m: float               # sensor origin to the disc's face
    contact_radius_m: float
    contact_azimuth_rad: float
    # person [Z]
    hand_stiffness_n_per_m: float
    hand_damping_ns_per_m: float
    handle_radius_m: float
    handle_azimuth_rad: float
    handle_height_m: float
    pushes: tuple[Push, ...]
    # sensor
    filter_cutoff_hz: float
    noise_n: float
    bias_n: tuple[float, float, float]
    bias_nm: tuple[float, float, float]
    drift_n_per_s: float

    @property
    def wheel_speed_m_per_s(self) -> float:
        return math.pi * self.wheel_diameter_m * self.spindle_rpm / 60.0

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _draw_pushes(rng: np.random.Generator, first_s: float, last_s: float) -> tuple[Push, ...]:
    """1-3 pushes inside ``[first_s, last_s]``, at least 1 s apart (a person's corrections are separate acts)."""
    n_pushes = int(rng.integers(1, 4))
    pushes: list[Push] = []
    for _ in range(50):
        if len(pushes) == n_pushes:
            break
        hold_s = float(rng.uniform(0.4, 2.0))
        tau_off_s = float(rng.uniform(0.03, 0.12))
        span_s = hold_s + 8 * tau_off_s
        if last_s - span_s <= first_s:
            continue
        start_s = float(rng.uniform(first_s, last_s - span_s))
        end_s = start_s + span_s
        if any(start_s < q.start_s + q.hold_s + 8 * q.tau_off_s + 1.0 and q.start_s < end_s + 1.0 for q in pushes):
            continue
        pushes.append(Push(start_s=start_s, hold_s=hold_s, peak_n=_log_uniform(rng, 4.0, 50.0),
                           tau_on_s=float(rng.uniform(0.02, 0.08)), tau_off_s=tau_off_s,
                           polar_rad=float(np.deg2rad(rng.uniform(0.0, 60.0))),
                           azimuth_rad=float(rng.uniform(0, 2 * math.pi)),
                           tremor_hz=float(rng.uniform(8.0, 12.0)), tremor_fraction=float(rng.uniform(0.01, 0.04)),
                           wander_fraction=float(rng.uniform(0.05, 0.2)), wander_hz=float(rng.uniform(0.3, 1.0))))
    return tuple(sorted(pushes, key=lambda q: q.start_s))


def draw_pass(rng: np.random.Generator) -> PassParams:
    """Draw one pass: approach in air, plunge, 5-9 s of cutting with 1-3 pushes, retract, a short idle."""
    gap_m = float(rng.uniform(0.2e-3, 0.6e-3))
    depth_cmd_m = float(rng.uniform(0.25e-3, 0.6e-3))
    plunge = float(rng.uniform(1e-3, 4e-3))
    retract = float(rng.uniform(4e-3, 10e-3))
    plunge_start_s = float(rng.uniform(0.6, 1.5))
    plunge_end_s = plunge_start_s + (gap_m + depth_cmd_m) / plunge
    retract_start_s = plunge_end_s + float(rng.uniform(5.0, 9.0))
    pass_s = retract_start_s + (depth_cmd_m + 2 * gap_m) / retract + float(rng.uniform(0.3, 0.6))
    diameter = float(rng.uniform(0.100, 0.125))
    return PassParams(
        plunge_start_s=plunge_start_s, plunge_end_s=plunge_end_s, retract_start_s=retract_start_s, pass_s=pass_s,
        gap_m=gap_m, depth_cmd_m=depth_cmd_m, plunge_m_per_s=plunge, retract_m_per_s=retract,
        spindle_rpm=float(rng.uniform(1800, 2200)), wheel_diameter_m=diameter, n_blades=int(rng.integers(6, 13)),
        traverse_m_per_s=float(rng.uniform(0.005, 0.020)), width_m=float(rng.uniform(0.008, 0.015)),
        specific_force_n_per_m=float(rng.uniform(1.5e3, 4e3)), chip_exponent=float(rng.uniform(0.6, 0.85)),
        force_ratio=float(rng.uniform(0.3, 0.5)), contact_stiffness_n_per_m15=_log_uniform(rng, 2e6, 1e7),
        contact_length_m=float(rng.uniform(0.005, 0.015)), grinding_ratio=float(rng.uniform(1.0, 4.0)),
        runout_m=float(rng.uniform(5e-6, 30e-6)), unbalance_n=float(rng.uniform(0.2, 1.0)),
        blade_ripple=float(rng.uniform(0.05, 0.25)), blade_decay=float(rng.uniform(0.1, 0.3)),
        grit_noise=float(rng.uniform(0.02, 0.06)),
        robot_stiffness_n_per_m=_log_uniform(rng, 0.5e6, 2e6), flange_mass_kg=float(rng.uniform(8, 20)),
        robot_damping_ratio=float(rng.uniform(0.05, 0.15)), link_stiffness_n_per_m=_log_uniform(rng, 5e6, 2e7),
        tool_mass_kg=float(rng.uniform(1.0, 2.5)), link_damping_ratio=float(rng.uniform(0.02, 0.06)),
        tool_length_m=float(rng.uniform(0.10, 0.18)), contact_radius_m=float(rng.uniform(0.3, 0.45)) * diameter,
        contact_azimuth_rad=float(rng.uniform(0, 2 * math.pi)),
        hand_stiffness_n_per_m=float(rng.uniform(300, 1500)), hand_damping_ns_per_m=float(rng.uniform(5, 25)),
        handle_radius_m=float(rng.uniform(0.06, 0.12)), handle_azimuth_rad=float(rng.uniform(0, 2 * math.pi)),
        handle_height_m=float(rng.uniform(0.03, 0.08)),
        pushes=_draw_pushes(rng, plunge_end_s + 0.3, retract_start_s - 0.3),
        filter_cutoff_hz=float(rng.uniform(1200, 2000)), noise_n=float(rng.uniform(0.03, 0.10)),
        bias_n=tuple(float(b) for b in rng.normal(0, 0.2, 3)), bias_nm=tuple(float(b) for b in rng.normal(0, 0.01, 3)),
        drift_n_per_s=float(rng.uniform(-0.02, 0.02)))
