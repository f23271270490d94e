"""The ceilings of the three targets the recommended method misses, measured with oracles (issue 19, ninth pass).

An oracle knows what no estimator is given, and so bounds what any estimator of the given information could
remove of a miss. None is a method; each is a measurement on the evaluation's own scored people and episodes
(:func:`phri.intent.experiments.evaluation.evaluate_methods`, :func:`~phri.intent.experiments.evaluation.evaluate_arm`,
the release scenario of :func:`phri.intent.experiments.release_screen.release_travel`):

* :func:`drift_ceiling` (>= 50 % below the tuned admittance): the recommended method and the tuned admittance
  (the evaluation's retuning on its tuning seeds) on the same people and sensors, the sensor as drawn, with its
  bias drift halved and set to 0 (:attr:`~phri.intent.plant.sensor.SensorDraw.drift_scale`; every other draw
  unchanged), and with the drift 0 and the coloured noise white (``coloured_white``: the same RMS, the same draws);
* :func:`fragile_ceiling` (fragile item 0/16 on fast operation): the force on the hand if the robot followed
  the person's own intended motion exactly (:func:`contact_on_intention`), with the handle's inertia carried by
  the robot, by the hand (``m_handle x''`` of the intention: what a robot that zeroes the force beyond its sensor
  leaves), or given back by the recommended method's 1 Hz compensation; beside the recommended method's peaks;
* :func:`release_ceiling` (release without a grip switch <= 10 mm): a detector that knows the release instant
  and brakes at once with the guard's brake (the grip switch's path, ``ScenarioConfig.grip_switch``), then the
  same told ``grip_switch_delay_s`` late; per release the largest delay that keeps 10 mm
  (:func:`delay_budget_s`: from the speed and the brake), and measured on a grid of delays; and
  :func:`force_only_delay`, the delay of a likelihood-ratio detector on the force alone
  (:mod:`~phri.intent.experiments.release_llr`) given the drift and the handle's inertia exactly.

``python -m phri.intent.experiments.ceilings [--seeds 8] [--population realistic] [--json] [--figure PNG]
[--peer M_D C_D]`` (the scored seeds ``0..n-1``; the tuned admittance from the tuning seeds, as the evaluation, or
the fixed ``--peer``; beside it the retuning's criterion for admittances off its grid, :func:`off_grid_force`).

Examples
--------
>>> SENSORS[2], round(1e3 * brake_travel_m(0.25, 10.0), 3)
('drift 0', 3.125)
>>> round(1e3 * delay_budget_s(0.25, 4.0e-3, 10.0e-3), 1)      # 6 mm left at 0.25 m/s
24.0
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from phri._progress import progress as progress_bar
from phri.errors import PhriInputError
from phri.intent.config import IntentConfig
from phri.intent.control.commissioning import commission
from phri.intent.control.recommended import RECOMMENDED, recommended_config
from phri.intent.experiments.closed_loop import ADMITTANCE, KALMAN, draw_episode, run_episode
from phri.intent.experiments.evaluation import (ARM_FAMILY, FAMILIES, TUNED, TUNING_SEED_BASE, Method, _episode_rng,
                                                _mean_force, evaluate_arm, evaluate_methods, family_motions,
                                                family_summary, plain_admittance, retune_admittance)
from phri.intent.experiments.fragile_mechanism import _low_pass
from phri.intent.experiments.oracle_cli import oracle_parser, peer_of, print_progress, report
from phri.intent.experiments.release_llr import (compensated_force, cusum_alarms, false_release_level, fit_ar,
                                                 llr_per_tick)
from phri.intent.experiments.release_screen import release_travel
from phri.intent.experiments.safety import release_motion, with_scenario
from phri.intent.plant.person import RealisticTrace, contact_on_path

__all__ = ["DELAYS_S", "FRAGILE_N", "OFF_GRID", "RELEASE_M", "SENSORS", "brake_travel_m", "ceilings", "contact_on_intention",
           "delay_budget_s", "drift_ceiling", "figure", "force_only_delay", "fragile_bounds", "fragile_ceiling",
           "held_force", "main", "off_grid_force", "release_ceiling", "sensor_config", "summary_lines"]

#: the sensor conditions: as drawn, the bias drift halved (a sensor drifting up to 0.5 N per episode), the drift 0,
#: the drift 0 and the coloured noise white
SENSORS = ("as drawn", "drift halved", "drift 0", "drift 0, coloured noise white")
#: the fragile item breaks above this force on the hand (N)
FRAGILE_N = 10.0
#: the release target: travel after the hand lets go (m)
RELEASE_M = 10e-3
#: the detection delays measured for the release (s)
DELAYS_S = (0.0, 0.005, 0.01, 0.015, 0.02, 0.025, 0.03, 0.04, 0.05)


def sensor_config(config: IntentConfig, sensor: str) -> IntentConfig:
    """``config`` with the realistic sensor of condition ``sensor`` (:data:`SENSORS`)."""
    drift, white = {"as drawn": (1.0, False), "drift halved": (0.5, False), "drift 0": (0.0, False),
                    "drift 0, coloured noise white": (0.0, True)}[sensor]
    return dc.replace(config, realistic_sensor=dc.replace(config.realistic_sensor, drift_scale=drift, coloured_white=white))


def _figures(entry: dict) -> dict:
    keys = ("mean_abs_force_n", "change_vs_tuned_admittance", "change_vs_tuned_worst_seed", "peak_force_n", "n_broken",
            "fallback_fraction", "diverged_episodes")
    return {k: entry[k] for k in keys if k in entry}


def drift_ceiling(config: IntentConfig, seeds, n_episodes: int = 2, *, families=FAMILIES, arm: bool = True,
                  sensors=SENSORS, n_tuning_seeds: int = 2, peer: tuple[float, float] | None = None,
                  progress=lambda s: None) -> dict:
    """Per sensor condition (``sensors``, of :data:`SENSORS`) and family (the 1-D ones and, ``arm``, the 2-D arm): the mean |f|
    of the recommended method and of the tuned admittance (tuned once, as drawn, on the tuning seeds; ``peer``:
    this fixed ``(M_d, C_d)`` instead), the change against it under the same sensor, and each episode's peak."""
    tune = [TUNING_SEED_BASE + i for i in range(n_tuning_seeds)]
    if peer is None:
        tuned, info = retune_admittance(config, tune, progress)
    else:
        tuned, info = plain_admittance(config, *peer), {"mass_kg": peer[0], "damping_ns_per_m": peer[1]}
    out = {"tuned_admittance": {"mass_kg": info["mass_kg"], "damping_ns_per_m": info["damping_ns_per_m"],
                                "fixed": peer is not None},
           "off_grid_tuning_force_n": off_grid_force(config, tune), "sensors": {}}
    for name in sensors:
        cfg = sensor_config(config, name)
        methods = [Method(TUNED, ADMITTANCE, sensor_config(tuned, name)), Method(RECOMMENDED, KALMAN, recommended_config(cfg))]
        rows, _ = evaluate_methods(cfg, methods, seeds, n_episodes, families=families, progress=progress, keep=0)
        if arm:
            rows[ARM_FAMILY] = evaluate_arm(cfg, seeds, n_episodes, progress, tuned=methods[0].config, names=(TUNED, RECOMMENDED))
        out["sensors"][name] = {
            fam: {m: {**_figures(v), "per_episode_peak_n": [r.get("peak_force_n", float("inf")) for r in r_fam[m]]}
                  for m, v in family_summary(r_fam, baseline=TUNED, break_force_n=FRAGILE_N).items()}
            for fam, r_fam in rows.items()}
    return out


#: fixed admittances beside the evaluation's retuning grid (lighter damping, lighter mass), for :func:`off_grid_force`
OFF_GRID = ((0.5, 2.0), (0.5, 1.0), (0.5, 0.5), (0.5, 0.2), (0.5, 0.1), (0.25, 2.0), (0.25, 1.0))


def off_grid_force(config: IntentConfig, tune_seeds, pairs=OFF_GRID) -> dict:
    """The retuning's own criterion (mean |f| on the tuning seeds, back-and-forth and random smooth) for each
    ``(M_d, C_d)`` of ``pairs``; None where the loop diverges."""
    out = {}
    for m_d, c_d in pairs:
        try:
            out[f"{m_d} kg, {c_d} N*s/m"] = _mean_force(plain_admittance(config, m_d, c_d), ADMITTANCE, tune_seeds,
                                                        ("back-and-forth", "random smooth"), 1)
        except PhriInputError:
            out[f"{m_d} kg, {c_d} N*s/m"] = None
    return out


def contact_on_intention(tr):
    """The contact force (N, (n,)) of person ``tr`` (a :data:`~phri.intent.plant.person.RealisticTrace`) when the
    handle moves exactly on the person's intention (at tick ``k`` the handle where the intention is at ``k``), the
    limb starting on it: what the contact needs (tremor, reflex, and the limb's own integration of the intention);
    :func:`~phri.intent.plant.person.contact_on_path` on ``tr.x_hd``."""
    return contact_on_path(tr, tr.x_hd, tr.v_hd)


def fragile_bounds(trace: RealisticTrace, handle_mass_kg: float, *, given_back_kg: float = 0.0,
                   cutoff_hz: float = 1.0) -> dict[str, np.ndarray]:
    """The force on the hand (N, each (n,)) if the robot followed ``trace``'s intention exactly: ``"robot carries
    the handle"`` (the contact alone, :func:`contact_on_intention`), ``"hand carries the handle"`` (that plus
    ``handle_mass_kg`` times the intended acceleration: the sensor reads ``f_c - m_handle x''``, and a robot that
    zeroes it leaves the handle's inertia to the hand), and ``"1 Hz compensation"`` (less ``given_back_kg`` times the
    intended acceleration low-passed at ``cutoff_hz``, what the recommended method gives back)."""
    contact = contact_on_intention(trace)
    inertia = handle_mass_kg * trace.a_hd
    return {"robot carries the handle": contact, "hand carries the handle": contact + inertia,
            "1 Hz compensation": contact + inertia - given_back_kg * _low_pass(trace.a_hd, cutoff_hz, trace.dt)}


def fragile_ceiling(config: IntentConfig, seeds, n_episodes: int = 2, *, family: str = "fast operation") -> dict:
    """Per bound of :func:`fragile_bounds`, over the scored episodes of ``family`` (the evaluation's people and
    motions): episodes whose peak passes :data:`FRAGILE_N`, the largest peak, each episode's peak."""
    rec = recommended_config(config)
    dt = 1.0 / config.control_rate_hz
    peaks: dict[str, list[float]] = {}
    for seed in seeds:
        motions = family_motions(family, config, np.random.default_rng([seed, 11, FAMILIES.index(family)]), n_episodes)
        for i, motion in enumerate(motions):
            _, _, real, sensor, _ = draw_episode(config, motion, _episode_rng(seed, family, i), "realistic")
            found = commission(rec.kalman, sensor, dt).handle_mass_kg
            for name, f in fragile_bounds(real, sensor.handle_mass_kg, given_back_kg=found,
                                          cutoff_hz=rec.kalman.handle_cutoff_hz).items():
                peaks.setdefault(name, []).append(float(np.max(np.abs(f))))
            peaks.setdefault("intended acceleration (m/s^2)", []).append(float(np.max(np.abs(motion.a_m_per_s2))))
            peaks.setdefault("handle (kg)", []).append(float(sensor.handle_mass_kg))
    return {name: {"over_limit": int(np.sum(np.asarray(p) > FRAGILE_N)), "n_episodes": len(p), "peak": float(np.max(p)),
                   "per_episode": p} for name, p in peaks.items()}


def brake_travel_m(speed_m_per_s: float, decel_m_per_s2: float) -> float:
    """Travel (m) of a brake from ``speed_m_per_s`` at ``decel_m_per_s2``, applied at once: ``v^2 / (2 a)``."""
    return speed_m_per_s**2 / (2.0 * decel_m_per_s2)


def delay_budget_s(speed_m_per_s: float, oracle_travel_m: float, limit_m: float = RELEASE_M) -> float:
    """The largest detection delay (s) that keeps a release within ``limit_m``: the robot going on at its speed
    while the detector decides, then the oracle's own stop (``oracle_travel_m``, the brake and the loop's lag)."""
    return max(limit_m - oracle_travel_m, 0.0) / speed_m_per_s


def release_ceiling(config: IntentConfig, seeds, *, delays_s=DELAYS_S) -> dict:
    """The release scenario (``release_screen --scored``'s releases) under the recommended method with a detector
    that knows the release instant (the grip switch's brake) told ``d`` late, for each ``d`` of ``delays_s``: travel
    per release; per release the delay budget of :func:`delay_budget_s` and the largest measured delay within 10 mm."""
    rec = with_scenario(recommended_config(config), grip_switch=True)
    runs = {}
    for d in delays_s:
        runs[d] = release_travel(with_scenario(rec, grip_switch_delay_s=d), seeds)
    oracle = runs[delays_s[0]]
    speeds, travel = np.asarray(oracle["speed_m_per_s"]), 1e-3 * np.asarray(oracle["travel_mm"])
    measured = [max((d for d in delays_s if runs[d]["travel_mm"][i] <= 1e3 * RELEASE_M), default=None)
                for i in range(len(speeds))]
    decel = config.guard.hold_decel_m_per_s2
    return {"decel_m_per_s2": decel, "speed_m_per_s": speeds.tolist(), "oracle_travel_mm": oracle["travel_mm"],
            "oracle_travel_mm_mean": oracle["travel_mm_mean"], "oracle_travel_mm_worst": oracle["travel_mm_worst"],
            "brake_alone_mm": [1e3 * brake_travel_m(v, decel) for v in speeds],
            "loop_lag_ms": [1e3 * (t - brake_travel_m(v, decel)) / v for v, t in zip(speeds, travel)],
            "delay_budget_ms": [1e3 * delay_budget_s(v, t) for v, t in zip(speeds, travel)],
            "largest_measured_delay_ms": [None if d is None else 1e3 * d for d in measured],
            "travel_mm_by_delay_ms": {f"{1e3 * d:g}": runs[d]["travel_mm"] for d in delays_s}}



def held_force(config: IntentConfig, motion, seed_sequence) -> tuple[np.ndarray, np.ndarray]:
    """One realistic episode under ``config`` (rng ``seed_sequence``): the force with the handle's inertia taken
    off exactly and the sensor's bias drift subtracted (:func:`~phri.intent.experiments.release_llr.compensated_force`;
    the drift from the same draws with ``drift_scale = 0``), and that sensor's noise without its drift; each (n,)."""
    dt = 1.0 / config.control_rate_hz
    sensor = draw_episode(config, motion, np.random.default_rng(seed_sequence), "realistic")[3]
    still = draw_episode(sensor_config(config, "drift 0"), motion, np.random.default_rng(seed_sequence), "realistic")[3]
    ep = run_episode(config, motion, np.random.default_rng(seed_sequence), mode=KALMAN)
    y = compensated_force(ep.f_measured_n, ep.v_m_per_s, sensor.handle_mass_kg, dt) - (sensor.noise_n - still.noise_n)
    return y, still.noise_n


def force_only_delay(config: IntentConfig, seeds, n_episodes: int = 2, *, family: str = "random smooth",
                     settle_s: float = 1.0, per_minute: float = 1.0) -> dict:
    """The likelihood-ratio detector of :mod:`~phri.intent.experiments.release_llr` on the release scenario's
    episodes (the recommended method, no switch): its level set for ``per_minute`` false releases per minute over
    the held data (each release episode before its release, and ``family``'s scored episodes, the hand holding
    throughout; the first ``settle_s`` left out), and its delay after each release (ms; None: no alarm in the 10 s
    after it), the CUSUM running on from the held part and restarted at the release."""
    rec = recommended_config(config)
    k0 = int(round(settle_s * config.control_rate_hz))
    held, runs = [], []
    for seed in seeds:
        motion, k = release_motion(seed, 15.0)
        y, noise = held_force(with_scenario(rec, release_s=k / config.control_rate_hz), motion, [seed, 42])
        llr = llr_per_tick(y[k0:], fit_ar(noise), fit_ar(y[k0:k]))
        held.append(llr[:k - k0])
        runs.append((llr, k - k0))
        for i, m in enumerate(family_motions(family, config, np.random.default_rng([seed, 11, FAMILIES.index(family)]), n_episodes)):
            y, noise = held_force(rec, m, [seed, FAMILIES.index(family), 7000 + i])
            held.append(llr_per_tick(y[k0:], fit_ar(noise), fit_ar(y[k0:])))
    level = false_release_level(held, config.control_rate_hz, per_minute)
    ms = 1e3 / config.control_rate_hz
    on, restarted = [], []
    for llr, k in runs:
        after = cusum_alarms(llr, level)
        after = after[after >= k]
        on.append(float((after[0] - k) * ms) if after.size else None)
        fresh = cusum_alarms(llr[k:], level)
        restarted.append(float(fresh[0] * ms) if fresh.size else None)
    return {"level": level, "held_minutes": sum(x.size for x in held) / config.control_rate_hz / 60.0,
            "false_releases": int(sum(cusum_alarms(x, level).size for x in held)),
            "delay_ms": on, "delay_ms_restarted": restarted}

def ceilings(config: IntentConfig, seeds, n_episodes: int = 2, *, peer: tuple[float, float] | None = None,
             progress=lambda s: None) -> dict:
    """The three ceilings on ``seeds`` (:func:`drift_ceiling`, :func:`fragile_ceiling` beside the recommended
    method's fast-operation peaks, :func:`release_ceiling`). On the nominal population the sensor has no drift or
    coloured noise and no handle beyond it: only the "as drawn" rows and the release are measured."""
    realistic = config.population == "realistic"
    out = {"population": config.population, "seeds": list(seeds), "n_episodes": n_episodes}
    with progress_bar("ceilings", 3) as advance:
        out["drift"] = drift_ceiling(config, seeds, n_episodes, sensors=SENSORS if realistic else SENSORS[:1], peer=peer,
                                     progress=progress)
        advance()
        if realistic:
            out["fragile"] = fragile_ceiling(config, seeds, n_episodes)
            rec = out["drift"]["sensors"]["as drawn"]["fast operation"][RECOMMENDED]
            out["fragile"]["recommended method"] = {"over_limit": rec["n_broken"], "n_episodes": len(rec["per_episode_peak_n"]),
                                                    "peak": rec["peak_force_n"], "per_episode": rec["per_episode_peak_n"]}
        advance()
        out["release"] = release_ceiling(config, seeds)
        if realistic:
            out["release"]["force_only"] = force_only_delay(config, seeds, n_episodes)
        advance()
    return out



def summary_lines(result: dict) -> list[str]:
    """The three ceilings as markdown tables (what ``main`` prints without ``--json``)."""
    peer = result["drift"]["tuned_admittance"]
    lines = [f"peer: admittance {peer['mass_kg']} kg, {peer['damping_ns_per_m']} N*s/m "
             f"({'fixed' if peer.get('fixed') else 'retuned on the tuning seeds'}); the retuning's criterion off its grid: "
             + ", ".join(f"{k} {'diverged' if v is None else f'{v:.3f} N'}" for k, v in result["drift"]["off_grid_tuning_force_n"].items()),
             "", "| sensor | family | recommended mean \\|f\\| | tuned admittance | change vs tuned (worst seed) |",
             "|---|---|---|---|---|"]
    for sensor, fams in result["drift"]["sensors"].items():
        for fam, m in fams.items():
            r, t = m[RECOMMENDED], m[TUNED]
            lines.append(f"| {sensor} | {fam} | {r['mean_abs_force_n']:.3f} N | {t['mean_abs_force_n']:.3f} N | "
                         f"{100 * r['change_vs_tuned_admittance']:+.1f} % ({100 * r['change_vs_tuned_worst_seed']:+.1f} %) |")
    if "fragile" in result:
        lines += ["", "| fast operation, force on the hand | episodes above 10 N | largest peak |", "|---|---|---|"]
        for name, v in result["fragile"].items():
            if name not in ("intended acceleration (m/s^2)", "handle (kg)"):
                lines.append(f"| {name} | {v['over_limit']} of {v['n_episodes']} | {v['peak']:.1f} N |")
    rel = result["release"]
    lines += ["", "| release | speed | brake alone | oracle travel | loop lag | delay budget | largest measured delay within 10 mm |",
              "|---|---|---|---|---|---|---|"]
    for i, v in enumerate(rel["speed_m_per_s"]):
        d = rel["largest_measured_delay_ms"][i]
        lines.append(f"| {i} | {v:.3f} m/s | {rel['brake_alone_mm'][i]:.1f} mm | {rel['oracle_travel_mm'][i]:.1f} mm | "
                     f"{rel['loop_lag_ms'][i]:.1f} ms | {rel['delay_budget_ms'][i]:.1f} ms | {'-' if d is None else f'{d:g} ms'} |")
    lines.append(f"oracle travel mean / worst: {rel['oracle_travel_mm_mean']:.1f} / {rel['oracle_travel_mm_worst']:.1f} mm")
    if "force_only" in rel:
        fo = rel["force_only"]
        lines.append(f"force-only likelihood-ratio detector (level {fo['level']:.1f}, {fo['false_releases']} false releases in "
                     f"{fo['held_minutes']:.1f} min held): delay {_ms(fo['delay_ms'])} ms (restarted at the release: "
                     f"{_ms(fo['delay_ms_restarted'])} ms)")
    return lines


def _ms(delays) -> str:
    return ", ".join("none" if d is None else f"{d:.0f}" for d in delays)


def figure(path, result: dict) -> None:
    """The three ceilings in one PNG: change against the tuned admittance per sensor condition and family; the
    fast-operation peaks against the bounds; the release travel against the detection delay."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.plots import save_figure

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    sensors = result["drift"]["sensors"]
    fams = list(next(iter(sensors.values())))
    width = 0.8 / len(sensors)
    for j, (name, rows) in enumerate(sensors.items()):
        axes[0].bar(np.arange(len(fams)) + j * width, [100 * rows[f][RECOMMENDED]["change_vs_tuned_admittance"] for f in fams],
                    width, label=name)
    axes[0].axhline(-50.0, color="k", lw=0.8, ls="--", label="target -50 %")
    axes[0].set_xticks(np.arange(len(fams)) + 0.4 - width / 2, [f.replace("2-D arm, random smooth", "2-D arm") for f in fams],
                       rotation=25, fontsize=7)
    axes[0].set_ylabel("recommended vs tuned admittance (%)")
    axes[0].set_title("(a) the sensor's drift and coloured noise", fontsize=9)
    axes[0].set_ylim(-100.0, 0.0)
    axes[0].legend(fontsize=7, ncol=2, loc="lower center")
    if "fragile" in result:
        for name, v in result["fragile"].items():
            if name not in ("intended acceleration (m/s^2)", "handle (kg)"):
                axes[1].plot(v["per_episode"], "o-" if name == "recommended method" else ".--", ms=4, lw=0.7,
                             label=f"{name}: {v['over_limit']}/{v['n_episodes']} above 10 N")
        axes[1].axhline(FRAGILE_N, color="r", lw=0.8)
        axes[1].set_yscale("log")
        axes[1].set_xlabel("fast-operation episode (seed x 2 + episode)")
        axes[1].set_ylabel("peak force on the hand (N)")
        axes[1].legend(fontsize=7)
    axes[1].set_title("(b) fragile item: the robot on the intention exactly", fontsize=9)
    rel = result["release"]
    delays = [float(d) for d in rel["travel_mm_by_delay_ms"]]
    travel = np.array(list(rel["travel_mm_by_delay_ms"].values()))       # (delays, releases)
    for i, v in enumerate(rel["speed_m_per_s"]):
        axes[2].plot(delays, travel[:, i], ".-", lw=0.8, label=f"{v:.2f} m/s")
    axes[2].axhline(1e3 * RELEASE_M, color="g", lw=0.8)
    if "force_only" in rel:
        found = [d for d in rel["force_only"]["delay_ms"] if d is not None]
        axes[2].text(0.02, 0.97, f"force-only likelihood-ratio detector: {min(found):.0f}-{max(found):.0f} ms"
                     if found else "force-only likelihood-ratio detector: no alarm", transform=axes[2].transAxes,
                     fontsize=7, va="top")
    axes[2].set_xlabel("detection delay after the release (ms)")
    axes[2].set_ylabel("travel after the release (mm)")
    axes[2].set_title("(c) release: a detector that knows the instant, told late", fontsize=9)
    axes[2].legend(fontsize=6, ncol=2)
    fig.suptitle(f"the ceilings of the three misses, {result['population']} population, scored seeds "
                 f"{result['seeds'][0]}-{result['seeds'][-1]}", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def main(argv=None) -> None:
    p = oracle_parser(__doc__.split("\n\n")[0], "write the three ceilings as a PNG here")
    p.add_argument("--population", choices=("realistic", "nominal"), default="realistic")
    a = p.parse_args(argv)
    config = dc.replace(IntentConfig(), population=a.population)
    res = ceilings(config, list(range(a.seeds)), a.episodes, peer=peer_of(a), progress=print_progress)
    report(a, res, figure, summary_lines)


if __name__ == "__main__":
    main()
