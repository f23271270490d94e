"""The paper's comparison on the planar two-link arm (:mod:`phri.intent.plant.arm2dof`).

The same steps as in one dimension: Lissajous training motions (sine/cosine
velocity profiles per axis) under per-axis adaptive impedance control, 50 Hz
recording, matching by the force->velocity delay (per axis, averaged), a
6-input 2-output RBF network, and a comparison on unseen random 2-D motions
with the same person and noise. The recording's channels are
``fx_n fy_n x_m y_m vx_m_per_s vy_m_per_s vx_intended_m_per_s vy_intended_m_per_s``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from phri.errors import PhriInputError
from phri.human import human_profile
from phri.intent.plant.arm2dof import ArmParams, ArmPeople, arm_kernel, inverse_kinematics
from phri.intent.control.commissioning import commission
from phri.intent.control.release_detector import without_probe
from phri.intent.control.passivity import with_handle
from phri.intent.experiments.closed_loop import POPULATIONS
from phri.intent.experiments.loop_args import Network, _cutoff_alpha, _unused_realistic, loop_args, network_args
from phri.intent.experiments.collection import logged_recording
from phri.intent.plant.person import draw_realistic
from phri.intent.plant.sensor import draw_sensor
from phri.intent.experiments.experiment import FALLBACK_SUFFIX, OOD_SUPPORT, method_config
from phri.intent.config import IntentConfig
from phri.intent.experiments.matching import estimate_delay_s
from phri.intent.experiments.motions import IntendedMotion, lissajous_profile, random_smooth_2d
from phri.intent.control.rbf_network import RBFNetworkRegressor
from phri.recording import Recording

__all__ = ["ArmEpisode", "run_arm_episode", "arm_recording", "match_2d", "run_arm_experiment", "CHANNELS_2D"]

CHANNELS_2D = ("fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s", "vx_intended_m_per_s", "vy_intended_m_per_s")


@dataclasses.dataclass(frozen=True)
class ArmEpisode:
    """One 2-D episode at the control rate; vectors (n_steps, 2)."""

    time_s: np.ndarray
    p_m: np.ndarray
    v_m_per_s: np.ndarray
    f_n: np.ndarray
    f_measured_n: np.ndarray
    v_ref_m_per_s: np.ndarray
    p_intended_m: np.ndarray
    v_intended_m_per_s: np.ndarray
    manipulability_m2: np.ndarray
    joint_speed_rad_per_s: np.ndarray
    support: np.ndarray
    method: str
    guard_mode: np.ndarray | None = None
    passivity_active: np.ndarray | None = None
    tank_j: np.ndarray | None = None


def _arm_people(config: IntentConfig, motion: IntendedMotion, rng: np.random.Generator, population: str, dt: float):
    """``(kind, people, reals, noise (n, 2), sensor)``: one person per Cartesian axis, the sensor's error; ``sensor``
    the first axis's :data:`~phri.intent.plant.sensor.SensorTrace` (its handle is the arm's), None for nominal people."""
    n = motion.n_steps
    if population == "nominal":
        people = [human_profile(config.human, n, dt, rng) for _ in range(2)]     # one per Cartesian axis
        col = lambda name: np.ascontiguousarray(np.column_stack([getattr(p, name) for p in people]))  # noqa: E731
        noise = rng.normal(0.0, config.sensor.force_noise_n, (n, 2))
        unused = _unused_realistic(dt)
        return 0, ArmPeople(motion.x_m, motion.v_m_per_s, motion.a_m_per_s2, col("mass_kg"), col("damping_ns_per_m"),
                            col("stiffness_n_per_m"), col("tremor_n")), (unused, unused), noise, None
    if population != "realistic":
        raise PhriInputError("population", population, f"one of {POPULATIONS}")
    reals = tuple(draw_realistic(config.realistic, np.ascontiguousarray(motion.x_m[:, i]), np.ascontiguousarray(motion.v_m_per_s[:, i]),
                                 np.ascontiguousarray(motion.a_m_per_s2[:, i]), dt, rng)[0] for i in range(2))
    sensors = [draw_sensor(config.realistic_sensor, n, dt, rng) for _ in range(2)]
    z = np.zeros((1, 2))
    return 1, ArmPeople(z, z, z, z, z, z, z), reals, np.column_stack([s.noise_n for s in sensors]), sensors[0]


def run_arm_episode(config: IntentConfig, motion: IntendedMotion, rng: np.random.Generator,
                    network: RBFNetworkRegressor | None = None, *, kalman: bool = False,
                    population: str | None = None) -> ArmEpisode:
    """One 2-D episode: adaptive impedance, the network, or (``kalman``) the guarded intention filter per axis.

    The people: ``population`` (default ``config.population``); the passivity layer: ``config.passivity``.
    The arm's joint encoders are exact (no quantisation, unlike the realistic slide).
    """
    dt = 1.0 / config.control_rate_hz
    kind, people, reals, noise, sensor = _arm_people(config, motion, rng, population or config.population, dt)
    handle = sensor.handle_mass_kg if sensor is not None else 0.0
    # the commissioning run before the person takes the handle (the slide's: phri.intent.control.commissioning)
    found = commission(config.kalman, sensor, dt).handle_mass_kg if sensor is not None else config.kalman.handle_mass_kg
    comp = np.array([found if config.kalman.arm_handle else 0.0, _cutoff_alpha(config.kalman.handle_cutoff_hz, dt)])
    arm = config.arm
    params = ArmParams(np.array([*arm.link_lengths_m, *arm.link_masses_kg]), float(arm.joint_viscous_nms_per_rad),
                       float(arm.joint_coulomb_nm), float(arm.joint_gain_nms_per_rad), float(config.slide.position_gain_per_s),
                       float(config.slide.model_error), float(arm.dls_damping_m), float(arm.dls_threshold))
    _, _, ctl = loop_args(config, dt)
    ctl = ctl._replace(passivity=with_handle(ctl.passivity, found, dt))   # the controller's loop through the handle
    if config.guard.probe_speed_m_per_s > 0.0:      # the release probe is the slide's; the arm's axes are not probed
        ctl = ctl._replace(guard=without_probe(ctl.guard))
    q0 = inverse_kinematics(arm, motion.x_m[0])
    mode = 2 if kalman else (0 if network is None else 1)
    out = arm_kernel(mode, kind, dt, q0, people, reals, np.ascontiguousarray(noise), float(handle), params, ctl,
                     Network(*network_args(network)), float(config.sensor.reference_time_constant_s),
                     float(config.network.fallback_support), comp)
    if not np.all(np.isfinite(out)):
        raise PhriInputError("config", "the arm's closed loop diverged", "a stable loop (check M_d, C_d and the gains)")
    return ArmEpisode(np.arange(motion.n_steps) * dt, out[:, 0:2], out[:, 2:4], out[:, 4:6], out[:, 6:8], out[:, 10:12],
                      motion.x_m, motion.v_m_per_s, out[:, 8], out[:, 9], out[:, 12],
                      ("adaptive impedance", "RBF network", "Kalman filter")[mode], out[:, 13:15], out[:, 15], out[:, 16])


def arm_recording(config: IntentConfig, episodes: list[ArmEpisode], metadata: dict) -> Recording:
    """50 Hz samples of the episodes as one Recording (``CHANNELS_2D``)."""
    step = int(round(config.control_rate_hz / config.collection.sample_rate_hz))
    columns = [(ep.time_s, np.column_stack([ep.f_measured_n, ep.p_m, ep.v_m_per_s, ep.v_intended_m_per_s])) for ep in episodes]
    return logged_recording(columns, step, config.collection.sample_rate_hz, CHANNELS_2D, metadata)


def match_2d(recording: Recording, label: str) -> tuple[np.ndarray, np.ndarray, float]:
    """``X`` (n, 6) = [fx, fy, vx, vy, x, y], ``y`` (n, 2) and the delay used (mean of the two axes)."""
    rate = recording.sample_rate_hz
    delays = [estimate_delay_s(recording.channel(f), recording.channel(v), rate, 1.0)
              for f, v in (("fx_n", "vx_m_per_s"), ("fy_n", "vy_m_per_s"))]
    delay = max(0.0, float(np.mean(delays)))
    shift = int(round(delay * rate)) if label == "robot" else 0
    targets = ("vx_m_per_s", "vy_m_per_s") if label == "robot" else ("vx_intended_m_per_s", "vy_intended_m_per_s")
    Xs, ys = [], []
    for _, sl in recording.episode_slices():
        rec = recording.samples[sl]
        n = rec.shape[0] - shift
        cols = [recording.channel_index(c) for c in ("fx_n", "fy_n", "vx_m_per_s", "vy_m_per_s", "x_m", "y_m")]
        Xs.append(rec[:n, cols])
        ys.append(rec[shift:, [recording.channel_index(t) for t in targets]])
    return np.concatenate(Xs), np.concatenate(ys), delay


def _metrics(eps: list[ArmEpisode], name: str) -> dict:
    per = []
    for ep in eps:
        rate = 1.0 / (ep.time_s[1] - ep.time_s[0])
        lag = np.mean([estimate_delay_s(ep.v_intended_m_per_s[:, i], ep.v_m_per_s[:, i], rate, 1.0) for i in range(2)])
        per.append({"mean_abs_force_n": float(np.mean(np.linalg.norm(ep.f_n, axis=1))),
                    "peak_abs_force_n": float(np.max(np.linalg.norm(ep.f_n, axis=1))), "lag_s": float(lag),
                    "estimate_rmse_m_per_s": float(np.sqrt(np.mean(np.sum((ep.v_ref_m_per_s - ep.v_intended_m_per_s) ** 2, axis=1)))),
                    "min_manipulability_m2": float(ep.manipulability_m2.min()),
                    "peak_joint_speed_rad_per_s": float(ep.joint_speed_rad_per_s.max()),
                    "out_of_distribution_fraction": float(np.mean(ep.support < OOD_SUPPORT))})
    out = {k: float(np.mean([p[k] for p in per])) for k in per[0]}
    out["min_manipulability_m2"] = min(p["min_manipulability_m2"] for p in per)
    return {"method": name, **out}


def run_arm_experiment(config: IntentConfig, seed: int, n_test: int = 2) -> tuple[dict, dict]:
    """Collect, train (two rounds when configured), compare in 2-D; (JSON-ready summary, episodes for plots)."""
    c, arm = config.collection, config.arm
    kinds = ("sine", "cosine")
    train = [lissajous_profile(c.run_s, c.speeds_m_per_s[i % 2:] + c.speeds_m_per_s[: i % 2], centre_m=arm.centre_m,
                               amplitude_m=arm.amplitude_m, rate_hz=config.control_rate_hz, kind=kinds[i % 2])
             for i in range(c.n_runs)]
    rng_test = np.random.default_rng([seed, 2500])
    tests = [random_smooth_2d(c.test_s, rng_test, centre_m=arm.centre_m, rms_speed_m_per_s=0.6 * c.test_speed_m_per_s,
                              amplitude_m=arm.amplitude_m, rate_hz=config.control_rate_hz,
                              peak_speed_m_per_s=0.7 * max(c.speeds_m_per_s)) for _ in range(n_test)]
    networks: dict[str, RBFNetworkRegressor | None] = {"adaptive impedance": None}
    n = config.network

    def fit(Xs, ys):
        net = RBFNetworkRegressor(n_centers=n.n_centers or "auto", max_centers=n.max_centers,
                                  sigma_rule=n.sigma_rule, solver=n.solver, max_iter=n.max_iter,
                                  clip_inputs=n.clip_inputs, linear_tail=n.linear_tail, random_state=seed)
        return net.fit(np.concatenate(Xs), np.concatenate(ys))

    def collect_round(cfg, rnd, net):
        rng = np.random.default_rng([seed, 2000 + rnd])
        eps = [run_arm_episode(cfg, m, rng, net) for m in train]
        return match_2d(arm_recording(cfg, eps, {"round": rnd + 1}), n.label)

    X1, y1, d1 = collect_round(config, 0, None)
    net1 = networks["RBF network (round 1)"] = fit([X1], [y1])
    delays = [d1]
    if c.second_round:
        X2, y2, d2 = collect_round(config, 1, net1)
        networks["RBF network (round 2)"] = fit([X1, X2], [y1, y2])
        delays.append(d2)
        name_fb = "RBF network (round 2)" + FALLBACK_SUFFIX
        cfg_fb = method_config(config, name_fb)
        if cfg_fb is not config:
            X3, y3, _ = collect_round(cfg_fb, 1, net1)
            networks[name_fb] = fit([X1, X3], [y1, y3])
    episodes = {name: [run_arm_episode(method_config(config, name), m, np.random.default_rng([seed, 3000 + i]), nw)
                       for i, m in enumerate(tests)] for name, nw in networks.items()}
    methods = [_metrics(eps, name) for name, eps in episodes.items()]
    red = {m["method"]: 100.0 * (1.0 - m["mean_abs_force_n"] / methods[0]["mean_abs_force_n"]) for m in methods[1:]}
    summary = {"methods": methods, "reduction_percent": red["RBF network (round 1)"],
               "reduction_percent_round2": red.get("RBF network (round 2)"), "reduction_percent_by_method": red, "matching_delay_s": delays,
               "n_centers": [int(nw.n_centers_) for nw in networks.values() if nw is not None]}
    return summary, episodes
