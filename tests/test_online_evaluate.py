"""Online evaluation: reaction times, false human decisions and time to fault, on hand-made and simulated streams."""

from __future__ import annotations

import numpy as np
import pytest

from phri.grinding import simulate, window_dataset
from phri.models import StateModel
from phri.online import Decision, OnlineClassifier
from phri.online.evaluate import DecisionTrace, evaluate_online, reaction_times, stream_recording, time_to_fault

NAMES = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")
FS = 1000.0


def trace_of(decided: list[int], index: list[int], true: np.ndarray) -> DecisionTrace:
    ds = [Decision(i / FS, i, i, "x" if k >= 0 else "fault", k, None, k < 0, k < 0, None, 0.0) for k, i in zip(decided, index)]
    return DecisionTrace.from_decisions(ds, true, NAMES, 1e-3, 5)


def test_reaction_time_is_the_kth_consecutive_correct_decision():
    true = np.repeat([0, 4, 3], [100, 100, 100])  # idle -> collaborative at 100, -> stable_cutting at 200
    index = list(range(0, 300, 5))
    decided = [0 if i < 100 else (4 if i < 200 else 3) for i in index]
    decided[index.index(120)] = 3  # one wrong decision inside the collaborative run breaks the streak
    rt = reaction_times(trace_of(decided, index, true), true, FS, stable_decisions=3)
    # collaborative: decisions 100,105,110,115 right, 120 wrong, 125,130,135 right -> stable at 110 (k = 3)
    assert rt["idle->collaborative"] == {"n": 1, "missed": 0, "detected": 1, "median_ms": 10.0, "p95_ms": 10.0, "max_ms": 10.0,
                                        "times_ms": [10.0]}
    assert rt["collaborative->stable_cutting"]["median_ms"] == 10.0
    rt5 = reaction_times(trace_of(decided, index, true), true, FS, stable_decisions=5)
    assert rt5["idle->collaborative"]["median_ms"] == 45.0  # 125..145 is the first run of five


def test_a_run_that_ends_before_a_stable_decision_is_missed_and_unlabelled_gaps_are_skipped():
    true = np.repeat([0, -1, 1, 0], [50, 10, 12, 50])  # a 12-sample cutting_in run after an unlabelled gap
    index = list(range(0, 122, 5))
    decided = [0] * len(index)
    rt = reaction_times(trace_of(decided, index, true), true, FS, stable_decisions=3)
    assert rt["idle->cutting_in"]["missed"] == 1 and rt["idle->cutting_in"]["median_ms"] is None
    assert rt["cutting_in->idle"]["detected"] == 1


@pytest.fixture(scope="module")
def classifier():
    rec = simulate(n_episodes=3, seed=0)
    m = StateModel(model_params={"n_iterations": 40, "hidden_size": 8, "dense_size": 8}).fit_windows(
        window_dataset(rec, 5, n_windows=500))
    return OnlineClassifier(m)


@pytest.fixture(scope="module")
def episode():
    return simulate(n_episodes=1, seed=11)


def test_time_to_fault_per_failure(classifier, episode):
    fs = episode.sample_rate_hz
    for failure in ("nan", "saturation", "status"):  # flagged at the corrupted sample itself
        assert time_to_fault(classifier, episode, failure) == 0.0
    gap = time_to_fault(classifier, episode, "sequence_gap", gap_samples=5)
    assert gap == pytest.approx(5 / fs)  # detected at the first sample after the gap
    stale = time_to_fault(classifier, episode, "stale")
    limit = classifier.fault_config.stale_after_s
    assert limit - 1 / fs < stale <= limit + 1e-4  # the silence exceeds stale_after_s, polled every 0.1 ms


def test_evaluate_online_on_a_continuous_episode(classifier, episode):
    summary, trace = evaluate_online(classifier, episode, failures=("status",))
    assert trace.n_decisions == episode.n_samples // classifier.hop_samples
    assert np.all(np.diff(trace.index) == classifier.hop_samples)
    assert summary["fault_decisions"] == (classifier.fault_config.recovery_samples - 1) // classifier.hop_samples
    assert 0.0 <= summary["accuracy"] <= 1.0 and summary["coverage"] > 0.99
    # the accuracy is the one of the decisions against the newest samples' labels
    scored = (trace.true_label >= 0) & ~trace.fault
    assert summary["accuracy"] == pytest.approx(np.mean(trace.label[scored] == trace.true_label[scored]))
    fc = summary["false_collaborative"]
    grinding = np.isin(trace.true_label, [1, 2, 3])
    assert fc["decisions"] == int(np.sum(grinding & (trace.label == 4)))
    assert fc["robot_only_minutes"] == pytest.approx(grinding.sum() * 1e-3 / 60)
    for row in summary["reaction_time"].values():
        assert row["n"] == row["detected"] + row["missed"]
        if row["detected"]:
            assert 0 <= row["median_ms"] <= row["p95_ms"] <= row["max_ms"]
    assert summary["time_to_fault_ms"] == {"status": 0.0}


def test_stream_recording_resets_and_repeats(classifier, episode):
    a = stream_recording(classifier, episode)
    b = stream_recording(classifier, episode, block_size=13)
    common, ia, ib = np.intersect1d(a.index, b.index, return_indices=True)
    assert common.size > 0.4 * a.n_decisions
    np.testing.assert_allclose(a.probabilities[ia], b.probabilities[ib], rtol=0, atol=1e-12, equal_nan=True)
