"""Streaming features: sample-by-sample values equal to the batch features of the same window."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.features import FEATURE_NAMES, StreamingFeatures, extract_features

FS = 7000.0


def force_signal(n: int, T: int, seed: int = 0) -> np.ndarray:
    """Grinding-like normal force: a rise, tool ripple, noise, then constant, zero and spiky stretches."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    x = 20.0 + 5.0 * np.sin(2 * np.pi * 233.0 * t) + rng.normal(0.0, 0.3, n) + 300.0 * t ** 2
    a = n // 4
    x[a:a + 2 * T] = 7.25                              # constant (a stalled reading)
    x[2 * a:2 * a + 2 * T] = 0.0                        # zero (tool lifted, sensor biased)
    x[3 * a:] = rng.normal(0.0, 0.01, n - 3 * a)        # idle noise after large forces ...
    x[3 * a + T // 2] = 60.0                            # ... with one impact spike
    return x


def natural_scale(window: np.ndarray, T: int) -> np.ndarray:
    """Per-feature scale of a window, for values that are rounding noise about zero (flat or symmetric data)."""
    big = np.abs(window).max()
    s_sub = max(T // 4, 2)
    return np.array([big, big ** 2, big, big ** 2 * T, big, big, big, 1, 1, 1, 1, 1, 1,
                     big * FS / T, big * FS ** 2 / T ** 2, big * FS / s_sub])


def assert_stream_equals_batch(x: np.ndarray, T: int, every: int = 1) -> int:
    sf = StreamingFeatures(T, sample_rate_hz=FS)
    checked = 0
    for i, v in enumerate(x):
        sf.update(v)
        if not sf.is_ready or (i % every and i % 97 > 3):
            continue
        window = x[i - T + 1:i + 1]
        batch = extract_features(window[None, None, :], channels="fz_n", sample_rate_hz=FS).X[0]
        stream = sf.values()
        tol = 1e-9 * np.maximum(np.abs(batch), 1e-3 * natural_scale(window, T))
        bad = np.abs(stream - batch) > tol
        assert not bad.any(), (i, [(FEATURE_NAMES[j], stream[j], batch[j]) for j in np.flatnonzero(bad)])
        checked += 1
    return checked


@pytest.mark.parametrize("T", [1, 2, 3, 5, 35, 140])
def test_streaming_equals_batch_at_every_sample(T):
    x = force_signal(2400, T, seed=T)
    assert assert_stream_equals_batch(x, T, every=1 if T < 100 else 3) > 500


def test_streaming_equals_batch_for_the_longest_window_after_a_long_run():
    T = 700
    x = np.concatenate([force_signal(30_000, T, seed=1), force_signal(6_000, T, seed=2) + 50.0])
    sf = StreamingFeatures(T, sample_rate_hz=FS)
    sf.update_many(x[:-3000])
    for i in range(x.size - 3000, x.size):
        sf.update(x[i])
        if i % 50 == 0:
            window = x[i - T + 1:i + 1]
            batch = extract_features(window[None, None, :], channels="fz_n", sample_rate_hz=FS).X[0]
            np.testing.assert_allclose(sf.values(), batch, rtol=1e-9, atol=0)


def test_most_values_match_to_far_better_than_the_tolerance():
    T = 140
    x = 20.0 + np.random.default_rng(5).normal(0.0, 1.0, 5000).cumsum() * 0.05
    sf = StreamingFeatures(T, sample_rate_hz=FS)
    sf.update_many(x)
    batch = extract_features(x[None, None, -T:], channels="fz_n", sample_rate_hz=FS).X[0]
    np.testing.assert_allclose(sf.values(), batch, rtol=1e-11, atol=0)


def test_block_and_single_updates_agree_exactly():
    x = force_signal(3000, 35)
    one, block = StreamingFeatures(35, sample_rate_hz=FS), StreamingFeatures(35, sample_rate_hz=FS)
    for v in x:
        one.update(v)
    block.update_many(x[:1234])
    block.update_many(x[1234:])
    np.testing.assert_array_equal(one.values(), block.values())
    assert one.n_seen == block.n_seen == 3000


def test_feature_subset_and_dict():
    x = force_signal(500, 35)
    sf = StreamingFeatures(35, sample_rate_hz=FS, features=["slope", "mean"])
    sf.update_many(x)
    full = StreamingFeatures(35, sample_rate_hz=FS)
    full.update_many(x)
    assert sf.names == ("slope", "mean")
    np.testing.assert_array_equal(sf.values(), full.values()[[FEATURE_NAMES.index("slope"), 0]])
    assert set(sf.as_dict()) == {"slope", "mean"}


def test_values_are_undefined_until_a_window_has_arrived_and_pure_after():
    sf = StreamingFeatures(10, sample_rate_hz=FS)
    sf.update_many(np.arange(9.0))
    assert not sf.is_ready
    with pytest.raises(PhriInputError, match="n_seen"):
        sf.values()
    sf.update(9.0)
    first = sf.values()
    np.testing.assert_array_equal(sf.values(), first)  # reading twice changes nothing
    sf.reset()
    assert sf.n_seen == 0 and not sf.is_ready


def test_non_finite_samples_are_rejected_and_leave_the_state_alone():
    sf = StreamingFeatures(5, sample_rate_hz=FS)
    sf.update_many(np.arange(6.0))
    before = sf.values()
    with pytest.raises(PhriInputError):
        sf.update(float("nan"))
    with pytest.raises(PhriInputError, match="sample 2 of the block"):
        sf.update_many(np.array([6.0, 7.0, np.inf, 8.0]))
    assert sf.n_seen == 8
    ref = StreamingFeatures(5, sample_rate_hz=FS)
    ref.update_many(np.arange(8.0))
    np.testing.assert_array_equal(sf.values(), ref.values())
    assert not np.array_equal(before, sf.values())


def test_pickle_and_copy_continue_identically():
    x = force_signal(1000, 35)
    sf = StreamingFeatures(35, sample_rate_hz=FS)
    sf.update_many(x[:600])
    twin = pickle.loads(pickle.dumps(sf))
    deep = copy.deepcopy(sf)
    for s in (sf, twin, deep):
        s.update_many(x[600:])
    np.testing.assert_array_equal(twin.values(), sf.values())
    np.testing.assert_array_equal(deep.values(), sf.values())


@pytest.mark.parametrize("kwargs", [{"n_timesteps": 0}, {"n_timesteps": 5, "sample_rate_hz": 0.0}, {"n_timesteps": 5},
                                    {"n_timesteps": 5, "n_subwindows": 0}, {"n_timesteps": 5, "features": ["nope"]}])
def test_bad_settings_are_rejected(kwargs):
    with pytest.raises(PhriInputError):
        StreamingFeatures(**kwargs)
