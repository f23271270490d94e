"""The release probe (phri.intent.control.release_detector): a released handle stops, a held one is not released.

The guard runs against a robot whose velocity follows the commanded one behind a first-order lag of
``release_detector.PROBE_LAG_S`` (an inner loop as the probe's compensation assumes), with a handle of known mass
beyond the force sensor and a hand defined here (a limb mass on the handle, a spring and a damper towards an intention moving at
constant speed). The force
trace is the same white and coloured noise in both runs; only what is behind the handle differs.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from phri.intent.config import GuardConfig, KalmanConfig
from phri.intent.control.guard import HOLD, N_MEMORY, guard_args, guarded_estimate
from phri.intent.control.kalman import kalman_args
from phri.intent.control.recommended import RELEASE_PROBE
from phri.intent.control import release_detector as rd

DT = 1e-3
SPEED = 0.25                 # m/s, the release scenario's typical speed
HANDLE_KG = 0.4
DECEL = 10.0


def _noise(n, seed):
    rng = np.random.default_rng(seed)
    white = rng.normal(0.0, 0.1, n)
    coloured = np.empty(n)
    c, keep = 0.0, np.exp(-DT / 0.02)
    for k in range(n):                         # first-order coloured noise, 0.1 N RMS, 20 ms
        c = keep * c + rng.normal(0.0, 0.1 * np.sqrt(1 - keep**2))
        coloured[k] = c
    return white + coloured


def _run(release_k, *, probe=True, n=1500, seed=0, stiffness=3000.0, damping=30.0, mass=1.5):
    """``(x (n,), v (n,), phase (n,), mode (n,))``: the hand lets go at ``release_k`` (never: n)."""
    cfg = GuardConfig(**(RELEASE_PROBE if probe else {}))
    ga = rd.with_handle_mass(guard_args(cfg, DT), HANDLE_KG)
    kf = kalman_args(KalmanConfig(), DT)
    s, P, g = np.array([0.0, SPEED, 0.0]), np.diag([1e-4, 1e-2, 1.0]), np.zeros(N_MEMORY)
    noise = _noise(n, seed)
    x, v, a = 0.0, SPEED, 0.0
    lag = 1.0 - np.exp(-DT / rd.PROBE_LAG_S)
    out = np.zeros((n, 4))
    for k in range(n):
        hand = stiffness * (SPEED * k * DT - x) + damping * (SPEED - v) - mass * a if k < release_k else 0.0
        f = hand - HANDLE_KG * a + noise[k]          # the sensor sees the handle's inertia too
        _, vd, _ = guarded_estimate(s, P, g, f, x, v, a, 1.0, DT, kf, ga)
        a = lag * (vd - v) / DT                      # the inner loop follows the commanded velocity, lagged
        v += DT * a
        x += DT * v
        out[k] = x, v, g[rd.M_PHASE], g[0]
    return out[:, 0], out[:, 1], out[:, 2], out[:, 3]


def _promised_mm(speed):
    """The design's bound: the refractory wait, the quiet dwell and the probe at full speed, then the brake."""
    p = RELEASE_PROBE
    return 1e3 * (speed * (p["probe_refractory_s"] + p["probe_dwell_s"] + p["probe_s"]) + speed**2 / (2 * DECEL))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_released_handle_stops_within_the_promised_distance(seed):
    k = 800
    x, v, phase, mode = _run(k, seed=seed)
    travel_mm = 1e3 * np.max(np.abs(x[k:] - x[k]))
    assert np.any(phase[k:] == rd.RELEASED)
    assert travel_mm <= _promised_mm(SPEED)
    assert abs(v[-1]) < 1e-3 and mode[-1] == HOLD            # it holds still to the end


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_held_handle_under_the_same_force_trace_is_not_released(seed):
    x, v, phase, mode = _run(10**9, seed=seed)
    assert not np.any(phase == rd.RELEASED)
    assert np.any(phase == rd.PROBING)                        # it was probed, and the hand answered
    assert abs(x[-1] - SPEED * (len(x) - 1) * DT) < 0.01      # and it still follows the intention


def test_without_the_probe_a_released_handle_runs_on():
    k = 800
    x, *_ = _run(k, probe=False)
    assert 1e3 * np.max(np.abs(x[k:] - x[k])) > 3 * _promised_mm(SPEED)


def test_off_by_default_and_the_guard_unchanged():
    cfg = GuardConfig()
    assert cfg.probe_speed_m_per_s == 0.0
    ga_off = guard_args(cfg, DT)
    ga_on = guard_args(dc.replace(cfg, **RELEASE_PROBE), DT)
    assert np.array_equal(ga_off[:rd.FIRST_ARG], ga_on[:rd.FIRST_ARG])   # the guard's own parameters as before
    x_off, v_off, phase, _ = _run(800, probe=False)
    assert not np.any(phase)                                  # the probe's memory is never touched


def test_the_arm_is_not_probed():
    """The probe is the slide's (its release scenario); the 2-D arm's episodes are the same with the setting on."""
    from phri.intent.config import IntentConfig
    from phri.intent.control.recommended import first_recommended_config, variant_config
    from phri.intent.experiments.arm_experiment import run_arm_episode
    from phri.intent.experiments.motions import random_smooth_2d

    base = dc.replace(IntentConfig(), population="realistic")
    arm = base.arm
    m = random_smooth_2d(2.0, np.random.default_rng(0), centre_m=arm.centre_m, rms_speed_m_per_s=0.2,
                         amplitude_m=arm.amplitude_m, rate_hz=base.control_rate_hz, peak_speed_m_per_s=0.4)
    eps = [run_arm_episode(variant_config(first_recommended_config(base), v), m, np.random.default_rng(1), kalman=True)
           for v in ("passivity-controller", "release-probe")]
    assert np.array_equal(eps[0].p_m, eps[1].p_m) and np.array_equal(eps[0].f_n, eps[1].f_n)
