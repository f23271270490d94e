"""Feature selection (Spearman grouping, RF-RFE), its report, the feature file and the CLI."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
import scipy.stats
from sklearn.base import clone
from sklearn.ensemble import RandomForestClassifier
from sklearn.pipeline import Pipeline
from sklearn.utils.estimator_checks import parametrize_with_checks

from phri.errors import PhriInputError
from phri.features import (
    FEATURE_NAMES,
    PAPER_SELECTION,
    FeatureMatrix,
    RandomForestRFE,
    SpearmanFilter,
    WindowFeatures,
    extract_features,
    read_features,
    select_features,
    spearman_matrix,
    write_features,
)
from phri.features.names import parse_feature_names
from phri.features.selection import redundancy_groups
from phri.io import write_windows
from phri.recording import WRENCH_CHANNELS
from phri.windows import WindowSet


@parametrize_with_checks([SpearmanFilter(), RandomForestRFE(n_estimators=5)])
def test_sklearn_contract(estimator, check):
    check(estimator)


def labelled_features(n=300, seed=0):
    """Columns: 0 informative, 1 = exp(0) (redundant), 2 weakly informative, 3 noise, 4 = -0 + tiny noise."""
    rng = np.random.default_rng(seed)
    y = rng.integers(0, 3, n)
    a = y + 0.4 * rng.normal(size=n)
    X = np.stack([a, np.exp(a), 0.3 * y + rng.normal(size=n), rng.normal(size=n), -a + 1e-3 * rng.normal(size=n)], axis=1)
    return X, y


def test_spearman_matrix_agrees_with_scipy():
    X, _ = labelled_features()
    X = np.column_stack([X, np.round(X[:, 3])])  # with ties
    np.testing.assert_allclose(spearman_matrix(X), scipy.stats.spearmanr(X).statistic, atol=1e-12)


def test_grouping_uses_the_strict_threshold_and_the_most_connected_representative():
    C = np.array([[1.0, 0.95, 0.2, 0.2],
                  [0.95, 1.0, 0.92, 0.91],
                  [0.2, 0.92, 1.0, 0.9],
                  [0.2, 0.91, 0.9, 1.0]])
    assert redundancy_groups(C, 0.9) == [[1, 0, 2, 3]]       # 1 has three partners above 0.9
    assert redundancy_groups(C, 0.95) == [[0], [1], [2], [3]]  # 0.95 is not above 0.95
    assert redundancy_groups(-C + 2 * np.eye(4), 0.9) == [[1, 0, 2, 3]]  # |rho|


def test_spearman_filter_keeps_one_per_group():
    X, y = labelled_features()
    sf = SpearmanFilter().fit(X)
    assert sf.groups_ == [[0, 1, 4], [2], [3]]
    assert sf.get_support().tolist() == [True, False, True, True, False]
    np.testing.assert_array_equal(sf.transform(X), X[:, [0, 2, 3]])
    assert list(sf.get_feature_names_out(["a", "b", "c", "d", "e"])) == ["a", "c", "d"]
    signed = SpearmanFilter(absolute=False).fit(X)
    assert [0, 1] in signed.groups_ and [4] in signed.groups_


def test_rfe_ranks_every_feature_and_is_reproducible():
    X, y = labelled_features()
    a = RandomForestRFE(n_estimators=30, random_state=3).fit(X, y)
    b = RandomForestRFE(n_estimators=30, random_state=3).fit(X, y)
    assert sorted(a.ranking_.tolist()) == [1, 2, 3, 4, 5]
    np.testing.assert_array_equal(a.ranking_, b.ranking_)
    np.testing.assert_array_equal(a.oob_scores_, b.oob_scores_)
    assert a.ranking_[3] == 5 or a.ranking_[3] == 4  # pure noise goes early
    assert a.ranking_[[0, 1, 4]].min() == 1            # an informative column is kept longest
    best = a.oob_scores_.max()
    assert a.n_features_ == int(np.flatnonzero(a.oob_scores_ >= best - a.tol)[0]) + 1
    assert a.get_support().sum() == a.n_features_
    two = RandomForestRFE(n_estimators=30, n_features_to_select=2).fit(X, y)
    assert two.transform(X).shape == (300, 2)


def test_rfe_reports_its_progress_and_rejects_bad_settings():
    X, y = labelled_features(n=60)
    calls = []
    RandomForestRFE(n_estimators=5).fit(X, y, callback=lambda step, total: calls.append((step, total)))
    assert calls == [(k, 5) for k in range(1, 6)]
    for bad in ({"n_features_to_select": 0}, {"n_features_to_select": 6}, {"n_features_to_select": "most"}, {"tol": 1.5}):
        with pytest.raises(PhriInputError):
            RandomForestRFE(n_estimators=5, **bad).fit(X, y)
    with pytest.raises(PhriInputError):
        SpearmanFilter(threshold=1.0).fit(X)


def test_selection_in_a_pipeline_from_raw_windows():
    rng = np.random.default_rng(1)
    y = np.repeat([0, 1, 2], 40)
    X = rng.normal(10.0, 1.0, (120, 6, 70))
    X[y == 1, 2, :] += np.linspace(0.0, 6.0, 70)
    X[y == 2, 2, :] *= 3.0
    pipe = Pipeline([("features", WindowFeatures(channels="fz_n", channel_names=WRENCH_CHANNELS, sample_rate_hz=7000.0)),
                     ("spearman", SpearmanFilter()),
                     ("rfe", RandomForestRFE(n_estimators=20)), ("forest", RandomForestClassifier(n_estimators=30, random_state=0))])
    pipe.fit(X[::2], y[::2])
    assert pipe.score(X[1::2], y[1::2]) > 0.9
    kept = pipe[:-1].get_feature_names_out()
    assert set(kept) <= set(FEATURE_NAMES) and 1 <= len(kept) < 16
    again = clone(pipe).fit(X[::2], y[::2])
    assert list(again[:-1].get_feature_names_out()) == list(kept)
    assert pickle.loads(pickle.dumps(pipe)).score(X[1::2], y[1::2]) == pipe.score(X[1::2], y[1::2])


def _window_set(n=150, T=70, seed=0):
    rng = np.random.default_rng(seed)
    y = np.arange(n) % 3
    X = rng.normal(0.0, 1.0, (n, 6, T)) + 20.0
    X[y == 1, 2, :] += np.linspace(0.0, 5.0, T)
    X[y == 2, 2, :] += 2.0 * np.sin(np.linspace(0, 6 * np.pi, T))
    return WindowSet(X=X.astype(np.float32), y=y, episode=np.arange(n) // 30, start=np.arange(n) * T,
                     channels=("fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm"), units=("N",) * 3 + ("N*m",) * 3,
                     label_names=("idle", "cutting_in", "collaborative"), sample_rate_hz=7000.0, window_ms=10.0,
                     metadata={"seed": 0})


def test_feature_file_round_trip_and_refusals(tmp_path):
    fm = extract_features(_window_set(), channels="fz_n")
    path = write_features(fm, tmp_path / "f.h5")
    back = read_features(path)
    np.testing.assert_array_equal(back.X, fm.X)
    assert back.names == fm.names and back.label_names == fm.label_names and back.window_ms == 10.0
    np.testing.assert_array_equal(back.y, fm.y)
    assert back.metadata["features"]["channels"] == ["fz_n"] and back.metadata["windows"]["seed"] == 0
    with pytest.raises(PhriInputError):
        write_features(fm, path)                       # exists, no overwrite
    bare = read_features(write_features(FeatureMatrix(np.zeros((2, 1)), ("mean",)), tmp_path / "bare.h5"))
    assert bare.y.tolist() == [-1, -1] and bare.window_ms is None
    write_windows(_window_set(n=3), tmp_path / "w.h5")
    with pytest.raises(PhriInputError, match="format"):
        read_features(tmp_path / "w.h5")
    with pytest.raises(PhriInputError):
        read_features(tmp_path / "missing.h5")


def test_selection_report_beside_the_paper(tmp_path):
    fm = extract_features(_window_set(), channels="fz_n")
    report = select_features(fm, n_estimators=20, random_state=0)
    again = select_features(fm, n_estimators=20, random_state=0)
    assert report.selected == again.selected and dict(report.ranking) == dict(again.ranking)
    kept = set(report.spearman_kept)
    assert kept | {m for _, members in report.groups for m in members} == set(FEATURE_NAMES)
    assert set(report.ranking) == kept and set(report.selected) <= kept
    comp = report.paper_comparison()
    assert comp["paper_selection"] == list(PAPER_SELECTION)
    assert set(comp["in_both"]) | set(comp["only_ours"]) == set(report.selected)
    paths = report.write(tmp_path / "sel")
    data = json.loads(paths["json"].read_text())
    assert data["selected"] == list(report.selected) and len(data["correlation"]) == 16
    assert "paper" in data and data["config"]["random_state"] == 0
    assert paths["correlation"].read_bytes()[:4] == b"\x89PNG" and paths["rfe"].stat().st_size > 0
    assert "| 14 | slope |" in paths["markdown"].read_text()
    with pytest.raises(PhriInputError):
        report.write(tmp_path / "sel")
    unlabelled = FeatureMatrix(fm.X, fm.names)
    with pytest.raises(PhriInputError, match="labelled"):
        select_features(unlabelled)


def test_cli_features_and_select(tmp_path):
    from phri.cli._apps import run

    write_windows(_window_set(), tmp_path / "w.h5")
    assert run(["grinding", "features", str(tmp_path / "w.h5"), "--out", str(tmp_path / "f.h5"),
                "--channel", "fz_n"]) == 0
    fm = read_features(tmp_path / "f.h5")
    assert fm.X.shape == (150, 16) and fm.y.tolist()[:3] == [0, 1, 2]
    assert run(["grinding", "features", str(tmp_path / "w.h5"), "--out", str(tmp_path / "f.h5")]) == 2  # exists
    assert run(["grinding", "features", str(tmp_path / "w.h5"), "--out", str(tmp_path / "all.h5"),
                "--features", "mean,slope"]) == 0                     # default: every channel of the windows
    assert read_features(tmp_path / "all.h5").names[:2] == ("fx_n:mean", "fx_n:slope")
    assert run(["grinding", "select", str(tmp_path / "all.h5"), "--out-dir", str(tmp_path / "pairs"),
                "--n-estimators", "10"]) == 0
    pairs = json.loads((tmp_path / "pairs" / "selection.json").read_text())
    assert pairs["selected"] and all(":" in n for n in pairs["selected"])
    assert parse_feature_names(",".join(pairs["selected"]), WRENCH_CHANNELS) == tuple(pairs["selected"])
    assert next(iter(pairs["axes"])) == "fz_n"                      # only the normal force tells the classes apart
    assert run(["grinding", "select", str(tmp_path / "f.h5"), "--out-dir", str(tmp_path / "sel"),
                "--n-estimators", "10", "--n-features", "3"]) == 0
    data = json.loads((tmp_path / "sel" / "selection.json").read_text())
    assert len(data["selected"]) == 3
    assert run(["grinding", "select", str(tmp_path / "w.h5"), "--out-dir", str(tmp_path / "x")]) == 2  # not a feature file
