"""The 13 time-domain features, the feature matrix and the window transformers."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import scipy.stats
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.base import clone
from sklearn.ensemble import RandomForestClassifier
from sklearn.pipeline import Pipeline

from phri.errors import PhriInputError
from phri.features import (
    FEATURE_NAMES,
    TIME_DOMAIN_FEATURES,
    FeatureMatrix,
    FrameFeatures,
    WindowFeatures,
    extract_features,
    time_domain_features,
)
from phri.recording import WRENCH_CHANNELS
from phri.windows import WindowSet

PAPER_ORDER = ["mean", "variance", "average amplitude", "energy", "root mean square", "root square amplitude",
               "standard deviation", "peak coefficient", "shape coefficient", "skewness", "pulse factor",
               "margin factor", "kurtosis"]
DIMENSIONLESS = ["peak_coefficient", "shape_coefficient", "skewness", "impulse_factor", "margin_factor", "kurtosis"]
SHAPE = ["variance", "std", "skewness", "kurtosis"]  # invariant under a shift of the signal


def td(x) -> dict[str, float]:
    return dict(zip(TIME_DOMAIN_FEATURES, time_domain_features(np.atleast_2d(np.asarray(x, dtype=float)))[0]))


def test_names_follow_the_paper_numbering():
    assert len(TIME_DOMAIN_FEATURES) == 13
    short = {"rms": "root mean square", "std": "standard deviation", "impulse_factor": "pulse factor"}
    assert [short.get(n, n.replace("_", " ")) for n in TIME_DOMAIN_FEATURES] == PAPER_ORDER
    assert FEATURE_NAMES[:13] == TIME_DOMAIN_FEATURES and len(FEATURE_NAMES) == 16


def test_hand_computed_window():
    f = td([1.0, 2.0, 3.0, 4.0])
    rsa = ((1 + np.sqrt(2) + np.sqrt(3) + 2) / 4) ** 2
    expected = {"mean": 2.5, "variance": 1.25, "average_amplitude": 2.5, "energy": 30.0, "rms": np.sqrt(7.5),
                "root_square_amplitude": rsa, "std": np.sqrt(1.25), "peak_coefficient": 4 / np.sqrt(7.5),
                "shape_coefficient": np.sqrt(7.5) / 2.5, "skewness": 0.0, "impulse_factor": 1.6, "margin_factor": 4 / rsa,
                "kurtosis": 2.5625 / 1.5625}
    for name, value in expected.items():
        assert f[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name


def test_hand_computed_signed_window():
    f = td([-2.0, 0.0, 0.0, 2.0, 5.0])
    assert f["mean"] == pytest.approx(1.0)
    assert f["average_amplitude"] == pytest.approx(9 / 5)
    assert f["energy"] == pytest.approx(33.0)
    assert f["variance"] == pytest.approx((9 + 1 + 1 + 1 + 16) / 5)
    assert f["impulse_factor"] == pytest.approx(5 / (9 / 5))
    m2, m3 = 28 / 5, (-27 - 1 - 1 + 1 + 64) / 5
    assert f["skewness"] == pytest.approx(m3 / m2 ** 1.5)


@pytest.mark.parametrize("n", [3, 35, 700])
def test_agrees_with_numpy_and_scipy(n):
    X = np.random.default_rng(n).gamma(2.0, 3.0, (50, n)) - 2.0
    F = time_domain_features(X)
    col = {name: F[:, i] for i, name in enumerate(TIME_DOMAIN_FEATURES)}
    np.testing.assert_allclose(col["mean"], X.mean(1), rtol=1e-12)
    np.testing.assert_allclose(col["variance"], X.var(1), rtol=1e-11)
    np.testing.assert_allclose(col["std"], X.std(1), rtol=1e-11)
    np.testing.assert_allclose(col["energy"], (X ** 2).sum(1), rtol=1e-12)
    np.testing.assert_allclose(col["rms"], np.sqrt((X ** 2).mean(1)), rtol=1e-12)
    np.testing.assert_allclose(col["skewness"], scipy.stats.skew(X, axis=1, bias=True), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(col["kurtosis"], scipy.stats.kurtosis(X, axis=1, fisher=False, bias=True), rtol=1e-10)
    np.testing.assert_allclose(col["peak_coefficient"], np.abs(X).max(1) / np.sqrt((X ** 2).mean(1)), rtol=1e-12)


def test_agrees_with_tsfresh_where_they_overlap(optional_module):
    fc = optional_module("tsfresh.feature_extraction.feature_calculators")
    rng = np.random.default_rng(7)
    for n in (5, 35, 140):
        for x in rng.normal(20.0, 2.0, (10, n)) + rng.gamma(1.0, 1.0, (10, n)):
            f = td(x)
            assert f["mean"] == pytest.approx(fc.mean(x), rel=1e-12)
            assert f["variance"] == pytest.approx(fc.variance(x), rel=1e-10)
            assert f["std"] == pytest.approx(fc.standard_deviation(x), rel=1e-10)
            assert f["energy"] == pytest.approx(fc.abs_energy(x), rel=1e-12)
            assert f["rms"] == pytest.approx(fc.root_mean_square(x), rel=1e-12)
            # tsfresh (pandas) reports the bias-corrected G1 and the bias-corrected *excess* G2.
            g1, b2 = f["skewness"], f["kurtosis"]
            assert g1 * np.sqrt(n * (n - 1)) / (n - 2) == pytest.approx(fc.skewness(x), rel=1e-8, abs=1e-12)
            G2 = ((n + 1) * (b2 - 3) + 6) * (n - 1) / ((n - 2) * (n - 3))
            assert G2 == pytest.approx(fc.kurtosis(x), rel=1e-8, abs=1e-10)


@pytest.mark.parametrize("shift", [-30.0, 0.5, 1e3])
def test_shape_features_ignore_a_shift(shift):
    x = np.random.default_rng(1).normal(0.0, 1.5, 200)
    a, b = td(x), td(x + shift)
    for name in SHAPE:
        assert b[name] == pytest.approx(a[name], rel=1e-8, abs=1e-10), name
    assert b["mean"] == pytest.approx(a["mean"] + shift)


@pytest.mark.parametrize("scale", [1e-3, 0.7, 250.0])
def test_dimensionless_features_ignore_the_scale(scale):
    x = np.random.default_rng(2).normal(3.0, 1.0, 150)
    a, b = td(x), td(scale * x)
    for name in DIMENSIONLESS:
        assert b[name] == pytest.approx(a[name], rel=1e-10), name
    assert b["variance"] == pytest.approx(scale ** 2 * a["variance"], rel=1e-10)
    flipped = td(-x)
    assert flipped["skewness"] == pytest.approx(-a["skewness"], rel=1e-10)
    assert flipped["kurtosis"] == pytest.approx(a["kurtosis"], rel=1e-10)


def test_edge_windows_have_documented_values():
    const = td([4.2] * 35)
    assert const["variance"] == 0.0 and const["std"] == 0.0 and const["skewness"] == 0.0 and const["kurtosis"] == 0.0
    assert const["peak_coefficient"] == const["shape_coefficient"] == const["impulse_factor"] == const["margin_factor"] == 1.0
    assert const["mean"] == pytest.approx(4.2) and const["rms"] == pytest.approx(4.2)
    assert const["energy"] == pytest.approx(35 * 4.2 ** 2)
    assert all(v == 0.0 for v in td([0.0] * 10).values())
    one = td([-3.0])
    assert one["mean"] == -3.0 and one["average_amplitude"] == 3.0 and one["kurtosis"] == 0.0 and one["impulse_factor"] == 1.0
    two = td([1.0, 3.0])
    assert two["skewness"] == 0.0 and two["kurtosis"] == 1.0 and two["variance"] == 1.0
    assert td([2.0, -2.0])["mean"] == 0.0 and td([2.0, -2.0])["impulse_factor"] == 1.0


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.integers(1, 40), elements=st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)))
def test_any_finite_window_gives_finite_features(x):
    F = extract_features(x[None, None, :], channels="fz_n", sample_rate_hz=7000.0).X
    assert np.isfinite(F).all()
    assert F[0, 1] >= 0 and F[0, 3] >= 0 and F[0, 12] >= 0


def test_float32_windows_are_computed_in_float64():
    X = np.random.default_rng(3).normal(20.0, 0.01, (20, 1, 140)).astype(np.float32)
    np.testing.assert_array_equal(extract_features(X, channels="fz_n", sample_rate_hz=7000.0).X,
                                  extract_features(X.astype(np.float64), channels="fz_n", sample_rate_hz=7000.0).X)


#: Names and rate always come from the data (or are given): never a silent fz_n or 7 kHz.
NAMED = {"channel_names": WRENCH_CHANNELS, "sample_rate_hz": 7000.0}


def _wrench_windows(n=12, T=70, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(0.0, 1.0, (n, 6, T)) + np.array([1, 2, 30, 0.1, 0.2, 0.3])[None, :, None]


def test_default_channels_are_all_of_the_data_and_all_channels_are_named():
    X = _wrench_windows()
    fm = extract_features(X, channels="fz_n", **NAMED)
    assert fm.channels == ("fz_n",) and fm.names == FEATURE_NAMES
    np.testing.assert_array_equal(fm.X, extract_features(X[:, 2:3, :], channels="fz_n", sample_rate_hz=7000.0).X)
    every = extract_features(X, **NAMED)
    assert every.X.shape == (12, 96) and every.names[0] == "fx_n:mean" and every.names[-1] == "tz_nm:slope_range"
    np.testing.assert_array_equal(extract_features(X, channels="all", **NAMED).X, every.X)
    np.testing.assert_array_equal(every.select([f"fz_n:{n}" for n in FEATURE_NAMES]).X, fm.X)
    two = extract_features(X, channels=["fx_n", 5], features=["std", "slope"], **NAMED)
    assert two.names == ("fx_n:std", "fx_n:slope", "tz_nm:std", "tz_nm:slope")


@pytest.mark.parametrize("kwargs, field", [({"sample_rate_hz": 7000.0}, "channel_names"),
                                           ({"channel_names": WRENCH_CHANNELS}, "sample_rate_hz")])
def test_an_unnamed_array_or_one_without_a_rate_is_an_error(kwargs, field):
    with pytest.raises(PhriInputError) as err:
        extract_features(_wrench_windows(n=2), **kwargs)
    assert err.value.field == field
    with pytest.raises(PhriInputError) as err:
        WindowFeatures(**kwargs).fit(_wrench_windows(n=2))
    assert err.value.field == field


def test_window_set_provenance_is_carried():
    X = _wrench_windows(n=4).astype(np.float32)
    ws = WindowSet(X=X, y=np.array([0, 1, 1, 0]), episode=np.array([0, 0, 1, 1]), start=np.arange(4) * 70,
                   channels=("fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm"), units=("N",) * 3 + ("N*m",) * 3,
                   label_names=("a", "b"), sample_rate_hz=1000.0, window_ms=70.0, metadata={"seed": 3})
    fm = extract_features(ws)
    assert fm.channels == ws.channels and fm.n_features == 96     # a window set: all its channels, its rate
    assert isinstance(fm, FeatureMatrix) and fm.y.tolist() == [0, 1, 1, 0] and fm.label_names == ("a", "b")
    assert fm.sample_rate_hz == 1000.0 and fm.window_ms == 70.0 and fm.metadata["windows"]["seed"] == 3
    assert fm.subset(np.array([1, 2])).episode.tolist() == [0, 1]


@pytest.mark.parametrize("kwargs, field", [
    ({"channels": "fq_n"}, "channels"), ({"channels": 9}, "channels"), ({"features": ["mean", "median"]}, "features"),
    ({"features": ["mean", "mean"]}, "features"), ({"sample_rate_hz": -1.0}, "sample_rate_hz"),
    ({"n_subwindows": 0}, "n_subwindows"), ({"channel_names": ["a", "b"]}, "channel_names")])
def test_bad_arguments_name_the_field(kwargs, field):
    with pytest.raises(PhriInputError) as err:
        extract_features(_wrench_windows(n=2), **{"channels": "fz_n", **NAMED, **kwargs})
    assert err.value.field == field


def test_non_finite_windows_are_rejected_with_their_index():
    X = _wrench_windows(n=5)
    X[3, 2, 10] = np.nan
    with pytest.raises(PhriInputError, match="index 3"):
        extract_features(X, channels="fz_n", **NAMED)
    extract_features(X, channels="fx_n", **NAMED)  # the bad sample is in another channel
    with pytest.raises(PhriInputError):
        extract_features(np.zeros((2, 35)), **NAMED)
    with pytest.raises(PhriInputError):
        time_domain_features(np.zeros((2, 0)))


def test_window_features_transformer():
    X = _wrench_windows()
    wf = WindowFeatures(features=["mean", "kurtosis", "slope_range"], channels="all", **NAMED).fit(X)
    assert wf.transform(X).shape == (12, 18) and wf.get_feature_names_out()[1] == "fx_n:kurtosis"
    assert wf.get_params()["channels"] == "all"
    np.testing.assert_array_equal(clone(wf).fit_transform(X), wf.transform(X))
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(wf)).transform(X), wf.transform(X))
    with pytest.raises(PhriInputError):
        wf.transform(X[:, :3, :])


def test_frame_features_are_features_of_each_frame_in_time_order():
    X = _wrench_windows(n=3, T=23)
    out = FrameFeatures(n_frames=4, channels="fz_n", **NAMED).fit_transform(X)   # frames of 5; the oldest 3 dropped
    assert out.shape == (3, 16, 4)
    for j in range(4):
        frame = X[:, :, 3 + 5 * j: 3 + 5 * (j + 1)]
        np.testing.assert_array_equal(out[:, :, j], extract_features(frame, channels="fz_n", **NAMED).X)
    single = FrameFeatures(n_frames=1, channels="fz_n", **NAMED).fit_transform(X)
    np.testing.assert_array_equal(single[:, :, 0], WindowFeatures(channels="fz_n", **NAMED).fit_transform(X))
    with pytest.raises(PhriInputError):
        FrameFeatures(n_frames=24, **NAMED).fit(X)


def test_transformers_work_in_a_pipeline_and_clone():
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1], 40)
    X = rng.normal(10.0, 1.0, (80, 6, 35))
    X[y == 1, 2, :] += np.linspace(0, 5, 35)  # class 1: the normal force ramps up
    pipe = Pipeline([("features", WindowFeatures(channels="fz_n", **NAMED)),
                     ("forest", RandomForestClassifier(n_estimators=20, random_state=0))])
    pipe.fit(X[::2], y[::2])
    assert pipe.score(X[1::2], y[1::2]) > 0.9
    twin = clone(pipe)
    assert twin.get_params()["features__channels"] == "fz_n"
    frames = Pipeline([("frames", FrameFeatures(n_frames=5, channels="fz_n", **NAMED))]).fit(X)
    assert frames.transform(X).shape == (80, 16, 5)
    twin_frames = clone(frames)
    assert twin_frames.get_params()["frames__n_frames"] == 5
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(frames)).transform(X), frames.transform(X))
