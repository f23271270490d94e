"""Online evaluation: reaction times, false human decisions and time to fault, on hand-made and simulated streams."""

from __future__ import annotations

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.recording import WRENCH_CHANNELS
from phri.grinding import simulate, window_dataset
from phri.models import StateModel
from phri.online import Decision, OnlineClassifier
from phri.online.evaluate import DecisionTrace, evaluate_online, reaction_times, stream_recording, time_to_fault
from phri.online.scoring import change_points, continuous_scores, distance_to

NAMES = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")
FS = 1000.0


def trace_of(decided: list[int], index: list[int], true: np.ndarray, latency_s=None) -> DecisionTrace:
    ds = [Decision(i / FS, i, i, "x" if k >= 0 else "fault", k, None, k < 0, k < 0, None, 0.0) for k, i in zip(decided, index)]
    return DecisionTrace.from_decisions(ds, true, NAMES, 1e-3, 5, latency_s=latency_s)


def test_continuous_scores_of_a_hand_built_sequence():
    # idle 0-199, cutting_in 200-399, collaborative 400-499, stable_cutting 500-999; one decision per 1 ms sample
    true = np.repeat([0, 1, 4, 3], [200, 200, 100, 500])
    decided = true.copy()
    decided[200:220] = 0        # 20 late at the cut-in (within 50 ms of the change)
    decided[500:540] = 4        # 40 false contacts just after the push ends (within 100 ms of it)
    decided[800:810] = 4        # 10 false contacts far from any contact
    decided[700] = 0            # one wrong state, far from every change
    decided[900] = -1           # one fault: counted wrong per decision
    index = np.arange(1000)
    s = continuous_scores(trace_of(decided.tolist(), index.tolist(), true, latency_s=np.arange(1000) * 1e-6),
                          true, FS, episode=np.repeat([0, 1], 500))
    assert s["per_decision_accuracy"] == pytest.approx(928 / 1000)
    # where they lie: the near ones in the second pass's first 40 ms, the far ones in its 300th ms
    assert [(r["pass"], r["decisions_near"], r["decisions_elsewhere"]) for r in s["false_collaborative"]["by_pass"]] \
        == [(1, 40, 10)]
    # far (>= 50 samples from 200, 400, 500): 0-150, 250-350, 450, 550-999 = 703 decisions, 12 of them wrong
    assert s["n_decisions_away_from_transitions"] == 703
    assert s["accuracy_away_from_transitions"] == pytest.approx(691 / 703)
    assert (s["human_reaction_ms_p50"], s["human_reaction_ms_p95"], s["joins"], s["joins_missed"]) == (2.0, 2.0, 1, 0)
    minutes = 700 * 1e-3 / 60                      # robot-only grinding: 200 cutting_in + 500 stable_cutting decisions
    assert s["false_collaborative_per_min_near"] == pytest.approx(40 / minutes)
    assert s["false_collaborative_per_min_elsewhere"] == pytest.approx(10 / minutes)
    assert s["false_collaborative"]["per_minute"] == pytest.approx(50 / minutes)
    assert s["per_class_recall"] == {"idle": 1.0, "cutting_in": 0.9, "deformation_release": None,
                                     "stable_cutting": pytest.approx(448 / 500), "collaborative": 1.0}
    assert s["decision_latency_us_p99"] == pytest.approx(np.percentile(np.arange(1000), 99))


def test_a_short_contact_is_a_missed_join_and_unlabelled_decisions_are_not_scored():
    true = np.repeat([0, 4, 0, -1], [100, 4, 100, 20])       # a 4 ms push: too short for 3 stable decisions at 2 ms
    index = np.arange(0, 224, 2)
    decided = [int(true[i]) if true[i] >= 0 else 0 for i in index]
    s = continuous_scores(trace_of(decided, index.tolist(), true), true, FS)
    assert s["joins"] == 1 and s["joins_missed"] == 1 and s["human_reaction_ms_p50"] is None
    assert s["per_decision_accuracy"] == 1.0 and s["n_scored_decisions"] == 102
    assert s["false_collaborative_per_min_elsewhere"] is None          # no robot-only grinding at all


def test_change_points_include_episode_starts_and_distances_are_two_sided():
    labels = np.array([0, 0, 0, 0, 0, 0])
    assert change_points(labels).size == 0
    assert change_points(labels, np.array([0, 0, 0, 1, 1, 1])).tolist() == [3]
    assert distance_to(np.arange(6), np.array([3])).tolist() == [3, 2, 1, 0, 1, 2]
    assert np.isinf(distance_to(np.arange(3), np.array([], dtype=int))).all()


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
    m = StateModel(model="lstm", model_params={"n_iterations": 40, "hidden_size": 8, "dense_size": 8}).fit_windows(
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
    assert sum(r["decisions_near"] + r["decisions_elsewhere"] for r in fc["by_pass"]) == fc["decisions"]
    assert fc["robot_only_minutes"] == pytest.approx(grinding.sum() * 1e-3 / 60)
    for row in summary["reaction_time"].values():
        assert row["n"] == row["detected"] + row["missed"]
        if row["detected"]:
            assert 0 <= row["median_ms"] <= row["p95_ms"] <= row["max_ms"]
    assert summary["time_to_fault_ms"] == {"status": 0.0}
    # per decision, a fault is wrong; the non-fault accuracy leaves it out
    right = (trace.label == trace.true_label) & ~trace.fault & (trace.true_label >= 0)
    assert summary["per_decision_accuracy"] == pytest.approx(right.sum() / np.sum(trace.true_label >= 0))
    assert summary["per_decision_accuracy"] <= summary["accuracy"]
    assert summary["false_collaborative_per_min_near"] + summary["false_collaborative_per_min_elsewhere"] == \
        pytest.approx(fc["per_minute"])
    assert summary["joins_missed"] == summary["human_contact"]["missed"]
    assert summary["decision_latency_us_p99"] >= summary["decision_latency_us_p50"] > 0


def test_stream_recording_resets_and_repeats(classifier, episode):
    a = stream_recording(classifier, episode)
    b = stream_recording(classifier, episode, block_size=13)
    common, ia, ib = np.intersect1d(a.index, b.index, return_indices=True)
    assert common.size > 0.4 * a.n_decisions
    np.testing.assert_allclose(a.probabilities[ia], b.probabilities[ib], rtol=0, atol=1e-12, equal_nan=True)


def _direct_decisions(classifier, recording, block_size):
    """The reference: the pass's wrench fed to ``classifier.update`` block by block, each block arriving at
    its newest sample's time (what ``stream_recording`` did before it went through a StreamSession)."""
    from phri.sensors.base import SampleBlock
    from phri.sensors.replay import _continuous_time

    classifier.reset()
    t, w = _continuous_time(recording), recording.select(WRENCH_CHANNELS).samples
    out = []
    for a in range(0, recording.n_samples, block_size):
        b = min(a + block_size, recording.n_samples)
        out.extend(classifier.update(SampleBlock(time_s=t[a:b], samples=w[a:b], sequence=np.arange(a, b),
                                                 status=np.zeros(b - a, np.uint32), receive_time_s=float(t[b - 1]))))
    return out


@pytest.mark.parametrize("block_size", [7, 10])
def test_the_session_path_decides_as_a_direct_classifier_loop(classifier, episode, block_size, monkeypatch):
    import dataclasses as dc

    from phri.online import session

    n = 9000                                       # 1.3 s of a pass, with a fault in it
    short = dc.replace(episode, samples=episode.samples[:n].copy(), time_s=episode.time_s[:n],
                       labels=episode.labels[:n], episode=episode.episode[:n])
    short.samples[4000, 2] = 10 * classifier.fault_config.wrench_range[2]   # a saturated sample
    used, session_run = [], session.StreamSession.run
    monkeypatch.setattr(session.StreamSession, "run", lambda self, **kw: used.append(self) or session_run(self, **kw))
    trace = stream_recording(classifier, short, block_size=block_size)
    assert len(used) == 1 and used[0].log is None                   # it went through one StreamSession, no log
    direct = _direct_decisions(classifier, short, block_size)
    assert trace.n_decisions == len(direct) > 1000
    for k, d in enumerate(direct):                                  # decision for decision
        assert (trace.index[k], trace.time_s[k], trace.label[k], trace.fault[k], trace.source[k]) == \
            (d.index, d.time_s, d.label, d.fault, d.source)
        if d.probabilities is None:
            assert np.isnan(trace.probabilities[k]).all()
        else:
            np.testing.assert_array_equal(trace.probabilities[k], d.probabilities)
    assert trace.fault.any() and not trace.fault.all()
    np.testing.assert_array_equal(trace.true_label, short.labels[[d.index for d in direct]])
    assert np.all(trace.latency_s > 0) and trace.latency_s.size == trace.n_decisions


def test_evaluate_online_cli_prints_one_json_object_and_refuses_old_results_before_work(classifier, tmp_path, capsys,
                                                                                         monkeypatch):
    import json

    from phri.cli import run

    model = classifier.model.save(tmp_path / "m.pt")
    out = tmp_path / "eval"
    args = ["grinding", "evaluate-online", "-m", str(model), "-n", "1", "--seed", "11", "-o", str(out), "--json"]
    assert run(args) == 0
    printed = json.loads(capsys.readouterr().out)            # stdout holds exactly one JSON object
    for key in ("per_decision_accuracy", "accuracy_away_from_transitions", "human_reaction_ms_p50",
                "human_reaction_ms_p95", "joins_missed", "false_collaborative_per_min_elsewhere",
                "false_collaborative_per_min_near", "decision_latency_us_p99"):
        assert key in printed
    assert printed == json.loads((out / "results.json").read_text())
    assert (out / "timeline.png").read_bytes()[:4] == b"\x89PNG"

    def no_work(*args, **kwargs):
        raise AssertionError("simulated before refusing the existing output")

    monkeypatch.setattr("phri.cli.grinding.simulate_with_progress", no_work)
    assert run(args) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_a_recording_at_another_rate_is_resampled_onto_the_models_grid(classifier):
    import dataclasses as dc

    from phri.grinding import GrindingConfig

    slow = simulate(dc.replace(GrindingConfig(), sensor_rate_hz=1000.0), n_episodes=1, seed=12)
    with pytest.raises(PhriInputError, match="sample_rate_hz"):
        evaluate_online(classifier, slow, failures=(), n_resamples=0)   # another rate: refused unless asked
    from phri.grinding.ceiling import causal_ceiling_release_stable

    summary, trace = evaluate_online(classifier, slow, failures=(), n_resamples=0, resample=True,
                                     causal_ceiling=causal_ceiling_release_stable)
    assert summary["resampled_from_hz"] == 1000.0
    assert summary["n_samples"] == pytest.approx(slow.duration_s * 7000.0, abs=8)
    assert summary["causal_ceiling_release_stable"] is None      # labels no longer those of the simulated passes
