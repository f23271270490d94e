"""No blind start-up: a short-context model decides until the main window is clean; both saved in one file."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri.models import load_state_model
from phri.online import OnlineClassifier
from phri.online.classifier import START_UP_SOURCE
from phri.online.evaluate import evaluate_online, stream_recording
from phri.recording import Recording


@pytest.fixture(scope="module")
def recording(tiny_context):
    return tiny_context["rec"]


def _prefix(rec: Recording, n: int) -> Recording:
    """The first ``n`` samples of ``rec`` (the stream's start: what a test needs of it)."""
    return dataclasses.replace(rec, samples=rec.samples[:n], time_s=rec.time_s[:n], episode=rec.episode[:n],
                               labels=rec.labels[:n])


def _passes(rec: Recording, n: int) -> Recording:
    """The first ``n`` passes of ``rec``."""
    return _prefix(rec, int(np.flatnonzero(rec.episode == rec.episodes[n])[0]))


@pytest.fixture(scope="module")
def model_file(tiny_context):
    return tiny_context["path"]


def test_the_file_holds_the_start_up_model_and_the_detector(model_file):
    m = load_state_model(model_file)
    assert m.start_up_model_.window_ms == 100.0 and m.start_up_model_.n_timesteps_in_ == 700
    assert m.n_timesteps_in_ == 14_000 and m.contact_detector_["config"]["threshold"] > 0


@pytest.fixture(scope="module")
def evaluated(model_file, recording):
    """The first two passes (16 s: the 2 s context, its recovery and a pass change) through the default classifier,
    scored: ``(classifier, summary, trace)``, shared by the tests that read the start-up's decisions."""
    clf = OnlineClassifier(model_file)
    summary, trace = evaluate_online(clf, _passes(recording, 2), failures=(), n_resamples=20)
    return clf, summary, trace


def test_decisions_from_100_ms_on_the_start_up_model_until_the_context_is_full(model_file, recording, evaluated):
    clf, _, trace = evaluated
    first = trace.index[~trace.fault][0]
    assert first < 800                                         # blind for 100 ms, not 2 s
    sources = trace.source[~trace.fault]
    idx = trace.index[~trace.fault]
    assert set(sources[idx < 13_999]) <= {START_UP_SOURCE, "contact_detector"}
    # the main model once its 2 s are clean: the monitor's first recovery_samples count as not yet clean
    assert START_UP_SOURCE not in set(sources[idx >= 14_000 + clf.fault_config.recovery_samples])
    blind = OnlineClassifier(model_file, start_up_model=False)
    assert stream_recording(blind, _prefix(recording, 21_000)).index[0] >= 0
    assert blind.fault_config.recovery_samples >= 14_000


def test_after_a_fault_the_start_up_model_bridges_the_context(model_file, recording):
    rec = recording
    clf = OnlineClassifier(model_file)
    x = rec.samples.copy()
    x[30_000, 2] = np.nan                                      # one corrupt sample mid-stream
    for a in range(0, 60_000, 7):
        t = rec.time_s[a:a + 7]
        out = clf.update(x[a:a + 7], time_s=t, receive_time_s=t[-1])
        for d in out:
            if 30_000 + 800 <= d.index < 30_000 + 13_900:
                assert not d.fault and d.source in (START_UP_SOURCE, "contact_detector")
            if d.index >= 30_000 + 14_001 + clf.fault_config.recovery_samples:
                assert d.source != START_UP_SOURCE


def test_evaluate_online_scores_the_start_up_and_reports_its_share(evaluated):
    _, summary, _ = evaluated
    share = summary["start_up_model_share"]
    assert 0 < share < 0.5 and summary["start_up_model_share_ci95"] is not None
    assert summary["fault_decisions"] < 150                    # only the first 100 ms


def test_a_contact_never_outlives_the_pass(model_file, recording):
    """The detector is gated by the model's process phase (idle resets a contact), not by the fused decision: a contact it would
    hold for ever (no release rule can fire: a release level nothing reaches, no share of the onset's statistic, no force
    release) is still let go once the tool is off the part, within the gate's ``lift_s`` (and a margin for the state
    model's own idle to follow the truth). The first pass (a push at 6.4-7.3 s) and the idle start of the second: 11 s,
    ~1,900 idle decisions."""
    m = load_state_model(model_file)
    cfg = {**m.contact_detector_["config"], "release_level": 1e-12, "release_ratio": 0.0, "release_force_n": 0.0}
    m.contact_detector_ = {**m.contact_detector_, "config": cfg}
    trace = stream_recording(OnlineClassifier(m), _prefix(recording, 77_000))
    idle = trace.true_label == 0
    assert idle.sum() > 1000
    starts = np.flatnonzero(idle & ~np.r_[False, idle[:-1]])             # each idle spell's first decision
    since = trace.index - trace.index[starts[np.searchsorted(starts, np.arange(idle.size), side="right") - 1]]
    held = idle & (trace.label == 4)
    assert held.any()                    # the held contact reached the idle (else this test shows nothing)
    limit_s = cfg["lift_s"] + 0.1
    assert since[held].max() <= limit_s * recording.sample_rate_hz, since[held].max() / recording.sample_rate_hz
