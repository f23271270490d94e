"""phri.experiments.contact_edges: false contacts near a push placed at its edges, and the figure of one push."""

from __future__ import annotations

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.experiments.contact_edges import contact_edge_errors, plot_contact_edges
from phri.online import Decision
from phri.online.evaluate import DecisionTrace

NAMES = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")


def _trace(decided, labels):
    ds = [Decision(i / 1e3, i, i, NAMES[k], k, None, False, False, None, 0.0) for i, k in enumerate(decided)]
    return DecisionTrace.from_decisions(ds, labels, NAMES, 1e-3, 5)


@pytest.fixture()
def push():
    labels = np.array([3] * 200 + [4] * 100 + [3] * 200)
    force = np.r_[np.linspace(0, 0.99, 200), np.full(100, 5.0), np.linspace(0.49, 0, 200)]
    # early by 5, late by 7, and a separate 4-decision re-trigger 50 ms after the end
    decided = [3] * 195 + [4] * 112 + [3] * 43 + [4] * 4 + [3] * 146
    return _trace(decided, labels), labels, force


def test_edges_are_split_before_and_after_and_a_retrigger_is_separate(push):
    trace, labels, force = push
    e = contact_edge_errors(trace, labels, force, 1000.0)
    assert (e["false_near_decisions"], e["before_onset"], e["after_end"]) == (16, 5, 11)
    assert (e["attached"], e["separate"]) == (12, 4)
    lo, mid, hi = e["before_onset_force_n_p10_p50_p90"]
    assert 0.9 < lo <= mid <= hi < 1.0                  # just under the labels' 1 N onset
    assert max(e["after_end_force_n_p10_p50_p90"]) < 0.5   # under the 0.5 N end
    # a perfect detector has nothing near its edges
    assert contact_edge_errors(_trace(labels.tolist(), labels), labels, force, 1000.0)["false_near_decisions"] == 0


def test_the_figure_is_a_png_written_whole(push, tmp_path):
    trace, labels, force = push
    out = plot_contact_edges(trace, labels, force, 1000.0, tmp_path / "edges.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(PhriInputError, match="does not exist yet"):
        plot_contact_edges(trace, labels, force, 1000.0, out)


def test_the_release_figure_shows_the_push_held_longest_and_each_detectors_hold(tmp_path):
    from phri.experiments.contact_edges import held_past_end, plot_release
    from phri.models.contact_detector import ContactDetectorConfig

    # a contact held 30 samples past the first push's end, none past the second's
    contact = np.zeros(400, bool)
    contact[50:130] = True
    contact[250:300] = True
    labels = np.full(400, 3)
    labels[50:100] = 4
    labels[250:300] = 4
    assert held_past_end(contact, labels, 4).tolist() == [30, 0]
    assert held_past_end(contact, np.full(400, 3), 4).size == 0
    rng = np.random.default_rng(0)
    n = 7000
    x = rng.normal(0, [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3], (n, 6)) + [20, 8, 1, 0, 1, 0]
    x[4000:5000, 3] += 0.2                                  # a push's torque about x
    labels = np.full(n, 3)
    labels[4000:5000] = 4
    force = np.where(labels == 4, 5.0, 0.0)
    cfgs = {"a": ContactDetectorConfig(threshold=60.0), "b": ContactDetectorConfig(threshold=60.0, ratio_lowpass_hz=0.0)}
    out = plot_release(x, np.zeros(n, bool), labels, force, 7000.0, cfgs, tmp_path / "release.png", human=4)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(PhriInputError, match="does not exist yet"):
        plot_release(x, np.zeros(n, bool), labels, force, 7000.0, cfgs, out, human=4)


def test_the_detector_alone_trades_near_push_contact_for_latency_and_the_tradeoff_figure_is_written(tmp_path):
    from phri.experiments.contact_edges import detector_alone, plot_tradeoff
    from phri.grinding import simulate
    from phri.models.contact_detector import DETECTOR_CHANNELS, ContactDetectorConfig

    rec = simulate(n_episodes=4, seed=11)
    x = np.ascontiguousarray(rec.select(list(DETECTOR_CHANNELS)).samples)
    rows = {f"threshold: {h:g}": detector_alone(x, rec.labels, rec.label_names, rec.sample_rate_hz,
                                                ContactDetectorConfig(threshold=h)) for h in (1500.0, 25000.0)}
    low, high = rows["threshold: 1500"], rows["threshold: 25000"]
    assert low["pushes"] >= 2 and low["elsewhere_ms_per_min"] == 0.0
    # a later onset: less contact before the labels' 1 N, paid for in onset time
    assert high["near_before_onset_ms_per_min"] < low["near_before_onset_ms_per_min"]
    assert high["onset_ms_p50_p95"][1] > low["onset_ms_p50_p95"][1]
    out = plot_tradeoff(rows, tmp_path / "t.png", chosen="threshold: 1500")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
