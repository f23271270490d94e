"""The handle beyond the force sensor: its mass identified unheld, and its inertia taken off the hand."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.intent.config import IntentConfig
from phri.intent.control.handle import _low_pass, identify_handle_mass
from phri.intent.control.recommended import recommended_config, second_recommended_config
from phri.intent.experiments.closed_loop import KALMAN, draw_episode, run_episode
from phri.intent.experiments.matching import estimate_delay_s
from phri.intent.experiments.motions import reaching
from phri.intent.plant.sensor import SensorDraw, draw_sensor, unheld_excitation


def test_the_handle_mass_is_identified_from_what_the_robot_measures():
    rng = np.random.default_rng(3)
    for _ in range(10):                 # realistic sensors: white + coloured noise, drift, a 0.1-1 um encoder
        sensor = draw_sensor(SensorDraw(), 5000, 1e-3, rng)
        f, x = unheld_excitation(sensor, 1e-3)
        assert identify_handle_mass(f, x, 1e-3) == pytest.approx(sensor.handle_mass_kg, abs=0.02)
    nothing = draw_sensor(dc.replace(SensorDraw(), handle_mass_kg=(0.0, 0.0)), 5000, 1e-3, rng)
    assert identify_handle_mass(*unheld_excitation(nothing, 1e-3), 1e-3) < 0.02      # no handle: (about) nothing


@pytest.mark.parametrize("f, x", [(np.zeros(5), np.zeros(5)), (np.zeros(20), np.zeros(21)), (np.full(20, np.nan), np.zeros(20))])
def test_bad_identification_input_is_one_error_naming_the_signals(f, x):
    with pytest.raises(PhriInputError, match="f_n/x_m"):
        identify_handle_mass(f, x, 1e-3)


def _episodes(cfg, n=4):
    cfg = dc.replace(cfg, population="realistic")
    out = []
    for i in range(n):              # screening-style seeds, not the scored 0..7
        motion = reaching(8.0, np.random.default_rng([10200, i]), amplitude_m=0.25)
        handle = draw_episode(cfg, motion, np.random.default_rng([10200, 1, i]), "realistic")[3].handle_mass_kg
        out.append((run_episode(cfg, motion, np.random.default_rng([10200, 1, i]), mode=KALMAN), handle))
    return out


def test_the_hand_no_longer_carries_the_handle_and_follows_with_less_lag():
    base = IntentConfig()
    before, after = _episodes(second_recommended_config(base)), _episodes(recommended_config(base))
    lp = lambda s: _low_pass(s, 1.0 - np.exp(-2 * np.pi * 2.0 * 1e-3))      # the reaches' band, below 2 Hz
    ratios = []
    for (b, m_h), (a, _) in zip(before, after):
        # the hand's force regressed on the handle's acceleration: about the handle's mass when the measured
        # force is zeroed (the hand accelerates the handle), less once the filter reads the hand's force
        carried_b = np.polyfit(lp(np.gradient(b.v_m_per_s, 1e-3)), lp(b.f_n), 1)[0]
        carried_a = np.polyfit(lp(np.gradient(a.v_m_per_s, 1e-3)), lp(a.f_n), 1)[0]
        assert carried_b == pytest.approx(m_h, rel=0.25)
        ratios.append(carried_a / carried_b)
    assert max(ratios) < 0.9 and np.mean(ratios) < 0.75
    lag = lambda eps: np.mean([estimate_delay_s(e.v_intended_m_per_s, e.v_m_per_s, 1000.0, 0.5) for e, _ in eps])
    assert lag(after) < lag(before) - 1e-3
    force = lambda eps: np.mean([np.mean(np.abs(e.f_n)) for e, _ in eps])
    assert force(after) < force(before)



def test_the_coloured_noise_state_is_the_three_state_filter_when_it_has_no_noise_to_carry():
    from phri.intent.config import KalmanConfig
    from phri.intent.control.kalman import filter_step, initial_covariance, kalman_args

    rng = np.random.default_rng(4)
    k3 = kalman_args(KalmanConfig())
    k4 = kalman_args(KalmanConfig(), coloured_rms_n=1e-12, coloured_time_s=0.02)    # a noise state with no noise
    s3, P3 = np.zeros(3), initial_covariance(3)
    s4, P4 = np.zeros(4), initial_covariance(4, 0.0)
    for _ in range(500):
        f, x, v, a = rng.normal(0, 2), rng.normal(0, 0.01), rng.normal(0, 0.1), rng.normal(0, 1)
        nis3 = filter_step(s3, P3, f, x, v, a, 1e-3, k3[0], k3)
        nis4 = filter_step(s4, P4, f, x, v, a, 1e-3, k4[0], k4)
        assert nis4 == pytest.approx(nis3, rel=1e-6)
    np.testing.assert_allclose(s4[:3], s3, rtol=1e-6, atol=1e-12)
    assert abs(s4[3]) < 1e-9


def test_the_running_tare_keeps_a_drifting_sensor_bias_from_moving_the_robot():
    from phri.intent.config import GuardConfig, KalmanConfig
    from phri.intent.control.guard import guard_args, guarded_estimate
    from phri.intent.control.kalman import initial_covariance, kalman_args

    kf = kalman_args(KalmanConfig())
    drift = np.linspace(0.0, 1.0, 10000)            # 0 -> 1 N over 10 s on a still handle, nobody pushing
    end = {}
    for tare_s in (0.0, 1.0):
        ga = guard_args(GuardConfig(dwell_s=0.0, running_tare_s=tare_s))
        s, P, g = np.zeros(3), initial_covariance(), np.zeros(9)
        for f in drift:
            x_d, _, _ = guarded_estimate(s, P, g, f, 0.0, 0.0, 0.0, 1.0, 1e-3, kf, ga)
        end[tare_s] = x_d
    assert end[0.0] == pytest.approx(1.0 / 800.0, rel=0.1)     # the bias read as a push: G = 800 N/m, 1.25 mm
    assert abs(end[1.0]) < 0.15 * end[0.0]                    # the tare follows it: about slope x 1 s / G


def test_the_robot_lags_as_the_replayed_limb_and_the_handle_inertia_carries_it():
    """lag_mechanism: the person's limb replayed under the force it felt lags as the robot did (the robot follows
    the hand); under the second pass most of that lag comes from the handle's inertia, none from the rest."""
    from phri.intent.experiments.lag_mechanism import decompose_lag

    base = IntentConfig()
    base = dc.replace(base, collection=dc.replace(base.collection, test_s=8.0))
    for seed in (10201, 10202):
        r = decompose_lag(second_recommended_config(base), "reaching", seed, 0)
        limb = r["limb_lag_ms"]
        assert limb["whole contact force"] == pytest.approx(r["robot_lag_ms"], abs=1.0)
        assert limb["handle inertia only"] > 0.75 * limb["whole contact force"] > 2.0
        assert abs(limb["the rest"]) < 0.5


def test_the_handle_in_the_filter_model_is_the_hand_force_with_the_mass_moved_to_the_intention():
    """``kalman.filter_step`` with a handle in its row reads ``f + m_h x''`` with the intention's mass ``M - m_h``:
    the same step as the three-state filter given that force and that mass (the robot's side unchanged)."""
    from phri.intent.config import KalmanConfig
    from phri.intent.control.kalman import filter_step, kalman_args

    plain, held = kalman_args(KalmanConfig()), kalman_args(KalmanConfig(), handle_mass_kg=0.4)
    assert held.shape == plain.shape and held[9] == 0.4 and plain[9] == 0.0
    rng = np.random.default_rng(5)
    s1, s2 = np.zeros(3), np.zeros(3)
    P1, P2 = np.diag([1e-4, 1e-2, 1.0]), np.diag([1e-4, 1e-2, 1.0])
    for _ in range(500):
        f, x, v, a = rng.normal(0.0, [1.0, 0.01, 0.1, 2.0])
        # the same innovation: f + G x + C v + 1.0 a - (G s0 + C s1 + 0.6 s2) = (f + 0.4 a) + G x + C v + 0.6 a - (...)
        n1 = filter_step(s1, P1, f, x, v, a, 1e-3, 1.0, held)
        n2 = filter_step(s2, P2, f + 0.4 * a, x, v, a, 1e-3, 0.6, plain)
        assert n1 == pytest.approx(n2, rel=1e-9)
    assert np.allclose(s1, s2, rtol=1e-9, atol=1e-15)


def test_the_fragile_items_peak_is_the_handles_inertia_the_1_hz_compensation_does_not_give_back():
    """The worst fast-operation screening episode of the third pass: at the peak force on the hand (above the
    fragile item's 10 N) that force is the handle's inertia less what the 1 Hz compensation gave back, and the robot
    overshoots the intention (the compensation's negative damping at 2-3 Hz)."""
    from phri.intent.experiments.fragile_mechanism import alternative_config, decompose
    from phri.intent.experiments.tuning import SCREEN_SEED_BASE

    cfg = alternative_config(IntentConfig(), "third pass (measured acceleration, 1 Hz)")
    r = decompose(cfg, "fast operation", SCREEN_SEED_BASE + 3, 0)
    assert abs(r["peak_force_n"]) > 10.0
    assert r["peak_force_n"] == pytest.approx(r["handle_inertia_n"] - r["given_back_1hz_n"], abs=1.0)
    assert abs(r["given_back_1hz_n"]) < 0.2 * abs(r["handle_inertia_n"])
    assert r["robot_speed_peak_m_per_s"] > 1.15 * r["intended_speed_peak_m_per_s"]


def _with_handle(cfg, handle_kg):
    """``cfg`` on the realistic population with every drawn handle ``handle_kg`` beyond the sensor."""
    cfg = dc.replace(cfg, population="realistic")
    return dc.replace(cfg, realistic_sensor=dc.replace(cfg.realistic_sensor, handle_mass_kg=(handle_kg, handle_kg)))


def _excess(cfg, **kalman):
    return dc.replace(cfg, kalman=dc.replace(cfg.kalman, handle_keep_kg=0.3, **kalman))


def _run(cfg, motion, seed):
    return run_episode(cfg, motion, np.random.default_rng([10200, 2, seed]), mode=KALMAN)


def test_a_handle_no_heavier_than_the_kept_mass_leaves_the_episode_bit_identical():
    from phri.intent.experiments.motions import fast_random

    cfg = _with_handle(recommended_config(IntentConfig()), 0.25)
    motion = fast_random(4.0, np.random.default_rng([10200, 3]))
    today, kept = _run(cfg, motion, 0), _run(_excess(cfg, handle_excess_soft=True), motion, 0)
    np.testing.assert_array_equal(today.f_n, kept.f_n)
    np.testing.assert_array_equal(today.v_m_per_s, kept.v_m_per_s)


def test_the_handles_excess_over_the_kept_mass_is_taken_off_the_hand_in_phase():
    """A 0.55 kg handle on fast motion: the hand's force regressed on the robot's acceleration in the motion's band
    (below 5 Hz) is the mass the hand carries; giving back the 0.25 kg above the kept 0.3 kg in phase takes most
    of that excess off it, where the 1 Hz compensation alone leaves it (the fourth pass's mechanism)."""
    from phri.intent.experiments.motions import fast_random

    base = _with_handle(recommended_config(IntentConfig()), 0.55)
    lp = lambda s: _low_pass(s, 1.0 - np.exp(-2 * np.pi * 5.0 * 1e-3))
    carried = {}
    for name, cfg in (("today", base), ("excess", _excess(base))):
        masses = []
        for i in range(3):
            ep = _run(cfg, fast_random(6.0, np.random.default_rng([10200, 4, i])), i)
            masses.append(np.polyfit(lp(np.gradient(ep.v_m_per_s, 1e-3)), lp(ep.f_n), 1)[0])
        carried[name] = np.array(masses)
    assert np.all(carried["excess"] < carried["today"] - 0.6 * 0.25)
    assert np.all(carried["excess"] > -0.1)                   # not more than the excess: the hand is not pulled


def test_the_soft_dead_zone_gives_a_term_below_the_noise_back_only_in_proportion():
    from phri.intent.control.handle import soft_dead_zone

    r = 0.3
    c = np.linspace(-3.0, 3.0, 601)
    out = np.array([soft_dead_zone(x, r) for x in c])
    np.testing.assert_allclose(out[np.abs(c) >= r], c[np.abs(c) >= r])                  # whole above the noise
    small = np.abs(c) < r
    np.testing.assert_allclose(out[small], c[small] * np.abs(c[small]) / r)               # quadratic below it
    np.testing.assert_allclose(out, -out[::-1])                                           # odd, continuous at r
    assert soft_dead_zone(0.03, r) == pytest.approx(0.003) and soft_dead_zone(0.5, 0.0) == 0.5
