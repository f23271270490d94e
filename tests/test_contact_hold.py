"""The robot-only learning held while the CUSUM holds evidence of a push (``learn_hold``, phri.models.contact_hold)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.models.contact_detector import ContactDetector, ContactDetectorConfig

FS = 7000.0
N = 28000
ONSET = 14000


def _grinding(seed: int = 0, n: int = N):
    """Robot-only grinding with its blade ripple: ``y = b fz + c`` plus noise (1 mN m on the torques)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    fz = 20 + 2 * np.sin(2 * np.pi * 250 * t)
    w = np.stack([0.4 * fz, 0.05 * fz, -0.006 * fz, 0.05 * fz, 0 * fz], 1)
    return np.column_stack([fz, w]) + rng.normal(0, [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3], (n, 6))


def _slow_push(peak_nm: float = 0.003, rise_s: float = 0.4, seed: int = 0):
    """A push whose lever-arm torque about ``x`` builds over ``rise_s`` (minimum jerk, the simulator's slowest join)
    to ``peak_nm`` (3 mN m: a weak push's torque, a few times the torque noise) and is held."""
    x = _grinding(seed)
    s = np.clip((np.arange(N) - ONSET) / (rise_s * FS), 0.0, 1.0)
    x[:, 3] += peak_nm * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
    return x


def _config(**kw) -> ContactDetectorConfig:
    return ContactDetectorConfig(**{"threshold": 10000.0, **kw})


@pytest.mark.parametrize("seed", [0, 1])
def test_a_slowly_rising_push_the_rule_before_never_enters_is_entered(seed):
    x = _slow_push(seed=seed)
    before = ContactDetector(_config()).run(x)
    now = ContactDetector(_config(learn_hold=0.02, learn_hold_s=0.4)).run(x)
    assert not before.any()          # learnt as grinding while its evidence accumulated: the CUSUM never fires
    assert not now[:ONSET].any()     # nothing before the push
    onset = int(np.argmax(now)) - ONSET
    assert now.any() and 0 < onset < 0.6 * FS
    assert now[-1]                   # held while the push is


def test_the_held_learning_enters_a_slow_push_earlier_where_both_enter():
    x = _slow_push(peak_nm=0.004)
    before = ContactDetector(_config(threshold=3000.0)).run(x)
    now = ContactDetector(_config(threshold=3000.0, learn_hold=0.02, learn_hold_s=0.4)).run(x)
    assert before.any() and now.any()
    assert int(np.argmax(now)) < int(np.argmax(before)) - 0.02 * FS


def test_a_slow_drift_of_the_grinding_is_still_learnt():
    """Robot-only grinding whose ``fx`` ratio drifts 0.40 -> 0.43 and whose ``tx`` bias drifts 3 mN m over 3 s:
    the grinding changing, no person. The time limit lets the statistics learn it: no contact."""
    x = _grinding(n=42000)
    ramp = np.clip((np.arange(42000) - 14000) / (3 * FS), 0.0, 1.0)
    x[:, 1] += 0.03 * ramp * x[:, 0]
    x[:, 3] += 0.003 * ramp
    got = ContactDetector(_config(learn_hold=0.02, learn_hold_s=0.4)).run(x)
    assert not got.any()


def test_off_is_the_rule_before_and_a_file_without_it_loads_off():
    x = _slow_push(peak_nm=0.004)
    cfg = _config(threshold=3000.0)
    data = dataclasses.asdict(cfg)
    for key in ("learn_hold", "learn_hold_s"):
        data.pop(key)
    old = ContactDetectorConfig.from_dict(data)
    assert old.learn_hold == 0.0
    c0, d0 = ContactDetector(cfg).run(x, return_d2=True)
    c1, d1 = ContactDetector(old).run(x, return_d2=True)
    c2, d2 = ContactDetector(dataclasses.replace(cfg, learn_hold_s=0.05)).run(x, return_d2=True)  # off: no effect
    assert np.array_equal(c0, c1) and np.array_equal(d0, d1)
    assert np.array_equal(c0, c2) and np.array_equal(d0, d2)


@pytest.mark.parametrize(("key", "value"), [("learn_hold", -0.1), ("learn_hold", 1.0), ("learn_hold_s", 0.0)])
def test_bad_settings_are_refused_by_name(key, value):
    with pytest.raises(PhriInputError, match=f"contact_detector.{key}"):
        ContactDetectorConfig(**{key: value}).check()


def test_the_calibration_sets_the_hold_above_the_cusums_robot_only_level():
    from phri.models.contact_calibration import calibrate_detector

    x = _slow_push(peak_nm=0.02, rise_s=0.1)
    labels = np.full(N, 3)
    push = np.clip((np.arange(N) - ONSET) / (0.1 * FS), 0.0, 1.0)
    labels[ONSET + np.flatnonzero(push[ONSET:] > 0.3)] = 4
    names = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")
    off, _ = calibrate_detector(x, labels, names, FS, force_gate_n=None)
    on, report = calibrate_detector(x, labels, names, FS, force_gate_n=None, learn_hold_s=0.4)
    assert off.learn_hold == 0.0
    got = report["chosen"]["learn_hold"]
    assert got["learn_hold_s"] == 0.4 and got["cusum_max_robot_only"] >= 0
    assert on.learn_hold == got["learn_hold"] > 0 and on.learn_hold * on.threshold >= got["cusum_max_robot_only"]
    assert dataclasses.replace(on, learn_hold=0.0, learn_hold_s=off.learn_hold_s) == off


def test_a_new_context_file_is_calibrated_with_the_hold(tiny_context):
    from phri.models import load_state_model
    from phri.models.contact_calibration import LEARN_HOLD_S

    det = load_state_model(tiny_context["path"]).contact_detector_
    report = det["calibration"]["chosen"]["learn_hold"]
    cfg = ContactDetectorConfig.from_dict(det["config"])
    assert report["learn_hold_s"] == LEARN_HOLD_S
    if report["kept"]:      # the false alarms stayed within the rate with it
        assert cfg.learn_hold == report["learn_hold"] > 0 and cfg.learn_hold_s == LEARN_HOLD_S
    else:
        assert cfg.learn_hold == 0.0
