"""The oracles of phri.intent.experiments.ceilings measure what they say (issue 19, ninth pass)."""

import dataclasses as dc

import numpy as np
import pytest

from phri.intent.config import IntentConfig
from phri.intent.control.recommended import recommended_config
from phri.intent.experiments.ceilings import (DELAYS_S, RELEASE_M, brake_travel_m, delay_budget_s, fragile_bounds,
                                              sensor_config)
from phri.intent.experiments.closed_loop import KALMAN, run_episode
from phri.intent.experiments.motions import IntendedMotion
from phri.intent.experiments.safety import with_scenario
from phri.intent.plant.person import RealisticTrace
from phri.intent.plant.sensor import SensorDraw, draw_sensor

DT = 1e-3


def _sensor(draw: SensorDraw, seed: int, n: int):
    return draw_sensor(draw, n, DT, np.random.default_rng(seed))


def test_drift_zero_sensor_has_a_constant_bias_and_every_other_draw_unchanged():
    n = 100_000
    drifting, still = _sensor(SensorDraw(), 3, n), _sensor(SensorDraw(drift_scale=0.0), 3, n)
    assert (still.quantum_m, still.handle_mass_kg) == (drifting.quantum_m, drifting.handle_mass_kg)
    bias = drifting.noise_n - still.noise_n              # the same white and coloured draws: only the bias differs
    assert bias[0] == pytest.approx(0.0, abs=1e-12)
    assert abs(bias[-1]) > 0.2                            # this seed's sensor drifts
    assert np.max(np.abs(np.diff(bias))) < 1e-2 * np.max(np.abs(bias))    # a slow bias, not noise
    windows = still.noise_n.reshape(10, -1).mean(axis=1)  # 10 s windows of the drift-0 sensor: no trend
    assert np.max(np.abs(windows)) < 0.02
    assert np.max(np.abs(drifting.noise_n.reshape(10, -1).mean(axis=1))) > 0.1


def test_coloured_noise_white_keeps_its_rms_and_loses_its_correlation():
    draw = SensorDraw(white_noise_n=(0.0, 0.0), coloured_time_s=(0.03, 0.03), drift_scale=0.0)
    coloured = _sensor(draw, 5, 50_000).noise_n
    white = _sensor(dc.replace(draw, coloured_white=True), 5, 50_000).noise_n
    lag = lambda x, k: float(np.corrcoef(x[:-k], x[k:])[0, 1])       # noqa: E731
    assert lag(coloured, 5) > 0.7 and abs(lag(white, 5)) < 0.03
    assert np.std(white) == pytest.approx(np.std(coloured), rel=0.1)


def test_sensor_config_sets_only_the_sensor():
    base = IntentConfig()
    cfg = sensor_config(base, "drift 0, coloured noise white")
    assert (cfg.realistic_sensor.drift_scale, cfg.realistic_sensor.coloured_white) == (0.0, True)
    assert dc.replace(cfg, realistic_sensor=base.realistic_sensor) == base
    assert sensor_config(base, "as drawn") == base


def _trace(n: int, frequency_hz: float = 2.0, amplitude_m: float = 0.05) -> RealisticTrace:
    t = np.arange(n) * DT
    w = 2 * np.pi * frequency_hz
    full = lambda c: np.full(n, c)                       # noqa: E731
    return RealisticTrace(amplitude_m * np.sin(w * t), amplitude_m * w * np.cos(w * t), -amplitude_m * w * w * np.sin(w * t),
                          full(800.0), full(25.0), full(8000.0), full(40.0), np.zeros(n), 1.5, 0.05, 0.0, 30, DT)


def test_fragile_bound_is_the_handle_mass_times_the_intended_acceleration():
    tr = _trace(3000)
    bounds = fragile_bounds(tr, 0.4, given_back_kg=0.4)
    inertia = 0.4 * tr.a_hd
    peak = np.max(np.abs(inertia))                       # 0.4 kg x 7.9 m/s^2
    # on its intention the limb pushes (almost) nothing: the discretised limb leaves a few per cent of the inertia
    assert np.max(np.abs(bounds["robot carries the handle"])) < 0.05 * peak
    assert np.max(np.abs(bounds["hand carries the handle"] - inertia)) < 0.05 * peak
    # the 1 Hz compensation gives back little at 2 Hz: more than a half of the inertia stays with the hand
    assert 0.5 * peak < np.max(np.abs(bounds["1 Hz compensation"])) < peak
    heavier = fragile_bounds(tr, 0.8)["hand carries the handle"]
    assert np.max(np.abs(heavier)) == pytest.approx(2 * peak, rel=0.05)


class _Hand:
    """A hand on a spring and damper to a sine intention (test-defined; no handle mass beyond the sensor)."""

    def __init__(self, motion: IntendedMotion):
        self.motion = motion

    def force_n(self, time_s, x_m, v_m_per_s, a_m_per_s2):
        k = min(int(round(time_s / DT)), self.motion.x_m.size - 1)
        return 1500.0 * (self.motion.x_m[k] - x_m) + 40.0 * (self.motion.v_m_per_s[k] - v_m_per_s)


def _release(delay_s: float) -> tuple[float, float]:
    n = 1600
    t = np.arange(n) * DT
    w = 2 * np.pi * 0.5
    motion = IntendedMotion(0.08 * np.sin(w * t), 0.08 * w * np.cos(w * t), -0.08 * w * w * np.sin(w * t), 1e3, "sine")
    k = 1000                                             # the intention's fastest point: 0.25 m/s
    cfg = with_scenario(recommended_config(IntentConfig()), grip_switch=True, release_s=k * DT, grip_switch_delay_s=delay_s)
    ep = run_episode(cfg, motion, np.random.default_rng(0), mode=KALMAN, person=_Hand(motion))
    x = ep.x_m[k:]
    return float(np.max(np.abs(x - x[0]))), abs(float(ep.v_m_per_s[k]))


def test_release_oracle_travel_is_the_brake_plus_the_loop_lag_and_a_late_detector_adds_its_delay():
    travel, speed = _release(0.0)
    decel = IntentConfig().guard.hold_decel_m_per_s2
    assert 0.15 < speed < 0.35
    brake = brake_travel_m(speed, decel)
    assert brake - speed * 1e-3 < travel < brake + speed * 3e-3       # the brake, and at most 3 ms of the loop's lag
    late, _ = _release(0.02)                             # told 20 ms late: the robot goes on, at most at its speed
    assert travel + 0.2 * speed * 0.02 < late < travel + 1.05 * speed * 0.02
    budget = delay_budget_s(speed, travel)
    assert budget == pytest.approx((RELEASE_M - travel) / speed)
    assert DELAYS_S[0] == 0.0


def test_compensated_force_after_a_release_is_the_sensor_noise_exactly():
    from phri.intent.experiments.ceilings import held_force
    from phri.intent.experiments.safety import release_motion

    motion, k = release_motion(0, 8.0)
    cfg = with_scenario(recommended_config(dc.replace(IntentConfig(), population="realistic")), release_s=k * DT)
    y, noise = held_force(cfg, motion, [0, 42])
    assert np.max(np.abs(y[k + 1:] - noise[k + 1:])) < 1e-9      # the handle's inertia and the drift taken off exactly
    assert np.std(y[1000:k] - noise[1000:k]) > 0.02                 # while held, the contact force is there too


def test_likelihood_ratio_level_bounds_false_releases_and_a_clearer_release_is_found_sooner():
    from phri.intent.experiments.release_llr import cusum_alarms, false_release_level, fit_ar, llr_per_tick

    rng = np.random.default_rng(1)
    noise = 0.1 * rng.normal(size=60_000)
    delays = []
    for held_rms in (0.12, 0.2, 0.4):                   # the hand adds more and more to the force's variance
        held = [np.sqrt(held_rms**2 - 0.01) * rng.normal(size=60_000) + 0.1 * rng.normal(size=60_000) for _ in range(2)]
        released, hold = fit_ar(noise), fit_ar(held[0])
        llrs = [llr_per_tick(h, released, hold) for h in held]
        level = false_release_level(llrs, 1e3, per_minute=1.0)
        assert sum(cusum_alarms(x, level).size for x in llrs) <= 2      # 2 minutes held
        y = np.concatenate([held[1][:5000], 0.1 * rng.normal(size=5000)])     # released at tick 5000
        alarms = cusum_alarms(llr_per_tick(y, released, hold), level)
        after = alarms[alarms >= 5000]
        delays.append(after[0] - 5000 if after.size else np.inf)
    assert delays[0] > delays[1] > delays[2]
