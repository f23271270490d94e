"""Record the closed loop's outputs on fixed episodes that pass through every branch of the guard, or compare a
run with a recorded one exactly: the check behind a refactoring of :mod:`phri.intent.control.guard` that must
leave its outputs bit-identical.

``python -m phri.intent.experiments.guard_record record OUT.npz`` before the change, then (with the numba
caches cleared: a kernel that inlines the guard does not recompile on its own)
``python -m phri.intent.experiments.guard_record compare OUT.npz`` after it; it prints ``IDENTICAL`` or the
arrays that differ and exits 1. The episodes: both populations; today's filter and every recommended pass's
guard and three screened variants on a random smooth motion (engaged, safe mode, mass steps); fast operation;
the loop beyond the filter (10 ms actuator lag + 5 ms delay) on three screening seeds, where every guard latches
(the heavy window, the ramp, the light loop's checks); a release with the grip switch, with the force-only
detector and with an untared offset (the hold); and the 2-D arm. About a minute.

Examples
--------
>>> sorted(GUARDS)[:3]
['fallback-kind', 'fifth', 'first']
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import sys

import numpy as np

from phri.intent.config import IntentConfig
from phri.intent.control.recommended import (fifth_recommended_config, first_recommended_config, fourth_recommended_config,
                                             recommended_config, variant_config)
from phri.intent.experiments.arm_experiment import run_arm_episode
from phri.intent.experiments.closed_loop import KALMAN, run_episode
from phri.intent.experiments.evaluation import family_motions
from phri.intent.experiments.motions import random_smooth, random_smooth_2d
from phri.intent.experiments.safety import with_scenario
from phri.intent.experiments.tuning import SCREEN_SEED_BASE

__all__ = ["GUARDS", "compare", "record"]

#: the guards recorded: name -> the config made from a population's base config
GUARDS = {"today": lambda c: c, "first": first_recommended_config, "fourth": fourth_recommended_config,
          "fifth": fifth_recommended_config, "recommended": recommended_config,
          "oscillation": lambda c: variant_config(first_recommended_config(c), "oscillation"),
          "handle-tare": lambda c: variant_config(first_recommended_config(c), "handle-tare"),
          "fallback-kind": lambda c: variant_config(first_recommended_config(c), "fallback-kind")}
_FIELDS = ("f_n", "x_m", "v_m_per_s", "guard_mode", "tank_j", "passivity_active")


def record() -> dict[str, np.ndarray]:
    """``{episode/field: array}`` of every recorded episode."""
    out = {}

    def put(name, ep):
        for k in _FIELDS:
            if getattr(ep, k, None) is not None:
                out[f"{name}/{k}"] = np.asarray(getattr(ep, k))

    for pop in ("realistic", "nominal"):
        base = dc.replace(IntentConfig(), population=pop)
        cfgs = {name: make(base) for name, make in GUARDS.items()}
        m = random_smooth(6.0, np.random.default_rng(3), rms_speed_m_per_s=0.2, peak_speed_m_per_s=0.4)
        for name, c in cfgs.items():
            put(f"{pop}/smooth/{name}", run_episode(c, m, np.random.default_rng(4), mode=KALMAN))
        fm = family_motions("fast operation", base, np.random.default_rng([1, 11, 2]), 1)[0]
        put(f"{pop}/fast/recommended", run_episode(cfgs["recommended"], fm, np.random.default_rng(5), mode=KALMAN))
        for seed in range(SCREEN_SEED_BASE, SCREEN_SEED_BASE + 3):
            lm = random_smooth(4.0, np.random.default_rng([seed, 43]), rms_speed_m_per_s=0.2, peak_speed_m_per_s=0.4)
            for name, c in cfgs.items():
                put(f"{pop}/latch{seed}/{name}", run_episode(with_scenario(c, actuator_time_constant_s=0.01, force_delay_s=0.005),
                                                             lm, np.random.default_rng([seed, 44, 0]), mode=KALMAN))
        rm = random_smooth(8.0, np.random.default_rng([0, 41]), rms_speed_m_per_s=0.2, peak_speed_m_per_s=0.4)
        rec = cfgs["recommended"]
        for name, c in (("grip", with_scenario(rec, grip_switch=True, release_s=3.0)),
                        ("dwell", dc.replace(with_scenario(rec, release_s=3.0), guard=dc.replace(rec.guard, dwell_s=0.05))),
                        ("offset", with_scenario(rec, release_s=3.0, force_offset_n=0.5, grip_switch=True))):
            put(f"{pop}/release/{name}", run_episode(c, rm, np.random.default_rng([0, 42]), mode=KALMAN))
        arm = rec.arm
        am = random_smooth_2d(6.0, np.random.default_rng([2, 12]), centre_m=arm.centre_m, rms_speed_m_per_s=0.2,
                              amplitude_m=arm.amplitude_m, rate_hz=base.control_rate_hz, peak_speed_m_per_s=0.4)
        for name in ("recommended", "fifth", "today"):
            put(f"{pop}/arm/{name}", run_arm_episode(cfgs[name], am, np.random.default_rng([2, 99, 7000]), kalman=True))
    return out


def compare(recorded: dict[str, np.ndarray], now: dict[str, np.ndarray]) -> list[str]:
    """The names whose arrays differ (NaN equal to NaN), or that one side lacks."""
    names = sorted(set(recorded) | set(now))
    return [k for k in names if k not in recorded or k not in now or not np.array_equal(recorded[k], now[k], equal_nan=True)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("action", choices=("record", "compare"))
    p.add_argument("path")
    a = p.parse_args(argv)
    now = record()
    if a.action == "record":
        from phri._atomic import atomic_path
        with atomic_path(a.path, overwrite=True) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **now)
        print(f"recorded {len(now)} arrays")
        return 0
    with np.load(a.path) as f:
        recorded = {k: f[k] for k in f.files}
    bad = compare(recorded, now)
    print(f"compared {len(recorded)} arrays: " + ("IDENTICAL" if not bad else f"{len(bad)} differ: {', '.join(bad[:10])}"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
