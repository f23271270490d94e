"""Every outer loop against the people written outside phri (``tests/test_intent_person.py``: ``SpringHand``;
``tests/test_intent_arm_person.py``: ``TwoSegmentArm``): mean and peak |force|, guard fallback, divergences.

Run: ``python benchmarks/intent_people.py`` (both people), ``--people spring`` or ``--people arm``, and
``--sensor realistic`` to give the people the realistic population's sensor (drift, coloured noise, a quantised
encoder, a handle beyond the sensor; default: white noise only, as in their tests),
``--variants fallback-tuned latch-tuned ...`` to add screened variants of the recommended method
(:func:`phri.intent.control.recommended.variant_config`), ``--figure PATH`` for a PNG of the mean forces;
``--phases`` instead splits the recommended method's (and the variants') time and force by the guard's phase
(:mod:`phri.intent.experiments.fallback_phases`), ``--figure`` then drawing that split; ``--innovations`` prints the
filter's NIS per stint (:mod:`phri.intent.experiments.innovation_evidence`). The people are defined in the test files on purpose, away
from :mod:`phri.human` and :mod:`phri.intent.plant.person`; this script imports them from there.

``SpringHand``: the test's own 4 s episode, mean |f| after the first second (as in the test). ``TwoSegmentArm``:
``--seeds`` people (drawn from the screening seeds of :mod:`phri.intent.experiments.tuning`, never the scored ones)
on random smooth and back-and-forth motions of ``--test-s`` each, mean |f| over the whole episode.
Not a speed benchmark: there is no peer timing, only the table of forces.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from phri.errors import PhriInputError  # noqa: E402
from phri.intent.config import IntentConfig  # noqa: E402
from phri.intent.control.recommended import (FIFTH_RECOMMENDED, FOURTH_RECOMMENDED, RECOMMENDED,  # noqa: E402
                                             SIXTH_RECOMMENDED, TUNED_FALLBACK, fifth_recommended_config,
                                             sixth_recommended_config,
                                             first_recommended_config, fourth_recommended_config,
                                             recommended_config, variant_config)
from phri.intent.experiments.closed_loop import ADMITTANCE, KALMAN, VARIABLE, run_episode  # noqa: E402
from phri.intent.experiments.evaluation import BASELINE, OMEGA_LEAK_S, TUNED, VARIABLE_NAME, family_motions, safety_fields  # noqa: E402
from phri.intent.experiments.tuning import SCREEN_SEED_BASE  # noqa: E402
from phri.intent.plant.sensor import draw_sensor  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

#: the best fixed admittance on the realistic population (``phri.intent.experiments.admittance_search``, tenth pass:
#: the refinement from the grid's best until no neighbour needs less force; docs/intent.md), the peer the issue asks for
BEST_FIXED = (0.5, 0.0625)


def methods(config: IntentConfig, variants=()) -> list[tuple[str, int, IntentConfig]]:
    """(name, kernel mode, config) of every peer and estimator, plus the named variants of the recommended method."""
    adm = config.admittance
    m_d, c_d = TUNED_FALLBACK                      # the guard's latched fallback, the ninth pass's grid corner
    light = dc.replace(config, admittance=dc.replace(adm, mass_kg=m_d, damping_ns_per_m=c_d, update_rate=0.0,
                                                     update_damping_ns_per_m=c_d))
    b_m, b_c = BEST_FIXED
    best = dc.replace(config, admittance=dc.replace(adm, mass_kg=b_m, damping_ns_per_m=b_c, update_rate=0.0,
                                                    update_damping_ns_per_m=b_c))
    rows = [("adaptive impedance (paper's Eq. 7, per cm)", ADMITTANCE, config),
            (BASELINE, ADMITTANCE, dc.replace(config, admittance=dc.replace(adm, omega_leak_s=OMEGA_LEAK_S))),
            (f"{TUNED} ({m_d} kg, {c_d} N*s/m)", ADMITTANCE, light),
            (f"best fixed admittance ({b_m} kg, {b_c} N*s/m)", ADMITTANCE, best),
            (f"{VARIABLE_NAME} ({m_d} kg, {c_d} N*s/m)", VARIABLE, light),
            ("Kalman filter", KALMAN, config),
            (FOURTH_RECOMMENDED, KALMAN, fourth_recommended_config(config)),
            (FIFTH_RECOMMENDED, KALMAN, fifth_recommended_config(config)),
            (SIXTH_RECOMMENDED, KALMAN, sixth_recommended_config(config)),
            (RECOMMENDED, KALMAN, recommended_config(config))]
    rows += [(f"variant {v}", KALMAN, variant_config(first_recommended_config(config), v)) for v in variants]
    return rows


def _row(ep, skip: int) -> dict:
    f = np.abs(ep.f_n[skip:])
    return {**safety_fields(ep.guard_mode, ep.passivity_active, ep.tank_j, ep.rate_hz),
            "mean_abs_force_n": float(np.mean(f)), "peak_force_n": float(np.max(np.abs(ep.f_n))), "diverged": 0}


def _sensor(config: IntentConfig, motion, seed: int, kind: str):
    """The episode's sensor: None (the white noise of ``config.sensor``) or, with ``kind`` "realistic", one drawn as
    the realistic population's (drift, coloured noise, encoder quantisation, a handle beyond the sensor), from
    ``[seed, 7]``: the same for every method."""
    if kind != "realistic":
        return None
    return draw_sensor(config.realistic_sensor, motion.n_steps, 1.0 / config.control_rate_hz, np.random.default_rng([seed, 7]))


def _run(name, mode, cfg, motion, rng, person, skip, sensor=None) -> dict:
    try:
        ep = run_episode(cfg, motion, rng, mode=mode, person=person, sensor=sensor)
    except PhriInputError:
        return {"mean_abs_force_n": float("inf"), "peak_force_n": float("inf"), "fallback_fraction": float("nan"),
                "latched_fraction": float("nan"), "passivity_active_fraction": float("nan"), "passivity_longest_ms": float("nan"),
                "tank_min_j": None, "diverged": 1}
    r = _row(ep, skip)
    r["diverged"] = int(not np.all(np.abs(ep.x_m) < cfg.slide.stroke_m))
    return r


def spring_table(config: IntentConfig, variants=(), sensor: str = "ideal", n_seeds: int = 1) -> dict:
    """The test's SpringHand episode (4 s, mean |f| after 1 s) under every method; with ``sensor`` "realistic"
    (:func:`_sensor`) on ``n_seeds`` drawn sensors, per method the mean over them (as :func:`arm_table`)."""
    from test_intent_person import SpringHand, _motion_of
    motion = _motion_of(SpringHand(), 4000)
    if sensor != "realistic":
        return {name: _run(name, mode, cfg, motion, np.random.default_rng(0), SpringHand(), 1000)
                for name, mode, cfg in methods(config, variants)}
    traces = [_sensor(config, motion, SCREEN_SEED_BASE + i, sensor) for i in range(n_seeds)]
    return {name: _aggregate([_run(name, mode, cfg, motion, np.random.default_rng(0), SpringHand(), 1000, t) for t in traces])
            for name, mode, cfg in methods(config, variants)}


def _aggregate(rows: list[dict]) -> dict:
    """One method's episodes: the mean of the means (and the worst episode's), the worst peak, the mean fallback
    and passivity fractions, the longest passivity action, the lowest tank, the divergences summed."""
    ok = [r for r in rows if not r["diverged"]]
    return {"mean_abs_force_n": float(np.mean([r["mean_abs_force_n"] for r in ok])) if ok else float("inf"),
            "worst_episode_mean_abs_force_n": max((r["mean_abs_force_n"] for r in ok), default=float("inf")),
            "peak_force_n": max((r["peak_force_n"] for r in ok), default=float("inf")),
            "fallback_fraction": float(np.mean([r["fallback_fraction"] for r in ok])) if ok else float("nan"),
            "latched_fraction": float(np.mean([r["latched_fraction"] for r in ok])) if ok else float("nan"),
            "passivity_active_fraction": float(np.mean([r["passivity_active_fraction"] for r in ok])) if ok else float("nan"),
            "passivity_longest_ms": max((r["passivity_longest_ms"] for r in ok), default=0.0),
            "tank_min_j": min((r["tank_min_j"] for r in ok if r["tank_min_j"] is not None), default=None),
            "diverged": sum(r["diverged"] for r in rows), "n_episodes": len(rows)}


def arm_table(config: IntentConfig, n_seeds: int = 2, test_s: float = 10.0, variants=(), sensor: str = "ideal") -> dict:
    """TwoSegmentArm people on random smooth and back-and-forth motions; per method the mean over episodes
    (mean and peak |f| the worst), and the divergences summed."""
    from test_intent_arm_person import draw_arm
    cfg0 = dc.replace(config, collection=dc.replace(config.collection, test_s=test_s))
    episodes = []
    for i in range(n_seeds):
        seed = SCREEN_SEED_BASE + i
        for fam in ("random smooth", "back-and-forth"):
            m = family_motions(fam, cfg0, np.random.default_rng([seed, 11]), 1)[0]
            episodes.append((seed, m))
    out = {}
    for name, mode, cfg in methods(cfg0, variants):
        rows = [_run(name, mode, cfg, m, np.random.default_rng([seed, 5]), draw_arm(m, np.random.default_rng([seed, 6]))[0], 0,
                     _sensor(cfg0, m, seed, sensor))
                for seed, m in episodes]
        out[name] = _aggregate(rows)
    return out


def _episodes(config: IntentConfig, n_seeds: int, test_s: float):
    """(person label, config, motion, rng, person, skip) of every episode of both people, as the tables run them."""
    from test_intent_arm_person import draw_arm
    from test_intent_person import SpringHand, _motion_of
    yield "SpringHand", config, _motion_of(SpringHand(), 4000), np.random.default_rng(0), SpringHand(), 1000
    cfg0 = dc.replace(config, collection=dc.replace(config.collection, test_s=test_s))
    for i in range(n_seeds):
        seed = SCREEN_SEED_BASE + i
        for fam in ("random smooth", "back-and-forth"):
            m = family_motions(fam, cfg0, np.random.default_rng([seed, 11]), 1)[0]
            yield "TwoSegmentArm", cfg0, m, np.random.default_rng([seed, 5]), draw_arm(m, np.random.default_rng([seed, 6]))[0], 0


def phase_table(config: IntentConfig, n_seeds: int = 2, test_s: float = 10.0, variants=()) -> dict:
    """Per person, for the recommended method (and ``variants``): time and |f| integral split by the guard's phase
    (:mod:`phri.intent.experiments.fallback_phases`), summed over episodes, and per episode the latch time and the
    retries before it."""
    from phri.intent.control.guard import guard_args
    from phri.intent.experiments.fallback_phases import PHASES, PhaseRecorder
    out = {}
    named = [(RECOMMENDED, recommended_config)] + [(f"variant {v}", lambda c, v=v: variant_config(first_recommended_config(c), v))
                                                    for v in variants]
    for name, make in named:
        acc = {}
        for who, cfg0, m, rng, person, skip in _episodes(config, n_seeds, test_s):
            cfg = make(cfg0)
            rec = PhaseRecorder(m.n_steps, 1.0 / cfg.control_rate_hz, guard_args(cfg.guard, 1.0 / cfg.control_rate_hz))
            ep = run_episode(cfg, m, rng, mode=KALMAN, person=person, on_tick=rec)
            summ = rec.summary(ep.f_n, ep.passivity_active, skip)
            a = acc.setdefault(who, {"time_s": dict.fromkeys(PHASES, 0.0), "integral_ns": dict.fromkeys(PHASES, 0.0),
                                     "active_s": dict.fromkeys(PHASES, 0.0), "episodes": []})
            for ph, r in summ["phases"].items():
                a["time_s"][ph] += r["time_s"]
                a["integral_ns"][ph] += r["force_integral_ns"]
                a["active_s"][ph] += r["time_s"] * r["passivity_active_fraction"]
            a["episodes"].append({"latch_s": summ["latch_s"], "retries": summ["retries"], "divergence_s": summ["divergence_s"],
                                  "mean_abs_force_n": summ["mean_abs_force_n"]})
        out[name] = acc
    return out


def _print_phases(table: dict) -> None:
    for name, people in table.items():
        for who, a in people.items():
            t_all, i_all = sum(a["time_s"].values()), sum(a["integral_ns"].values())
            eps = a["episodes"]
            print(f"\n{who}, {name}: mean |f| {i_all / t_all:.3f} N over {len(eps)} episode(s)\n"
                  "| phase | time | share of time | |f| integral (N*s) | share of the integral | mean |f| (N) | passivity acting |\n"
                  "|---|---|---|---|---|---|---|")
            for ph, t in a["time_s"].items():
                if t > 0:
                    i = a["integral_ns"][ph]
                    print(f"| {ph} | {t:.2f} s | {100 * t / t_all:.1f} % | {i:.2f} | {100 * i / i_all:.1f} % | {i / t:.3f} | "
                          f"{100 * a['active_s'][ph] / t:.1f} % |")
            print("episodes (latch s, retries before it, divergences at s, mean |f| N): " + "; ".join(
                f"{e['latch_s']:.3f}, {e['retries']}, [{', '.join(f'{d:.3f}' for d in e['divergence_s'])}], "
                f"{e['mean_abs_force_n']:.3f}" for e in eps))


def phase_figure(path, table: dict) -> None:
    """Per person and method a bar of the mean |f| (N), split by the guard's phase (its share of the integral) -> PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.plots import save_figure
    from phri.intent.experiments.fallback_phases import PHASES

    bars = [(f"{who}\n{name if len(name) < 40 else name[:37] + '...'}", a) for name, people in table.items() for who, a in people.items()]
    bars.sort(key=lambda b: b[0])
    fig, ax = plt.subplots(figsize=(8, 0.6 * len(bars) + 1.6))
    colours = plt.get_cmap("tab10").colors
    for i, (_, a) in enumerate(bars):
        t_all, left = sum(a["time_s"].values()), 0.0
        for j, ph in enumerate(PHASES):
            w = a["integral_ns"][ph] / t_all
            ax.barh(i, w, left=left, color=colours[j], label=ph if i == 0 else None)
            left += w
    ax.set_yticks(range(len(bars)), [b[0] for b in bars], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("mean |force| (N), by what the guard renders")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def _print(title: str, table: dict) -> None:
    print(f"\n{title}\n| method | mean |f| (N) | peak |f| (N) | fallback | latched | passivity acting (longest) | lowest tank (J) | "
          "diverged |\n|---|---|---|---|---|---|---|---|")
    for name, r in table.items():
        div = f"{r['diverged']}/{r['n_episodes']}" if "n_episodes" in r else str(r["diverged"])
        tank = "-" if r["tank_min_j"] is None else f"{r['tank_min_j']:.3f}"
        print(f"| {name} | {r['mean_abs_force_n']:.3f} | {r['peak_force_n']:.1f} | {100 * r['fallback_fraction']:.1f} % | "
              f"{100 * r['latched_fraction']:.1f} % | {100 * r['passivity_active_fraction']:.2f} % ({r['passivity_longest_ms']:.0f} ms) | "
              f"{tank} | {div} |")


def figure(path, tables: dict) -> None:
    """Mean |f| per method (log scale), one panel per person -> PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.plots import save_figure

    fig, axes = plt.subplots(1, len(tables), figsize=(6 * len(tables), 4.5), squeeze=False)
    for ax, (title, table) in zip(axes[0], tables.items()):
        names = list(table)
        ax.barh(range(len(names)), [table[n]["mean_abs_force_n"] for n in names], color="tab:blue")
        ax.set_yticks(range(len(names)), [n if len(n) < 48 else n[:45] + "..." for n in names],
                      fontsize=7)
        ax.set_xscale("log")
        ax.invert_yaxis()
        ax.set_xlabel("mean |force| (N)")
        ax.set_title(title.replace(" (", "\n(", 1), fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--people", nargs="+", choices=("spring", "arm"), default=["spring", "arm"])
    p.add_argument("--variants", nargs="*", default=[])
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--test-s", type=float, default=10.0)
    p.add_argument("--figure", default="", help="also write the mean forces as a PNG here")
    p.add_argument("--sensor", choices=("ideal", "realistic"), default="ideal",
                   help="the people's force sensor: white noise only (as their tests), or one drawn as the realistic "
                        "population's (drift, coloured noise, a quantised encoder, a handle beyond the sensor), the same "
                        "for every method")
    p.add_argument("--phases", action="store_true", help="instead: time and force of the recommended method (and "
                   "--variants) split by the guard's phase, per person")
    p.add_argument("--json", default="", help="with --innovations: also write every stint here, per person")
    p.add_argument("--innovations", action="store_true", help="instead: the filter's NIS per stint (engaged from a "
                   "(re)start to a divergence) of the recommended method (and --variants), per episode")
    a = p.parse_args(argv)
    config = IntentConfig()
    if a.innovations:
        from phri.intent.experiments.innovation_evidence import print_stints, record
        named = [(RECOMMENDED, recommended_config)] + [(f"variant {v}", lambda c, v=v: variant_config(first_recommended_config(c), v))
                                                        for v in a.variants]
        saved = {}
        for name, make in named:
            eps = [(who, f"{who} {i}", record(make(cfg0), m, rng, person))
                   for i, (who, cfg0, m, rng, person, _) in enumerate(_episodes(config, a.seeds, a.test_s))]
            print_stints(f"{name}: the two people written outside phri", [e[1:] for e in eps])
            for who, label, rows in eps:
                saved.setdefault(f"{who}" if name == RECOMMENDED else f"{who}, {name}", []).append((label, rows))
        if a.json:
            import json
            with open(a.json, "w") as fh:
                json.dump(saved, fh, indent=1)
        return
    if a.phases:
        table = phase_table(config, a.seeds, a.test_s, a.variants)
        _print_phases(table)
        if a.figure:
            phase_figure(a.figure, table)
        return
    tables = {}
    if "spring" in a.people:
        title = ("SpringHand (tests/test_intent_person.py), 4 s, mean |f| after the first second, "
                 + (f"{a.seeds} realistic sensors" if a.sensor == "realistic" else "ideal sensor"))
        tables[title] = spring_table(config, a.variants, a.sensor, a.seeds)
        _print(title, tables[title])
    if "arm" in a.people:
        title = f"TwoSegmentArm (tests/test_intent_arm_person.py), {a.seeds} people x 2 motions of {a.test_s:g} s, {a.sensor} sensor"
        tables[title] = arm_table(config, a.seeds, a.test_s, a.variants, a.sensor)
        _print(title, tables[title])
    if a.figure:
        figure(a.figure, tables)


if __name__ == "__main__":
    main()
