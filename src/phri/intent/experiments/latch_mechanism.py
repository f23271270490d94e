"""Where the latched light fallback's peak comes from (issue 19, sixth pass): one loop the filter cannot hold.

:func:`latch_episode` runs one episode of a safety scenario (``loop beyond the filter``: 10 ms actuator lag + 5 ms
force delay; or ``force delay``: +3 ms, a 30 Hz force filter, 5x noise) under each named variant of
:func:`~phri.intent.control.recommended.variant_config` and returns its force, velocity and guard mode, the time the
guard latched and the peak force after it. ``python -m phri.intent.experiments.latch_mechanism --out
docs/img/intent_latch_mechanism.png`` finds the screening episode with the highest peak after the latch under the
fifth pass's method and draws it, the variants beside it.

Examples
--------
>>> sorted(SCENARIOS)
['force delay', 'loop beyond the filter']
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json

import numpy as np

from phri.intent.config import IntentConfig
from phri.intent.control.guard import LATCHED
from phri.intent.control.recommended import first_recommended_config, variant_config
from phri.intent.experiments.closed_loop import KALMAN, run_episode
from phri.intent.experiments.evaluation import family_motions
from phri.intent.experiments.tuning import SCREEN_SEED_BASE

__all__ = ["SCENARIOS", "latch_episode", "main"]

#: the safety scenarios' changes (as :mod:`phri.intent.experiments.safety`)
SCENARIOS = {"loop beyond the filter": ({"actuator_time_constant_s": 0.01, "force_delay_s": 0.005}, {}),
             "force delay": ({"force_delay_s": 0.003}, {"force_cutoff_hz": 30.0, "force_noise_factor": 5.0})}


def _config(scenario: str, variant: str, population: str = "realistic") -> IntentConfig:
    base = dc.replace(IntentConfig(), population=population)
    scen, sens = SCENARIOS[scenario]
    if sens:
        base = dc.replace(base, sensor=dc.replace(base.sensor, force_cutoff_hz=sens["force_cutoff_hz"],
                                                  force_noise_n=sens["force_noise_factor"] * base.sensor.force_noise_n))
    base = dc.replace(base, scenario=dc.replace(base.scenario, **scen))
    return variant_config(first_recommended_config(base), variant)


def latch_episode(scenario: str, variant: str, seed: int, population: str = "realistic") -> dict:
    """The safety scenario's episode (random smooth, as :func:`~phri.intent.experiments.safety.divergence`) of
    ``seed`` under ``variant``: signals, the latch time (s, nan if it never latches) and the peaks before and after."""
    cfg = _config(scenario, variant, population)
    m = family_motions("random smooth", cfg, np.random.default_rng([seed, 43]), 1)[0]
    ep = run_episode(cfg, m, np.random.default_rng([seed, 44, 0]), mode=KALMAN)
    f = np.abs(ep.f_n)
    hit = np.flatnonzero(ep.guard_mode == LATCHED)
    k = int(hit[0]) if hit.size else f.size
    return {"t": ep.time_s, "f": ep.f_n, "v": ep.v_m_per_s, "mode": ep.guard_mode,
            "latch_s": float(ep.time_s[k]) if hit.size else float("nan"),
            "peak_before_n": float(f[:k].max()) if k else 0.0, "peak_after_n": float(f[k:].max()) if hit.size else 0.0,
            "mean_n": float(f.mean())}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", choices=sorted(SCENARIOS), default="loop beyond the filter")
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--variants", nargs="+", default=["latch-kind", "safe-medium", "latch-ramp"])
    p.add_argument("--population", choices=("realistic", "nominal"), default="realistic")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    runs = {v: [latch_episode(a.scenario, v, SCREEN_SEED_BASE + i, a.population) for i in range(a.seeds)] for v in a.variants}
    table = {v: [{k: r[k] for k in ("latch_s", "peak_before_n", "peak_after_n", "mean_n")} for r in rs] for v, rs in runs.items()}
    print(json.dumps({"scenario": a.scenario, "population": a.population, "seeds": [SCREEN_SEED_BASE + i for i in range(a.seeds)], "episodes": table}, indent=1))
    if a.out:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from phri._atomic import atomic_path
        first = a.variants[0]
        i = int(np.argmax([r["peak_after_n"] for r in runs[first]]))
        t0 = runs[first][i]["latch_s"]
        t0 = 0.0 if np.isnan(t0) else t0
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for v in a.variants:
            r = runs[v][i]
            sl = (r["t"] >= t0 - 0.5) & (r["t"] <= t0 + 1.5)
            axes[0].plot(r["t"][sl] - t0, r["f"][sl], lw=0.8, label=f"{v} (peak after latch {r['peak_after_n']:.0f} N)")
            axes[1].plot(r["t"][sl] - t0, r["v"][sl], lw=0.8, label=v)
            axes[2].plot(r["t"][sl] - t0, r["mode"][sl], lw=0.8, label=v)
        axes[0].set_ylabel("force on the hand (N)")
        axes[1].set_ylabel("robot velocity (m/s)")
        axes[2].set_ylabel("guard mode (0 engaged, 2 safe, 3 latched)")
        axes[2].set_xlabel(f"time since the fifth pass's latch (s), seed {SCREEN_SEED_BASE + i}")
        axes[0].set_title(f"{a.scenario} ({a.population} population): the latched fallback's first second")
        axes[0].legend(fontsize=7)
        fig.tight_layout()
        with atomic_path(a.out, overwrite=True) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        plt.close(fig)


if __name__ == "__main__":
    main()
