"""Issue 20, part 7: a 1 ms block through OnlineClassifier.update_into allocates nothing after warm-up.

Measured with phri.online.alloc_probe (sys.getallocatedblocks and tracemalloc, the probe's own loop
subtracted). On main (before update_into) the same 1,000 updates through update() kept ~2.3 KB and 10 blocks
and peaked ~16 KB above the start (a Decision, its probability array and numpy temporaries per decision),
so the bounds below fail there.
"""

from __future__ import annotations

import numpy as np
import pytest

from phri.models import StateModel
from phri.grinding import window_dataset
from phri.online import FaultConfig, OnlineClassifier
from phri.online.alloc_probe import allocations
from phri.sensors import SampleBlock

@pytest.fixture(scope="module")
def recording(tiny_context):
    return tiny_context["rec"]


@pytest.fixture(scope="module")
def context_model(tiny_context):
    from phri.models import load_state_model

    return load_state_model(tiny_context["path"])


@pytest.fixture(scope="module")
def lstm_model(recording):
    params = {"n_iterations": 20, "hidden_size": 8, "dense_size": 8}
    return StateModel(model="lstm", channels="fz_n", model_params=params).fit_windows(
        window_dataset(recording, 5, n_windows=300))


def one_ms_blocks(recording, n_blocks):
    w, t = recording.samples, recording.time_s
    return [SampleBlock(t[7 * k:7 * k + 7], w[7 * k:7 * k + 7], np.arange(7 * k, 7 * k + 7), np.zeros(7, np.uint32),
                        float(t[7 * k + 6])) for k in range(n_blocks)]


def measure(clf, blocks, n_warm, n):
    buf = clf.decision_buffer(16)
    for block in blocks[:n_warm]:
        buf.clear()
        clf.update_into(block, buf)
    it = iter(blocks[n_warm:])

    def step():
        buf.clear()
        clf.update_into(next(it), buf)

    return allocations(step, n)


@pytest.mark.parametrize("kind, detector", [("context", False), ("context", True), ("lstm", False)])
def test_a_1ms_block_allocates_nothing_after_warm_up(kind, detector, recording, context_model, lstm_model):
    model = context_model if kind == "context" else lstm_model
    clf = OnlineClassifier(model, contact_detector=detector)
    assert (clf.contact_detector_ is not None) == detector  # the detector's step (a 4.4 kB peak before its scratch)
    assert clf.path_.allocation_free and (clf.start_up_path_ is None or clf.start_up_path_.allocation_free)
    blocks = one_ms_blocks(recording, 3000 + 1100)
    got = measure(clf, blocks, 3000, 1000)
    assert clf.monitor.predict() is None  # healthy decisions were timed, model and all
    # nothing kept; the transient peak is a few small objects (numba's call of a kernel), not one per decision
    assert got["net_blocks"] <= 2 and got["net_bytes"] <= 256, got
    assert got["peak_bytes"] <= 2048, got


def _compiled_versions() -> dict[str, int]:
    """How many versions (signatures) each of phri's compiled kernels holds in this process."""
    import sys

    from numba.core.registry import CPUDispatcher

    return {f"{name}.{attr}": len(obj.signatures) for name, module in list(sys.modules.items())
            if name.startswith("phri.") for attr, obj in list(vars(module).items()) if isinstance(obj, CPUDispatcher)}


def test_a_live_block_of_read_only_arrays_compiles_nothing_after_warm_up(recording, context_model):
    """A datagram parsed with np.frombuffer gives read-only arrays, and a read-only array is another signature to
    numba: the block must hand the decision path the arrays warm-up compiled it for, or the first live block would
    compile every kernel again (seconds, with the sensor's data piling up)."""
    clf = OnlineClassifier(context_model)
    clf.warm_up()
    read_only = lambda a: np.frombuffer(np.ascontiguousarray(a).tobytes(), dtype=a.dtype).reshape(np.shape(a))
    blocks = [SampleBlock(*(read_only(a) for a in (b.time_s, b.samples, b.sequence, b.status)), b.receive_time_s)
              for b in one_ms_blocks(recording, 40)]
    assert not read_only(recording.time_s[:7]).flags.writeable and blocks[0].time_s.flags.writeable
    before = _compiled_versions()
    buf = clf.decision_buffer(16)
    for block in blocks:
        buf.clear()
        clf.update_into(block, buf)
    assert _compiled_versions() == before


def test_the_decisions_are_those_of_update(recording, context_model):
    blocks = one_ms_blocks(recording, 600)
    a, b = OnlineClassifier(context_model), OnlineClassifier(context_model)
    buf = b.decision_buffer(1000)
    want = [d for block in blocks for d in a.update(block)]
    for block in blocks:
        b.update_into(block, buf)
    got = buf.decisions()
    assert len(got) == len(want) > 500 and any(d.fault for d in want) and any(not d.fault for d in want)
    for x, y in zip(got, want):
        assert (x.index, x.state, x.fault, x.reason, x.source, x.stop) == (y.index, y.state, y.fault, y.reason,
                                                                          y.source, y.stop)
        assert (x.probabilities is None) == (y.probabilities is None)
        if x.probabilities is not None:
            np.testing.assert_array_equal(x.probabilities, y.probabilities)
    assert b.predict().index == a.predict().index == want[-1].index


def test_a_full_buffer_is_refused_before_anything_changes(recording, context_model):
    from phri.errors import PhriInputError

    clf = OnlineClassifier(context_model)
    block = one_ms_blocks(recording, 1)[0]
    with pytest.raises(PhriInputError, match="out"):
        clf.update_into(block, clf.decision_buffer(1))
    assert clf.n_samples_ == 0 and clf.monitor.n_samples_ == 0


def test_run_stream_keeps_its_decisions_in_preallocated_chunks(recording, context_model):
    from phri.online.decision_log import CHUNK, DecisionLog, FloatLog
    from phri.online.runner import run_stream
    from phri.sensors import RecordingReplay

    part = recording.episode_recording(0)
    sample_clock = FaultConfig(recovery_samples=14000, host_stale=False)  # a fast replay: no host-time faults
    run = run_stream(OnlineClassifier(context_model, fault_config=sample_clock),
                     RecordingReplay(part, realtime=False, block_size=7))
    assert isinstance(run.decisions, DecisionLog) and isinstance(run.lag_s, FloatLog)
    assert len(run.decisions) > CHUNK and run.decisions.n_chunks == -(-len(run.decisions) // CHUNK)
    assert len(run.lag_s) == run.n_blocks
    # the same decisions as the convenience API gives, block by block, with the replay's labels
    clf = OnlineClassifier(context_model, fault_config=sample_clock)
    want = [d for block in RecordingReplay(part, realtime=False, block_size=7) for d in clf.update(block)]
    assert [(d.index, d.state, d.fault) for d in run.decisions] == [(d.index, d.state, d.fault) for d in want]
    assert run.true_labels == [int(part.labels[d.index]) for d in want]


def test_a_block_in_another_channel_order_with_an_extra_channel_decides_the_same(recording, context_model):
    from phri.recording import WRENCH_CHANNELS

    blocks = one_ms_blocks(recording, 300)
    order = [5, 2, 0, 4, 1, 3]
    plain, bound = OnlineClassifier(context_model), OnlineClassifier(context_model)
    a, b = plain.decision_buffer(1000), bound.decision_buffer(1000)
    for block in blocks:
        plain.update_into(block, a)
        extra = np.column_stack([block.samples[:, order], np.full(block.n_samples, 7.0)])
        moved = SampleBlock(block.time_s, extra, block.sequence, block.status, block.receive_time_s,
                            channels=tuple(WRENCH_CHANNELS[k] for k in order) + ("temperature_c",))
        bound.update_into(moved, b)
    assert a.n == b.n > 250
    np.testing.assert_array_equal(a.codes[:a.n, :8], b.codes[:b.n, :8])
    np.testing.assert_array_equal(a.probabilities[:a.n], b.probabilities[:b.n])
