"""Screen an estimator variant on the *tuning* seeds only (never the scored seeds ``0..n-1``).

``python -m phri.intent.experiments.tuning --variant NAME --seeds 24`` runs the named variant of the recommended
estimator (:data:`VARIANTS`) on the tuning seeds ``TUNING_SEED_BASE + 100 + i`` (an extra block beside the
evaluation's own tuning seeds ``TUNING_SEED_BASE + i``, so that the evaluation's tuned peers are not reused),
in the families that showed the misses, on the realistic population, and prints per family the mean |f|, the
worst episode's mean |f|, the guard's fallback fraction (mean, worst episode), the passivity layer's active
fraction, the peak force, the episodes above the fragile item's 10 N and the worst episode's lag. ``--safety`` prints the safety scenarios instead, the variant as the recommended method.
Each alternative in ``docs/intent.md``
was measured once with this command; the choice was made on these figures alone.

Examples
--------
>>> "mass-step-short" in VARIANTS, SCREEN_SEED_BASE
(True, 10100)
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json

import numpy as np

from phri.intent.config import IntentConfig
from phri.intent.control.recommended import VARIANT_NAMES, first_recommended_config, variant_config
from phri.intent.experiments.closed_loop import KALMAN, run_episode
from phri.intent.experiments.evaluation import FAMILIES, TUNING_SEED_BASE, arm_episode_rng, arm_motions, family_motions
from phri.intent.experiments.matching import estimate_delay_s

__all__ = ["EXTRA_FAMILIES", "SCREEN_SEED_BASE", "VARIANTS", "episode_inputs", "screen"]

#: the screening seeds: SCREEN_SEED_BASE + i, disjoint from the scored seeds and the evaluation's tuning seeds
SCREEN_SEED_BASE = TUNING_SEED_BASE + 100
#: the variants measured (see :func:`phri.intent.control.recommended.variant_config`; "recommended" is the first
#: pass's recommended method, "today" today's filter)
VARIANTS = (*VARIANT_NAMES, "today")


#: families beyond :data:`~phri.intent.experiments.evaluation.FAMILIES`: the arm (``evaluate_arm``'s motions and
#: people) and the heavy rigid person of ``safety.far_person`` (random smooth, one episode per seed)
EXTRA_FAMILIES = ("2-D arm", "far person")


def episode_inputs(cfg: IntentConfig, fam: str, seed: int, n_episodes: int):
    """``(config, motions, rng seeds)`` of the slide's episodes of ``fam`` (not the arm) for ``seed``, as screened."""
    if fam == "far person":
        from phri.intent.experiments.safety import FAR_PERSON
        cfg = dc.replace(cfg, human=dc.replace(cfg.human, **FAR_PERSON), population="nominal")
        return cfg, family_motions("random smooth", cfg, np.random.default_rng([seed, 43]), n_episodes), [[seed, 44, i] for i in range(n_episodes)]
    motions = family_motions(fam, cfg, np.random.default_rng([seed, 11, FAMILIES.index(fam)]), n_episodes)
    return cfg, motions, [[seed, FAMILIES.index(fam), 7000 + i] for i in range(n_episodes)]


def _episodes(cfg: IntentConfig, fam: str, seed: int, n_episodes: int):
    """``(episode, |f| (n,), safe mode (n,), lag (ms))`` of each episode of ``fam`` for ``seed``."""
    if fam == "2-D arm":
        from phri.intent.experiments.arm_experiment import run_arm_episode
        for i, m in enumerate(arm_motions(cfg, seed, n_episodes)):
            ep = run_arm_episode(cfg, m, arm_episode_rng(seed, i), kalman=True)
            rate = 1.0 / (ep.time_s[1] - ep.time_s[0])
            lag = np.mean([estimate_delay_s(ep.v_intended_m_per_s[:, j], ep.v_m_per_s[:, j], rate, 0.5) for j in range(2)])
            yield ep, np.linalg.norm(ep.f_n, axis=1), np.any(ep.guard_mode >= 2, axis=1), 1e3 * float(lag)
        return
    cfg, motions, rngs = episode_inputs(cfg, fam, seed, n_episodes)
    for m, r in zip(motions, rngs):
        ep = run_episode(cfg, m, np.random.default_rng(r), mode=KALMAN)
        yield ep, np.abs(ep.f_n), ep.guard_mode >= 2, 1e3 * estimate_delay_s(ep.v_intended_m_per_s, ep.v_m_per_s, ep.rate_hz, 0.5)


def screen(variant: str, seeds, families=("fast operation", "back-and-forth"), n_episodes: int = 2,
           test_s: float = 20.0, population: str = "realistic") -> dict:
    """Per family (:data:`~phri.intent.experiments.evaluation.FAMILIES` or :data:`EXTRA_FAMILIES`): the figures
    of ``variant`` over ``seeds`` x ``n_episodes`` episodes of ``test_s``."""
    base = IntentConfig()
    base = dc.replace(base, population=population, collection=dc.replace(base.collection, test_s=test_s))
    cfg = base if variant == "today" else variant_config(first_recommended_config(base), variant)
    out = {}
    for fam in families:
        rows = []
        for seed in seeds:
            for i, (ep, f, safe, lag) in enumerate(_episodes(cfg, fam, seed, n_episodes)):
                rows.append({"seed": seed, "episode": i, "mean_f": float(np.mean(f)), "peak_f": float(np.max(f)),
                             "fallback": float(np.mean(safe)), "passivity": float(np.mean(ep.passivity_active)),
                             "lag_ms": lag})
        worst = max(rows, key=lambda r: r["mean_f"])
        out[fam] = {"mean_abs_force_n": float(np.mean([r["mean_f"] for r in rows])),
                    "worst_episode": worst,
                    "fallback_mean": float(np.mean([r["fallback"] for r in rows])),
                    "fallback_worst": max(r["fallback"] for r in rows),
                    "passivity_mean": float(np.mean([r["passivity"] for r in rows])),
                    "peak_force_n": max(r["peak_f"] for r in rows),
                    "over_10_n": sum(r["peak_f"] > 10.0 for r in rows), "n_episodes": len(rows),
                    "lag_ms_worst_episode": max((r["lag_ms"] for r in rows), key=abs),
                    "episodes_falling_back": [(r["seed"], r["episode"]) for r in rows if r["fallback"] > 0.0]}
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--variant", choices=VARIANTS, default="recommended")
    p.add_argument("--seeds", type=int, default=24)
    p.add_argument("--seed-base", type=int, default=SCREEN_SEED_BASE,
                   help=f"the first screening seed (default {SCREEN_SEED_BASE}; a fresh block for a candidate made after "
                        "seeing the default block; must lie at or above it: never the scored or the evaluation's tuning seeds)")
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--test-s", type=float, default=20.0)
    p.add_argument("--population", choices=("realistic", "nominal"), default="realistic")
    p.add_argument("--safety", action="store_true", help="instead: the safety scenarios (phri.intent.experiments.safety) "
                   "with the variant as the recommended method, on the screening seeds (realistic population)")
    p.add_argument("--families", nargs="+", default=["fast operation", "back-and-forth"], choices=(*FAMILIES, *EXTRA_FAMILIES))
    a = p.parse_args(argv)
    if a.seed_base < SCREEN_SEED_BASE:
        p.error(f"--seed-base: got {a.seed_base}, expected {SCREEN_SEED_BASE} or more (below are the scored and the "
                "evaluation's tuning seeds)")
    seeds = [a.seed_base + i for i in range(a.seeds)]
    if a.safety:
        from phri.intent.experiments.safety import run_safety
        base = dc.replace(IntentConfig(), population=a.population)
        base = dc.replace(base, collection=dc.replace(base.collection, test_s=a.test_s))
        res = run_safety(base, seeds, 1, recommended=lambda c: c if a.variant == "today" else
                         variant_config(first_recommended_config(c), a.variant))
        print(json.dumps({"variant": a.variant, "population": a.population, "safety": res}, indent=1))
        return
    res = screen(a.variant, seeds, tuple(a.families), a.episodes, a.test_s,
                 a.population)
    print(json.dumps({"variant": a.variant, "population": a.population, "seeds": seeds, "families": res}, indent=1))


if __name__ == "__main__":
    main()
