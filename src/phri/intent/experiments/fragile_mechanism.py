"""Why the fragile item breaks in fast operation: the handle's inertia the compensation does not reach (issue 19, (b)).

The fragile item breaks when the force on the hand passes 10 N. Under the recommended method the failing
fast-operation episodes (screening seeds; the third pass's method, whose handle compensation the recommended
method keeps) peak where the robot accelerates hardest (16-28 m/s^2) with a heavy
handle (0.42-0.55 kg): the force on the hand is then almost exactly the handle's inertia ``m_handle x''`` less
what the filter was given back of it. The recommended method gives back ``m_handle`` times the robot's
acceleration low-passed at 1 Hz; a first-order low-pass of the acceleration is exactly ``w_c`` times the
high-passed velocity (``LP(x'') = w_c (x' - LP(x'))``), so at the 2-3 Hz of fast operation it gives back little
of the inertia (in phase: about 14 % at 2.5 Hz) and acts mostly as a *negative damping* of ``m_handle w_c``
(about 3.5 N*s/m for 0.55 kg): the filter reads a push along the motion, the robot overshoots the intention and
drags the hand (:func:`decompose`).

:data:`ALTERNATIVES` are the compensations measured once each on the screening seeds (:func:`screen`); none
removes every failure without new divergences (``docs/intent.md``, "Fourth pass").

``python -m phri.intent.experiments.fragile_mechanism --out docs/img/intent_fragile_mechanism.png --screen``
prints the decomposition of the worst screening episode, the screening table, and draws the figure.

Examples
--------
>>> "commanded acceleration, 10 Hz, limb mass less the handle" in ALTERNATIVES
True
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
from pathlib import Path

import numpy as np

from phri.intent.config import IntentConfig
from phri.intent.control.commissioning import commission
from phri.intent.control.recommended import (VARIANT_NAMES, first_recommended_config, third_recommended_config,
                                             variant_config)
from phri.intent.experiments.closed_loop import KALMAN, draw_episode, run_episode
from phri.intent.experiments.evaluation import FAMILIES, _episode_rng, family_motions
from phri.intent.experiments.tuning import SCREEN_SEED_BASE

__all__ = ["ALTERNATIVES", "alternative_config", "decompose", "main", "screen", "screen_configs"]

#: the handle compensations measured, as changes of the recommended method's ``KalmanConfig``
ALTERNATIVES = {
    "third pass (measured acceleration, 1 Hz)": {},
    "commanded acceleration, unfiltered": {"handle_acceleration": "commanded", "handle_cutoff_hz": 0.0},
    "handle in the filter's model (intention mass less the handle)": {"handle_acceleration": "model", "handle_cutoff_hz": 0.0},
    "commanded acceleration, 3 Hz": {"handle_acceleration": "commanded", "handle_cutoff_hz": 3.0},
    "commanded acceleration, 10 Hz": {"handle_acceleration": "commanded", "handle_cutoff_hz": 10.0},
    "measured acceleration, 3 Hz": {"handle_cutoff_hz": 3.0},
    "measured acceleration, two stages at 1 Hz": {"handle_filter_order": 2},
    "commanded acceleration, two stages at 8 Hz": {"handle_acceleration": "commanded", "handle_cutoff_hz": 8.0,
                                                   "handle_filter_order": 2},
    "commanded acceleration, 10 Hz, limb mass less the handle": {"handle_acceleration": "commanded", "handle_cutoff_hz": 10.0,
                                                                  "handle_off_limb": True},
    "commanded acceleration, 5 Hz, limb mass less the handle": {"handle_acceleration": "commanded", "handle_cutoff_hz": 5.0,
                                                                 "handle_off_limb": True},
    "measured acceleration, unfiltered, limb mass less the handle": {"handle_cutoff_hz": 0.0, "handle_off_limb": True},
}


def alternative_config(base: IntentConfig, name: str) -> IntentConfig:
    """The third pass's method of ``base`` (the handle compensation it measured) with the handle compensation
    ``name`` (:data:`ALTERNATIVES`)."""
    cfg = third_recommended_config(dc.replace(base, population="realistic"))
    return dc.replace(cfg, kalman=dc.replace(cfg.kalman, **ALTERNATIVES[name]))


def _low_pass(signal: np.ndarray, cutoff_hz: float, dt: float) -> np.ndarray:
    alpha, y, out = 1.0 - np.exp(-2 * np.pi * cutoff_hz * dt), 0.0, np.empty_like(signal)
    for k, s in enumerate(signal):
        y += alpha * (s - y)
        out[k] = y
    return out


def decompose(config: IntentConfig, family: str, seed: int, episode: int) -> dict:
    """One realistic episode under ``config``: at the peak force on the hand, that force, the handle's inertia
    ``m_handle x''``, what a 1 Hz compensation gives back of it, and the robot's and the intention's velocity peaks.

    The peak split (``split_n``): the handle's inertia at the *intended* acceleration (what a robot exactly on the
    intention leaves to the hand), the robot's acceleration beyond the intention times the handle (its overshoot),
    the 1 Hz compensation's term with its sign as felt by the hand (``-given``), and what is left (the contact:
    tremor, reflex, the limb's own lag; with ``KalmanConfig.handle_keep_kg``, the excess's own term as well)."""
    motion = family_motions(family, config, np.random.default_rng([seed, 11, FAMILIES.index(family)]), episode + 1)[episode]
    _, _, real, sensor, _ = draw_episode(config, motion, _episode_rng(seed, family, episode), "realistic")
    ep = run_episode(config, motion, _episode_rng(seed, family, episode), mode=KALMAN)
    dt = 1.0 / ep.rate_hz
    a = np.gradient(ep.v_m_per_s, dt)
    m_found = commission(dc.replace(config.kalman, identify_handle=True), sensor, dt).handle_mass_kg
    inertia, given = sensor.handle_mass_kg * a, m_found * _low_pass(a, 1.0, dt)
    k = int(np.argmax(np.abs(ep.f_n)))
    w = slice(max(k - 300, 0), k + 1)
    m_h, a_int = float(sensor.handle_mass_kg), float(motion.a_m_per_s2[k])
    split = {"inertia_on_intention_n": m_h * a_int, "robot_beyond_intention_n": m_h * (float(a[k]) - a_int),
             "compensation_n": -float(given[k])}
    split["rest_n"] = float(ep.f_n[k]) - sum(split.values())
    return {"peak_force_n": float(ep.f_n[k]), "peak_time_s": k * dt, "handle_mass_kg": float(sensor.handle_mass_kg),
            "handle_identified_kg": float(m_found), "robot_acceleration_m_per_s2": float(a[k]),
            "intended_acceleration_m_per_s2": float(motion.a_m_per_s2[k]), "handle_inertia_n": float(inertia[k]),
            "given_back_1hz_n": float(given[k]), "contact_stiffness_n_per_m": float(real.contact_k[k]),
            "robot_speed_peak_m_per_s": float(np.max(np.abs(ep.v_m_per_s[w]))),
            "intended_speed_peak_m_per_s": float(np.max(np.abs(motion.v_m_per_s[w]))),
            "negative_damping_ns_per_m": float(m_found * 2 * np.pi * 1.0), "split_n": split,
            "episode": ep, "inertia": inertia, "given": given}


def screen(base: IntentConfig, names, seeds, families=("fast operation", "back-and-forth"), n_episodes: int = 2) -> dict:
    """Per alternative and family over ``seeds`` x ``n_episodes``: mean |f|, episodes above 10 N, peak, guard fallback."""
    return screen_configs({name: alternative_config(base, name) for name in names}, seeds, families, n_episodes)


def screen_configs(configs: dict, seeds, families=("fast operation",), n_episodes: int = 2) -> dict:
    """:func:`screen` for named configs (the evaluation's episodes of ``seeds``: its motions and people), with the
    episodes above 10 N listed as ``(seed, episode, peak)``."""
    out = {}
    for name, cfg in configs.items():
        out[name] = {}
        for fam in families:
            rows = []
            for seed in seeds:
                for i, m in enumerate(family_motions(fam, cfg, np.random.default_rng([seed, 11, FAMILIES.index(fam)]), n_episodes)):
                    ep = run_episode(cfg, m, _episode_rng(seed, fam, i), mode=KALMAN)
                    rows.append((float(np.mean(np.abs(ep.f_n))), float(np.max(np.abs(ep.f_n))), float(np.mean(ep.guard_mode >= 2)),
                                 seed, i))
            r = np.array([row[:3] for row in rows])
            out[name][fam] = {"mean_abs_force_n": float(r[:, 0].mean()), "over_10_n": int(np.sum(r[:, 1] > 10.0)),
                              "n_episodes": len(rows), "peak_force_n": float(r[:, 1].max()),
                              "fallback_mean": float(r[:, 2].mean()),
                              "breaks": [(seed, i, round(peak, 2)) for _, peak, _, seed, i in rows if peak > 10.0]}
    return out


def _figure(path: Path, rows: dict, title: str = "worst fast-operation screening episode") -> None:
    from phri.intent.experiments.report import _finish, _pyplot
    plt = _pyplot()
    fig, ax = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    first = rows[next(iter(rows))]
    ep0 = first["episode"]
    k = int(round(first["peak_time_s"] * ep0.rate_hz))
    sl = slice(max(k - 500, 0), k + 300)
    t = ep0.time_s[sl]
    ax[0].plot(t, ep0.v_intended_m_per_s[sl], "k", lw=2, label="intended")
    ax[1].plot(t, first["inertia"][sl], "k:", label="handle inertia m_handle x'' (third pass)")
    ax[1].plot(t, first["given"][sl], "k--", lw=0.8, label="given back by the 1 Hz compensation")
    for (name, r), c in zip(rows.items(), ("tab:red", "tab:blue")):
        ep = r["episode"]
        ax[0].plot(t, ep.v_m_per_s[sl], color=c, label=f"robot, {name}")
        ax[1].plot(t, ep.f_n[sl], color=c, label=f"force on the hand, {name} (peak {r['peak_force_n']:+.1f} N)")
    ax[1].axhspan(-10, 10, color="g", alpha=0.08, label="fragile item holds (|f| < 10 N)")
    ax[0].set_ylabel("velocity (m/s)")
    ax[1].set_ylabel("force (N)")
    ax[1].set_xlabel("time (s)")
    ax[0].set_title(f"{title}: handle {first['handle_mass_kg']:.2f} kg, robot "
                    f"{first['robot_acceleration_m_per_s2']:.0f} m/s^2 at the peak (intended "
                    f"{first['intended_acceleration_m_per_s2']:.0f})", fontsize=9)
    _finish(fig, ax, path, "upper left")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=SCREEN_SEED_BASE + 3)
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="PNG of the episode (the recommended method and the 10 Hz alternative)")
    p.add_argument("--screen", action="store_true", help="also run every alternative on the screening seeds")
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--scored", action="store_true", help="with --variant: also run those variants on the evaluation's "
                   "scored fast-operation episodes (seeds 0..--seeds-1; for information, never to choose)")
    p.add_argument("--variant", action="append", choices=VARIANT_NAMES, default=None,
                   help="decompose under these variants of phri.intent.control.recommended instead (as the screening "
                        "builds them; passivity-controller is the recommended method), e.g. a scored episode's break")
    a = p.parse_args(argv)
    base = IntentConfig()
    if a.variant:
        realistic = dc.replace(base, population="realistic")
        label = lambda v: "recommended (passivity-controller)" if v == "passivity-controller" else v
        rows = {label(v): decompose(variant_config(first_recommended_config(realistic), v), "fast operation", a.seed, a.episode)
                for v in a.variant}
    else:
        shown = ("third pass (measured acceleration, 1 Hz)", "commanded acceleration, 10 Hz, limb mass less the handle")
        rows = {name: decompose(alternative_config(base, name), "fast operation", a.seed, a.episode) for name in shown}
    skip = ("episode", "inertia", "given")
    result = {"seed": a.seed, "episode": a.episode, "decomposition": {n: {k: v for k, v in r.items() if k not in skip}
                                                                      for n, r in rows.items()}}
    if a.screen:
        result["screen"] = screen(base, ALTERNATIVES, [SCREEN_SEED_BASE + i for i in range(a.seeds)])
    if a.scored and a.variant:
        realistic = dc.replace(base, population="realistic")
        result["scored"] = screen_configs({v: variant_config(first_recommended_config(realistic), v) for v in a.variant},
                                          range(a.seeds))
    print(json.dumps(result, indent=1))
    if a.out is not None:
        _figure(a.out, rows, f"fast operation, seed {a.seed}, episode {a.episode}" if a.variant else
                "worst fast-operation screening episode")


if __name__ == "__main__":
    main()
