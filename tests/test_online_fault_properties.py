"""Fail-safe property of the online classifier: over random corruptions of a real force stream, no decision
whose window holds a corrupted sample (or spans lost samples) is a state; a clean window after the last one recovers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from phri.grinding import simulate, window_dataset
from phri.models import StateModel
from phri.online import FAULT_STATE, FaultConfig, OnlineClassifier
from phri.sensors import SampleBlock

N = 420
KINDS = ("nan", "inf", "saturate", "status", "duplicate", "swap", "drop", "time_jump")
CFG = FaultConfig(stale_after_s=0.01, recovery_samples=35)


@pytest.fixture(scope="module")
def setup():
    rec = simulate(n_episodes=3, seed=1)
    model = StateModel(model_params={"n_iterations": 20, "hidden_size": 8, "dense_size": 8}).fit_windows(
        window_dataset(rec, 5, n_windows=300))
    return rec, OnlineClassifier(model, fault_config=CFG)


def corrupt(rec, start, events):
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
            w[i, axis] = 1.5 * CFG.wrench_range[axis]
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
        bad[i] = True
    return t[keep], w[keep], seq[keep], status[keep], bad[keep]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(events=st.lists(st.tuples(st.sampled_from(KINDS), st.integers(0, (N - 4) // 4).map(lambda k: 4 * k + 2),
                                 st.integers(0, 2)), max_size=5, unique_by=lambda e: e[1]),
       sizes=st.lists(st.integers(1, 15), min_size=1, max_size=8), start=st.integers(0, 50_000))
def test_no_corrupted_window_gives_a_state(setup, events, sizes, start):
    rec, clf = setup
    clf.reset()
    t, w, seq, status, bad = corrupt(rec, start, events)
    decisions, a, k = [], 0, 0
    while a < t.size:
        b = min(a + sizes[k % len(sizes)], t.size)
        decisions += clf.update(SampleBlock(t[a:b], w[a:b], seq[a:b], status[a:b], receive_time_s=float(t[b - 1])))
        a, k = b, k + 1
    T = clf.n_timesteps
    for d in decisions:
        window_bad = d.index < T - 1 or bad[max(0, d.index - T + 1):d.index + 1].any()
        if window_bad:
            assert d.fault and d.stop and d.state == FAULT_STATE and d.probabilities is None, (d, events)
        if not d.fault:
            assert d.state in clf.label_names_ and d.probabilities is not None
    # recovery: after a full clean window past the last corruption, decisions are states again
    last_bad = np.flatnonzero(bad).max() if bad.any() else -1
    after = [d for d in decisions if d.index - last_bad >= max(CFG.recovery_samples, T)]
    assert all(not d.fault for d in after)
