"""The 1 kHz loop's arguments: the named tuples the compiled kernel (:func:`~phri.intent.experiments.closed_loop.simulate_kernel`)
takes instead of positional arrays, and their construction from an :class:`~phri.intent.config.IntentConfig`
(:func:`loop_args`, :func:`scenario_args`, :func:`network_args`, :func:`initial_state`).
:mod:`phri.intent.experiments.closed_loop` re-exports every name here.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from phri.intent.config import IntentConfig, ScenarioConfig
from phri.intent.control.admittance import admittance_args
from phri.intent.control.guard import guard_args
from phri.intent.control.multiple_model import bank_state, kalman_bank
from phri.intent.control.passivity import passivity_args, passivity_state
from phri.intent.control.rbf_network import RBFNetworkRegressor
from phri.intent.plant.person import RealisticTrace
from phri.intent.plant.robot import plant_args

__all__ = ["Controllers", "EXTERNAL", "Loop", "LoopState", "N_OUT", "Network", "Plant", "REALISTIC", "RIGID", "RigidTrace",
           "Scenario", "initial_state", "loop_args", "network_args", "scenario_args"]


#: the slide's parameters (:func:`~phri.intent.plant.robot.plant_args`)
Plant = namedtuple("Plant", ["mass", "viscous", "coulomb", "stiction", "stribeck", "smoothing", "stroke"])
#: the inner loop (Eq. 3-4) and the reference shaping: gains, adaptation, the network's acceleration feed-forward
#: (0/1), its 3 ms command smoothing, the force low-pass (alpha, 1 = off), the network fallback support and the
#: low-pass (alpha, 1 = off) on the acceleration the filter sees; the handle's mass given back, its low-pass (alpha),
#: commanded (0/1) and stages; the handle's excess over ``KalmanConfig.handle_keep_kg`` given back in phase, its
#: low-pass (alpha), soft dead zone (the filter's force noise, 0 = linear) and stages
Loop = namedtuple("Loop", ["gain", "gamma", "adapt", "model_error", "accel_ff", "ref_tc", "f_alpha", "fallback", "a_alpha",
                           "handle_mass", "handle_alpha", "handle_commanded", "handle_order", "handle_excess",
                           "handle_excess_alpha", "handle_excess_soft", "handle_excess_order"])
#: the outer loops' parameter arrays: adaptive impedance (:func:`~phri.intent.control.admittance.admittance_args`),
#: the filter bank (:func:`~phri.intent.control.multiple_model.kalman_bank`, its NIS averaging and switch ratio), the guard
#: (:func:`~phri.intent.control.guard.guard_args`) and the passivity layer
#: (:func:`~phri.intent.control.passivity.passivity_args`)
Controllers = namedtuple("Controllers", ["adm", "kf", "guard", "passivity", "nis_alpha", "switch_ratio"])
#: the RBF network's arrays (:meth:`~phri.intent.control.rbf_network.RBFNetworkRegressor.kernel_args`)
Network = namedtuple("Network", ["mean", "scale", "low", "high", "centers", "inv2s2", "weights", "intercept", "tail"])
#: the test conditions (:func:`scenario_args`)
Scenario = namedtuple("Scenario", ["delay", "offset", "release", "v_max", "a_max", "u_max", "actuator_tc", "grip_switch",
                                   "grip_delay"])
#: the nominal person (Eq. 5, rigid on the handle): intention and the limb's M, C, G and tremor, each (n,)
RigidTrace = namedtuple("RigidTrace", ["x_hd", "v_hd", "a_hd", "mass", "damping", "stiffness", "extra"])
#: everything the loop carries from one tick to the next (so a Python person can drive it tick by tick)
LoopState = namedtuple("LoopState", ["st", "s", "P", "g", "mm", "theta", "f_hist", "tank", "limb", "reflex", "out"])

#: person kinds: the nominal rigid limb (solved with the slide), a compiled realistic person, a force from outside
RIGID, REALISTIC, EXTERNAL = 0, 1, 2
# scalar state st: x, v, x_d, v_d, a_d, omega, v_adm, support, f_filt, u_act, v_prev, x_res, x_meas, v_meas,
# a_filter, a (true), the handle's acceleration low-passed (first stage, output), the commanded acceleration
# low-passed for the handle's excess mass (first stage, output)
_N_ST = 20
N_OUT = 10


_EMPTY_NET = (np.zeros(3), np.ones(3), np.zeros(3), np.zeros(3), np.zeros((1, 3)), 1.0, np.zeros((1, 1)), np.zeros(1),
              np.zeros((3, 1)))


def network_args(network: RBFNetworkRegressor | None) -> tuple:
    return _EMPTY_NET if network is None else network.kernel_args()


def scenario_args(scenario: ScenarioConfig, n_steps: int, dt_s: float) -> Scenario:
    """The test conditions as the kernel takes them (:data:`Scenario`; a release tick of -1 = never)."""
    sc = scenario
    release = int(round(sc.release_s / dt_s)) if sc.release_s >= 0 else -1
    return Scenario(float(round(sc.force_delay_s / dt_s)), float(sc.force_offset_n),
                    float(min(release, n_steps)) if release >= 0 else -1.0, float(sc.max_velocity_m_per_s),
                    float(sc.max_acceleration_m_per_s2), float(sc.max_force_n), float(sc.actuator_time_constant_s),
                    float(sc.grip_switch), float(round(sc.grip_switch_delay_s / dt_s)))


def _cutoff_alpha(cutoff_hz: float, dt: float) -> float:
    return 1.0 if cutoff_hz <= 0 else float(1.0 - np.exp(-2 * np.pi * cutoff_hz * dt))


def loop_args(config: IntentConfig, dt: float) -> tuple[Plant, Loop, Controllers]:
    """The slide, the inner loop and the outer loops' parameters of ``config``."""
    s = config.slide
    loop = Loop(float(s.loop_gain_ns_per_m), float(s.position_gain_per_s), float(s.adaptation_rate), float(s.model_error),
                float(config.network.acceleration_feedforward), float(config.sensor.reference_time_constant_s),
                _cutoff_alpha(config.sensor.force_cutoff_hz, dt), float(config.network.fallback_support),
                _cutoff_alpha(config.kalman.acceleration_cutoff_hz, dt), float(config.kalman.handle_mass_kg),
                _cutoff_alpha(config.kalman.handle_cutoff_hz, dt), float(config.kalman.handle_acceleration == "commanded"),
                float(config.kalman.handle_filter_order), 0.0, _cutoff_alpha(config.kalman.handle_excess_cutoff_hz, dt),
                float(config.kalman.force_noise_n) if config.kalman.handle_excess_soft else 0.0,
                float(config.kalman.handle_excess_order))
    k = config.kalman
    ctl = Controllers(admittance_args(config.admittance, dt), kalman_bank(k, dt), guard_args(config.guard, dt),
                      passivity_args(config.passivity), float(1.0 - np.exp(-dt / k.model_nis_time_s)), float(k.model_switch_ratio))
    return Plant(*map(float, plant_args(s))), loop, ctl


def initial_state(n: int, x0: float, scen: Scenario, ctl: Controllers, config: IntentConfig, real: RealisticTrace) -> LoopState:
    """The loop at rest at ``x0``: the filter at the handle, a full tank, the person's limb at its intention."""
    theta = np.array([config.slide.mass_kg, config.slide.viscous_ns_per_m, config.slide.coulomb_n]) * (1.0 - config.slide.model_error)
    st = np.zeros(_N_ST)
    st[0] = st[2] = st[12] = x0
    st[7] = 1.0
    S, PP, g, mm = bank_state(ctl.kf, x0)
    return LoopState(st, S, PP, g, mm, theta, np.zeros(int(scen.delay) + 1),
                     passivity_state(ctl.passivity), np.array([float(real.x_hd[0]), 0.0]), np.zeros(max(int(real.delay), 1)),
                     np.empty((n, N_OUT)))


def _unused_realistic(dt: float) -> RealisticTrace:
    z = np.zeros(1)
    return RealisticTrace(z, z, z, z, z, z, z, z, 1.0, 1.0, 0.0, 1, float(dt))


def _unused_rigid() -> RigidTrace:
    z = np.zeros(1)
    return RigidTrace(z, z, z, z, z, z, z)
