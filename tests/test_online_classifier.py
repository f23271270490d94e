"""The online classifier: decisions equal the batch model's on the same windows, on every inference path."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.grinding import simulate, window_dataset
from phri.models import StateModel
from phri.online import (
    FAULT_STATE,
    FaultConfig,
    FaultReason,
    OnlineClassifier,
    RingBuffer,
)
from phri.sensors import RecordingReplay, iter_blocks

SMALL = {"n_iterations": 40, "hidden_size": 12, "dense_size": 8}


@pytest.fixture(scope="module")
def recording():
    return simulate(n_episodes=3, seed=0)


@pytest.fixture(scope="module")
def model(recording):
    return StateModel(model="lstm", model_params=SMALL).fit_windows(window_dataset(recording, 5, n_windows=600))


def batch_proba(model, recording, index):
    """The batch model on the float32 window ending at each stream index."""
    T = model.n_timesteps_in_
    X = np.stack([recording.samples[i - T + 1:i + 1].T for i in index]).astype(np.float32)  # (n, 6, T)
    return model.predict_proba(X)


def feed(clf, recording, a, b, wrench=None):
    """Samples a..b as one update, arriving on a simulated host clock (the sample clock), so no host stall counts."""
    t = recording.time_s[a:b]
    return clf.update(recording.samples[a:b] if wrench is None else wrench, time_s=t, receive_time_s=t[-1])


def stream(clf, recording, sizes, n_samples):
    out, a, k = [], 0, 0
    while a < n_samples:
        b = min(a + sizes[k % len(sizes)], n_samples)
        out += feed(clf, recording, a, b)
        a, k = b, k + 1
    return out


@pytest.mark.parametrize("sizes", [[7], [1], [3, 11, 1, 20, 7]])
def test_online_decisions_equal_the_batch_model(model, recording, sizes):
    clf = OnlineClassifier(model)
    assert clf.path_.name == "streaming+numba"
    decisions = stream(clf, recording, sizes, 3000)
    healthy = [d for d in decisions if not d.fault]
    index = np.array([d.index for d in healthy])
    # one decision per hop on the grid (the stream is clean: no extra fault-onset decisions)
    assert [d.index for d in decisions] == list(range(6, 3000, 7))
    assert index[0] == clf.fault_config.recovery_samples - 1  # the first window after recovery
    P = np.stack([d.probabilities for d in healthy])
    np.testing.assert_allclose(P, batch_proba(model, recording, index), rtol=0, atol=2e-6)
    assert [d.state for d in healthy] == [model.label_names_[k] for k in model.predict(
        np.stack([recording.samples[i - 34:i + 1].T for i in index]).astype(np.float32))]
    assert all(d.time_s == recording.time_s[d.index] for d in decisions)


@pytest.mark.parametrize("backend", ["numba", "numpy", "torch", "reference"])
def test_every_backend_gives_the_same_answers(model, recording, backend):
    clf = OnlineClassifier(model, backend=backend)
    assert clf.probe_max_abs_diff_ < 1e-5
    healthy = [d for d in stream(clf, recording, [7], 1500) if not d.fault]
    index = [d.index for d in healthy]
    np.testing.assert_allclose(np.stack([d.probabilities for d in healthy]), batch_proba(model, recording, index),
                               rtol=0, atol=2e-6)


@pytest.mark.parametrize("kind, params, path", [
    ("raw-lstm", {}, "raw+numba"),
    ("lstm", {"n_frames": 5}, "batch+numba"),
    ("lstm-fcn", {}, "streaming+torch"),
])
def test_other_models_take_a_path_that_agrees(recording, kind, params, path):
    extra = {"filters": (8, 8, 8), "hidden_size": 4} if kind == "lstm-fcn" else SMALL
    ws = window_dataset(recording, 5, n_windows=300)
    m = StateModel(model=kind, model_params={**extra, "n_iterations": 20}, **params).fit_windows(ws)
    clf = OnlineClassifier(m)
    assert clf.path_.name == path
    healthy = [d for d in stream(clf, recording, [7], 700) if not d.fault]
    index = [d.index for d in healthy]
    np.testing.assert_allclose(np.stack([d.probabilities for d in healthy]), batch_proba(m, recording, index),
                               rtol=0, atol=2e-6)


def test_model_file_and_replay_source(model, recording, tmp_path):
    path = model.save(tmp_path / "state.pt")
    clf = OnlineClassifier(path)
    rec = recording.episode_recording(0)
    decisions = []
    for block in iter_blocks(RecordingReplay(rec, realtime=False, block_size=7)):
        decisions += clf.update(block)
    # one per hop (a host stall over stale_after_s between two blocks would add a stale fault onset: not a state)
    assert len([d for d in decisions if d.index % 7 == 6]) == rec.n_samples // 7
    healthy = [d for d in decisions if not d.fault][::50]
    np.testing.assert_allclose(np.stack([d.probabilities for d in healthy]),
                               batch_proba(model, rec, [d.index for d in healthy]), rtol=0, atol=2e-6)


def test_predict_is_pure_and_reports_staleness(model, recording):
    clf = OnlineClassifier(model)
    assert clf.predict() is None
    stream(clf, recording, [7], 140)
    d = clf.predict()
    assert clf.predict() is d and not d.fault and d.index == 139
    stale = clf.predict(now_s=1e9)
    assert stale.fault and stale.stop and stale.reason is FaultReason.STALE and stale.probabilities is None
    assert clf.predict() is d and clf.n_samples_ == 140  # nothing changed


def test_fault_decision_at_once_and_recovery_after_a_clean_window(model, recording):
    clf = OnlineClassifier(model)
    stream(clf, recording, [7], 140)
    w = recording.samples[140:150].copy()
    w[2, 2] = np.inf  # sample 142, between two hop boundaries (139, 146)
    out = feed(clf, recording, 140, 150, w)
    assert [(d.index, d.state) for d in out] == [(142, FAULT_STATE), (146, FAULT_STATE)]
    assert out[0].reason is FaultReason.NON_FINITE and out[0].stop
    later = stream_from(clf, recording, 150, 300)
    first_ok = next(d for d in later if not d.fault)
    assert first_ok.index - 142 >= clf.fault_config.recovery_samples  # a full clean window after the fault
    assert first_ok.index - 142 < clf.fault_config.recovery_samples + clf.hop_samples


def stream_from(clf, recording, a, b, size=7):
    out = []
    for i in range(a, b, size):
        j = min(i + size, b)
        out += feed(clf, recording, i, j)
    return out


def test_validation(model):
    with pytest.raises(PhriInputError, match="recovery_samples"):
        OnlineClassifier(model, fault_config=FaultConfig(recovery_samples=10))
    with pytest.raises(PhriInputError, match="hop_samples"):
        OnlineClassifier(model, hop_samples=0)
    with pytest.raises(PhriInputError, match="backend"):
        OnlineClassifier(model, backend="tpu")
    clf = OnlineClassifier(model)
    with pytest.raises(PhriInputError, match="time_s"):
        clf.update(np.zeros(6))
    with pytest.raises(PhriInputError, match="X"):
        clf.update(np.zeros((3, 4)), time_s=0.0)


def test_ring_buffer_keeps_the_newest_window_in_order():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(100, 3)).astype(np.float32)
    rb, k = RingBuffer(9, 3), 0
    for size in [1, 4, 9, 13, 2, 30, 5, 8, 28]:
        rb.extend(x[k:k + size])
        k += size
        np.testing.assert_array_equal(rb.window(), x[max(0, k - 9):k].T if k >= 9 else rb.window())
    assert rb.n_seen == 100
    rb.append(x[0])
    np.testing.assert_array_equal(rb.window()[:, -1], x[0])


def test_decisions_are_frozen(model, recording):
    clf = OnlineClassifier(model)
    d = stream(clf, recording, [7], 140)[-1]
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.state = "idle"


def test_a_block_that_faults_and_recovers_names_the_fault(model, recording):
    clf = OnlineClassifier(model)
    w = recording.samples[:700].copy()
    w[300, 0] = np.nan
    out = feed(clf, recording, 0, 700, w)
    after = [d for d in out if d.index >= 300]
    faults = [d for d in after if d.fault]
    assert faults and all(d.reason.value == "non_finite" for d in faults)
    assert not after[-1].fault


def test_latched_stop_outlives_the_fault_until_acknowledged(model, recording):
    clf = OnlineClassifier(model, fault_config=FaultConfig(recovery_samples=35, latch_stop=True))
    w = recording.samples[:400].copy()
    w[100, 2] = 1e6  # saturated
    out = feed(clf, recording, 0, 400, w)
    healthy_after = [d for d in out if d.index > 140 and not d.fault]
    assert healthy_after and all(d.stop for d in healthy_after)  # states again, but the stop request stays
    clf.monitor.acknowledge()
    more = feed(clf, recording, 400, 414)
    assert more and not any(d.stop for d in more)


def test_pickles_mid_stream_and_carries_on_identically(model, recording):
    import pickle

    clf = OnlineClassifier(model)
    stream(clf, recording, [7], 700)
    copy = pickle.loads(pickle.dumps(clf))
    a, b = feed(clf, recording, 700, 721), feed(copy, recording, 700, 721)
    assert [d.index for d in a] == [d.index for d in b]
    np.testing.assert_array_equal(np.stack([d.probabilities for d in a]), np.stack([d.probabilities for d in b]))


# -- issue 13: the online path never guesses ---------------------------------------------------------------
def test_a_model_whose_output_is_nan_gives_faults_and_stop_never_a_state(model, recording):
    import copy

    import torch

    broken = copy.deepcopy(model)
    with torch.no_grad():
        for p in broken.classifier_.network_.parameters():
            p.fill_(float("nan"))
    clf = OnlineClassifier(broken)
    assert np.isnan(clf.probe_max_abs_diff_)  # the start-up check says so (it used to report 0.0)
    out = feed(clf, recording, 0, 700)
    assert out and all(d.fault and d.stop and d.state == FAULT_STATE and d.probabilities is None for d in out)
    assert {d.reason for d in out[-10:]} == {FaultReason.MODEL_OUTPUT}
    assert clf.n_model_faults_ > 0


@pytest.mark.parametrize("jump", [2, 5, 40])
def test_a_time_jump_without_sequence_numbers_is_a_gap_fault(model, recording, jump):
    """Samples given without sequence numbers: a jump of `jump` periods in their times is a gap (no window spans it)."""
    clf = OnlineClassifier(model)
    T = clf.n_timesteps
    t = recording.time_s[:1400].copy()
    t[700:] += (jump - 1) / recording.sample_rate_hz  # jump - 1 samples missing before sample 700
    decisions = []
    for a in range(0, 1400, 7):
        decisions += clf.update(recording.samples[a:a + 7], time_s=t[a:a + 7], receive_time_s=t[a + 6])
    spanning = [d for d in decisions if 700 <= d.index < 700 + T]
    assert spanning and all(d.fault for d in spanning)
    assert spanning[0].index == 700 and spanning[0].reason is FaultReason.SEQUENCE_GAP
    assert not decisions[-1].fault  # a clean window later: states again


def test_block_channels_are_bound_by_name_not_position(model, recording):
    """A source that sends the wrench axes in another order gives the same decisions; a missing one is refused."""
    from phri.sensors import SampleBlock

    order = [5, 2, 0, 4, 1, 3]
    names = tuple(recording.channels[i] for i in order)
    a, b = OnlineClassifier(model), OnlineClassifier(model)
    da, db = [], []
    for s in range(0, 700, 7):
        t = recording.time_s[s:s + 7]
        block = {"time_s": t, "sequence": np.arange(s, s + 7), "status": np.zeros(7, np.uint32), "receive_time_s": t[-1]}
        da += a.update(SampleBlock(samples=recording.samples[s:s + 7, :6], **block))
        db += b.update(SampleBlock(samples=recording.samples[s:s + 7][:, order], channels=names, **block))
    assert [d.state for d in da] == [d.state for d in db]
    np.testing.assert_array_equal(da[-1].probabilities, db[-1].probabilities)
    with pytest.raises(PhriInputError, match="missing"):
        b.update(SampleBlock(np.zeros(1), np.zeros((1, 2)), np.zeros(1, int), np.zeros(1, np.uint32), 0.0,
                             channels=("fx_n", "fy_n")))


def test_a_source_at_another_rate_is_refused(model, recording):
    import dataclasses as dc

    from phri.online.runner import run_stream

    rec5k = dc.replace(recording, sample_rate_hz=5000.0, time_s=np.arange(recording.n_samples) / 5000.0)
    clf = OnlineClassifier(model)
    with pytest.raises(PhriInputError, match="sample_rate_hz") as err:
        run_stream(clf, RecordingReplay(rec5k, realtime=False))
    assert err.value.value == 5000.0 and "7000 Hz" in str(err.value)
    assert clf.n_samples_ == 0  # refused before a single decision


def _compiled_signatures() -> dict[str, int]:
    """How many specialisations each compiled kernel of the decision path holds."""
    import importlib

    out = {}
    for name in ("phri.online._fault_kernel", "phri.online._update_kernel", "phri.online.faults",
                 "phri.online.ring_buffer", "phri.models._lstm_kernel"):
        module = importlib.import_module(name)
        for attr, f in vars(module).items():
            if hasattr(f, "signatures") and hasattr(f, "py_func"):
                out[f"{name}.{attr}"] = len(f.signatures)
    return out


def test_a_warmed_up_classifier_compiles_nothing_at_its_first_blocks(model, recording):
    """A fresh install compiles at first use: the constructor's warm-up does it, never a live sensor's first block."""
    clf = OnlineClassifier(model)
    before = _compiled_signatures()
    blocks = list(iter_blocks(RecordingReplay(recording.episode_recording(0), realtime=False, block_size=7)))[:300]
    bad = blocks[150]
    blocks[150] = dataclasses.replace(bad, samples=np.where(np.arange(bad.n_samples)[:, None] == 3, np.nan, bad.samples))
    for b in blocks:
        clf.update(b)
    assert clf.n_fault_decisions_ > 0  # the fault path ran too
    assert _compiled_signatures() == before
