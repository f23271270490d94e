"""What the filter's innovations say before a divergence (issue 19, thirteenth pass): a measurement, per filter stint.

:class:`InnovationRecorder` is an ``on_tick`` callback of :func:`~phri.intent.experiments.closed_loop.run_episode`
(a person object or a drawn person, the loop run tick by tick): after each tick it reads the guard memory (mode,
the last normalised innovation squared ``g[M_NIS]``, its 50 ms mean, the 20 Hz means of the squared one- and
two-tick force changes, the divergence count and the mass factor). :meth:`InnovationRecorder.stints` then cuts the
episode into the filter's stints (engaged from a (re)start to the next divergence or the episode's end) and gives
per stint:

* ``mass_kg``: the filter's limb mass in that stint (``kf[0]`` times the guard's mass factor);
* ``duration_s``, and whether it ended in a divergence;
* ``nis_median``, ``nis_mean``, ``nis_mean_first_100ms``: the NIS over the stint (dimensionless; 1 where the
  model fits and the noise is as assumed) and over its first 100 ms; ``nis_above_1``: the fraction of its ticks
  with a NIS above 1;
* ``time_above_s``: per level in :data:`NIS_LEVELS`, how long after the stint's start the 50 ms mean NIS first
  passes it (None if never): how early the mismatch shows;
* at the divergence, ``freq_hz``: the frequency of the force's oscillation from the ratio of the squared two- and
  one-tick changes (for a sinusoid at ``f`` sampled at ``dt``, ``D2/D1 = 4 cos^2(pi f dt)``), ``d1_rms_n`` the
  20 Hz RMS of the one-tick change, and ``by_nis`` whether the mean NIS (rather than the force) passed its limit.

It reads the memory only; the loop runs as without it.

Examples
--------
>>> round(oscillation_hz(4.0 * np.cos(np.pi * 40.0 * 1e-3) ** 2, 1.0, 1e-3), 6)
40.0
"""

from __future__ import annotations

import numpy as np

from phri.intent.control import guard as gd

__all__ = ["InnovationRecorder", "NIS_LEVELS", "SCENARIOS", "oscillation_hz", "print_stints", "record"]

#: the 50 ms mean NIS levels whose first passing time each stint reports (the guard's limit is ``nis_limit``, 50)
NIS_LEVELS = (3.0, 10.0, 25.0)


#: the safety scenarios of :mod:`~phri.intent.experiments.safety` where the filter is retried: their ``with_scenario``
#: settings and the sensor's (the drive limits, the loop beyond the filter, the +3 ms force delay with 5x noise)
SCENARIOS = {"actuator limits": ({"max_velocity_m_per_s": 1.0, "max_acceleration_m_per_s2": 10.0, "max_force_n": 150.0,
                                  "actuator_time_constant_s": 0.005}, {}),
             "loop beyond the filter": ({"actuator_time_constant_s": 0.01, "force_delay_s": 0.005}, {}),
             "force delay": ({"force_delay_s": 0.003}, {"force_cutoff_hz": 30.0, "force_noise_scale": 5.0})}


def oscillation_hz(d2_sq: float, d1_sq: float, dt_s: float) -> float:
    """The frequency (Hz) of a sinusoid whose squared two-tick change is ``d2_sq`` times ... one-tick ``d1_sq``."""
    r = np.sqrt(max(d2_sq, 0.0) / d1_sq) / 2.0 if d1_sq > 0.0 else 1.0
    return float(np.arccos(min(r, 1.0)) / (np.pi * dt_s))


class InnovationRecorder:
    """``on_tick(k, state)``: per tick the guard's mode, NIS, mean NIS, force-change means, divergences, mass factor.
    ``mass_kg``: the filter's limb mass before any divergence (``config.kalman.limb.mass_kg``); ``guard_args``:
    :func:`~phri.intent.control.guard.guard_args` of the episode's ``config.guard``."""

    def __init__(self, n_steps: int, dt_s: float, mass_kg: float, guard_args: np.ndarray):
        self.dt_s, self.mass_kg, self.ga = dt_s, mass_kg, guard_args
        self.mode = np.zeros(n_steps, dtype=np.int8)
        self.nis, self.nis_mean = np.zeros(n_steps), np.zeros(n_steps)
        self.d1, self.d2 = np.zeros(n_steps), np.zeros(n_steps)
        self.divergences, self.log_mass = np.zeros(n_steps), np.zeros(n_steps)

    def __call__(self, k: int, state) -> None:
        g = state.g
        self.mode[k] = int(g[gd.M_MODE])
        self.nis[k], self.nis_mean[k] = g[gd.M_NIS], g[gd.M_NIS_MEAN]
        self.d1[k], self.d2[k] = g[gd.M_D1_SQ], g[gd.M_D2_SQ]
        self.divergences[k], self.log_mass[k] = g[gd.M_DIVERGENCES], g[gd.M_LOG_MASS]

    def stints(self) -> list[dict]:
        """Per filter stint the figures of the module docstring."""
        engaged = self.mode == gd.ENGAGED
        n, out, k = engaged.size, [], 0
        while k < n:
            if not engaged[k]:
                k += 1
                continue
            j = k
            while j < n and engaged[j]:
                j += 1
            # tick j (if any) is the divergence tick (or a hold): its memory holds the state at the divergence
            ended = j < n and self.divergences[j] > self.divergences[k]
            nis = self.nis[k:j]
            nm = self.nis_mean[k:j]
            first = {}
            for lev in NIS_LEVELS:
                hit = np.flatnonzero(nm > lev)
                first[lev] = float(hit[0] * self.dt_s) if hit.size else None
            row = {"start_s": k * self.dt_s, "duration_s": (j - k) * self.dt_s, "diverged": bool(ended),
                   "mass_kg": self.mass_kg * float(np.exp(self.log_mass[k])),
                   "nis_median": float(np.median(nis)), "nis_mean": float(np.mean(nis)),
                   "nis_mean_first_100ms": float(np.mean(nis[:100])), "nis_above_1": float(np.mean(nis > 1.0)),
                   "time_above_s": first}
            if ended:
                # the force-change means at the divergence tick (the guard's own, updated before its decision)
                row["freq_hz"] = oscillation_hz(self.d2[j], self.d1[j], self.dt_s)
                row["d1_rms_n"] = float(np.sqrt(self.d1[j]))
                # the mean NIS the guard decided on at tick j (its memory zeroes it at a divergence)
                m = self.nis_mean[j - 1] + self.ga[gd.A_NIS_ALPHA] * (self.nis[j] - self.nis_mean[j - 1])
                row["by_nis"] = bool(m > self.ga[gd.A_NIS_LIMIT])
            out.append(row)
            k = j
        return out


def record(config, motion, rng, person=None) -> list[dict]:
    """The stints (:meth:`InnovationRecorder.stints`) of one episode of phri's filter ``config`` (a guarded
    :data:`~phri.intent.experiments.closed_loop.KALMAN` config) against ``person`` (or one drawn from the config's
    population), plus the episode's mean |f| (N) in each row."""
    from phri.intent.experiments.closed_loop import KALMAN, run_episode

    dt = 1.0 / config.control_rate_hz
    rec = InnovationRecorder(motion.n_steps, dt, config.kalman.limb.mass_kg, gd.guard_args(config.guard, dt))
    ep = run_episode(config, motion, rng, mode=KALMAN, person=person, on_tick=rec)
    rows = rec.stints()
    for r in rows:
        r["episode_mean_abs_force_n"] = float(np.mean(np.abs(ep.f_n)))
    return rows


def print_stints(title: str, episodes: list[tuple[str, list[dict]]]) -> None:
    """A markdown table of the stints of each ``(label, stints)`` episode."""
    print(f"\n{title}\n| episode | stint | mass (kg) | start (s) | duration (s) | NIS median, mean | NIS > 1 | NIS first 100 ms | "
          "50 ms NIS first > " + " / ".join(f"{lev:g}" for lev in NIS_LEVELS) + " (s) | diverged: Hz, D1 RMS (N), by NIS |\n"
          "|---|---|---|---|---|---|---|---|---|---|")
    for label, rows in episodes:
        for i, r in enumerate(rows):
            above = " / ".join("-" if r["time_above_s"][lev] is None else f"{r['time_above_s'][lev]:.3f}" for lev in NIS_LEVELS)
            div = f"{r['freq_hz']:.0f} Hz, {r['d1_rms_n']:.2f} N, {'NIS' if r['by_nis'] else 'force'}" if r["diverged"] else "no"
            print(f"| {label} | {i + 1} | {r['mass_kg']:.3g} | {r['start_s']:.3f} | {r['duration_s']:.3f} | "
                  f"{r['nis_median']:.2f}, {r['nis_mean']:.2f} | {100 * r['nis_above_1']:.0f} % | "
                  f"{r['nis_mean_first_100ms']:.2f} | {above} | {div} |")


def stint_figure(path, groups: dict) -> None:
    """The mean NIS of each stint by its number (1: the first try at 1 kg, 2: the retry, 3: the third try), one
    column of points per group (``{name: [(label, stints), ...]}``, as :func:`main`'s ``--json`` writes it); filled
    where the stint ended in a divergence, open where it held -> PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.plots import save_figure

    fig, axes = plt.subplots(1, 3, figsize=(10, 3.8), sharey=True)
    names = list(groups)
    for i, ax in enumerate(axes):
        for j, name in enumerate(names):
            pts = [(r["nis_mean"], r["diverged"]) for _, rows in groups[name] if len(rows) > i for r in rows[i:i + 1]]
            jitter = np.linspace(-0.25, 0.25, len(pts)) if len(pts) > 1 else np.zeros(len(pts))
            for (y, div), dx in zip(pts, jitter):
                c = plt.get_cmap("tab20")(j % 20)
                ax.scatter(j + dx, max(y, 1e-3), s=14, color=c, facecolors=c if div else "none")
        ax.axhline(5.0, color="k", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=7)
        ax.set_title(("first try (1 kg)", "retry (half the mass; the heavy person: twice)", "third try")[i], fontsize=9)
    axes[0].set_ylabel("mean NIS over the stint")
    fig.tight_layout()
    save_figure(fig, path, dpi=90)


def main(argv=None) -> None:
    """The realistic population's families on the screening seeds (:mod:`~phri.intent.experiments.tuning`)."""
    import argparse
    import dataclasses as dc
    import json

    from phri.intent.config import IntentConfig
    from phri.intent.control.recommended import first_recommended_config, variant_config
    from phri.intent.experiments.evaluation import FAMILIES, family_motions
    from phri.intent.experiments.safety import with_scenario
    from phri.intent.experiments.tuning import SCREEN_SEED_BASE, episode_inputs

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--variant", default="passivity-controller")
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--first-seed", type=int, default=0, help="screening seed offset")
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--test-s", type=float, default=20.0)
    p.add_argument("--families", nargs="+", default=["fast operation", "far person"], choices=(*FAMILIES, "far person"))
    p.add_argument("--scenario", choices=sorted(SCENARIOS), default="",
                   help="instead of the families' own episodes: this safety scenario on each family (its motions and seeds)")
    p.add_argument("--only-diverging", action="store_true", help="print only the episodes with a divergence")
    p.add_argument("--json", default="", help="also write every stint here")
    p.add_argument("--figure", default="", help="instead: draw the stints of the --from JSON files (this module's "
                   "--json, or intent_people.py --innovations --json) into this PNG")
    p.add_argument("--from", dest="sources", nargs="*", default=[], metavar="NAME=FILE",
                   help="with --figure: a group name and a JSON file, each group of that file drawn as NAME: group")
    a = p.parse_args(argv)
    if a.figure:
        groups = {}
        for item in a.sources:
            label, _, path = item.partition("=")
            with open(path) as fh:
                for fam, eps in json.load(fh).items():
                    groups[f"{label}: {fam}" if label else fam] = eps
        stint_figure(a.figure, groups)
        return
    base = IntentConfig()
    base = dc.replace(base, population="realistic", collection=dc.replace(base.collection, test_s=a.test_s))
    cfg = variant_config(first_recommended_config(base), a.variant)
    out = {}
    for fam in a.families:
        eps = []
        for seed in range(SCREEN_SEED_BASE + a.first_seed, SCREEN_SEED_BASE + a.first_seed + a.seeds):
            if a.scenario:                      # as phri.intent.experiments.safety runs its scenarios
                scen, sens = SCENARIOS[a.scenario]
                c = cfg
                if sens:
                    c = dc.replace(c, sensor=dc.replace(c.sensor, force_cutoff_hz=sens["force_cutoff_hz"],
                                                        force_noise_n=sens["force_noise_scale"] * c.sensor.force_noise_n))
                c = with_scenario(c, **scen)
                motions, rngs = family_motions(fam, c, np.random.default_rng([seed, 43]), a.episodes), [[seed, 44, i] for i in range(a.episodes)]
            else:
                c, motions, rngs = episode_inputs(cfg, fam, seed, a.episodes)
            for i, (m, r) in enumerate(zip(motions, rngs)):
                eps.append((f"{fam} {seed}/{i}", record(c, m, np.random.default_rng(r))))
        out[fam] = eps
        shown = [e for e in eps if any(r["diverged"] for r in e[1])] if a.only_diverging else eps
        print_stints(f"{fam}{', ' + a.scenario if a.scenario else ''}, variant {a.variant}, {len(eps)} episodes ({len(shown)} shown)", shown)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
