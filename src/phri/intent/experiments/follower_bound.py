"""The bound on ">= 50 % below the best fixed admittance": a robot that follows the intention exactly (issue 19, eleventh pass).

An oracle robot knows the person's intended motion and drives the handle along it, infinitely stiffly, whatever the
person does (:func:`~phri.intent.plant.person.contact_on_path`); it needs no estimate, has no lag and never falls
back. Measured on the evaluation's own scored people, sensors and motions (the slide's families and the 2-D arm),
beside the best fixed admittance (the evaluation's retuning on its tuning seeds, or a fixed ``--peer``) and the
recommended method, as the evaluation scores them (:func:`~phri.intent.experiments.evaluation.evaluate_methods`,
:func:`~phri.intent.experiments.evaluation.evaluate_arm`). The oracles (:data:`FOLLOWERS`):

* ``exact follower`` (the robot carries the handle's inertia itself): the contact force with the handle on the
  intention;
* ``exact follower, the hand carries the handle``: that plus ``m_handle x''`` of the intention (what a robot that
  zeroes the force beyond its sensor leaves the hand: :func:`phri.intent.experiments.ceilings.fragile_bounds`);
* ``exact follower, offset as the method``: the handle on the intention shifted in time by the recommended method's own
  position offset in that episode (:func:`position_offset_s`: the least-squares ``tau`` of ``x - x_hd = tau x_hd'``;
  positive = the robot runs ahead), so the part of the method's force that a pure lead or lag explains;
* ``the intention with the peer's compliance``: a robot that knows the intention and renders the best fixed
  admittance's apparent inertia and damping (``M_d + m_handle``, ``C_d``) for the handle's deviation from it, with an
  ideal force sensor and no loop delay (:func:`compliant_on_intention`): what knowing the intention gives a robot
  that also yields to what the intention does not explain (the tremor), as the peer does.

Each under :data:`CONDITIONS`: the sensor as drawn, with no drift and white noise (the ninth pass's
:func:`~phri.intent.experiments.ceilings.sensor_config`), with no noise at all, or with no handle beyond it; the same
people with their tremor or without it; every other draw unchanged (:data:`CHANGES`). The oracles read no sensor: a
condition changes them only through the people and the handle.

``python -m phri.intent.experiments.follower_bound [--seeds 8] [--json] [--figure PNG] [--peer M_D C_D]
[--condition C ...] [--family F ...] [--no-arm]`` (the scored seeds ``0..n-1``; the peer retuned on the tuning
seeds as the evaluation does, or fixed).

Examples
--------
>>> CONDITIONS[1], FOLLOWERS[0]
('drift 0, coloured noise white', 'exact follower')
>>> change_vs({0: 1.0, 1: 3.0}, {0: 2.0, 1: 2.0})            # mean over seeds against the peer's; worst seed
(0.0, 0.5)
"""

from __future__ import annotations

import dataclasses as dc

import numba
import numpy as np

from phri.errors import PhriInputError
from phri.intent.config import IntentConfig
from phri.intent.control.recommended import RECOMMENDED, recommended_config
from phri.intent.experiments.arm_experiment import _arm_people, run_arm_episode
from phri.intent.experiments.closed_loop import ADMITTANCE, KALMAN, draw_episode, run_episode
from phri.intent.experiments.evaluation import (ARM_FAMILY, FAMILIES, TUNED, TUNING_SEED_BASE, Method, _episode_rng,
                                                _per_seed, arm_episode_rng, arm_motions, evaluate_arm, evaluate_methods,
                                                plain_admittance, retune_admittance, seed_motions)
from phri.intent.experiments.oracle_cli import oracle_parser, peer_of, print_progress, report
from phri.intent.plant.person import contact_on_path, realistic_force

__all__ = ["CHANGES", "CONDITIONS", "FOLLOWERS", "TARGET", "change_vs", "compliant_on_intention", "condition_config",
           "episode_followers", "follower_bound",
           "figure", "main", "position_offset_s", "summary_lines"]

#: the conditions, each a list of the changes of :data:`CHANGES` (", "-joined) to the people and the sensor, every draw kept
CONDITIONS = ("as drawn", "drift 0, coloured noise white", "no tremor", "no tremor, drift 0, coloured noise white",
              "no tremor, no sensor noise")
#: what each change sets: the sensor's drift and noise colour (:func:`~phri.intent.experiments.ceilings.sensor_config`),
#: the people's tremor (``RealisticDraw.tremor_scale``), the sensor's white and coloured noise and its drift
#: (``SensorDraw.noise_scale``, ``drift_scale``; the encoder's quantisation stays), the handle beyond the sensor
#: (``SensorDraw.handle_scale``; not a default condition: without the handle's mass on the soft contact the 1 kg filter's
#: loop rings, docs/intent.md, "Eleventh pass")
CHANGES = {"drift 0": {"drift_scale": 0.0}, "coloured noise white": {"coloured_white": True},
           "no sensor noise": {"noise_scale": 0.0, "drift_scale": 0.0}, "no handle": {"handle_scale": 0.0},
           "no tremor": {"tremor_scale": 0.0}}
FOLLOWERS = ("exact follower", "exact follower, the hand carries the handle", "exact follower, offset as the method",
             "the intention with the peer's compliance")
#: the target: this much below the best fixed admittance
TARGET = -0.5


def condition_config(config: IntentConfig, condition: str) -> IntentConfig:
    """``config`` under ``condition`` (one of :data:`CONDITIONS`, or any ", "-joined changes of :data:`CHANGES`)."""
    sensor, people = {}, {}
    for change in ([] if condition == "as drawn" else condition.split(", ")):
        if change not in CHANGES:
            raise PhriInputError("condition", condition, f"'as drawn' or changes among {tuple(CHANGES)}")
        for k, v in CHANGES[change].items():
            (people if k == "tremor_scale" else sensor)[k] = v
    return dc.replace(config, realistic=dc.replace(config.realistic, **people),
                      realistic_sensor=dc.replace(config.realistic_sensor, **sensor)) if sensor or people else config


def position_offset_s(x_m: np.ndarray, x_intended_m: np.ndarray, v_intended_m_per_s: np.ndarray) -> float:
    """The time (s) by which the handle ``x_m`` runs ahead of the intention (behind: negative), by least squares of
    the position error on the intended velocity: ``x - x_hd ~ tau x_hd'`` (each (n,)).

    >>> t = np.arange(1000) * 1e-3
    >>> round(1e3 * position_offset_s(np.sin(t + 2e-3), np.sin(t), np.cos(t)), 2)
    2.0
    """
    v = np.asarray(v_intended_m_per_s)
    return float(np.dot(np.asarray(x_m) - x_intended_m, v) / max(float(np.dot(v, v)), 1e-300))


@numba.njit(cache=True)
def compliant_on_intention(tr, mass_kg, damping_ns_per_m):
    """The contact force (N, (n,)) of person ``tr`` on a handle that moves on the intention plus a deviation ``d``
    rendered as ``mass_kg d'' + damping_ns_per_m d' = f`` (an ideal admittance around the intention: exact force,
    no delay), the limb and the handle starting on the intention. ``mass_kg`` to infinity: the exact follower."""
    n = tr.x_hd.shape[0]
    st = np.array([tr.x_hd[0], tr.v_hd[0]])
    hist = np.zeros(max(tr.delay, 1))
    out = np.empty(n)
    d, dv = 0.0, 0.0
    for k in range(n):
        f = realistic_force(k, tr.x_hd[k] + d, tr.v_hd[k] + dv, tr, st, hist)
        dv += tr.dt * (f - damping_ns_per_m * dv) / mass_kg
        d += tr.dt * dv
        out[k] = f
    return out


def episode_followers(trace, handle_mass_kg: float, offset_s: float = 0.0, *,
                      peer: tuple[float, float] = (0.5, 0.0625)) -> dict[str, np.ndarray]:
    """The force on the hand (N, each (n,)) of :data:`FOLLOWERS` for one person ``trace`` on one axis; the offset
    follower's handle ``offset_s`` ahead of the intention (to first order: ``x_hd + tau x_hd'``, ``x_hd' + tau x_hd''``);
    the compliant one renders ``peer`` = ``(M_d kg, C_d N*s/m)`` with the handle's mass added to ``M_d``."""
    exact = contact_on_path(trace, trace.x_hd, trace.v_hd)
    offset = contact_on_path(trace, trace.x_hd + offset_s * trace.v_hd, trace.v_hd + offset_s * trace.a_hd)
    compliant = compliant_on_intention(trace, peer[0] + handle_mass_kg, peer[1])
    return dict(zip(FOLLOWERS, (exact, exact + handle_mass_kg * trace.a_hd, offset, compliant)))


def change_vs(per: dict[int, float], peer: dict[int, float]) -> tuple[float, float]:
    """The change of the seeds' mean against the peer's (a fraction) and the worst seed's own change, as the
    evaluation computes ``change_vs_tuned_admittance`` and ``change_vs_tuned_worst_seed``."""
    mean = float(np.mean(list(per.values()))) / float(np.mean(list(peer.values()))) - 1.0
    return mean, max(per[s] / peer[s] - 1.0 for s in per)


def _method_offsets_s(cfg: IntentConfig, motion, arm: bool, rng: np.random.Generator) -> list[float]:
    """The recommended method's :func:`position_offset_s` in one episode, per axis (0 where it diverges)."""
    rec = recommended_config(cfg)
    try:
        if arm:
            ep = run_arm_episode(rec, motion, rng, kalman=True)
            return [position_offset_s(ep.p_m[:, j], motion.x_m[:, j], motion.v_m_per_s[:, j]) for j in range(2)]
        ep = run_episode(rec, motion, rng, mode=KALMAN)
        return [position_offset_s(ep.x_m, motion.x_m, motion.v_m_per_s)]
    except PhriInputError:
        return [0.0, 0.0]


def _follower_rows(cfg: IntentConfig, seeds, n_episodes: int, family: str, peer: tuple[float, float]) -> dict[str, list[dict]]:
    """Per oracle, one row per scored episode (seed, episode, mean and peak |f|, the method's offset in ms) of
    ``family`` (or the arm)."""
    rows: dict[str, list[dict]] = {f: [] for f in FOLLOWERS}
    dt = 1.0 / cfg.control_rate_hz
    arm = family == ARM_FAMILY
    for seed in seeds:
        motions = arm_motions(cfg, seed, n_episodes) if arm else seed_motions(family, cfg, seed, n_episodes)
        for i, motion in enumerate(motions):
            rng = (lambda: arm_episode_rng(seed, i)) if arm else (lambda: _episode_rng(seed, family, i))
            offsets = _method_offsets_s(cfg, motion, arm, rng())
            if arm:                                  # one person per Cartesian axis; the arm's handle on both
                _, _, reals, _, sensor = _arm_people(cfg, motion, rng(), "realistic", dt)
                axes = [episode_followers(r, sensor.handle_mass_kg, o, peer=peer) for r, o in zip(reals, offsets)]
                forces = {f: np.hypot(axes[0][f], axes[1][f]) for f in FOLLOWERS}
            else:
                _, _, real, sensor, _ = draw_episode(cfg, motion, rng(), "realistic")
                forces = episode_followers(real, sensor.handle_mass_kg, offsets[0], peer=peer)
            for f, force in forces.items():
                rows[f].append({"seed": seed, "episode": i, "mean_abs_force_n": float(np.mean(np.abs(force))),
                                "peak_force_n": float(np.max(np.abs(force))), "offset_ms": 1e3 * float(np.mean(offsets))})
    return rows


def follower_bound(config: IntentConfig, seeds, n_episodes: int = 2, *, families=FAMILIES, arm: bool = True,
                   conditions=CONDITIONS, n_tuning_seeds: int = 2, peer: tuple[float, float] | None = None,
                   progress=lambda s: None) -> dict:
    """Per condition and family: the mean |f| (N) of the best fixed admittance (tuned once, as drawn, on the tuning
    seeds; ``peer``: this fixed ``(M_d, C_d)``), of the recommended method and of each oracle, and each one's change
    against the peer under the same condition (mean, worst seed); with the recommended method's lag, fallback and
    passivity figures."""
    tune = [TUNING_SEED_BASE + i for i in range(n_tuning_seeds)]
    if peer is None:
        tuned, info = retune_admittance(config, tune, progress)
    else:
        tuned, info = plain_admittance(config, *peer), {"mass_kg": peer[0], "damping_ns_per_m": peer[1]}
    out = {"population": config.population, "seeds": list(seeds), "n_episodes": n_episodes,
           "peer": {"mass_kg": info["mass_kg"], "damping_ns_per_m": info["damping_ns_per_m"], "fixed": peer is not None},
           "conditions": {}}
    for cond in conditions:
        cfg = condition_config(config, cond)
        peer_cfg = dc.replace(cfg, admittance=tuned.admittance)
        methods = [Method(TUNED, ADMITTANCE, peer_cfg), Method(RECOMMENDED, KALMAN, recommended_config(cfg))]
        progress(f"condition {cond!r}")
        rows, _ = evaluate_methods(cfg, methods, seeds, n_episodes, families=families, progress=progress, keep=0)
        if arm:
            rows[ARM_FAMILY] = evaluate_arm(cfg, seeds, n_episodes, progress, tuned=peer_cfg, names=(TUNED, RECOMMENDED))
        out["conditions"][cond] = {}
        for fam, r_fam in rows.items():
            followers = _follower_rows(cfg, seeds, n_episodes, fam, (info["mass_kg"], info["damping_ns_per_m"]))
            r_fam = {**r_fam, **followers}
            base = _per_seed(r_fam[TUNED], "mean_abs_force_n")
            entry = {}
            for name, rs in r_fam.items():
                per = _per_seed(rs, "mean_abs_force_n")
                change, worst = change_vs(per, base)
                entry[name] = {"mean_abs_force_n": float(np.mean(list(per.values()))), "change_vs_tuned_admittance": change,
                               "change_vs_tuned_worst_seed": worst, "diverged_episodes": sum(bool(r.get("diverged")) for r in rs),
                               "peak_force_n": max((r.get("peak_force_n", float("inf")) for r in rs), default=float("inf"))}
            rec = [r for r in r_fam[RECOMMENDED] if not r.get("diverged")]
            entry[RECOMMENDED].update({k: float(np.mean([r[k] for r in rec])) for k in
                                       ("lag_ms", "fallback_fraction", "passivity_active_fraction")})
            entry[RECOMMENDED]["position_offset_ms"] = float(np.mean([r["offset_ms"] for r in followers[FOLLOWERS[0]]]))
            out["conditions"][cond][fam] = entry
    return out


_SHORT = {TUNED: "best fixed admittance", RECOMMENDED: "recommended method"}


def summary_lines(result: dict) -> list[str]:
    """Markdown tables (what ``main`` prints without ``--json``): per condition, family and row, mean |f| and the
    change against the best fixed admittance (worst seed)."""
    p = result["peer"]
    lines = [f"peer: admittance {p['mass_kg']} kg, {p['damping_ns_per_m']} N*s/m "
             f"({'fixed' if p['fixed'] else 'retuned on the tuning seeds'})"]
    for cond, fams in result["conditions"].items():
        names = list(next(iter(fams.values())))
        lines += ["", f"{cond}:", "| family | " + " | ".join(_SHORT.get(n, n) for n in names) + " |",
                  "|---|" + "---|" * len(names)]
        for fam, rows in fams.items():
            cells = [f"{r['mean_abs_force_n']:.3f} N" if n == TUNED else
                     f"{r['mean_abs_force_n']:.3f} N, {100 * r['change_vs_tuned_admittance']:+.1f} % "
                     f"({100 * r['change_vs_tuned_worst_seed']:+.1f} %)" for n, r in rows.items()]
            lines.append(f"| {fam} | " + " | ".join(cells) + " |")
    return lines


def figure(path, result: dict) -> None:
    """Per condition, the change against the best fixed admittance of the recommended method and each oracle, per
    family, with the target."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.plots import save_figure

    conds = result["conditions"]
    fig, axes = plt.subplots(1, len(conds), figsize=(3.3 * len(conds), 3.8), sharey=True, squeeze=False)
    for ax, (cond, fams) in zip(axes[0], conds.items()):
        names = [n for n in next(iter(fams.values())) if n != TUNED]
        width = 0.8 / len(names)
        for j, n in enumerate(names):
            ax.bar(np.arange(len(fams)) + j * width, [100 * fams[f][n]["change_vs_tuned_admittance"] for f in fams], width,
                   label=_SHORT.get(n, n))
        ax.axhline(100 * TARGET, color="k", lw=0.8, ls="--")
        ax.axhline(0.0, color="grey", lw=0.6)
        ax.set_xticks(np.arange(len(fams)) + 0.4 - width / 2, [f.replace(ARM_FAMILY, "2-D arm") for f in fams],
                      rotation=30, fontsize=7)
        ax.set_title(cond, fontsize=9)
    axes[0][0].set_ylabel("change vs the best fixed admittance (%)")
    fig.legend(*axes[0][0].get_legend_handles_labels(), loc="lower center", ncol=len(names), fontsize=7)
    p = result["peer"]
    fig.suptitle(f"a robot on the exact intention against the best fixed admittance ({p['mass_kg']} kg, "
                 f"{p['damping_ns_per_m']} N*s/m), {result['population']} population, scored seeds "
                 f"{result['seeds'][0]}-{result['seeds'][-1]}; dashed: the target", fontsize=9)
    fig.tight_layout(rect=(0.0, 0.06, 1.0, 1.0))
    save_figure(fig, path)


def main(argv=None) -> None:
    ap = oracle_parser(__doc__.split("\n\n")[0], "write the bound as a PNG here")
    ap.add_argument("--condition", action="append", default=None, metavar="CONDITION",
                    help=f"measure this condition (repeatable; default every one of {CONDITIONS})")
    ap.add_argument("--family", action="append", default=None, choices=FAMILIES,
                    help="measure this slide family (repeatable; default every one)")
    ap.add_argument("--no-arm", action="store_true", help="leave the 2-D arm out")
    a = ap.parse_args(argv)
    config = dc.replace(IntentConfig(), population="realistic")
    res = follower_bound(config, list(range(a.seeds)), a.episodes, families=tuple(a.family or FAMILIES), arm=not a.no_arm,
                         conditions=tuple(a.condition or CONDITIONS), peer=peer_of(a), progress=print_progress)
    report(a, res, figure, summary_lines)


if __name__ == "__main__":
    main()
