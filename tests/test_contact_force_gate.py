"""The detector's force gate: the person's force in newtons from the residual, the labels' hysteresis on it, and the
CUSUM threshold kept in step with the noise."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.models.contact_calibration import fit_force_map
from phri.models.contact_detector import ContactDetector, ContactDetectorConfig

FS = 7000.0
N = 21000


def _stream(noise_scale: float = 1.0, seed: int = 0):
    """Robot-only grinding (the class doctest's signals), then a push rising linearly to 5 N over 0.2 s, held 0.3 s,
    falling to 0 over 0.2 s, at a handle whose lever arm makes 0.05 N m per N about x. Returns ``(x, push, labels)``:
    the labels are the ground truth's rule, collaborative from 1 N until under 0.5 N."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) / FS
    fz = 20 + 2 * np.sin(2 * np.pi * 250 * t)
    w = np.stack([0.4 * fz, 0.05 * fz, -0.006 * fz, 0.05 * fz, 0 * fz], 1)
    sd = noise_scale * np.array([0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3])
    x = np.column_stack([fz, w]) + rng.normal(0, sd, (N, 6))
    push = np.zeros(N)
    a = 14000
    push[a:a + 1400] = np.linspace(0.0, 5.0, 1400)
    push[a + 1400:a + 3500] = 5.0
    push[a + 3500:a + 4900] = np.linspace(5.0, 0.0, 1400)
    x[:, 0] += push
    x[:, 3] += 0.05 * push
    labels = np.zeros(N, np.int64)
    on = False
    for k in range(N):
        on = push[k] > 1.0 or (on and push[k] >= 0.5)
        labels[k] = 4 if on else 3
    return x, push, labels


def _edges(got):
    start = int(np.argmax(got))
    return start, start + int(np.argmin(got[start:]))


def test_the_force_gate_enters_and_leaves_where_the_labels_put_the_newtons():
    x, push, labels = _stream()
    plain = ContactDetectorConfig(threshold=300.0, release_ratio=0.0)
    _, squares = ContactDetector(plain).run(x, return_residual=True)
    q = fit_force_map(squares, labels, 4)              # from the labels alone: 1 N at the onset, 0.5 N at the end
    # the residual of the push in tx is (0.05 + 0.006) N m per N (its share of fz is regressed out with the grinding's)
    f_est = np.sqrt(squares[14700] @ np.asarray(q))
    assert f_est == pytest.approx(push[14700], rel=0.1)
    ungated = _edges(ContactDetector(plain).run(x))
    gated = _edges(ContactDetector(dataclasses.replace(plain, force_weights=q, onset_force_n=1.0,
                                                       release_force_n=0.5)).run(x))
    assert ungated[0] >= 14000 and push[ungated[0]] < 0.6   # the statistic alone sees the first fraction of a newton
    assert 0.8 <= push[gated[0]] <= 1.3                # the gate enters at the labels' 1 N
    assert 0.3 <= push[gated[1]] <= 0.65 and gated[1] < ungated[1]   # and leaves at their 0.5 N, before the statistic
    assert labels[gated[0] + 20] == 4 and labels[gated[1] + 20] == 3


def test_in_a_noisier_stream_the_threshold_follows_the_noise_and_stays_silent_on_grinding():
    x, _, labels = _stream()
    base = ContactDetectorConfig(threshold=4000.0, release_ratio=0.0)
    _, squares = ContactDetector(base).run(x, return_residual=True)
    q = fit_force_map(squares, labels, 4)
    reference = float((squares[7000:14000] @ np.asarray(q)).mean())   # the estimate's robot-only mean square
    gated = dataclasses.replace(base, force_weights=q, onset_force_n=0.7, release_force_n=0.6)
    noisy, push, _ = _stream(noise_scale=3.0, seed=1)
    fixed = ContactDetector(gated).run(noisy)
    scaled = ContactDetector(dataclasses.replace(gated, noise_ref_n2=reference, threshold_min=600.0)).run(noisy)
    assert not fixed[:14000].any() and not scaled[:14000].any()
    assert _edges(scaled)[0] < _edges(fixed)[0]
    # at the reference's own noise the scaling changes nothing
    same = dataclasses.replace(gated, noise_ref_n2=reference * 1.5, threshold_min=600.0)
    assert np.array_equal(ContactDetector(same).run(x), ContactDetector(gated).run(x))


def test_a_force_gate_needs_its_map_and_the_map_is_checked():
    with pytest.raises(PhriInputError, match="force_weights"):
        ContactDetector(ContactDetectorConfig(onset_force_n=1.0))
    with pytest.raises(PhriInputError, match="force_weights"):
        ContactDetector(ContactDetectorConfig(force_weights=(1.0, -2.0, 0.0, 0.0, 0.0)))
    with pytest.raises(PhriInputError, match="release_force_n"):
        ContactDetector(ContactDetectorConfig(release_force_n=-0.5))
    cfg = ContactDetectorConfig(force_weights=(0.3, 16.0, 370.0, 0.0, 0.0), onset_force_n=0.7, release_force_n=0.6)
    assert ContactDetector.from_dict(ContactDetector(cfg).to_dict()).config == cfg
    with pytest.raises(PhriInputError, match="force_weights"):
        ContactDetector.from_dict({"force_weights": "1,2"})
