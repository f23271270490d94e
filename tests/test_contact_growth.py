"""The growth-matched GLR beside the CUSUM: it finds a fast push's t^3 onset sooner, and is silent where it is off."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.models.contact_detector import ContactDetector, ContactDetectorConfig
from phri.models.contact_growth import growth_shape

FS = 7000.0


def _fast_push(rise_s: float = 0.15, peak_n: float = 8.0):
    """Stable cutting at 9 N (blade ripple, the wheel's unbalance, sensor noise) and, from 2 s, a minimum-jerk push
    of ``peak_n`` rising over ``rise_s`` at a handle whose lever arm loads ``ty``; returns x and the sample its force
    passes 1 N (the labels' onset)."""
    rng = np.random.default_rng(7)
    n = int(3.5 * FS)
    t = np.arange(n) / FS
    f_n = np.clip(t - 0.1, 0.0, 0.3) / 0.3 * 9.0 * (1 + 0.05 * np.sin(2 * np.pi * 376 * t))
    s = np.clip((t - 2.0) / rise_s, 0.0, 1.0)
    push = peak_n * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
    ratios = np.array([0.4, 0.07, -0.013, 0.05, 0.002])
    x = np.zeros((n, 6))
    x[:, 0] = f_n + 0.3 * np.sin(2 * np.pi * 33 * t) + 0.9 * push
    x[:, 1:] = f_n[:, None] * ratios
    x[:, 1] += 0.3 * np.cos(2 * np.pi * 33 * t) + 0.2 * push
    x[:, 4] += 0.05 * push
    x += rng.normal(0, [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3], (n, 6))
    return x, t < 0.4, int(np.argmax(push > 1.0))


def test_the_matched_shape_weighs_the_newest_samples_most():
    g = growth_shape(70)
    assert np.all(np.diff(g) > 0) and g[-1] > 20 * g[6] and np.isclose(g @ g, 1.0)


@pytest.mark.parametrize("rise_s", [0.08, 0.2])
def test_beside_the_cusum_a_fast_push_is_entered_sooner_and_grinding_stays_silent(rise_s):
    x, fast, one_newton = _fast_push(rise_s)
    cusum = ContactDetectorConfig(threshold=4000.0)
    both = dataclasses.replace(cusum, growth_threshold=400.0)
    a, b = ContactDetector(cusum).run(x, fast), ContactDetector(both).run(x, fast)
    grinding = slice(int(0.5 * FS), int(2.0 * FS))
    assert not a[grinding].any() and not b[grinding].any()
    first_a, first_b = int(np.argmax(a)), int(np.argmax(b))
    assert a.any() and b.any() and first_b < first_a                # sooner: the newest samples weigh most
    assert first_b - one_newton < int(0.02 * FS)
    with pytest.raises(PhriInputError, match="growth_threshold"):
        ContactDetectorConfig(growth_threshold=-1.0).check()
    with pytest.raises(PhriInputError, match="growth_window_ms"):
        ContactDetectorConfig(growth_window_ms=0.0).check()


def test_its_calibration_keeps_robot_only_false_alarms_within_the_rate():
    from phri.grinding import simulate
    from phri.models.contact_calibration import calibrate_growth
    from phri.models.contact_detector import DETECTOR_CHANNELS

    rec = simulate(n_episodes=4, seed=13)
    base = ContactDetectorConfig(threshold=4000.0)
    cfg, report = calibrate_growth(rec.select(list(DETECTOR_CHANNELS)).samples, rec.labels, rec.label_names,
                                   rec.sample_rate_hz, base, thresholds=(100.0, 400.0, 1600.0))
    rows = report["candidates"]
    assert rows and cfg.growth_threshold in (0.0, 100.0, 400.0, 1600.0) and cfg.threshold == base.threshold
    if cfg.growth_threshold == 0.0:       # off: even the highest threshold alarmed too often
        assert rows[0]["growth_threshold"] == 1600.0 and rows[0]["false_alarms_per_min_elsewhere"] > 0.5
    else:                                 # the smallest threshold within the rate, every lower one tried beyond it
        kept = [r for r in rows if r["growth_threshold"] >= cfg.growth_threshold]
        assert kept and all(r["false_alarms_per_min_elsewhere"] <= 0.5 for r in kept)
        assert all(r["false_alarms_per_min_elsewhere"] > 0.5 for r in rows if r["growth_threshold"] < cfg.growth_threshold)
