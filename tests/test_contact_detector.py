"""The human-contact detector: silent on robot-only grinding, fast on a push, the same in any block size."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.grinding import GrindingConfig, simulate
from phri.models.contact_detector import (
    DETECTOR_CHANNELS,
    ContactDetector,
    ContactDetectorConfig,
    calibrate_detector,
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
