"""The 1 kHz closed loop of person, handle, slide and controller.

Per 1 ms tick (:func:`simulate_kernel`, compiled):

1. the force sensor reads the limb force of the previous tick plus white noise
   (optionally low-passed) - the controller always acts on ``f(t - lambda)``;
2. the outer controller turns force and state into a reference velocity:
   adaptive impedance (Eq. 6-7) or the RBF network's estimate of the intended
   velocity (its output smoothed by a 3 ms first-order filter, which also
   gives the reference acceleration);
3. the inner loop (Eq. 3-4) computes the actuator force;
4. slide and limb advance together (Eq. 1 + Eq. 5).

:func:`run_episode` wraps one intended motion; :func:`~phri.intent.experiments.collection.collect` runs several
and returns the 50 Hz :class:`~phri.recording.Recording` with channels :data:`CHANNELS`
(``f_n x_m v_m_per_s v_intended_m_per_s x_intended_m v_ref_m_per_s``).
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np

from phri.errors import PhriInputError
from phri.human import human_profile
from phri.intent.control.admittance import admittance_step, variable_admittance_step
from phri.intent.config import IntentConfig
from phri.intent.control.guard import LATCHED, M_MODE, M_OFFSET, with_hand_monitor
from phri.intent.control.release_detector import probe_episode_args
from phri.intent.control.commissioning import commission
from phri.intent.control.handle import soft_dead_zone
from phri.intent.control.multiple_model import bank_estimate, kalman_bank
from phri.intent.control.network_reference import network_reference_step, network_trust
from phri.intent.control.passivity import passivity_restart, passivity_step, with_handle
from phri.intent.plant.person import Person, draw_realistic, realistic_force
from phri.intent.plant.sensor import SensorTrace, draw_sensor, ideal_sensor
from phri.intent.experiments.motions import IntendedMotion
from phri.intent.control.rbf_network import RBFNetworkRegressor, rbf_predict_one
from phri.intent.plant.robot import inner_loop_force, slide_step

__all__ = ["EpisodeResult", "network_trust", "network_reference_step", "simulate_kernel", "scenario_args", "run_episode",
           "CHANNELS", "ADMITTANCE", "NETWORK", "KALMAN", "RESIDUAL", "VARIABLE",
           "MODE_NAMES", "Plant", "Loop", "Controllers", "Network", "Scenario", "RigidTrace", "LoopState",
           "RIGID", "REALISTIC", "EXTERNAL", "POPULATIONS", "loop_args", "initial_state", "draw_episode", "network_args",
           "N_OUT"]

ADMITTANCE, NETWORK, KALMAN, RESIDUAL, VARIABLE = 0, 1, 2, 3, 4
MODE_NAMES = {ADMITTANCE: "adaptive impedance", NETWORK: "RBF network", KALMAN: "Kalman filter",
              RESIDUAL: "Kalman filter + RBF residual", VARIABLE: "variable admittance"}
CHANNELS = ("f_n", "x_m", "v_m_per_s", "v_intended_m_per_s", "x_intended_m", "v_ref_m_per_s")
# columns of the kernel's output: x, v, f (true), f (measured), v_ref, omega
_X, _V, _F, _FM, _VREF, _OMEGA = range(6)


from phri.intent.experiments.loop_args import (EXTERNAL, N_OUT, REALISTIC, RIGID, Controllers, Loop, LoopState, Network,
                                               Plant, RigidTrace, Scenario, _unused_realistic, _unused_rigid, initial_state,
                                               loop_args, network_args, scenario_args)



@numba.njit(cache=True)
def simulate_kernel(k0, k1, mode, kind, dt, rigid, real, sensor, plant, loop, ctl, net, scen, state, f_external):
    """Run ticks ``k0 .. k1 - 1`` of the loop, carrying ``state`` (:data:`LoopState`); rows ``k`` of ``state.out``
    (n, :data:`N_OUT`): x, v, f, f_meas, v_ref, omega, support, guard mode (ENGAGED, HOLD, SAFE or LATCHED of phri.intent.control.guard), passivity active (0/1), tank energy.

    ``mode``: :data:`ADMITTANCE` (Eq. 6-7), :data:`NETWORK` (the RBF network; ``support`` is its largest
    Gaussian activation, below ``loop.fallback`` (> 0) the command blends towards adaptive impedance,
    :func:`network_reference_step`), :data:`KALMAN` (the robot tracks the intention filter of
    :mod:`phri.intent.control.kalman` inside its guard) or :data:`RESIDUAL` (the filter plus the network's
    output as a velocity correction). ``kind``: :data:`RIGID` (``rigid``), :data:`REALISTIC` (``real``, a
    :data:`~phri.intent.plant.person.RealisticTrace`) or :data:`EXTERNAL` (``f_external[k]``, set by the caller
    before each tick). ``sensor`` is a :data:`~phri.intent.plant.sensor.SensorTrace`; the passivity layer
    (``ctl.passivity``) acts on every mode's reference when enabled.
    """
    st, s, P, g, theta = state.st, state.s, state.P, state.g, state.theta
    f_hist, out = state.f_hist, state.out
    nominal = np.array([plant.mass, plant.viscous, plant.coulomb])
    x, v, x_d, v_d, a_d, omega, v_adm, support = st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7]
    f_filt, u_act, v_prev, x_res, xm, vm, a_f, a = st[8], st[9], st[10], st[11], st[12], st[13], st[14], st[15]
    z = np.empty(3)
    y = np.empty(net.weights.shape[1])
    delay = int(scen.delay)
    n = out.shape[0]
    release_k = int(scen.release) if scen.release >= 0 else n
    q = sensor.quantum_m
    mass = plant.mass + sensor.handle_mass_kg
    adm = ctl.adm
    for k in range(k0, k1):
        f_raw = f_hist[k % (delay + 1)] + sensor.noise_n[k] + scen.offset      # the force of delay + 1 ticks ago
        f_filt = f_raw if loop.f_alpha >= 1.0 else f_filt + loop.f_alpha * (f_raw - f_filt)
        if q > 0.0:                                   # the encoder: quantised position, differenced velocity
            xq = np.floor(x / q + 0.5) * q
            vq = (xq - xm) / dt if k > 0 else 0.0
        else:
            xq, vq = x, v
        a_rob = (vq - vm) / dt if k > 0 else 0.0
        xm, vm = xq, vq
        a_f = a_rob if loop.a_alpha >= 1.0 else a_f + loop.a_alpha * (a_rob - a_f)
        f_hand = f_filt
        if loop.handle_mass > 0.0:                    # the hand's force: the handle's inertia beyond the sensor added
            a_h = a_d if loop.handle_commanded > 0.0 else a_rob    # back: the last commanded or the measured
            st[16] += loop.handle_alpha * (a_h - st[16])             # acceleration, low-passed (1 or 2 stages)
            st[17] = st[16] if loop.handle_order < 2 else st[17] + loop.handle_alpha * (st[16] - st[17])
            f_hand = f_filt + loop.handle_mass * st[17]
        if loop.handle_excess > 0.0:                  # the handle's mass above handle_keep_kg, given back in phase
            st[18] += loop.handle_excess_alpha * (a_d - st[18])
            st[19] = st[18] if loop.handle_excess_order < 2 else st[19] + loop.handle_excess_alpha * (st[18] - st[19])
            f_hand = f_hand + soft_dead_zone(loop.handle_excess * st[19], loop.handle_excess_soft)
        if mode == 0:
            v_d, a_d, omega = admittance_step(v_d, omega, f_filt, dt, adm[0], adm[1], adm[2], adm[3], adm[4], adm[5])
            x_d = x_d + dt * v_d
        elif mode == 4:
            v_d, a_d = variable_admittance_step(v_d, a_d, f_filt, dt, adm[0], adm[1], adm[6], adm[7])
            x_d = x_d + dt * v_d
        elif mode == 1:
            z[0], z[1], z[2] = f_filt, vq, xq
            support = rbf_predict_one(z, net.mean, net.scale, net.low, net.high, net.centers, net.inv2s2, net.weights,
                                      net.intercept, net.tail, y)
            v_d, a_d, v_adm, omega = network_reference_step(v_d, v_adm, omega, y[0], network_trust(support, loop.fallback),
                                                            f_filt, dt, loop.ref_tc, adm)
            x_d = x_d + dt * v_d
        else:
            grip = 1.0 if (scen.grip_switch <= 0.0 or k < release_k + scen.grip_delay) else 0.0
            was = g[M_MODE]
            x_d, v_d, a_d = bank_estimate(s, P, g, state.mm, f_hand, xq, vq, a_f, grip, dt, ctl.kf, ctl.guard,
                                          ctl.nis_alpha, ctl.switch_ratio)
            if g[M_MODE] == LATCHED and was != LATCHED:   # the filter replaced for good: the observer restarts
                passivity_restart(state.tank, ctl.passivity)
            if mode == 3 and g[M_MODE] == 0.0:           # (s, P: the bank; the residual rides on the model in command)
                z[0], z[1], z[2] = f_filt - g[M_OFFSET], vq, xq
                support = rbf_predict_one(z, net.mean, net.scale, net.low, net.high, net.centers, net.inv2s2,
                                          net.weights, net.intercept, net.tail, y)
                x_res += dt * y[0]
                v_d += y[0]
            x_d += x_res
        v_prev = vq
        active = 0.0
        if ctl.passivity[0] > 0.0:
            runs = state.tank[2]
            x_d, v_d, a_d = passivity_step(state.tank, f_hand - g[M_OFFSET], vq, xq, x_d, v_d, a_d, dt, ctl.passivity)
            active = 1.0 if state.tank[2] > runs else 0.0
        if scen.v_max > 0.0:                          # the drive's velocity and acceleration limits
            v_d = min(max(v_d, -scen.v_max), scen.v_max)
        if scen.a_max > 0.0:
            a_d = min(max(a_d, -scen.a_max), scen.a_max)
        ff = a_d if (mode != 1 or loop.accel_ff > 0.0) else 0.0
        f_cancel = f_filt
        if mode >= 2 and s.shape[1] > 3 and g[M_MODE] == 0.0:   # the filter's coloured-noise estimate is not the hand's
            f_cancel = f_filt - s[int(state.mm[-1]), 3]
        u = inner_loop_force(xq, vq, x_d, v_d, ff, f_cancel, theta, loop.gain, loop.gamma, plant.smoothing, loop.adapt,
                             nominal, dt)
        if scen.u_max > 0.0:
            u = min(max(u, -scen.u_max), scen.u_max)
        u_act = u if scen.actuator_tc <= 0.0 else u_act + dt / scen.actuator_tc * (u - u_act)
        if k >= release_k:                            # the hand has let go: no limb, no force
            x, v, a, f_true = slide_step(x, v, u_act, dt, mass, plant.viscous, plant.coulomb, plant.stiction,
                                         plant.stribeck, plant.smoothing, plant.stroke, 0.0, 0.0, 0.0, x, v, 0.0, 0.0)
        elif kind == 0:
            x, v, a, f_true = slide_step(x, v, u_act, dt, mass, plant.viscous, plant.coulomb, plant.stiction,
                                         plant.stribeck, plant.smoothing, plant.stroke, rigid.mass[k], rigid.damping[k],
                                         rigid.stiffness[k], rigid.x_hd[k], rigid.v_hd[k], rigid.a_hd[k], rigid.extra[k])
        else:
            f_c = realistic_force(k, x, v, real, state.limb, state.reflex) if kind == 1 else f_external[k]
            x, v, a, _ = slide_step(x, v, u_act, dt, mass, plant.viscous, plant.coulomb, plant.stiction, plant.stribeck,
                                    plant.smoothing, plant.stroke, 0.0, 0.0, 0.0, x, v, 0.0, f_c)
            f_true = f_c
        f_hist[k % (delay + 1)] = f_true - sensor.handle_mass_kg * a     # the sensor sees the handle's inertia
        out[k, 0], out[k, 1], out[k, 2], out[k, 3], out[k, 4], out[k, 5] = x, v, f_true, f_filt, v_d, omega
        out[k, 6], out[k, 7], out[k, 8], out[k, 9] = support, g[M_MODE], active, state.tank[0]
    st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7] = x, v, x_d, v_d, a_d, omega, v_adm, support
    st[8], st[9], st[10], st[11], st[12], st[13], st[14], st[15] = f_filt, u_act, v_prev, x_res, xm, vm, a_f, a


@dataclasses.dataclass(frozen=True)
class EpisodeResult:
    """One episode at the control rate: each array (n_steps,).

    ``passivity_active``: 1 where the passivity layer changed the reference; ``tank_j``: its energy (J);
    ``rejected_draws``: unstable people drawn and rejected before this episode's person (realistic population).
    """

    time_s: np.ndarray
    x_m: np.ndarray
    v_m_per_s: np.ndarray
    f_n: np.ndarray
    f_measured_n: np.ndarray
    v_ref_m_per_s: np.ndarray
    x_intended_m: np.ndarray
    v_intended_m_per_s: np.ndarray
    support: np.ndarray
    method: str
    motion: str
    guard_mode: np.ndarray | None = None
    passivity_active: np.ndarray | None = None
    tank_j: np.ndarray | None = None
    rejected_draws: int = 0

    @property
    def rate_hz(self) -> float:
        return 1.0 / (self.time_s[1] - self.time_s[0])



def draw_episode(config: IntentConfig, motion: IntendedMotion, rng: np.random.Generator, population: str) -> tuple:
    """The person and sensor of one episode: ``(kind, rigid, realistic, sensor, rejected draws)``.

    ``nominal``: Eq. 5 rigid on the handle (:func:`phri.human.human_profile`, then white sensor noise; the draws of
    the nominal loop). ``realistic``: :func:`~phri.intent.plant.person.draw_realistic`, then
    :func:`~phri.intent.plant.sensor.draw_sensor`.
    """
    dt = 1.0 / config.control_rate_hz
    n = motion.n_steps
    if population == "nominal":
        person = human_profile(config.human, n, dt, rng)
        noise = rng.normal(0.0, config.sensor.force_noise_n, n)
        rigid = RigidTrace(motion.x_m, motion.v_m_per_s, motion.a_m_per_s2, person.mass_kg, person.damping_ns_per_m,
                           person.stiffness_n_per_m, person.tremor_n)
        return RIGID, rigid, _unused_realistic(dt), ideal_sensor(noise), 0
    if population == "realistic":
        real, rejected = draw_realistic(config.realistic, motion.x_m, motion.v_m_per_s, motion.a_m_per_s2, dt, rng)
        return REALISTIC, _unused_rigid(), real, draw_sensor(config.realistic_sensor, n, dt, rng), rejected
    raise PhriInputError("population", population, f"one of {POPULATIONS}")


POPULATIONS = ("nominal", "realistic")


def run_episode(config: IntentConfig, motion: IntendedMotion, rng: np.random.Generator,
                network: RBFNetworkRegressor | None = None, *, mode: int | None = None, person: Person | None = None,
                population: str | None = None, on_tick=None, sensor: SensorTrace | None = None) -> EpisodeResult:
    """Simulate one intended motion under one outer loop.

    ``mode`` None: adaptive impedance (``network=None``) or the network; :data:`KALMAN` the intention
    filter (``config.kalman``, guarded by ``config.guard``); :data:`RESIDUAL` the filter plus ``network``
    as a learned velocity correction. ``config.scenario`` adds delays, offsets, a release, actuator limits;
    ``config.passivity`` the passivity layer.

    The person: ``person`` (any :class:`~phri.intent.plant.person.Person`; the loop then runs tick by tick in
    Python around the compiled step, with ``config.sensor``'s white noise, or with ``sensor``: the force sensor,
    encoder and handle of your choice, e.g. the realistic population's, ``draw_sensor(config.realistic_sensor, n,
    dt, rng)`` of :mod:`phri.intent.plant.sensor`, its noise at least the motion's length) or one drawn from ``population``
    (default ``config.population``: ``"nominal"`` or ``"realistic"``). ``motion`` is the intention the episode
    scores against (and, for a drawn person, what that person intends). ``on_tick(k, state)``: called after
    each tick ``k`` (the loop then runs tick by tick, a drawn person too) with the loop's :data:`LoopState` (read
    it, do not change it: the guard memory
    ``state.g`` says what the guard renders, for measurements such as :mod:`~phri.intent.experiments.fallback_phases`).
    """
    if mode is None:
        mode = ADMITTANCE if network is None else NETWORK
    if mode in (NETWORK, RESIDUAL) and network is None:
        raise PhriInputError("network", None, f"a fitted network for mode {MODE_NAMES[mode]!r}")
    dt = 1.0 / config.control_rate_hz
    n = motion.n_steps
    if person is not None:
        if not callable(getattr(person, "force_n", None)):
            raise PhriInputError("person", type(person).__name__, "an object with force_n(time_s, x_m, v_m_per_s, a_m_per_s2)")
        kind, rigid, real = EXTERNAL, _unused_rigid(), _unused_realistic(dt)
        if sensor is None:
            sensor = ideal_sensor(rng.normal(0.0, config.sensor.force_noise_n, n))
        elif not isinstance(sensor, SensorTrace) or np.shape(sensor.noise_n)[0] < n:
            raise PhriInputError("sensor", type(sensor).__name__ if not isinstance(sensor, SensorTrace) else
                                 f"noise of {np.shape(sensor.noise_n)[0]} samples",
                                 f"a SensorTrace whose noise covers the motion's {n} samples")
        rejected = 0
    else:
        if sensor is not None:
            raise PhriInputError("sensor", "given without a person", "a sensor only with person= (a drawn person draws its own)")
        kind, rigid, real, sensor, rejected = draw_episode(config, motion, rng, population or config.population)
    plant, loop, ctl = loop_args(config, dt)
    found = commission(config.kalman, sensor, dt)     # the commissioning run, before the person takes the handle
    ctl = ctl._replace(passivity=with_handle(ctl.passivity, found.handle_mass_kg, dt))
    in_model = config.kalman.handle_acceleration == "model"
    keep = config.kalman.handle_keep_kg
    excess = max(found.handle_mass_kg - keep, 0.0) if keep > 0.0 and not in_model else 0.0
    loop = loop._replace(handle_mass=0.0 if in_model else found.handle_mass_kg - excess, handle_excess=excess)
    if found.coloured_rms_n > 0.0 or in_model or config.kalman.handle_off_limb or excess > 0.0:
        ctl = ctl._replace(kf=kalman_bank(config.kalman, dt, coloured_rms_n=found.coloured_rms_n,
                                          coloured_time_s=found.coloured_time_s,
                                          handle_mass_kg=found.handle_mass_kg if in_model else 0.0))
        if config.kalman.handle_off_limb:            # the compensated handle no longer loads the sensor
            ctl.kf[:, 0] = np.maximum(ctl.kf[:, 0] - found.handle_mass_kg, 0.0)
        elif excess > 0.0:                           # ... and so does the excess given back in phase
            ctl.kf[:, 0] = np.maximum(ctl.kf[:, 0] - excess, 0.0)
    # the hand-force trigger adds the whole handle back (the loop's one-stage compensation, measured acceleration)
    ctl = ctl._replace(guard=with_hand_monitor(ctl.guard, found.handle_mass_kg,
                                               loop.handle_alpha if loop.handle_mass > 0.0 else 0.0))
    if config.guard.probe_speed_m_per_s > 0.0:       # the release probe takes the handle's inertia off its braking
        ctl = ctl._replace(guard=probe_episode_args(config.guard, ctl.guard, sensor, found.handle_mass_kg,
                                                    loop.handle_alpha if loop.handle_mass > 0.0 else 0.0, dt))
    scen = scenario_args(config.scenario, n, dt)
    net = Network(*network_args(network))
    state = initial_state(n, float(motion.x_m[0]), scen, ctl, config, real)
    f_ext = np.zeros(n)
    if kind == EXTERNAL:
        st = state.st
        for k in range(n):
            f_ext[k] = float(person.force_n(k * dt, st[0], st[1], st[15]))
            simulate_kernel(k, k + 1, mode, kind, dt, rigid, real, sensor, plant, loop, ctl, net, scen, state, f_ext)
            if on_tick is not None:
                on_tick(k, state)
    elif on_tick is not None:                        # a drawn person, tick by tick for the hook (the same ticks)
        for k in range(n):
            simulate_kernel(k, k + 1, mode, kind, dt, rigid, real, sensor, plant, loop, ctl, net, scen, state, f_ext)
            on_tick(k, state)
    else:
        simulate_kernel(0, n, mode, kind, dt, rigid, real, sensor, plant, loop, ctl, net, scen, state, f_ext)
    out = state.out
    if not np.all(np.isfinite(out)):
        k = int(np.argmax(~np.all(np.isfinite(out), axis=1)))
        raise PhriInputError("config", "the closed loop diverged", f"a stable loop (non-finite state at t = {k * dt:.3f} s "
                             f"under {MODE_NAMES[mode]}; check M_d, C_d and the gains)")
    return EpisodeResult(np.arange(n) * dt, out[:, _X], out[:, _V], out[:, _F], out[:, _FM], out[:, _VREF],
                         motion.x_m, motion.v_m_per_s, out[:, 6], MODE_NAMES[mode], motion.name, out[:, 7], out[:, 8],
                         out[:, 9], int(rejected))
