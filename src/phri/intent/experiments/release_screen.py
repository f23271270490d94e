"""The release probe measured: release distance without a grip switch, false releases and the cost while held.

``python -m phri.intent.experiments.release_screen --seeds 8`` runs the recommended method with and without the
release probe (:mod:`~phri.intent.control.release_detector`, variant ``release-probe`` of
:func:`~phri.intent.control.recommended.variant_config`) on the screening seeds (never the scored ones unless
``--scored``), and prints, per setting:

* the release scenario of :func:`phri.intent.experiments.safety.release` without a grip switch (the hand lets go at
  the fastest point of a random motion): the travel after the release (mean, worst) and the end-stop hits;
* in every 1-D family (:data:`~phri.intent.experiments.evaluation.FAMILIES`, the hand holding throughout): the
  mean |force|, the worst episode's lag, the guard's fallback fraction, the time the probe braked a held hand
  (the guard's hold) and the false releases (holds longer than a probe: the probe decided "released" while a hand
  held), and the change of the mean |force| against the setting off.

``--figure PATH`` writes the travel after each release, per setting, as a PNG.

Examples
--------
>>> r = release_travel(SETTINGS["probe"](_base("realistic")), [10100])
>>> sorted(r)
['end_stop_hits', 'n_releases', 'speed_m_per_s', 'travel_mm', 'travel_mm_mean', 'travel_mm_worst']
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json

import numpy as np

from phri._progress import progress
from phri.intent.config import IntentConfig
from phri.intent.control.recommended import first_recommended_config, variant_config
from phri.intent.experiments.closed_loop import KALMAN, run_episode
from phri.intent.experiments.evaluation import FAMILIES, family_motions
from phri.intent.experiments.matching import estimate_delay_s
from phri.intent.experiments.safety import release_motion, with_scenario
from phri.intent.experiments.tuning import SCREEN_SEED_BASE

__all__ = ["SETTINGS", "held_cost", "main", "release_travel", "screen"]

#: the settings compared: the recommended method, the same with the release probe (variant ``release-probe``), with
#: probes at least 100 ms apart, with the filter resumed from its intention after an answered probe, and only while
#: the intention coasts (below 1 m/s^2), and with the held answer's threshold at the 99th percentile of what the
#: episode's sensor noise gives a probe at rest (``probe_engage_quantile``)
SETTINGS = {"off": lambda c: variant_config(first_recommended_config(c), "passivity-controller"),
            "probe": lambda c: variant_config(first_recommended_config(c), "release-probe"),
            "probe, 100 ms apart": lambda c: _probe(c, probe_refractory_s=0.1),
            "probe, resume": lambda c: _probe(c, probe_resume=True),
            "probe, coasting": lambda c: _probe(c, probe_coast_m_per_s2=1.0),
            "probe, noise-scaled answer": lambda c: _probe(c, probe_engage_quantile=0.99)}


def _probe(config: IntentConfig, **kw) -> IntentConfig:
    c = variant_config(first_recommended_config(config), "release-probe")
    return dc.replace(c, guard=dc.replace(c.guard, **kw))


def _base(population: str) -> IntentConfig:
    return dc.replace(IntentConfig(), population=population)


def release_travel(config: IntentConfig, seeds, after_s: float = 10.0) -> dict:
    """The release scenario without a grip switch (:func:`phri.intent.experiments.safety.release`'s protocol)."""
    travel, stops, speeds = [], 0, []
    for seed in seeds:
        motion, k = release_motion(seed, 5.0 + after_s)
        c = with_scenario(config, release_s=k / config.control_rate_hz)
        ep = run_episode(c, motion, np.random.default_rng([seed, 42]), mode=KALMAN)
        x = ep.x_m[k:]
        travel.append(1e3 * float(np.max(np.abs(x - x[0]))))
        stops += int(np.max(np.abs(x)) >= config.slide.stroke_m - 1e-3)
        speeds.append(abs(float(ep.v_m_per_s[k])))
    return {"travel_mm": travel, "travel_mm_mean": float(np.mean(travel)), "travel_mm_worst": float(np.max(travel)),
            "end_stop_hits": stops, "n_releases": len(travel), "speed_m_per_s": speeds}


def _holds(mode: np.ndarray) -> np.ndarray:
    """Lengths (ticks) of the runs of the guard's hold in ``mode``."""
    hold = np.concatenate([[0], (mode == 1).astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(hold))
    return edges[1::2] - edges[::2]


def held_cost(config: IntentConfig, family: str, seeds, n_episodes: int = 2) -> dict:
    """A hand holding throughout (the evaluation's episodes of ``family``): force, lag, fallback, time held by the
    probe's braking and false releases (holds longer than ``probe_s`` plus a tick)."""
    probe_ticks = round(config.guard.probe_s * config.control_rate_hz) + 1
    rows = []
    for seed in seeds:
        motions = family_motions(family, config, np.random.default_rng([seed, 11, FAMILIES.index(family)]), n_episodes)
        for i, m in enumerate(motions):
            ep = run_episode(config, m, np.random.default_rng([seed, FAMILIES.index(family), 7000 + i]), mode=KALMAN)
            holds = _holds(ep.guard_mode)
            rows.append({"mean_f": float(np.mean(np.abs(ep.f_n))), "hold": float(np.mean(ep.guard_mode == 1)),
                         "fallback": float(np.mean(ep.guard_mode >= 2)), "probes": int(holds.size),
                         "false_releases": int(np.sum(holds > probe_ticks)),
                         "released_s": float(np.sum(holds[holds > probe_ticks])) / config.control_rate_hz,
                         "lag_ms": 1e3 * estimate_delay_s(ep.v_intended_m_per_s, ep.v_m_per_s, ep.rate_hz, 0.5),
                         "peak_f": float(np.max(np.abs(ep.f_n)))})
    return {"mean_abs_force_n": float(np.mean([r["mean_f"] for r in rows])),
            "lag_ms_worst_episode": max((r["lag_ms"] for r in rows), key=abs),
            "fallback_fraction": float(np.mean([r["fallback"] for r in rows])),
            "held_braked_fraction": float(np.mean([r["hold"] for r in rows])),
            "probes_per_s": float(np.sum([r["probes"] for r in rows])) / (len(rows) * config.collection.test_s),
            "false_releases": int(np.sum([r["false_releases"] for r in rows])),
            "false_release_s": float(np.sum([r["released_s"] for r in rows])),
            "over_10_n": int(np.sum([r["peak_f"] > 10.0 for r in rows])), "n_episodes": len(rows)}


def screen(seeds, population: str = "realistic", families=FAMILIES, n_episodes: int = 2, settings=tuple(SETTINGS)) -> dict:
    """Each of ``settings`` (names in :data:`SETTINGS`, ``"off"`` among them): the release travel and each family's
    held cost, and the force's change against ``"off"``."""
    out = {}
    with progress("release probe screen", len(settings) * (1 + len(families))) as advance:
        for name in settings:
            cfg = SETTINGS[name](_base(population))
            out[name] = {"release": release_travel(cfg, seeds)}
            advance()
            for fam in families:
                out[name][fam] = held_cost(cfg, fam, seeds, n_episodes)
                advance()
    for fam in families:
        off = out["off"][fam]["mean_abs_force_n"]
        for name in settings:
            out[name][fam]["change_vs_off"] = out[name][fam]["mean_abs_force_n"] / off - 1.0
    return out


def figure(path, result: dict, title: str = "") -> None:
    """The travel after each release, per setting (log scale) -> PNG; ``result`` as :func:`screen` returns it."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.plots import save_figure

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for j, (name, r) in enumerate(result.items()):
        t = r["release"]["travel_mm"]
        ax.scatter(np.arange(len(t)) + 0.15 * j, t, label=f"{name}: mean {np.mean(t):.0f} mm, worst {np.max(t):.0f} mm")
    ax.axhline(10.0, color="g", lw=0.8, label="target 10 mm")
    ax.set_yscale("log")
    ax.set_xlabel("release (seed index)")
    ax.set_ylabel("travel after the release (mm)")
    ax.set_title(title or "release without a grip switch: the recommended method, release probe off and on", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--population", choices=("realistic", "nominal"), default="realistic")
    p.add_argument("--scored", action="store_true", help="the scored seeds 0..n-1 instead of the screening seeds")
    p.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    p.add_argument("--figure", default=None, help="write the release travel as a PNG here")
    p.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS), help="'off' is always run")
    a = p.parse_args(argv)
    seeds = list(range(a.seeds)) if a.scored else [SCREEN_SEED_BASE + i for i in range(a.seeds)]
    res = screen(seeds, a.population, tuple(a.families), settings=("off", *[s for s in a.settings if s != "off"]))
    if a.figure:
        kind = "scored" if a.scored else "screening"
        figure(a.figure, res, f"release without a grip switch, {a.population} population, {kind} seeds {seeds[0]}-{seeds[-1]}")
    print(json.dumps({"population": a.population, "seeds": seeds, "settings": res}, indent=1))


if __name__ == "__main__":
    main()
