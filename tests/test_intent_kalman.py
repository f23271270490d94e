"""The intention filter (phri.intent.control.kalman) alone and in the 1 kHz loop, 1-D and 2-D."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from phri.intent.experiments.arm_experiment import run_arm_episode
from phri.intent.experiments.closed_loop import ADMITTANCE, KALMAN, run_episode
from phri.intent.config import IntentConfig
from phri.intent.experiments.evaluation import OMEGA_LEAK_S, episode_row, family_motions
from phri.intent.control.kalman import (
    IntentionKalmanFilter,
    KalmanConfig,
    LimbModel,
    kalman_args,
    kalman_step,
)
from phri.intent.experiments.motions import random_smooth_2d

CFG = dc.replace(IntentConfig(), collection=dc.replace(IntentConfig().collection, test_s=4.0))
LEAKY = dc.replace(CFG, admittance=dc.replace(CFG.admittance, omega_leak_s=OMEGA_LEAK_S))


@pytest.mark.parametrize("force_n", [-6.0, 2.0, 8.0])
def test_a_steady_push_on_a_still_handle_means_a_position_offset(force_n):
    kf = IntentionKalmanFilter()
    for _ in range(3000):
        v = kf.update(force_n, 0.0, 0.0)
    assert kf.position_m == pytest.approx(force_n / LimbModel().stiffness_n_per_m, abs=1e-5)
    assert abs(v) < 1e-4


def test_estimate_follows_a_hand_moving_through_the_nominal_limb():
    """Handle at rest, hand moving at 0.1 m/s: the force of the nominal limb reveals the hand's velocity."""
    lm, dt = LimbModel(), 1e-3
    kf = IntentionKalmanFilter(dt_s=dt)
    for k in range(3000):
        x_hd = 0.1 * k * dt
        kf.update(lm.damping_ns_per_m * 0.1 + lm.stiffness_n_per_m * x_hd, 0.0, 0.0)
    assert kf.velocity_m_per_s == pytest.approx(0.1, rel=1e-3)
    assert kf.nis < 1.0


def test_class_and_kernel_agree_step_for_step():
    rng = np.random.default_rng(0)
    kf = IntentionKalmanFilter()
    kf.reset(0.0)
    s, P = np.zeros(3), np.diag([1e-4, 1e-2, 1.0])
    args = kalman_args(KalmanConfig())[:7]      # the last two (a coloured-noise state) are not kalman_step's
    v_prev = 0.0
    for k in range(200):
        f, x, v = rng.normal(0, 2), rng.normal(0, 0.01), rng.normal(0, 0.1)
        out = kf.update(f, x, v)
        kalman_step(s, P, f, x, v, (v - v_prev) / 1e-3 if k else 0.0, 1e-3, *args)
        v_prev = v
        assert out == s[1]
    assert np.allclose(P, P.T)
    assert np.all(np.linalg.eigvalsh(P) > 0)


@pytest.mark.parametrize("family", ["back-and-forth", "random smooth", "fast operation", "beyond training"])
def test_filter_removes_most_of_the_force_and_the_lag(family):
    m = family_motions(family, CFG, np.random.default_rng([3, 1]), 1)[0]
    base = episode_row(run_episode(LEAKY, m, np.random.default_rng(5), mode=ADMITTANCE))
    kal = episode_row(run_episode(CFG, m, np.random.default_rng(5), mode=KALMAN))
    assert kal["mean_abs_force_n"] < 0.1 * base["mean_abs_force_n"]
    assert abs(kal["lag_ms"]) <= 10.0
    assert kal["rmse_estimate_m_per_s"] < base["rmse_estimate_m_per_s"]


def test_two_link_arm_with_the_filter_per_axis():
    arm = CFG.arm
    m = random_smooth_2d(4.0, np.random.default_rng(2), centre_m=arm.centre_m, rms_speed_m_per_s=0.12,
                         amplitude_m=arm.amplitude_m, peak_speed_m_per_s=0.28)
    base = run_arm_episode(LEAKY, m, np.random.default_rng(4))
    kal = run_arm_episode(CFG, m, np.random.default_rng(4), kalman=True)
    f_base, f_kal = (np.linalg.norm(e.f_n, axis=1).mean() for e in (base, kal))
    assert f_kal < 0.1 * f_base
    assert np.sqrt(np.mean(np.sum((kal.v_m_per_s - m.v_m_per_s) ** 2, axis=1))) < 0.02
