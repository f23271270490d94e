"""The stream session (issue 22 (3)): its decision sinks, a failing sink, a silent source's stale stop,
``open_stream_session`` (the model and episode: the ``online_files`` fixture, tests/conftest.py).
"""

from __future__ import annotations

import pytest

from phri.online import FaultReason, OnlineClassifier
from phri.sensors import RecordingReplay


class ToySink:
    """Records what the session hands it; ``fail_after``: raise on that publish (a broken receiver)."""

    def __init__(self, fail_after: int | None = None):
        self.calls: list[tuple] = []
        self.n_closed = 0
        self.fail_after = fail_after

    def publish(self, block, decisions):
        if self.fail_after is not None and len(self.calls) >= self.fail_after:
            raise ConnectionError("receiver gone")
        self.calls.append((block, list(decisions)))

    def close(self):
        self.n_closed += 1


def test_session_hands_every_decision_to_each_sink_once_then_closes_it(online_files):
    from phri.online.session import DecisionSink, StreamSession

    sinks = [ToySink(), ToySink()]
    assert all(isinstance(s, DecisionSink) for s in sinks)
    session = StreamSession(OnlineClassifier(online_files["model"]), RecordingReplay(online_files["rec"], realtime=False),
                            sinks=sinks)
    result = session.run()
    for sink in sinks:
        published = [d for _, ds in sink.calls for d in ds]
        assert published == result.run.decisions and published   # every decision, in order, exactly once
        assert all(block.n_samples and ds for block, ds in sink.calls)
        assert sink.n_closed == 1
    # each call carries the decisions of its own block: their newest samples lie inside it
    for block, ds in sinks[0].calls:
        assert all(block.sequence[0] <= d.sequence <= block.sequence[-1] for d in ds)
    assert result.problem is None and result.sink_errors == {}


def test_a_failing_sink_is_counted_and_named_not_the_end_of_the_stream(online_files):
    from phri.online.session import StreamSession

    broken, fine = ToySink(fail_after=3), ToySink()
    result = StreamSession(OnlineClassifier(online_files["model"]), RecordingReplay(online_files["rec"], realtime=False),
                           sinks=[broken, fine]).run()
    n_published = len(fine.calls)
    assert len(broken.calls) == 3 and broken.n_closed == 1
    assert result.sink_errors == {"0: ToySink": f"{n_published - 3} calls raised; first publish: ConnectionError: "
                                                "receiver gone"}        # still called each time: a stop may get through
    assert [d for _, ds in fine.calls for d in ds] == result.run.decisions
    assert result.run.end_reason == "exhausted" and fine.n_closed == 1


def test_sinks_are_closed_when_the_run_fails(online_files):
    from phri.online.session import StreamSession

    sink = ToySink()

    def crash(run, new):
        if run.n_blocks == 5:
            raise RuntimeError("display died")

    session = StreamSession(OnlineClassifier(online_files["model"]), RecordingReplay(online_files["rec"], realtime=False),
                            sinks=[sink])
    with pytest.raises(RuntimeError, match="display died"):
        session.run(on_block=crash)
    assert sink.n_closed == 1 and sink.calls


class _GoesSilent:
    """A live source of ``n`` samples of a recording, then nothing (a sensor unplugged)."""

    realtime = True

    def __init__(self, rec, n):
        self.replay = RecordingReplay(rec, realtime=False, block_size=7)
        self.n, self.sent = n, 0
        self.sample_rate_hz, self.channels = rec.sample_rate_hz, self.replay.channels

    def read_block(self, timeout_s=None):
        import dataclasses
        import time

        if self.sent >= self.n:
            time.sleep(timeout_s or 0.001)
            return None
        block = self.replay.read_block()
        self.sent += block.n_samples
        return dataclasses.replace(block, receive_time_s=time.perf_counter())

    exhausted = False

    def stats(self):
        return self.replay.stats()

    def close(self):
        self.replay.close()


def test_the_stale_stop_of_a_silent_source_reaches_the_sinks(online_files):
    from phri.online.session import StreamSession

    import dataclasses

    sink = ToySink()
    clf = OnlineClassifier(online_files["model"])
    # stale after 0.1 s of host time: a loaded machine's stall between two reads of the data is not silence
    clf = OnlineClassifier(online_files["model"], fault_config=dataclasses.replace(clf.fault_config, stale_after_s=0.1))
    result = StreamSession(clf, _GoesSilent(online_files["rec"], 700), idle_stop_s=0.5, sinks=[sink]).run()
    assert result.run.end_reason == "silent"
    block, ds = sink.calls[-1]
    assert block.n_samples == 0 and block.channels == online_files["rec"].channels[:6]   # no data came: a block of none
    assert len(ds) == 1 and ds[0].reason is FaultReason.STALE and ds[0].stop
    assert sum(b.n_samples == 0 for b, _ in sink.calls) == 1           # one stop, not one per poll


def test_open_stream_session_follows_the_model_and_the_data(online_files, tmp_path):
    from phri.errors import PhriInputError
    from phri.online.session import StreamSettings, open_stream_session

    settings = StreamSettings(hop_ms=2.5, realtime=False)
    with open_stream_session(online_files["model"], f"replay:{online_files['recording']}", settings) as session:
        assert session.classifier.hop_samples == 18                    # 2.5 ms at 7 kHz: 17.5 rounded
        assert "rounded to whole samples" in session.describe()
        assert session.classifier.fault_config.host_stale is False
        result = session.run()
    assert result.summary["n_samples"] == online_files["rec"].n_samples
    assert session.source.exhausted
    with pytest.raises(PhriInputError, match="--hop-ms"):
        open_stream_session(online_files["model"], f"replay:{online_files['recording']}", StreamSettings(hop_ms=0.01))
    with pytest.raises(PhriInputError, match="--model"):
        open_stream_session(tmp_path / "none.pt", f"replay:{online_files['recording']}")
