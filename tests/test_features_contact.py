"""The contact-dynamics features ΔF_h (slope), ΔḞ_h (slope_rate) and ΔF̄_h (slope_range, Eq. 11)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats

from phri import grinding
from phri.features import CONTACT_FEATURES, contact_features, extract_features
from phri.features.contact_dynamics import subwindow_bounds

FS = 7000.0


def cf(x, fs=FS, n_subwindows=4) -> dict[str, float]:
    return dict(zip(CONTACT_FEATURES, contact_features(np.atleast_2d(np.asarray(x, dtype=float)), fs, n_subwindows)[0]))


def test_a_linear_rise_has_its_slope_and_no_curvature_or_spread():
    t = np.arange(140) / FS
    f = cf(3.0 + 250.0 * t)                 # cutting-in: force rising linearly at 250 N/s
    assert f["slope"] == pytest.approx(250.0, rel=1e-10)
    assert f["slope_rate"] == pytest.approx(0.0, abs=1e-6)
    assert f["slope_range"] == pytest.approx(0.0, abs=1e-6)


def test_a_parabola_gives_its_second_derivative_and_mid_window_slope():
    t = np.arange(70) / FS
    a, b = -4e5, 120.0                       # F = a t^2 + b t
    f = cf(a * t ** 2 + b * t)
    assert f["slope"] == pytest.approx(b + 2 * a * t.mean(), rel=1e-9)
    assert f["slope_rate"] == pytest.approx(abs(2 * a), rel=1e-9)
    # Sub-window LS slopes of a parabola are the derivative at each sub-window's centre.
    bounds = subwindow_bounds(70)
    centres = [t[lo:hi].mean() for lo, hi in zip(bounds[:-1], bounds[1:])]
    slopes = [b + 2 * a * c for c in centres]
    assert f["slope_range"] == pytest.approx(max(slopes) - min(slopes), rel=1e-9)


def test_slope_range_of_a_bent_line_is_the_change_of_slope():
    x = np.concatenate([np.arange(20) * 1.0, 19 + np.arange(1, 21) * -2.0])  # +1 then -2 per sample
    f = cf(x, fs=1.0, n_subwindows=2)
    assert f["slope_range"] == pytest.approx(3.0, rel=1e-12)


def test_agrees_with_scipy_numpy_and_tsfresh_fits(optional_module):
    rng = np.random.default_rng(0)
    X = np.cumsum(rng.normal(0, 1, (20, 140)), axis=1) + 30.0
    F = contact_features(X, FS)
    t = np.arange(140) / FS
    for x, f in zip(X, F):
        assert f[0] == pytest.approx(scipy.stats.linregress(t, x).slope, rel=1e-9)
        assert f[1] == pytest.approx(abs(2 * np.polyfit(t, x, 2)[0]), rel=1e-7)
        sub = [scipy.stats.linregress(t[lo:hi], x[lo:hi]).slope for lo, hi in zip(subwindow_bounds(140)[:-1], subwindow_bounds(140)[1:])]
        assert f[2] == pytest.approx(max(sub) - min(sub), rel=1e-9)
    fc = optional_module("tsfresh.feature_extraction.feature_calculators")
    for x, f in zip(X, F):
        (_, slope_per_sample), = fc.linear_trend(x, [{"attr": "slope"}])
        assert f[0] == pytest.approx(slope_per_sample * FS, rel=1e-9)


def test_units_and_invariances():
    x = np.random.default_rng(1).normal(0, 1, 35).cumsum()
    base = cf(x)
    assert cf(x, fs=2 * FS)["slope"] == pytest.approx(2 * base["slope"])
    assert cf(x, fs=2 * FS)["slope_rate"] == pytest.approx(4 * base["slope_rate"])
    shifted = cf(x + 40.0)
    scaled = cf(-3.0 * x)
    for name in CONTACT_FEATURES:
        assert shifted[name] == pytest.approx(base[name], rel=1e-9, abs=1e-9), name
    assert scaled["slope"] == pytest.approx(-3 * base["slope"], rel=1e-10)
    assert scaled["slope_rate"] == pytest.approx(3 * base["slope_rate"], rel=1e-10)
    assert scaled["slope_range"] == pytest.approx(3 * base["slope_range"], rel=1e-10)
    assert base["slope_rate"] >= 0 and base["slope_range"] >= 0


@pytest.mark.parametrize("x", [[5.0], [0.0] * 35, [7.5] * 140, [-2.0] * 3])
def test_constant_and_single_sample_windows_are_zero(x):
    assert all(v == 0.0 for v in cf(x).values())


def test_very_short_windows():
    assert subwindow_bounds(2).tolist() == [0, 2] and subwindow_bounds(7).tolist() == [0, 2, 4, 7]
    two = cf([1.0, 3.0], fs=1.0)
    assert two == {"slope": 2.0, "slope_rate": 0.0, "slope_range": 0.0}
    three = cf([0.0, 1.0, 4.0], fs=1.0)
    assert three["slope"] == pytest.approx(2.0) and three["slope_rate"] == pytest.approx(2.0)
    assert np.isfinite(contact_features(np.random.default_rng(0).normal(size=(50, 4)), FS)).all()


def test_contact_features_separate_collaborative_from_cutting_in_on_simulated_data():
    """Each of the three beats chance on the simulator's windows (the paper's shuffled-window protocol)."""
    rec = grinding.simulate(grinding.GrindingConfig(), n_episodes=6, seed=0)
    ws = grinding.window_dataset(rec, window_ms=20, n_windows=1000, seed=0)
    fm = extract_features(ws, channels="fz_n", features=list(CONTACT_FEATURES))
    cutting_in = grinding.GRINDING_STATES.index("cutting_in")
    collaborative = grinding.GRINDING_STATES.index("collaborative")
    pick = np.isin(fm.y, [cutting_in, collaborative])
    X, y = fm.X[pick], (fm.y[pick] == collaborative).astype(int)
    assert 0 < y.mean() < 1
    for j, name in enumerate(CONTACT_FEATURES):
        # Two-sample Kolmogorov-Smirnov: the best threshold on this feature beats chance (either direction).
        result = scipy.stats.ks_2samp(X[y == 0, j], X[y == 1, j])
        assert result.pvalue < 1e-3, f"{name}: D = {result.statistic:.3f}, p = {result.pvalue:.2g}"
