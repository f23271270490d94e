"""The release in the push's own newtons: the force estimate less its robot-only floor (``release_floor``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.models.contact_calibration import fit_fz_share
from phri.models.contact_detector import ContactDetector, ContactDetectorConfig

FS = 7000.0
N = 21000
LATERAL = 0.2       # the push's lateral force in fx, N per N of push


def _stream(seed: int = 0):
    """Robot-only grinding whose ``fx`` is noisier than the other components (0.25 N, white: the detector's 1 ms
    low-pass leaves about 0.07 N), then a push rising to 5 N over 0.2 s, held 0.3 s, falling to 0 over 0.2 s, loading
    ``fz`` and (``LATERAL``) ``fx``; the map reads ``|dfx| / LATERAL``, so its robot-only floor is about
    ``(0.07 / LATERAL)^2`` = 0.12 N^2, half of half a newton's own 0.25 N^2. Returns ``(x, push)``."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) / FS
    fz = 20 + 2 * np.sin(2 * np.pi * 250 * t)
    w = np.stack([0.4 * fz, 0.05 * fz, -0.006 * fz, 0.05 * fz, 0 * fz], 1)
    x = np.column_stack([fz, w]) + rng.normal(0, [0.05, 0.25, 0.01, 1e-3, 1e-3, 1e-3], (N, 6))
    push = np.interp(np.arange(N), [14000, 15400, 17500, 18900], [0.0, 5.0, 5.0, 0.0], left=0.0, right=0.0)
    x[:, 0] += push
    x[:, 1] += LATERAL * push + 0.4 * push      # the lateral force, and the fz line's share of the push's fz
    return x, push


def _config(x=None, **kw) -> ContactDetectorConfig:
    """The force rule alone decides the release (the statistic's release level below any push); the onset above the
    noise's own excursions of the estimate; with ``x``, ``fz_share`` fitted on it as the calibration does."""
    cfg = ContactDetectorConfig(threshold=300.0, release_ratio=0.0, release_level=1e-3,
                                force_weights=(1.0 / LATERAL ** 2, 0.0, 0.0, 0.0, 0.0), onset_force_n=1.5,
                                release_force_n=0.6, **kw)
    if x is None:
        return cfg
    _, scale = ContactDetector(cfg).run(x, return_scale=True)
    labels = np.where(np.isfinite(scale), 4, 3)         # the pushes' own span (the scale is read within a contact)
    return dataclasses.replace(cfg, fz_share=fit_fz_share(scale, labels, 4))


def _edges(got):
    start = int(np.argmax(got))
    return start, start + int(np.argmin(got[start:]))


def test_the_release_reads_the_push_without_the_estimates_floor():
    x, push = _stream()
    before = _config(x, release_floor=False)            # the rule before: the scale applied to the floor as well
    assert before.fz_share > 0
    c_before, scale = ContactDetector(before).run(x, return_scale=True)
    c_now = ContactDetector(dataclasses.replace(before, release_floor=True)).run(x)
    with_floor, without = _edges(c_before), _edges(c_now)
    # nothing changes until the push's scale is measured (its fz has moved): the onset and the first ms are the same
    measured = int(np.flatnonzero(np.isfinite(scale))[0])
    assert with_floor[0] == without[0] < measured
    assert np.array_equal(c_before[:measured + 1], c_now[:measured + 1])
    assert 15400 < with_floor[1] and 15400 < without[1]   # both let go on the falling edge
    # with its floor the estimate's noise keeps it above 0.6 N until the push is well under the labels' 0.5 N; less
    # the floor the release comes near the 0.6 N it is set to
    assert push[with_floor[1]] < 0.4
    assert 0.45 <= push[without[1]] <= 0.8
    assert without[1] < with_floor[1]


def test_a_file_without_the_setting_releases_with_the_floor_as_before():
    x, _ = _stream(seed=1)
    old = dataclasses.asdict(_config())
    del old["release_floor"]                            # the settings a file saved before the setting holds
    loaded = ContactDetector.from_dict(old)
    assert loaded.config.release_floor is False
    assert np.array_equal(loaded.run(x), ContactDetector(_config(release_floor=False)).run(x))
    assert ContactDetectorConfig().release_floor is False   # measured, not adopted: a new calibration leaves it off
    new = ContactDetector(_config())
    assert ContactDetector.from_dict(new.to_dict()).config == new.config
    with pytest.raises(PhriInputError, match="release_floor"):
        ContactDetector.from_dict({**old, "release_floor": 1})


def test_without_a_force_map_the_setting_changes_nothing():
    x, _ = _stream(seed=2)
    plain = ContactDetectorConfig(threshold=300.0)
    assert np.array_equal(ContactDetector(dataclasses.replace(plain, release_floor=True)).run(x),
                          ContactDetector(dataclasses.replace(plain, release_floor=False)).run(x))
