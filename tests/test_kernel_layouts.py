"""The batch kernels compile once per dtype, whatever the layout of the windows (phri._kernel_types;
docs/testing.md, "Measured: numba compiles"), and give the same values for every layout."""
import numpy as np

from phri.features.context import ContextFeatures
from phri.features.time_domain import time_domain_features


def _layouts(X: np.ndarray) -> list[np.ndarray]:
    ro = X.copy()
    ro.flags.writeable = False
    return [X, np.asfortranarray(X), X[:, ::-1][:, ::-1], ro, X[:, :, 1:]]     # C, F, strided, read-only, a slice


def test_context_windows_of_every_layout_give_the_same_bits_from_one_compile_per_dtype():
    X = np.random.default_rng(0).normal(10.0, 1.0, (3, 2, 3000)).astype(np.float32)
    cf = ContextFeatures(channel_names=["fz_n", "fy_n"], sample_rate_hz=7000.0, context_ms=200.0).fit(X)
    ref = cf.transform(X)
    for v in _layouts(X)[1:-1]:
        assert np.array_equal(cf.transform(v), ref, equal_nan=True)
    assert np.array_equal(cf.transform(X[:, :, 1:]), cf.transform(np.ascontiguousarray(X[:, :, 1:])), equal_nan=True)
    assert np.array_equal(cf.transform(X.astype(np.float64)), ref, equal_nan=True)   # float32 values read as float64
    assert np.array_equal(cf.transform(X.astype(np.float16)), cf.transform(X.astype(np.float16).astype(np.float64)))
    from phri.features import _context_kernel

    assert _context_kernel._window_features.py_func is _context_kernel._window_features_py
    by_dtype = _context_kernel._window_features.compiled
    assert sorted(str(d) for d in by_dtype) == ["float32", "float64"]
    assert all(len(k.signatures) == 1 for k in by_dtype.values())


def test_time_domain_features_of_every_layout_give_the_same_bits():
    X = np.random.default_rng(1).normal(0.0, 2.0, (4, 3, 35)).astype(np.float32)
    ref = time_domain_features(np.ascontiguousarray(X[:, 1, :]))
    for v in _layouts(X)[:-1]:
        assert np.array_equal(time_domain_features(v[:, 1, :]), ref)
    assert np.array_equal(time_domain_features(X[:, 1, :].astype(np.float64)), ref)
    single = X[:, :1, :]                       # one channel: its slice is contiguous, the same kernel takes it
    assert np.array_equal(time_domain_features(single[:, 0, :]), time_domain_features(np.array(single[:, 0, :])))
