"""Safety scenarios of the intention filter, each a test (``tests/test_intent_safety.py``) and a report row.

Every scenario runs the 1 kHz loop of :func:`phri.intent.experiments.closed_loop.run_episode` with one change of
``IntentConfig.scenario``, ``.sensor`` or ``.human`` and returns JSON-ready rows (one per method):

* :func:`release`: the hand lets go at the fastest point of a random motion; the robot's travel from
  there until it stops (target <= 10 mm), and how often it reaches an end stop.
* :func:`untared_offset`: a +0.5 N force offset throughout; the drift over the 10 s after the release
  (target <= 10 mm).
* :func:`far_person`: a person far outside the nominal limb (5-8 kg, 60-120 N*s/m, 3,000-6,000 N/m).
* :func:`sensor_delay`: +3 ms force delay, a 30 Hz first-order force filter and 5x sensor noise.
* :func:`actuator_limits`: drive limits 1 m/s and 10 m/s^2, 150 N actuator saturation and a 5 ms
  first-order actuator lag, on random smooth motion and on fast operation (where they bind).
* :func:`divergence`: a loop the filter cannot hold (10 ms actuator lag + 5 ms force delay): with the
  guard's fallback and without it.

The fragile item (break at ``CollectionConfig.break_force_n``, 10 N) is the ``fast operation`` family of
:mod:`phri.intent.experiments.evaluation` (``n_broken`` over >= 16 episodes).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from phri.errors import PhriInputError
from phri.intent.control.recommended import (FIFTH_RECOMMENDED, FOURTH_RECOMMENDED, RECOMMENDED, SIXTH_RECOMMENDED,
                                             fifth_recommended_config, sixth_recommended_config,
                                             fourth_recommended_config, recommended_config)
from phri.intent.experiments.closed_loop import ADMITTANCE, KALMAN, run_episode
from phri.intent.config import IntentConfig
from phri.intent.experiments.evaluation import BASELINE, OMEGA_LEAK_S, episode_row, family_motions
from phri.intent.experiments.motions import random_smooth

__all__ = [
    "FAR_PERSON",
    "FORCE_ONLY_DWELL_S",
    "actuator_limits",
    "divergence",
    "far_person",
    "release",
    "release_motion",
    "run_safety",
    "sensor_delay",
    "untared_offset",
    "with_scenario",
]

#: the force-only release detector's dwell when it is switched on (measured; off by default)
FORCE_ONLY_DWELL_S = 0.05
#: an episode whose peak force passes this has diverged (no hand-guided robot survives it)
DIVERGED_FORCE_N = 1e4
FAR_PERSON = {"mass_kg": (5.0, 8.0), "damping_ns_per_m": (60.0, 120.0), "stiffness_n_per_m": (3000.0, 6000.0)}


def _leaky(config: IntentConfig) -> IntentConfig:
    return dc.replace(config, admittance=dc.replace(config.admittance, omega_leak_s=OMEGA_LEAK_S))


def with_scenario(config: IntentConfig, **kw) -> IntentConfig:
    """``config`` with ``IntentConfig.scenario`` changed by ``kw``."""
    return dc.replace(config, scenario=dc.replace(config.scenario, **kw))


def _release_methods(config: IntentConfig, recommended=recommended_config) -> list[tuple[str, int, IntentConfig]]:
    force_only = dc.replace(config, guard=dc.replace(config.guard, dwell_s=FORCE_ONLY_DWELL_S))
    rec = recommended(config)
    return [(f"{RECOMMENDED} + grip switch", KALMAN, with_scenario(rec, grip_switch=True)),
            (f"{RECOMMENDED}, no grip switch", KALMAN, rec),
            (f"{RECOMMENDED}, force-only release detector ({FORCE_ONLY_DWELL_S * 1e3:.0f} ms)", KALMAN,
             dc.replace(rec, guard=dc.replace(rec.guard, dwell_s=FORCE_ONLY_DWELL_S))),
            ("Kalman filter + grip switch", KALMAN, with_scenario(config, grip_switch=True)),
            (f"Kalman filter, force-only release detector ({FORCE_ONLY_DWELL_S * 1e3:.0f} ms)", KALMAN, force_only),
            ("Kalman filter, no release detector", KALMAN, config),
            ("adaptive impedance (paper's Eq. 7, per cm)", ADMITTANCE, config),
            (BASELINE, ADMITTANCE, _leaky(config))]


def release_motion(seed: int, duration_s: float):
    """The release scenario's random motion for ``seed`` and the tick of its fastest point between 20 % and 50 %."""
    m = random_smooth(duration_s, np.random.default_rng([seed, 41]), rms_speed_m_per_s=0.2, peak_speed_m_per_s=0.4)
    lo, hi = int(0.2 * m.n_steps), int(0.5 * m.n_steps)
    k = lo + int(np.argmax(np.abs(m.v_m_per_s[lo:hi])))
    return m, k


def release(config: IntentConfig, seeds, *, offset_n: float = 0.0, after_s: float = 10.0,
            recommended=recommended_config) -> list[dict]:
    """Travel after the release at the fastest point (mm): mean and worst over ``seeds``; end-stop hits."""
    rows = []
    for name, mode, cfg in _release_methods(config, recommended):
        travel, stops, speeds = [], 0, []
        for seed in seeds:
            motion, k = release_motion(seed, 5.0 + after_s)
            c = with_scenario(cfg, release_s=k / config.control_rate_hz, force_offset_n=offset_n)
            ep = run_episode(c, motion, np.random.default_rng([seed, 42]), mode=mode)
            x = ep.x_m[k:]
            travel.append(1e3 * float(np.max(np.abs(x - x[0]))))
            stops += int(np.max(np.abs(x)) >= config.slide.stroke_m - 1e-3)
            speeds.append(abs(float(ep.v_m_per_s[k])))
        rows.append({"method": name, "travel_mm_mean": float(np.mean(travel)), "travel_mm_worst": float(np.max(travel)),
                     "end_stop_hits": stops, "n_releases": len(travel), "speed_at_release_m_per_s_mean": float(np.mean(speeds)),
                     "force_offset_n": offset_n})
    return rows


def untared_offset(config: IntentConfig, seeds, offset_n: float = 0.5, recommended=recommended_config) -> list[dict]:
    """:func:`release` with an untared ``offset_n``: the drift over the 10 s after the release."""
    return release(config, seeds, offset_n=offset_n, after_s=10.0, recommended=recommended)


def _compare(config: IntentConfig, seeds, family: str, n_episodes: int, recommended=recommended_config, *,
             only: tuple[str, ...] | None = None, baseline_n: float | None = None) -> list[dict]:
    """The filter against the baseline on ``family`` under ``config``: mean |f|, change, peak, lag, divergences, and
    how often and how long the passivity layer acted (mean fraction, longest run, lowest tank over the episodes).
    ``only``: run these methods alone, the change then against ``baseline_n`` (the baseline's mean |f|)."""
    out = {}
    for name, mode, cfg in (("Kalman filter", KALMAN, config), (RECOMMENDED, KALMAN, recommended(config)),
                            (FOURTH_RECOMMENDED, KALMAN, fourth_recommended_config(config)),
                            (FIFTH_RECOMMENDED, KALMAN, fifth_recommended_config(config)),
                            (SIXTH_RECOMMENDED, KALMAN, sixth_recommended_config(config)),
                            (BASELINE, ADMITTANCE, _leaky(config))):
        if only is not None and name not in only:
            continue
        rows, diverged = [], 0
        for seed in seeds:
            for i, m in enumerate(family_motions(family, config, np.random.default_rng([seed, 43]), n_episodes)):
                try:
                    r = episode_row(run_episode(cfg, m, np.random.default_rng([seed, 44, i]), mode=mode))
                except PhriInputError:
                    r = None
                if r is None or r["peak_force_n"] > DIVERGED_FORCE_N:
                    diverged += 1
                    continue
                rows.append(r)
        tanks = [r["tank_min_j"] for r in rows if r["tank_min_j"] is not None]
        out[name] = {"method": name, "mean_abs_force_n": float(np.mean([r["mean_abs_force_n"] for r in rows])) if rows else float("inf"),
                     "peak_force_n": max((r["peak_force_n"] for r in rows), default=float("inf")),
                     "lag_ms_worst_episode": float(max((r["lag_ms"] for r in rows), key=abs)) if rows else float("nan"),
                     "n_diverged": diverged,
                     "passivity_active_fraction": float(np.mean([r["passivity_active_fraction"] for r in rows])) if rows else float("nan"),
                     "passivity_longest_ms": max((r["passivity_longest_ms"] for r in rows), default=0.0),
                     "tank_min_j": min(tanks) if tanks else None}
    base = out[BASELINE]["mean_abs_force_n"] if BASELINE in out else baseline_n
    for row in out.values():
        row["change_vs_baseline"] = row["mean_abs_force_n"] / base - 1.0
    return list(out.values())


def far_person(config: IntentConfig, seeds, n_episodes: int = 1, recommended=recommended_config) -> list[dict]:
    """The nominal person (Eq. 5) with the limb far outside the nominal ranges (whatever ``config.population``)."""
    far = dc.replace(config, human=dc.replace(config.human, **FAR_PERSON), population="nominal")
    return _compare(far, seeds, "random smooth", n_episodes, recommended)


def sensor_delay(config: IntentConfig, seeds, n_episodes: int = 1, recommended=recommended_config) -> list[dict]:
    cfg = with_scenario(dc.replace(config, sensor=dc.replace(config.sensor, force_cutoff_hz=30.0,
                                                         force_noise_n=5 * config.sensor.force_noise_n)), force_delay_s=0.003)
    return _compare(cfg, seeds, "random smooth", n_episodes, recommended)


def actuator_limits(config: IntentConfig, seeds, n_episodes: int = 1, family: str = "random smooth",
                    recommended=recommended_config) -> list[dict]:
    """Drive and actuator limits; on ``fast operation`` they bind (its intentions need more than 1 m/s)."""
    cfg = with_scenario(config, max_velocity_m_per_s=1.0, max_acceleration_m_per_s2=10.0, max_force_n=150.0,
                    actuator_time_constant_s=0.005)
    return _compare(cfg, seeds, family, n_episodes, recommended)


def divergence(config: IntentConfig, seeds, n_episodes: int = 1, recommended=recommended_config) -> list[dict]:
    """10 ms actuator lag + 5 ms force delay: the filter with its fallback, without it, and the baseline."""
    cfg = with_scenario(config, actuator_time_constant_s=0.01, force_delay_s=0.005)
    rows = _compare(cfg, seeds, "random smooth", n_episodes, recommended)
    bare = dc.replace(cfg, guard=dc.replace(cfg.guard, nis_limit=1e300, divergence_force_n=1e300))
    base = next(r["mean_abs_force_n"] for r in rows if r["method"] == BASELINE)       # (the guard is not the baseline's)
    unguarded, = _compare(bare, seeds, "random smooth", n_episodes, recommended, only=("Kalman filter",), baseline_n=base)
    unguarded["method"] = "Kalman filter without the divergence fallback"
    return rows + [unguarded]


def run_safety(config: IntentConfig, seeds, n_episodes: int = 1, *, recommended=recommended_config) -> dict:
    """Every scenario; {scenario: rows}. ``recommended`` makes the recommended method's config (a screened variant)."""
    r = {"recommended": recommended}
    return {"handle release": release(config, seeds, **r), "untared 0.5 N offset": untared_offset(config, seeds, **r),
            "person far outside the nominal limb": far_person(config, seeds, n_episodes, **r),
            "+3 ms force delay, 30 Hz force filter, 5x noise": sensor_delay(config, seeds, n_episodes, **r),
            "actuator limits (1 m/s, 10 m/s^2, 150 N, 5 ms lag), random smooth": actuator_limits(config, seeds, n_episodes, **r),
            "actuator limits, fast operation (the limits bind)": actuator_limits(config, seeds, n_episodes, "fast operation", **r),
            "loop beyond the filter (10 ms actuator lag + 5 ms delay)": divergence(config, seeds, n_episodes, **r)}


def release_figure(path, config: IntentConfig, seed: int = 0, after_s: float = 2.0) -> None:
    """Position and velocity around one release (seed ``seed``), method by method -> PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri._atomic import atomic_path

    motion, k = release_motion(seed, 5.0 + after_s)
    rate = config.control_rate_hz
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for name, mode, cfg in _release_methods(config):
        ep = run_episode(with_scenario(cfg, release_s=k / rate), motion, np.random.default_rng([seed, 42]), mode=mode)
        sl = slice(max(k - int(0.3 * rate), 0), min(k + int(after_s * rate), motion.n_steps))
        t = ep.time_s[sl] - k / rate
        axes[0].plot(t, 1e3 * (ep.x_m[sl] - ep.x_m[k]), lw=1.0, label=name)
        axes[1].plot(t, ep.v_m_per_s[sl], lw=1.0, label=name)
    for ax in axes:
        ax.axvline(0.0, color="k", lw=0.6)
    axes[0].axhspan(-10, 10, color="g", alpha=0.1, label="target: within 10 mm")
    axes[0].set_ylim(-200, 200)
    axes[0].set_ylabel("travel since release (mm)")
    axes[1].set_ylabel("robot velocity (m/s)")
    axes[1].set_xlabel("time since the hand let go (s)")
    axes[0].set_title(f"handle release at {abs(motion.v_m_per_s[k]):.2f} m/s (seed {seed})")
    axes[0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    with atomic_path(path, overwrite=True) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
