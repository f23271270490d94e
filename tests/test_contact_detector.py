"""The human-contact detector: silent on robot-only grinding, fast on a push, the same in any block size."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.grinding import GrindingConfig, simulate
from phri.models.contact_calibration import calibrate_detector
from phri.models.contact_detector import (
    DETECTOR_CHANNELS,
    ContactDetector,
    ContactDetectorConfig,
    fused_label,
)

FS = 7000.0


def gate(rec):
    """Idle or cutting in, from the labels (the state model's role online)."""
    return np.isin(rec.labels, [0, 1])


@pytest.fixture(scope="module")
def pushes():
    return simulate(n_episodes=6, seed=11)


def test_robot_only_grinding_never_looks_like_a_person():
    rec = simulate(GrindingConfig(collaboration_probability=0.0), n_episodes=4, seed=12)
    got = ContactDetector().run(rec.select(list(DETECTOR_CHANNELS)).samples, gate(rec))
    grinding = np.isin(rec.labels, [1, 2, 3])
    assert grinding.sum() > 4 * FS and not got[grinding].any()


def test_every_push_is_found_within_a_few_ms_of_its_first_newton(pushes):
    rec = pushes
    got = ContactDetector().run(rec.select(list(DETECTOR_CHANNELS)).samples, gate(rec))
    touch = rec.labels == 4
    onsets = np.flatnonzero(touch[1:] & ~touch[:-1]) + 1
    assert onsets.size >= 4
    for o in onsets:
        run_end = o + np.argmin(touch[o:])
        assert got[o:run_end].mean() > 0.9                    # held through the push
        window = got[o - int(0.1 * FS):o + int(0.02 * FS)]
        assert window.any()                                    # entered by 20 ms after the label's 1 N
    # and it lets go: once each push is over, within 50 ms, the detector is off
    offsets = np.flatnonzero(~touch[1:] & touch[:-1]) + 1
    for f in offsets:
        assert not got[f + int(0.05 * FS)]


def test_the_same_decisions_in_any_block_size(pushes):
    x = pushes.select(list(DETECTOR_CHANNELS)).samples[:120_000]
    fast = gate(pushes)[:120_000]
    whole = ContactDetector().run(x, fast)
    det = ContactDetector()
    got, ends, a = [], [], 0
    for size in [1, 7, 13, 700, 3] * 10_000:
        if a >= x.shape[0]:
            break
        det.push(x[a:a + size], fast[a:a + size])
        a = min(a + size, x.shape[0])
        got.append(det.contact)
        ends.append(a - 1)
    assert np.array_equal(np.array(got), whole[np.array(ends)])


def test_calibration_keeps_false_alarms_within_the_rate_and_round_trips_as_json(pushes):
    x = pushes.select(list(DETECTOR_CHANNELS)).samples
    cfg, report = calibrate_detector(x, pushes.labels, pushes.label_names, FS, thresholds=(250.0, 10000.0),
                                     release_levels=(40.0,))
    chosen = next(r for r in report["candidates"] if r["threshold"] == cfg.threshold)
    assert chosen["false_alarms_per_min_elsewhere"] <= 0.5
    again = ContactDetector.from_dict(ContactDetector(cfg).to_dict())
    assert again.config == cfg
    with pytest.raises(PhriInputError, match="contact_detector"):
        ContactDetector.from_dict({"threshold": 1.0, "code": "import os"})
    with pytest.raises(PhriInputError, match="threshold"):
        ContactDetector(dataclasses.replace(cfg, threshold=-1.0))
    # a model file's settings: text where a number or a flag goes, or a ring past its bound, is refused by name
    for field, bad in (("gate_snapshot", "false"), ("tail_drift", 1), ("threshold", "10000"),
                       ("force_weights", ["x"] * 5), ("growth_window_ms", 1e9)):
        with pytest.raises(PhriInputError, match=f"contact_detector.{field}"):
            ContactDetector.from_dict({**ContactDetector(cfg).to_dict(), field: bad})


def test_fusion_gives_contact_to_the_detector_alone():
    p = np.array([0.1, 0.2, 0.1, 0.2, 0.4])
    assert fused_label(p, True, 4) == 4 and fused_label(p, False, 4) in (1, 3)
    assert fused_label(p, False, -1) == 4          # a model without a human state: its own argmax


def _ramped_push(release_ratio: float) -> int:
    """The sample where a 5 N push, falling linearly to 0 over 0.2 s, is released (the class doctest's signals)."""
    rng = np.random.default_rng(0)
    n = 14000
    fz = 20 + 2 * np.sin(2 * np.pi * 250 * np.arange(n) / 7000)
    w = np.stack([0.4 * fz, 0.05 * fz, -0.006 * fz, 0.05 * fz, 0 * fz], 1)
    x = np.column_stack([fz, w]) + rng.normal(0, [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3], (n, 6))
    push = np.zeros(n)
    push[7000:9000] = 5.0
    push[9000:10400] = np.linspace(5.0, 0.0, 1400)
    x[:, 0] += push
    x[:, 3] += 0.05 * push                       # the lever arm's torque about x
    cfg = ContactDetectorConfig(threshold=60.0, release_ratio=release_ratio)
    got = ContactDetector(cfg).run(x)
    assert got[7100:9000].all() and not got[:7000].any()
    return int(7000 + np.argmin(got[7000:]))


def test_a_release_ratio_lets_go_earlier_on_a_falling_push_and_is_validated():
    plain, ratio = _ramped_push(0.0), _ramped_push(0.25)
    # d2 grows as the push's square: a quarter of the onset's statistic is about half its force
    assert 9000 < ratio < plain <= 10400 + int(0.01 * FS)
    with pytest.raises(PhriInputError, match="release_ratio"):
        ContactDetector(ContactDetectorConfig(release_ratio=1.5))
    # a model file from before these settings loads with them at their defaults
    old = {k: v for k, v in ContactDetector().to_dict().items() if k not in ("tail_drift", "release_ratio")}
    assert ContactDetector.from_dict(old).config == ContactDetectorConfig()


def test_the_letting_go_tail_neither_refires_nor_teaches_the_robot_only_statistics(pushes):
    """A release level well above the drift: without the tail rule the hand's tail is learnt as robot-only
    grinding (and the next pushes are missed or re-fired); with it each push is one held contact."""
    x = pushes.select(list(DETECTOR_CHANNELS)).samples
    touch = pushes.labels == 4
    held = {}
    for tail in (False, True):
        cfg = ContactDetectorConfig(release_level=150.0, release_ratio=0.0, tail_drift=tail)
        got = ContactDetector(cfg).run(x, gate(pushes))
        held[tail] = got[touch].mean()
        if tail:    # the tail does not re-fire: no contact begins in the 100 ms after a push has ended
            starts = np.flatnonzero(got[1:] & ~got[:-1]) + 1
            for f in np.flatnonzero(~touch[1:] & touch[:-1]) + 1:
                assert not np.any((starts > f) & (starts < f + int(0.1 * FS)))
    assert held[True] > 0.95 and held[True] > held[False] + 0.05


def test_the_in_place_inverse_is_numpys():
    """The detector's 5 x 5 covariance is inverted in place (no allocation per block): the same as np.linalg.inv."""
    from phri._linalg import invert_into

    rng = np.random.default_rng(1)
    for _ in range(100):
        b = rng.normal(size=(5, 5)) * rng.uniform(1e-3, 1e3)
        a = b @ b.T + 1e-6 * np.trace(b @ b.T) * np.eye(5)  # SPD with the detector's regularisation
        want = np.linalg.inv(a)
        got = np.zeros((5, 5))
        invert_into(a.copy(), got)
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9 * np.abs(want).max())
    perm = np.eye(5)[[1, 0, 2, 4, 3]]  # a zero on the diagonal: the partial pivoting is needed
    got = np.zeros((5, 5))
    invert_into(perm.copy(), got)
    np.testing.assert_allclose(got, perm.T)


def _push_while_the_wheel_lands_deeper(**config) -> tuple[int, np.ndarray]:
    """A pass whose wheel force rises from 9 to 24 N during a 60 N push (the feed goes on while the person holds the
    tool back), with the wheel's unbalance in ``fz`` and ``fx`` a quarter turn apart (so it is in the regressor, not
    in the ratios), and the state model's gate flickering for 5 ms a second after the plunge. Returns the sample
    the push's contact ends and the contact estimate of a detector with ``config``'s settings."""
    rng = np.random.default_rng(3)
    n = int(6 * FS)
    t = np.arange(n) / FS
    f_n = np.clip(t - 0.1, 0.0, 0.3) / 0.3 * 9.0                  # idle, the plunge to 9 N, stable cutting
    f_n = f_n + np.clip(t - 3.0, 0.0, 0.8) / 0.8 * 15.0           # ... landing at 24 N while the push holds
    f_n = f_n * (1 + 0.05 * np.sin(2 * np.pi * 376 * t))          # blade ripple: the grinding force itself
    e_x, e_z = 0.8 * np.cos(2 * np.pi * 33 * t), 0.8 * np.sin(2 * np.pi * 33 * t)
    push = 60.0 * np.clip(np.minimum((t - 2.5) / 0.1, (4.0 - t) / 0.05), 0.0, 1.0)   # ramps on and off
    ratios = np.array([0.4, 0.07, -0.013, 0.05, 0.002])
    x = np.zeros((n, 6))
    x[:, 0] = f_n + e_z + push
    x[:, 1:] = f_n[:, None] * ratios
    x[:, 1] += e_x + 0.1 * push                                    # the push's lateral share
    x[:, 3] += 0.1 * e_x                                           # the unbalance's torque about the sensor
    x[:, 4] += 0.05 * push                                         # the push's lever arm
    x += rng.normal(0, [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3], (n, 6))
    fast = (t < 0.4) | ((t >= 1.4) & (t < 1.405))
    got = ContactDetector(ContactDetectorConfig(**config)).run(x, fast)
    assert got[int(2.55 * FS):int(3.95 * FS)].all()                # the push is held either way
    return int(4.0 * FS), got


def test_ratios_from_the_slow_band_release_a_push_after_which_the_wheel_runs_deeper():
    """Learnt from the ripple while the wheel runs at 9 N, the ratios are diluted by the unbalance in fz (errors in
    variables) and mispredict the wheel at 24 N after the push: the contact is held on with no one touching. From
    the slow band (the plunge's 0-9 N), they predict it, and the contact ends with the push."""
    end, old = _push_while_the_wheel_lands_deeper(ratio_lowpass_hz=0.0)
    assert old[end + int(0.05 * FS)]                               # held 50 ms past the push with the old ratios
    end, new = _push_while_the_wheel_lands_deeper()
    assert not new[end + int(0.01 * FS):].any()                    # let go within 10 ms, and no re-fire
    # a gate's flicker is not a new pass: starting the ratios afresh there loses the plunge (and the release); the
    # statistics of before the flicker (gate_snapshot) would bring the plunge's back, so this rule is measured alone
    end, flicker = _push_while_the_wheel_lands_deeper(ratio_reset_s=1 / FS, gate_snapshot=False)
    assert flicker[end + int(0.05 * FS)]
    end, flicker = _push_while_the_wheel_lands_deeper(ratio_reset_s=1 / FS)
    assert not flicker[end + int(0.01 * FS):].any()
    with pytest.raises(PhriInputError, match="ratio_lowpass_hz"):
        ContactDetector(ContactDetectorConfig(ratio_lowpass_hz=5000.0))
    with pytest.raises(PhriInputError, match="ratio_min_spread_n"):
        ContactDetector(ContactDetectorConfig(ratio_min_spread_n=0.0))
    with pytest.raises(PhriInputError, match="ratio_reset_s"):
        ContactDetector(ContactDetectorConfig(ratio_reset_s=float("nan")))
