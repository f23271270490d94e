"""The compiled Gaussian noise of the simulator: the right distribution, reproducible by seed."""

import numpy as np
import pytest
from scipy import stats

from phri._signals import standard_normal
from phri.grinding.sensor import digitise


def test_compiled_normal_is_standard_normal():
    z = standard_normal(1_000_000, np.random.default_rng(3))
    assert abs(z.mean()) < 0.005 and z.std() == pytest.approx(1.0, abs=0.005)
    assert abs(stats.skew(z)) < 0.01 and abs(stats.kurtosis(z)) < 0.02
    assert stats.kstest(z, "norm").pvalue > 1e-3
    for t in (1.0, 2.0, 3.0, 3.6541528853610088, 4.0):        # both sides of the ziggurat's tail start
        expected = 2 * stats.norm.sf(t) * z.size
        assert abs(np.sum(np.abs(z) > t) - expected) < 5 * np.sqrt(expected) + 2, t


def test_compiled_normal_is_reproducible_and_independent_by_seed():
    a, b = standard_normal(1000, np.random.default_rng(1)), standard_normal(1000, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    c = standard_normal(100_000, np.random.default_rng(2))
    d = standard_normal(100_000, np.random.default_rng(4))
    assert abs(np.corrcoef(c, d)[0, 1]) < 0.02
    assert abs(np.corrcoef(c[:-1], c[1:])[0, 1]) < 0.02                # white: no lag-1 correlation


def test_sensor_noise_has_the_configured_sd_per_axis():
    wrench = np.zeros((200_000, 6))
    out = digitise(wrench, np.random.default_rng(0), bias=np.arange(6) * 0.1, force_noise_n=0.1, torque_noise_nm=0.002,
                   force_resolution_n=0.0, torque_resolution_nm=0.0, force_range_n=290.0, torque_range_nm=10.0)
    np.testing.assert_allclose(out.mean(axis=0), np.arange(6) * 0.1, atol=0.002)
    np.testing.assert_allclose(out.std(axis=0), [0.1] * 3 + [0.002] * 3, rtol=0.01)
    assert abs(np.corrcoef(out[:, 0], out[:, 1])[0, 1]) < 0.02         # axes draw independently
