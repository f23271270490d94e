"""The paper's experiment in simulation: collect, match, train, compare (sections 4-5, Table 2, Figures 4-7).

:func:`collect_round` runs the training motions under a controller and returns
the 50 Hz recording; :func:`train_network` matches and fits;
:func:`compare` runs adaptive impedance and the network(s) on the same unseen
intended motions, the same person and the same sensor noise, and returns
:class:`MethodMetrics` per method. :func:`run_experiment` chains them,
including the second collection round under the network's own control.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from phri.config import config_to_dict
from phri.intent.experiments.closed_loop import EpisodeResult, run_episode
from phri.intent.experiments.collection import collect
from phri.intent.config import IntentConfig
from phri.intent.experiments.matching import dominant_frequency_hz, estimate_delay_s, match, model_delay_s
from phri.intent.experiments.motions import IntendedMotion, fast_random, random_smooth, sine_profile
from phri.intent.control.rbf_network import RBFNetworkRegressor
from phri.recording import Recording

__all__ = ["MethodMetrics", "method_config", "OOD_SUPPORT", "FALLBACK_SUPPORT", "training_motions", "test_motions", "collect_round", "matching_report", "train_network",
           "episode_metrics", "compare", "fragile_test", "run_experiment"]

Progress = Callable[[str], None]
#: a 1 kHz input counts as outside the training data when its largest Gaussian activation is below this
OOD_SUPPORT = 0.1
#: support below which the "+ fallback" method hands over to adaptive impedance (about 1.5 sigma from every centre)
FALLBACK_SUPPORT = 0.3
FALLBACK_SUFFIX = " + fallback"


@dataclasses.dataclass(frozen=True)
class MethodMetrics:
    """Table-2 figures of one method over the test motions (means over motions)."""

    method: str
    mean_abs_force_n: float
    peak_abs_force_n: float
    lag_s: float
    velocity_rmse_m_per_s: float
    estimate_rmse_m_per_s: float
    out_of_distribution_fraction: float


def training_motions(config: IntentConfig) -> list[IntendedMotion]:
    """The paper's collection: ``n_runs`` runs of ``run_s``, alternating sine and cosine velocity profiles."""
    c = config.collection
    kinds = ("sine", "cosine")
    return [sine_profile(c.run_s, c.speeds_m_per_s[i % 2:] + c.speeds_m_per_s[: i % 2], kind=kinds[i % 2],
                         amplitude_m=c.amplitude_m, rate_hz=config.control_rate_hz) for i in range(c.n_runs)]


def test_motions(config: IntentConfig, rng: np.random.Generator, n_random: int = 2) -> list[IntendedMotion]:
    """Unseen motions: random smooth ones and a sine profile at speeds between the training speeds.

    As in the paper ("the running trajectory and speed are remained the same as much as possible") the
    test motions stay within the speeds the collection covered: the random ones are slowed down where
    they would exceed the fastest training speed. The fragile-item test goes beyond it on purpose.
    """
    c = config.collection
    speeds = np.asarray(c.speeds_m_per_s)
    between = tuple(((speeds[:-1] + speeds[1:]) / 2).tolist()) or tuple(speeds * 0.75)
    out = [random_smooth(c.test_s, rng, rms_speed_m_per_s=c.test_speed_m_per_s, amplitude_m=c.amplitude_m,
                         rate_hz=config.control_rate_hz, peak_speed_m_per_s=max(c.speeds_m_per_s))
           for _ in range(n_random)]
    out.append(sine_profile(c.test_s, between, kind="cosine", amplitude_m=c.amplitude_m, rate_hz=config.control_rate_hz))
    return out


def collect_round(config: IntentConfig, seed: int, network: RBFNetworkRegressor | None = None,
                  round_index: int = 1) -> tuple[Recording, list[EpisodeResult]]:
    """One collection round (all training motions) under adaptive impedance or ``network``."""
    rng = np.random.default_rng([seed, round_index])
    meta = {"round": round_index, "seed": seed, "config": config_to_dict(config)}
    return collect(config, training_motions(config), rng, network, meta)


def matching_report(config: IntentConfig, recording: Recording) -> dict:
    """Delay estimated from force and velocity, the one the model implies, and the true lag (simulation only)."""
    rate = recording.sample_rate_hz
    f, v = recording.channel("f_n"), recording.channel("v_m_per_s")
    freq = dominant_frequency_hz(v, rate)
    est = max(0.0, estimate_delay_s(f, v, rate, 1.0))
    return {"delay_estimated_s": est,
            "delay_model_s": model_delay_s(config.admittance.mass_kg, config.admittance.damping_ns_per_m, freq),
            "delay_model_low_frequency_s": config.admittance.mass_kg / config.admittance.damping_ns_per_m,
            "dominant_frequency_hz": freq,
            "lag_robot_behind_intention_s": estimate_delay_s(recording.channel("v_intended_m_per_s"), v, rate, 1.0)}


def train_network(config: IntentConfig, recordings: list[Recording], seed: int) -> tuple[RBFNetworkRegressor, list[dict]]:
    """Match each recording by its own estimated delay, pool the pairs, fit the RBF network."""
    Xs, ys, reports = [], [], []
    for rec in recordings:
        rep = matching_report(config, rec)
        X, y = match(rec, rep["delay_estimated_s"], label=config.network.label)
        Xs.append(X)
        ys.append(y)
        reports.append(rep)
    n = config.network
    net = RBFNetworkRegressor(n_centers=n.n_centers or "auto", max_centers=n.max_centers, sigma_rule=n.sigma_rule,
                              solver=n.solver, max_iter=n.max_iter, clip_inputs=n.clip_inputs, linear_tail=n.linear_tail, random_state=seed)
    net.fit(np.concatenate(Xs), np.concatenate(ys))
    return net, reports


def episode_metrics(ep: EpisodeResult) -> dict:
    rate = ep.rate_hz
    return {"mean_abs_force_n": float(np.mean(np.abs(ep.f_n))), "peak_abs_force_n": float(np.max(np.abs(ep.f_n))),
            "lag_s": estimate_delay_s(ep.v_intended_m_per_s, ep.v_m_per_s, rate, 1.0),
            "velocity_rmse_m_per_s": float(np.sqrt(np.mean((ep.v_m_per_s - ep.v_intended_m_per_s) ** 2))),
            "estimate_rmse_m_per_s": float(np.sqrt(np.mean((ep.v_ref_m_per_s - ep.v_intended_m_per_s) ** 2))),
            "out_of_distribution_fraction": float(np.mean(ep.support < OOD_SUPPORT))}


def method_config(config: IntentConfig, name: str) -> IntentConfig:
    """The config a method runs under: methods named ``... + fallback`` use :data:`FALLBACK_SUPPORT`."""
    if name.endswith(FALLBACK_SUFFIX) and config.network.fallback_support == 0.0:
        return dataclasses.replace(config, network=dataclasses.replace(config.network, fallback_support=FALLBACK_SUPPORT))
    return config


def compare(config: IntentConfig, motions: list[IntendedMotion], networks: dict[str, RBFNetworkRegressor | None],
            seed: int) -> tuple[list[MethodMetrics], dict[str, list[EpisodeResult]]]:
    """Each method on each motion with the same person and noise (same rng stream per motion)."""
    episodes: dict[str, list[EpisodeResult]] = {}
    metrics = []
    for name, net in networks.items():
        cfg = method_config(config, name)
        eps = [run_episode(cfg, m, np.random.default_rng([seed, 1000 + i]), net) for i, m in enumerate(motions)]
        episodes[name] = eps
        per = [episode_metrics(e) for e in eps]
        metrics.append(MethodMetrics(name, **{k: float(np.mean([p[k] for p in per])) for k in per[0]}))
    return metrics, episodes


def fragile_test(config: IntentConfig, networks: dict[str, RBFNetworkRegressor | None], seed: int,
                 n_motions: int = 2) -> tuple[dict, dict[str, list[EpisodeResult]]]:
    """Fast random operation with a fragile item in the hand: peak force against ``break_force_n``."""
    c = config.collection
    rng = np.random.default_rng([seed, 77])
    motions = [fast_random(c.test_s, rng, rms_speed_m_per_s=c.fast_speed_m_per_s, amplitude_m=c.amplitude_m,
                           rate_hz=config.control_rate_hz) for _ in range(n_motions)]
    metrics, episodes = compare(config, motions, networks, seed + 1)
    out = {}
    for m in metrics:
        eps = episodes[m.method]
        peak = max(float(np.max(np.abs(e.f_n))) for e in eps)
        over = float(np.mean(np.concatenate([np.abs(e.f_n) > c.break_force_n for e in eps])))
        out[m.method] = {"peak_abs_force_n": peak, "fraction_of_time_over_threshold": over,
                         "broken": peak > c.break_force_n, "mean_abs_force_n": m.mean_abs_force_n}
    return {"break_force_n": c.break_force_n, "methods": out}, episodes


def run_experiment(config: IntentConfig, seed: int, progress: Progress = lambda s: None) -> dict:
    """Collect (round 1), train, compare; second round under the network; fragile test. Returns everything.

    With ``second_round`` and the fallback off in ``config``, a third network repeats round 2 with the
    fallback to adaptive impedance active (:data:`FALLBACK_SUPPORT`), during collection and in use.
    """
    progress("collecting round 1 under adaptive impedance control")
    rec1, col_eps = collect_round(config, seed, None, 1)
    progress("training the RBF network on round 1")
    net1, rep1 = train_network(config, [rec1], seed)
    networks: dict[str, RBFNetworkRegressor | None] = {"adaptive impedance": None, "RBF network (round 1)": net1}
    recordings, reports, shift = [rec1], rep1, {}
    if config.collection.second_round:
        progress("collecting round 2 under the network's own control")
        rec2, _ = collect_round(config, seed, net1, 2)
        X2 = rec2.select(["f_n", "v_m_per_s", "x_m"]).samples
        shift = {"round2_inputs_outside_round1_data_fraction": float(np.mean(net1.support(X2) < OOD_SUPPORT)),
                 "round1_mean_abs_force_n": float(np.mean(np.abs(rec1.channel("f_n")))),
                 "round2_mean_abs_force_n": float(np.mean(np.abs(rec2.channel("f_n"))))}
        net2, rep2 = train_network(config, [rec1, rec2], seed)
        networks["RBF network (round 2)"] = net2
        name_fb = "RBF network (round 2)" + FALLBACK_SUFFIX
        cfg_fb = method_config(config, name_fb)
        if cfg_fb is not config:      # the same round 2, with the fallback also active while collecting it
            progress("collecting round 2 under the network with its fallback")
            rec2_fb, _ = collect_round(cfg_fb, seed, net1, 2)
            networks[name_fb], _ = train_network(cfg_fb, [rec1, rec2_fb], seed)
        recordings.append(rec2)
        reports = rep2
    progress("comparing on unseen intended motions")
    motions = test_motions(config, np.random.default_rng([seed, 500]))
    metrics, episodes = compare(config, motions, networks, seed)
    progress("fragile-item test")
    fragile, fragile_eps = fragile_test(config, networks, seed)
    return {"recordings": recordings, "collection_episodes": col_eps, "networks": networks, "matching": reports,
            "metrics": metrics, "episodes": episodes, "fragile": fragile, "distribution_shift": shift, "fragile_episodes": fragile_eps,
            "test_motions": [m.name for m in motions]}
