"""One closed-loop evaluation protocol for every outer loop (``phri intent evaluate``).

Every method drives the same slide in the same 1 kHz loop (:func:`phri.intent.experiments.closed_loop.run_episode`),
episode by episode with the same person, sensor noise and intended motion. Anything tuned or trained
(the retuned admittance's ``M_d, C_d``, both RBF networks, the residual network) sees only the
*tuning* seeds (:data:`TUNING_SEED_BASE` on), never the scored seeds ``0..n_seeds-1``.

Motion families (:data:`FAMILIES`), each reported on its own:

* ``back-and-forth``: the paper's sine/cosine velocity profiles over the workspace, at speed levels
  between the training speeds (0.1-0.4 m/s);
* ``random smooth``: band-limited random motion, 0.2 m/s RMS, peak capped at the fastest training speed;
* ``fast operation``: fast random operation, 0.7 m/s RMS up to 2 Hz (the fragile-item motions);
* ``beyond training``: sine profiles at 0.5-0.8 m/s and random motion at 0.45 m/s RMS, beyond every
  training speed.

Per family and method: mean |f| averaged over seeds and its change against :data:`BASELINE` (a fraction,
negative = less force), the worst seed's change, the lag of the robot behind the intention by
cross-correlation (mean, and the worst episode), the peak force, and the RMSE of the robot's and of
the estimate's velocity against the true intention (open-loop accuracy, reported beside the rest).
"""

from __future__ import annotations

import dataclasses as dc
from collections.abc import Callable

import numpy as np

from phri.errors import PhriInputError
from phri.intent.control.recommended import (
    FIFTH_RECOMMENDED,
    FIRST_RECOMMENDED,
    FOURTH_RECOMMENDED,
    RECOMMENDED,
    SECOND_RECOMMENDED,
    SIXTH_RECOMMENDED,
    THIRD_RECOMMENDED,
    fifth_recommended_config,
    first_recommended_config,
    fourth_recommended_config,
    recommended_config,
    second_recommended_config,
    sixth_recommended_config,
    third_recommended_config,
)
from phri.intent.experiments.admittance_search import RETUNE_GRID, search_admittance
from phri.intent.experiments.closed_loop import (
    ADMITTANCE,
    KALMAN,
    NETWORK,
    RESIDUAL,
    VARIABLE,
    EpisodeResult,
    run_episode,
)
from phri.intent.config import IntentConfig
from phri.intent.control.guard import LATCHED, SAFE
from phri.intent.experiments.experiment import collect_round, train_network, training_motions
from phri.intent.experiments.matching import estimate_delay_s
from phri.intent.experiments.motions import IntendedMotion, fast_random, random_smooth, reaching, sine_profile
from phri.intent.control.rbf_network import RBFNetworkRegressor

__all__ = [
    "BASELINE",
    "FAMILIES",
    "TUNED",
    "VARIABLE_NAME",
    "OMEGA_LEAK_S",
    "RETUNE_GRID",
    "TUNING_SEED_BASE",
    "Method",
    "build_methods",
    "evaluate_methods",
    "families_json",
    "family_motions",
]

FAMILIES = ("back-and-forth", "random smooth", "fast operation", "beyond training", "reaching")
BASELINE = "adaptive impedance (leaky Omega)"
#: the best fixed admittance, tuned on the tuning seeds of the same population
TUNED = "admittance, retuned"
VARIABLE_NAME = "variable admittance (after Lecours et al. 2012), retuned"
#: the tuning seeds are TUNING_SEED_BASE + i; scored seeds are 0..n-1
TUNING_SEED_BASE = 10_000
#: time constant of the leak on Omega of the baseline (s): the integral forgets within about a stroke
OMEGA_LEAK_S = 1.0

Progress = Callable[[str], None]


@dc.dataclass(frozen=True)
class Method:
    """One outer loop: its name, kernel mode, config and (where it has one) network."""

    name: str
    mode: int
    config: IntentConfig
    network: RBFNetworkRegressor | None = None


def family_motions(family: str, config: IntentConfig, rng: np.random.Generator, n_episodes: int) -> list[IntendedMotion]:
    """``n_episodes`` intended motions of one family (:data:`FAMILIES`)."""
    c, rate = config.collection, config.control_rate_hz
    speeds = np.asarray(c.speeds_m_per_s)
    out = []
    for i in range(n_episodes):
        if family == "back-and-forth":
            levels = tuple(np.sort(rng.uniform(speeds.min(), speeds.max(), 3)).tolist())
            out.append(sine_profile(c.test_s, levels, kind=("sine", "cosine")[i % 2], amplitude_m=c.amplitude_m, rate_hz=rate))
        elif family == "random smooth":
            out.append(random_smooth(c.test_s, rng, rms_speed_m_per_s=c.test_speed_m_per_s, amplitude_m=c.amplitude_m,
                                     rate_hz=rate, peak_speed_m_per_s=float(speeds.max())))
        elif family == "fast operation":
            out.append(fast_random(c.test_s, rng, rms_speed_m_per_s=c.fast_speed_m_per_s, amplitude_m=c.amplitude_m,
                                   rate_hz=rate))
        elif family == "reaching":
            out.append(reaching(c.test_s, rng, amplitude_m=c.amplitude_m, rate_hz=rate))
        elif family == "beyond training":
            if i % 2 == 0:
                levels = tuple(rng.uniform(1.25, 2.0, 3).round(3) * float(speeds.max()))
                out.append(sine_profile(c.test_s, levels, kind="cosine", amplitude_m=c.amplitude_m, rate_hz=rate))
            else:
                out.append(random_smooth(c.test_s, rng, rms_speed_m_per_s=0.45, amplitude_m=c.amplitude_m, rate_hz=rate))
        else:
            raise PhriInputError("family", family, f"one of {FAMILIES}")
    return out


def _episode_rng(seed: int, family: str, i: int) -> np.random.Generator:
    return np.random.default_rng([seed, FAMILIES.index(family), 7000 + i])


def seed_motions(family: str, config: IntentConfig, seed: int, n_episodes: int) -> list[IntendedMotion]:
    """The ``n_episodes`` intended motions of ``family`` that seed ``seed`` scores (the evaluation's own draws)."""
    return family_motions(family, config, np.random.default_rng([seed, 11, FAMILIES.index(family)]), n_episodes)


def _mean_force(config: IntentConfig, mode: int, seeds, families, n_episodes: int) -> float:
    forces = []
    for seed in seeds:
        for fam in families:
            for i, m in enumerate(family_motions(fam, config, np.random.default_rng([seed, 11, FAMILIES.index(fam)]), n_episodes)):
                forces.append(np.mean(np.abs(run_episode(config, m, _episode_rng(seed, fam, i), mode=mode).f_n)))
    return float(np.mean(forces))


def plain_admittance(config: IntentConfig, mass_kg: float, damping_ns_per_m: float) -> IntentConfig:
    """``config`` with a fixed admittance ``M_d = mass_kg``, ``C_d = damping_ns_per_m`` (no adaptation, ``eta = 0``)."""
    return dc.replace(config, admittance=dc.replace(config.admittance, mass_kg=mass_kg, damping_ns_per_m=damping_ns_per_m,
                                                    update_rate=0.0, update_damping_ns_per_m=damping_ns_per_m))


def retune_admittance(config: IntentConfig, tune_seeds, progress: Progress = lambda s: None, *,
                      mode: int = ADMITTANCE) -> tuple[IntentConfig, dict]:
    """A plain admittance (``eta = 0``; ``mode`` :data:`VARIABLE`: the variable admittance) with the ``(M_d, C_d)``
    that needs the least force on the tuning seeds (back-and-forth and random smooth) of ``config``'s population:
    :data:`RETUNE_GRID`, then refined until no halving or doubling of either is better
    (:func:`phri.intent.experiments.admittance_search.search_admittance`); diverging pairs are skipped. The info
    records every pair tried with its force and which rule stopped the search."""
    def criterion(m_d: float, c_d: float) -> float:
        try:
            return _mean_force(plain_admittance(config, m_d, c_d), mode, tune_seeds, ("back-and-forth", "random smooth"), 1)
        except PhriInputError:
            return float("inf")

    found = search_admittance(criterion, progress=progress)
    progress(f"retuned {'variable ' if mode == VARIABLE else ''}admittance: M_d = {found.mass_kg} kg, "
             f"C_d = {found.damping_ns_per_m} N*s/m ({found.stopped_by})")
    return plain_admittance(config, found.mass_kg, found.damping_ns_per_m), found.info()


def fit_residual(config: IntentConfig, seed: int) -> RBFNetworkRegressor:
    """The RBF network learning the filter's residual: the robot's velocity (what the paper can measure,
    matched by the force->velocity delay) minus the filter's estimate, from ``[f, x', x]``, on the
    training motions run under the filter. Gaussians only and unclamped: outside the data it is 0."""
    rng = np.random.default_rng([seed, 31])
    eps = [run_episode(config, m, rng, mode=KALMAN) for m in training_motions(config)]
    step = round(config.control_rate_hz / config.collection.sample_rate_hz)
    Xs, ys = [], []
    for ep in eps:
        delay = max(0.0, estimate_delay_s(ep.f_measured_n, ep.v_m_per_s, ep.rate_hz, 0.2))
        shift = round(delay * ep.rate_hz)
        n = ep.time_s.size - shift
        Xs.append(np.column_stack([ep.f_measured_n, ep.v_m_per_s, ep.x_m])[:n:step])
        ys.append((ep.v_m_per_s[shift:] - ep.v_ref_m_per_s[:n])[::step])
    net = RBFNetworkRegressor(n_centers=config.network.n_centers or "auto", max_centers=config.network.max_centers,
                              solver="lstsq", clip_inputs=False, linear_tail=False, random_state=seed)
    return net.fit(np.concatenate(Xs), np.concatenate(ys))


def build_methods(config: IntentConfig, n_tuning_seeds: int = 2, progress: Progress = lambda s: None) -> tuple[list[Method], dict]:
    """Every outer loop, trained and tuned on the tuning seeds; (methods, what the tuning chose)."""
    tune = [TUNING_SEED_BASE + i for i in range(n_tuning_seeds)]
    adm = config.admittance
    leaky = dc.replace(config, admittance=dc.replace(adm, omega_leak_s=OMEGA_LEAK_S))
    si = dc.replace(config, admittance=dc.replace(adm, mass_kg=3.0, damping_ns_per_m=3.0, update_damping_ns_per_m=3.0))
    progress("retuning the admittance peer on the tuning seeds")
    retuned, retune_info = retune_admittance(config, tune, progress)
    variable, variable_info = retune_admittance(config, tune, progress, mode=VARIABLE)
    progress("collecting and training the RBF networks on the tuning seeds")
    recs = [collect_round(config, s, None, 1)[0] for s in tune]
    clamp_cfg = dc.replace(config, network=dc.replace(config.network, clip_inputs=True, linear_tail=False))
    paper_net, _ = train_network(clamp_cfg, recs, tune[0])
    tail_cfg = dc.replace(config, network=dc.replace(config.network, clip_inputs=False, linear_tail=True))
    tail_net, _ = train_network(tail_cfg, recs, tune[0])
    progress("training the residual network under the Kalman filter")
    residual = fit_residual(config, tune[0])
    methods = [Method("adaptive impedance (paper's Eq. 7, per cm)", ADMITTANCE, config),
               Method(BASELINE, ADMITTANCE, leaky),
               Method("adaptive impedance read in SI (M_d 3 kg, C_d 3 N*s/m)", ADMITTANCE, si),
               Method(TUNED, ADMITTANCE, retuned),
               Method(VARIABLE_NAME, VARIABLE, variable),
               Method("RBF network (paper, inputs clamped)", NETWORK, clamp_cfg, paper_net),
               Method("RBF network (linear tail, no clamp)", NETWORK, tail_cfg, tail_net),
               Method("Kalman filter", KALMAN, config),
               Method("Kalman filter + RBF residual", RESIDUAL, config, residual),
               Method(FIRST_RECOMMENDED, KALMAN, first_recommended_config(config)),
               Method(SECOND_RECOMMENDED, KALMAN, second_recommended_config(config)),
               Method(THIRD_RECOMMENDED, KALMAN, third_recommended_config(config)),
               Method(FOURTH_RECOMMENDED, KALMAN, fourth_recommended_config(config)),
               Method(FIFTH_RECOMMENDED, KALMAN, fifth_recommended_config(config)),
               Method(SIXTH_RECOMMENDED, KALMAN, sixth_recommended_config(config)),
               Method(RECOMMENDED, KALMAN, recommended_config(config))]
    info = {"tuning_seeds": tune, "retuned_admittance": retune_info, "variable_admittance": variable_info,
            "omega_leak_s": OMEGA_LEAK_S,
            "rbf_centers": {"paper": int(paper_net.n_centers_), "linear tail": int(tail_net.n_centers_),
                            "residual": int(residual.n_centers_)}}
    return methods, info


def _longest_run_ms(flags: np.ndarray | None, rate_hz: float) -> float:
    """The longest stretch (ms) over which ``flags`` (n,) holds."""
    if flags is None or not np.any(flags):
        return 0.0
    f = np.concatenate([[0], (np.asarray(flags) > 0).astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(f))
    return float(np.max(edges[1::2] - edges[::2])) * 1e3 / rate_hz


def safety_fields(guard_mode: np.ndarray | None, active: np.ndarray | None, tank_j: np.ndarray | None, rate_hz: float) -> dict:
    """Fraction of the ticks in the guard's fallback (safe or latched) and in its latched fallback alone, fraction and longest run with the passivity layer acting,
    and the lowest tank energy (J; None without the layer)."""
    safe = latched = None
    if guard_mode is not None:                # (n,) on the slide, (n, 2) on the arm: safe on either axis
        gm = np.asarray(guard_mode)
        safe = np.any(gm >= SAFE, axis=1) if gm.ndim == 2 else gm >= SAFE        # the safe mode or the latched one
        latched = np.any(gm == LATCHED, axis=1) if gm.ndim == 2 else gm == LATCHED
    return {"fallback_fraction": float(np.mean(safe)) if safe is not None else 0.0,
            "latched_fraction": float(np.mean(latched)) if latched is not None else 0.0,
            "passivity_active_fraction": float(np.mean(active)) if active is not None else 0.0,
            "passivity_longest_ms": _longest_run_ms(active, rate_hz),
            "tank_min_j": float(np.min(tank_j)) if tank_j is not None else None}


def episode_row(ep: EpisodeResult) -> dict:
    """Mean and peak |f| (N), lag (ms, cross-correlation), robot and estimate RMSE vs the intention (m/s), and
    the :func:`safety_fields`."""
    return {**safety_fields(ep.guard_mode, ep.passivity_active, ep.tank_j, ep.rate_hz), "rejected_draws": ep.rejected_draws,
            "mean_abs_force_n": float(np.mean(np.abs(ep.f_n))), "peak_force_n": float(np.max(np.abs(ep.f_n))),
            "lag_ms": 1e3 * estimate_delay_s(ep.v_intended_m_per_s, ep.v_m_per_s, ep.rate_hz, 0.5),
            "rmse_robot_m_per_s": float(np.sqrt(np.mean((ep.v_m_per_s - ep.v_intended_m_per_s) ** 2))),
            "rmse_estimate_m_per_s": float(np.sqrt(np.mean((ep.v_ref_m_per_s - ep.v_intended_m_per_s) ** 2)))}


def evaluate_methods(config: IntentConfig, methods: list[Method], seeds, n_episodes: int, *, families=FAMILIES,
                     progress: Progress = lambda s: None, keep: int = 1) -> tuple[dict, dict]:
    """Run every method on every family, seed and episode; (rows[family][method] = per-episode rows with
    their seed, the first ``keep`` episodes of seed ``seeds[0]`` per family and method for the figures)."""
    rows: dict = {f: {m.name: [] for m in methods} for f in families}
    kept: dict = {f: {} for f in families}
    for fam in families:
        progress(f"family {fam!r}: {len(methods)} methods x {len(seeds)} seeds x {n_episodes} episodes")
        for seed in seeds:
            motions = seed_motions(fam, config, seed, n_episodes)
            for m in methods:
                for i, motion in enumerate(motions):
                    try:
                        ep = run_episode(m.config, motion, _episode_rng(seed, fam, i), m.network, mode=m.mode)
                        row = {"seed": seed, "episode": i, **episode_row(ep)}
                    except PhriInputError:             # a loop that diverges is reported, not hidden
                        ep, row = None, {"seed": seed, "episode": i, "diverged": True}
                    rows[fam][m.name].append(row)
                    if ep is not None and seed == seeds[0] and i < keep:
                        kept[fam].setdefault(m.name, []).append(ep)
    return rows, kept


def _per_seed(rows: list[dict], key: str) -> dict[int, float]:
    seeds = sorted({r["seed"] for r in rows})
    return {s: float(np.mean([r.get(key, np.inf) for r in rows if r["seed"] == s])) for s in seeds}


def family_summary(rows: dict[str, list[dict]], baseline: str = BASELINE, break_force_n: float | None = None,
                   tuned: str = TUNED) -> dict:
    """Per method: the JSON figures of the protocol plus RMSEs, divergences and (``break_force_n``) breaks;
    changes against ``baseline`` and against the tuned admittance ``tuned`` (where the family has it)."""
    base = _per_seed(rows[baseline], "mean_abs_force_n")
    tuned_per = _per_seed(rows[tuned], "mean_abs_force_n") if tuned in rows else None
    out = {}
    for name, rs in rows.items():
        per = _per_seed(rs, "mean_abs_force_n")
        ok = [r for r in rs if not r.get("diverged")]
        lags = [r["lag_ms"] for r in ok]
        mean_f = float(np.mean(list(per.values())))
        entry = {"mean_abs_force_n": mean_f,
                 "change_vs_baseline": mean_f / float(np.mean(list(base.values()))) - 1.0,
                 "change_worst_seed": max(per[s] / base[s] - 1.0 for s in per),
                 "lag_ms_mean": float(np.mean(lags)) if lags else float("nan"),
                 "lag_ms_worst_episode": float(max(lags, key=abs)) if lags else float("nan"),
                 "peak_force_n": max((r["peak_force_n"] for r in ok), default=float("inf")),
                 "rmse_robot_m_per_s": float(np.mean([r["rmse_robot_m_per_s"] for r in ok])) if ok else float("nan"),
                 "rmse_estimate_m_per_s": float(np.mean([r["rmse_estimate_m_per_s"] for r in ok])) if ok else float("nan"),
                 "n_episodes": len(rs), "n_diverged": len(rs) - len(ok), "diverged_episodes": len(rs) - len(ok),
                 "change_vs_tuned_admittance": (mean_f / float(np.mean(list(tuned_per.values()))) - 1.0) if tuned_per else float("nan"),
                 "change_vs_tuned_worst_seed": max(per[s] / tuned_per[s] - 1.0 for s in per) if tuned_per else float("nan"),
                 "fallback_fraction": float(np.mean([r.get("fallback_fraction", 0.0) for r in ok])) if ok else float("nan"),
                 "passivity_active_fraction": float(np.mean([r.get("passivity_active_fraction", 0.0) for r in ok])) if ok else float("nan"),
                 "passivity_longest_ms": max((r.get("passivity_longest_ms", 0.0) for r in ok), default=0.0),
                 "fallback_fraction_worst_episode": max((r.get("fallback_fraction", 0.0) for r in ok), default=0.0),
                 "latched_fraction": float(np.mean([r.get("latched_fraction", 0.0) for r in ok])) if ok else float("nan")}
        if break_force_n is not None:
            entry["n_broken"] = sum(1 for r in rs if r.get("diverged") or r["peak_force_n"] > break_force_n)
        out[name] = entry
    return out


JSON_KEYS = ("mean_abs_force_n", "change_vs_baseline", "change_worst_seed", "lag_ms_mean", "lag_ms_worst_episode",
             "peak_force_n", "change_vs_tuned_admittance", "change_vs_tuned_worst_seed", "diverged_episodes",
             "passivity_active_fraction", "passivity_longest_ms", "fallback_fraction", "fallback_fraction_worst_episode",
             "latched_fraction")


def families_json(summary: dict, population: str = "nominal") -> dict:
    """Exactly the ``--json`` object: ``{"population": ..., "families": {family: {method: {JSON_KEYS...}}}}``."""
    num = lambda x: float(x) if np.isfinite(x) else None      # noqa: E731
    return {"population": population,
            "families": {fam: {m: {k: num(v[k]) for k in JSON_KEYS if k in v} for m, v in methods.items()}
                         for fam, methods in summary.items()}}


ARM_FAMILY = "2-D arm, random smooth"


def arm_motions(config: IntentConfig, seed: int, n_episodes: int) -> list[IntendedMotion]:
    """The ``n_episodes`` random smooth 2-D motions that seed ``seed`` scores on the arm."""
    from phri.intent.experiments.motions import random_smooth_2d

    c, arm = config.collection, config.arm
    rng = np.random.default_rng([seed, 12])
    return [random_smooth_2d(c.test_s, rng, centre_m=arm.centre_m, rms_speed_m_per_s=0.6 * c.test_speed_m_per_s,
                             amplitude_m=arm.amplitude_m, rate_hz=config.control_rate_hz,
                             peak_speed_m_per_s=0.7 * max(c.speeds_m_per_s)) for _ in range(n_episodes)]


def arm_episode_rng(seed: int, i: int) -> np.random.Generator:
    """The random stream of the arm's episode ``i`` of seed ``seed`` (its people and sensors)."""
    return np.random.default_rng([seed, 99, 7000 + i])


def evaluate_arm(config: IntentConfig, seeds, n_episodes: int, progress: Progress = lambda s: None,
                 tuned: IntentConfig | None = None, *, names=None) -> dict:
    """The planar two-link arm on random smooth 2-D motions: both adaptive impedance readings, the tuned
    admittance of the 1-D slide (``tuned``, per Cartesian axis; not retuned on the arm), today's filter and
    the recommended one per Cartesian axis (through the Jacobian); rows[method] as in :func:`evaluate_methods`.
    ``names``: only these methods (default every one)."""
    from phri.intent.experiments.arm_experiment import run_arm_episode

    leaky = dc.replace(config, admittance=dc.replace(config.admittance, omega_leak_s=OMEGA_LEAK_S))
    methods = (("adaptive impedance (paper's Eq. 7, per cm)", config, False), (BASELINE, leaky, False),
               *(((TUNED, tuned, False),) if tuned is not None else ()),
               ("Kalman filter", config, True), (FIRST_RECOMMENDED, first_recommended_config(config), True),
               (SECOND_RECOMMENDED, second_recommended_config(config), True),
               (THIRD_RECOMMENDED, third_recommended_config(config), True),
               (FOURTH_RECOMMENDED, fourth_recommended_config(config), True),
               (FIFTH_RECOMMENDED, fifth_recommended_config(config), True),
               (SIXTH_RECOMMENDED, sixth_recommended_config(config), True), (RECOMMENDED, recommended_config(config), True))
    methods = tuple(m for m in methods if names is None or m[0] in names)
    rows: dict = {name: [] for name, _, _ in methods}
    progress(f"{ARM_FAMILY}: {len(methods)} methods x {len(seeds)} seeds x {n_episodes} episodes")
    for seed in seeds:
        motions = arm_motions(config, seed, n_episodes)
        for name, cfg, kalman in methods:
            for i, m in enumerate(motions):
                try:
                    ep = run_arm_episode(cfg, m, arm_episode_rng(seed, i), kalman=kalman)
                except PhriInputError:
                    rows[name].append({"seed": seed, "episode": i, "diverged": True})
                    continue
                rate = 1.0 / (ep.time_s[1] - ep.time_s[0])
                lag = np.mean([estimate_delay_s(ep.v_intended_m_per_s[:, j], ep.v_m_per_s[:, j], rate, 0.5) for j in range(2)])
                fn = np.linalg.norm(ep.f_n, axis=1)
                rows[name].append({"seed": seed, "episode": i, "mean_abs_force_n": float(np.mean(fn)),
                                   **safety_fields(ep.guard_mode, ep.passivity_active, ep.tank_j, rate),
                                   "peak_force_n": float(np.max(fn)), "lag_ms": 1e3 * float(lag),
                                   "rmse_robot_m_per_s": float(np.sqrt(np.mean(np.sum((ep.v_m_per_s - ep.v_intended_m_per_s) ** 2, axis=1)))),
                                   "rmse_estimate_m_per_s": float(np.sqrt(np.mean(np.sum((ep.v_ref_m_per_s - ep.v_intended_m_per_s) ** 2, axis=1))))})
    return rows
