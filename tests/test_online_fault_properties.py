"""Fail-safe property of the online classifier: over random corruptions of a real force stream, no decision
whose window holds a corrupted sample (or spans lost samples) is a state; a clean window after the last one recovers.

The stream comes with sequence numbers (a sensor's) or without (the API given samples and times only: gaps are
then seen in the times, at the model's nominal period); the fault range is the simulated sensor's own (580 N in z),
so a spike a 1,980 N default range would let through is a fault; and a model whose output turns non-finite on
some windows gives faults there, never a state."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from phri.grinding import simulate, window_dataset
from phri.models import StateModel
from phri.online import FAULT_STATE, FaultConfig, OnlineClassifier, fault_config_for
from phri.sensors import RecordingReplay, SampleBlock

N = 420
KINDS = ("nan", "inf", "saturate", "rail", "spike", "status", "duplicate", "swap", "drop", "time_jump", "small_jump")
SPIKE_N = 1500.0  # beyond the simulated sensor's 580 N in z, within the old default 1,980 N


@pytest.fixture(scope="module")
def setup():
    rec = simulate(n_episodes=3, seed=1)
    model = StateModel(model="lstm", model_params={"n_iterations": 20, "hidden_size": 8, "dense_size": 8}).fit_windows(
        window_dataset(rec, 5, n_windows=300))
    cfg = fault_config_for(RecordingReplay(rec), FaultConfig(stale_after_s=0.01, recovery_samples=35))
    assert cfg.wrench_range[2] == 580.0 < SPIKE_N
    return rec, OnlineClassifier(model, fault_config=cfg)


def corrupt(rec, start, events, cfg, with_sequence=True):
    """The received stream (time, wrench, sequence, status) and which received samples are corrupted."""
    t = rec.time_s[start:start + N].copy()
    w = rec.samples[start:start + N].copy()
    seq = np.arange(N, dtype=np.int64)
    status = np.zeros(N, np.uint32)
    bad = np.zeros(N, bool)
    keep = np.ones(N, bool)
    for kind, i, axis in events:  # at least 4 samples apart, so that no two undo each other
        if kind == "nan":
            w[i, axis] = np.nan
        elif kind == "inf":
            w[i, axis] = -np.inf
        elif kind == "saturate":
            w[i, axis] = 1.5 * cfg.wrench_range[axis]
        elif kind == "rail":  # held exactly at the range, as the simulated sensor clips (issue 20)
            w[i, axis] = cfg.wrench_range[axis]
        elif kind == "spike":
            w[i, 2] = SPIKE_N * (1 if axis else -1)
        elif kind == "status":
            status[i] = 1 << axis
        elif kind == "duplicate":  # the sample before, again, instead of sample i: i + 1 then follows a gap
            t[i], w[i], seq[i] = t[i - 1], w[i - 1], seq[i - 1]
            bad[i + 1] = True
        elif kind == "swap":  # i - 1 comes after a gap, i goes back, i + 1 follows a gap
            for a in (t, w, seq):
                a[[i - 1, i]] = a[[i, i - 1]]
            bad[i - 1] = bad[i + 1] = True
        elif kind == "drop":  # samples lost: the first one after the gap is the corrupted one
            keep[i:i + axis + 1] = False
            nxt = min(i + axis + 1, N - 1)
            bad[nxt] = True
            continue
        elif kind == "time_jump":
            t[i:] += 0.02
        elif kind == "small_jump":  # below the stale limit: without sequence numbers only the nominal period tells
            t[i:] += (axis + 1) / rec.sample_rate_hz
            if with_sequence:
                continue  # the sensor's sequence numbers say nothing was lost: no fault (a clock jump)
        bad[i] = True
    return t[keep], w[keep], seq[keep], status[keep], bad[keep]


def stream_decisions(clf, t, w, seq, status, sizes, with_sequence):
    decisions, a, k = [], 0, 0
    while a < t.size:
        b = min(a + sizes[k % len(sizes)], t.size)
        if with_sequence:
            decisions += clf.update(SampleBlock(t[a:b], w[a:b], seq[a:b], status[a:b], receive_time_s=float(t[b - 1])))
        else:
            decisions += clf.update(w[a:b], time_s=t[a:b], status=status[a:b], receive_time_s=float(t[b - 1]))
        a, k = b, k + 1
    return decisions


events_st = st.lists(st.tuples(st.sampled_from(KINDS), st.integers(0, (N - 4) // 4).map(lambda k: 4 * k + 2),
                               st.integers(0, 2)), max_size=5, unique_by=lambda e: e[1])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(events=events_st, sizes=st.lists(st.integers(1, 15), min_size=1, max_size=8), start=st.integers(0, 50_000),
       with_sequence=st.booleans())
def test_no_corrupted_window_gives_a_state(setup, events, sizes, start, with_sequence):
    rec, clf = setup
    clf.reset()
    t, w, seq, status, bad = corrupt(rec, start, events, clf.fault_config, with_sequence)
    decisions = stream_decisions(clf, t, w, seq, status, sizes, with_sequence)
    T = clf.n_timesteps
    for d in decisions:
        window_bad = d.index < T - 1 or bad[max(0, d.index - T + 1):d.index + 1].any()
        if window_bad:
            assert d.fault and d.stop and d.state == FAULT_STATE and d.probabilities is None, (d, events)
        if not d.fault:
            assert d.state in clf.label_names_ and d.probabilities is not None
    # recovery: after a full clean window past the last corruption, decisions are states again
    last_bad = np.flatnonzero(bad).max() if bad.any() else -1
    after = [d for d in decisions if d.index - last_bad >= max(clf.fault_config.recovery_samples, T)]
    assert all(not d.fault for d in after)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(marks=st.lists(st.integers(0, N - 1), max_size=4, unique=True), sizes=st.lists(st.integers(1, 15), min_size=1,
       max_size=8), start=st.integers(0, 50_000))
def test_a_window_the_model_cannot_score_is_a_fault(setup, marks, sizes, start):
    """The model's output is NaN on windows holding a marked (finite, in-range) sample: those decisions are faults."""
    rec, clf = setup
    clf.reset()
    t, w = rec.time_s[start:start + N], rec.samples[start:start + N].copy()
    marker = np.float32(123.25)  # finite and inside every range: only the model can object to it
    w[marks, 0] = marker
    proba = clf.path_.proba
    clf.path_.proba = lambda: np.full(len(clf.classes_), np.nan) if (clf.path_.window() == marker).any() else proba()

    def proba_into(out):  # the classifier's own call (the allocation-free form of proba)
        out[:] = clf.path_.proba()
        return out

    clf.path_.proba_into = proba_into
    try:
        decisions = stream_decisions(clf, t, w, None, np.zeros(N, np.uint32), sizes, with_sequence=False)
    finally:
        del clf.path_.proba, clf.path_.proba_into
    T = clf.n_timesteps
    for d in decisions:
        if any(d.index - T < m <= d.index for m in marks) and d.index >= T - 1:
            assert d.fault and d.stop and d.probabilities is None
        if not d.fault:
            assert np.isfinite(d.probabilities).all()


# -- issue 20: old data and a frozen sensor ---------------------------------------------------------------
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(at=st.integers(40, N - 60), pause_ms=st.floats(21.0, 200.0), sizes=st.lists(st.integers(1, 15), min_size=1,
       max_size=8), start=st.integers(0, 50_000))
def test_no_decision_on_old_data(setup, at, pause_ms, sizes, start):
    """The stream stalls at sample ``at`` for ``pause_ms``; then the backlog comes as one block and the stream is on
    time again: no state is decided on a sample older than the age limit when it arrived."""
    rec, clf = setup
    clf.reset()
    n = at + int(pause_ms * rec.sample_rate_hz / 1e3) + N  # the backlog, then N samples on time
    t, w = rec.time_s[start:start + n], rec.samples[start:start + n]
    arrive = t[at] + 1e-3 * pause_ms
    k = int(np.searchsorted(t, arrive, side="right"))
    bounds, a, j = [], 0, 0
    while a < at:  # blocks on time before the stall, then the backlog, then on time again
        bounds.append((a, min(a + sizes[j % len(sizes)], at)))
        a, j = bounds[-1][1], j + 1
    bounds.append((at, k))
    a = k
    while a < t.size:
        bounds.append((a, min(a + sizes[j % len(sizes)], t.size)))
        a, j = bounds[-1][1], j + 1
    limit_s = 1e-3 * clf.fault_config.max_data_age_ms
    states_after = 0
    for a, b in bounds:
        received = arrive if a == at else float(t[b - 1])
        seq = np.arange(a, b)
        for d in clf.update(SampleBlock(t[a:b], w[a:b], seq, np.zeros(b - a, np.uint32), receive_time_s=received)):
            if not d.fault:
                assert received - d.time_s <= limit_s + 1e-4, f"a state on data {1e3 * (received - d.time_s):.1f} ms old"
                states_after += d.index >= k
    assert states_after > 0, "no decision on the fresh data after the backlog"


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(at=st.integers(40, N - 40), length=st.integers(1, 2 * N), sizes=st.lists(st.integers(1, 15), min_size=1,
       max_size=8), start=st.integers(0, 50_000), with_sequence=st.booleans())
def test_no_state_on_a_frozen_sensor(setup, at, length, sizes, start, with_sequence):
    """Every channel repeats one reading for ``length`` samples: no state once it has lasted over 20 ms."""
    rec, clf = setup
    clf.reset()
    n = 3 * N
    t, w = rec.time_s[start:start + n], rec.samples[start:start + n].copy()
    end = min(at + length, n)
    w[at:end] = w[at]
    decisions = stream_decisions(clf, t, w, np.arange(n), np.zeros(n, np.uint32), sizes, with_sequence)
    frozen_for_s = t - t[at]
    for d in decisions:
        if at < d.index < end and frozen_for_s[d.index] > 1e-3 * clf.fault_config.frozen_after_ms + 1e-6:
            assert d.fault and d.state == FAULT_STATE, (d, at, end)
    recovered = [d for d in decisions if d.index >= end + clf.fault_config.recovery_samples]
    assert all(not d.fault for d in recovered)
