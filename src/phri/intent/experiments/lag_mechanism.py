"""Why an episode lags: replay the person's own limb under parts of the force it felt (issue 19, (b)).

The robot follows the hand; with the force near zero the hand follows its intention, so a lag of the robot
behind the intention is the limb's own lag under the force the hand feels. :func:`decompose_lag` replays the
episode's person (the same compiled :func:`~phri.intent.plant.person.realistic_force`, its reflex and stiffening,
the contact cut) driven by (a) the whole contact force of the episode, (b) only the handle's inertia
``m_handle x''`` (what the hand must push when the controller zeroes the *measured* force) and (c) the rest, and
reports the lag of each limb motion behind the intention (cross-correlation, as the evaluation). In the worst
reaching episode of the second pass (scored seed 6, episode 0) (b) alone gives 12.5 of the 13.4 ms.

``python -m phri.intent.experiments.lag_mechanism --out docs/img/intent_lag_mechanism.png`` prints the table of
``docs/intent.md`` and draws the figure (velocity, force and the replayed lags, the second pass beside the
recommended method).

Examples
--------
>>> "handle inertia only" in LOADS
True
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
from pathlib import Path

import numpy as np

from phri.intent.config import IntentConfig
from phri.intent.control.recommended import RECOMMENDED, SECOND_RECOMMENDED, recommended_config, second_recommended_config
from phri.intent.experiments.closed_loop import KALMAN, draw_episode, run_episode
from phri.intent.experiments.evaluation import FAMILIES, _episode_rng, family_motions
from phri.intent.experiments.matching import estimate_delay_s
from phri.intent.plant.person import realistic_force

__all__ = ["LOADS", "decompose_lag", "main"]

LOADS = ("whole contact force", "handle inertia only", "the rest")


def _limb_velocity(real, load_n: np.ndarray) -> np.ndarray:
    """The limb's velocity (n,) when the hand feels ``load_n`` (n,) instead of its contact (the same person)."""
    z = np.zeros_like(load_n)
    alone = real._replace(contact_k=z, contact_c=z, tremor=np.ascontiguousarray(real.tremor - load_n))
    st, hist = np.array([float(real.x_hd[0]), 0.0]), np.zeros(max(int(real.delay), 1))
    v = np.empty_like(load_n)
    for k in range(load_n.shape[0]):
        realistic_force(k, 0.0, 0.0, alone, st, hist)
        v[k] = st[1]
    return v


def decompose_lag(config: IntentConfig, family: str, seed: int, episode: int) -> dict:
    """One realistic episode under ``config`` (mode KALMAN): the lags (ms) of the robot and of the limb replayed
    under each of :data:`LOADS`, the person's handle mass and mean limb stiffness, and the episode's signals."""
    config = dc.replace(config, population="realistic")
    motion = family_motions(family, config, np.random.default_rng([seed, 11, FAMILIES.index(family)]), episode + 1)[episode]
    _, _, real, sensor, _ = draw_episode(config, motion, _episode_rng(seed, family, episode), "realistic")
    ep = run_episode(config, motion, _episode_rng(seed, family, episode), mode=KALMAN)
    rate = ep.rate_hz
    carried = sensor.handle_mass_kg * np.gradient(ep.v_m_per_s, 1.0 / rate)
    lag = lambda v: 1e3 * estimate_delay_s(ep.v_intended_m_per_s, v, rate, 0.5)       # noqa: E731
    loads = dict(zip(LOADS, (ep.f_n, carried, ep.f_n - carried)))
    return {"robot_lag_ms": lag(ep.v_m_per_s), "limb_lag_ms": {k: lag(_limb_velocity(real, f)) for k, f in loads.items()},
            "handle_mass_kg": float(sensor.handle_mass_kg), "limb_stiffness_n_per_m": float(np.mean(real.stiffness)),
            "mean_abs_force_n": float(np.mean(np.abs(ep.f_n))), "episode": ep, "carried_n": carried}


def _figure(path: Path, rows: dict, t0_s: float, t1_s: float) -> None:
    from phri.intent.experiments.report import _finish, _pyplot
    plt = _pyplot()
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for (name, r), c in zip(rows.items(), ("tab:red", "tab:blue")):
        ep = r["episode"]
        sl = slice(int(t0_s * ep.rate_hz), int(t1_s * ep.rate_hz))
        t = ep.time_s[sl]
        if c == "tab:red":
            ax[0].plot(t, ep.v_intended_m_per_s[sl], "k", lw=2, label="intended")
            ax[1].plot(t, r["carried_n"][sl], "k:", label="handle inertia m_handle x'' (second pass)")
        ax[0].plot(t, ep.v_m_per_s[sl], color=c, label=f"robot, {name} (lag {r['robot_lag_ms']:.1f} ms)")
        ax[1].plot(t, ep.f_n[sl], color=c, label=f"force on the hand, {name}")
        ax[2].plot(t, ep.f_measured_n[sl], color=c, lw=0.8, label=f"measured force, {name}")
    ax[0].set_ylabel("velocity (m/s)")
    ax[1].set_ylabel("force (N)")
    ax[2].set_ylabel("sensor (N)")
    ax[2].set_xlabel("time (s)")
    r = rows[next(iter(rows))]
    ax[0].set_title(f"worst reaching episode: handle {r['handle_mass_kg']:.2f} kg beyond the sensor, limb "
                    f"{r['limb_stiffness_n_per_m']:.0f} N/m; limb replayed under the handle's inertia alone: "
                    f"{r['limb_lag_ms']['handle inertia only']:.1f} ms", fontsize=9)
    _finish(fig, ax, path, "upper right")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--family", default="reaching", choices=FAMILIES)
    p.add_argument("--seed", type=int, default=6)
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="PNG of the episode (both methods)")
    a = p.parse_args(argv)
    base = IntentConfig()
    rows = {name: decompose_lag(cfg, a.family, a.seed, a.episode)
            for name, cfg in (("second pass", second_recommended_config(base)), ("recommended", recommended_config(base)))}
    print(json.dumps({"family": a.family, "seed": a.seed, "episode": a.episode,
                      "methods": {SECOND_RECOMMENDED: {k: v for k, v in rows["second pass"].items() if k not in ("episode", "carried_n")},
                                  RECOMMENDED: {k: v for k, v in rows["recommended"].items() if k not in ("episode", "carried_n")}}},
                     indent=1))
    if a.out is not None:
        _figure(a.out, rows, 2.0, 6.0)


if __name__ == "__main__":
    main()
