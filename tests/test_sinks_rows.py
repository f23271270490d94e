"""The row path: the stream's chunked loop publishes its decisions to the ring-backed sinks straight from the
DecisionBuffer rows (no Decision object); what the ring holds, and what a receiver gets, is byte for byte what the
object path writes."""

from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np
import pytest

from phri.online.decision_buffer import DecisionBuffer
from phri.online.session import StreamSession
from phri.online.sinks import open_sink
from phri.online.sinks.decision_ring import DecisionRing
from phri.online.sinks.records import HAS_SAMPLE, SHOWN
from phri.online.sinks.topics import ViewThinning
from phri.online.sinks.udp_sender import process_sender_supported
from phri.sensors import iter_blocks

pytest.importorskip("foxglove")
from test_sinks_stream import NAN_AT, _common, _drain, _receiver, _replay, classifier, stream  # noqa: E402,F401

needs_sender = pytest.mark.skipif(not process_sender_supported(), reason="no UDP sender process on this host")


def _blocks(model, rec, n):
    """The replay's blocks, one with a NaN sample (a fault and its stop request)."""
    for block in iter_blocks(_replay(model, rec, n), idle_stop_s=None, n_samples=n):
        if block.sequence[0] <= NAN_AT <= block.sequence[-1]:
            samples = block.samples.copy()
            samples[NAN_AT - block.sequence[0], 2] = np.nan
            block = dataclasses.replace(block, samples=samples)
        yield block


def _read_back(ring: DecisionRing) -> tuple[list[bytes], list[tuple]]:
    """What the ring's two readers get: the feed's datagrams, the view's records (NaN-safe for comparison)."""
    datagrams = [bytes(d) for d in ring.pending()]
    records = [tuple("nan" if x != x else x for x in r) for r in ring.records(0)[0]]
    return datagrams, records


@pytest.mark.parametrize("watched, thinned", [(True, False), (True, True), (False, False)])
def test_the_rows_read_back_byte_for_byte_as_the_decision_objects(stream, watched, thinned):
    model, rec, n = stream
    clf = classifier(model)
    common = _common(clf, rec)
    by_objects, by_rows = (DecisionRing(labels=common["labels"], channels=common["channels"], capacity=2048)
                           for _ in range(2))
    for ring in (by_objects, by_rows):
        ring.attach(feed=True)
        ring.subscribed = int(watched)  # a view's client watches: the view part (true label, sample) too
        ring.thinning = ViewThinning(0.01) if thinned else None  # the view's thinning, where it reads
    rows = DecisionBuffer(4096, len(common["labels"]), state_names=clf.state_names_, sources=clf.sources_)
    n_faults = n_unshown = 0
    for k, block in enumerate(_blocks(model, rec, n)):
        first = rows.n
        got = clf.update_into(block, rows, block.labels)
        if k % 7 == 3:  # a block neither sink is shown: the next one's rows are found by sequence number
            n_unshown += got
            continue
        if got:
            decisions = rows.decisions(first, first + got)
            n_faults += sum(d.fault for d in decisions)
            by_objects.publish(block, decisions)
            by_rows.publish_rows(block, rows, first, got)
            by_rows.publish_rows(block, rows, first, got)  # a second sink's call: written once
    assert n_faults and n_unshown  # the fault's rows; blocks the sinks were not shown
    assert by_rows.n_written == by_objects.n_written == rows.n - n_unshown
    datagrams, records = _read_back(by_rows)  # the feed's datagrams, the view's records (thinned where it reads)
    assert len(datagrams) == len(records) == by_rows.n_written and (datagrams, records) == _read_back(by_objects)
    if watched:
        by_rows.thinning = ViewThinning(0.01) if thinned else None  # a fresh thinning: the same records again
        records = by_rows.records(0)[0]
        assert {r[7] for r in records} == {0, 1, 2}  # the true label at each decision's sample
        shown = [bool(r[5] & SHOWN) for r in records]
        assert [bool(r[5] & HAS_SAMPLE) for r in records] == shown  # a shown decision has its sample, no other
        if not thinned:
            assert all(shown)
        else:  # thinned to 100 per s of sample time (decisions every 1 ms): every change of state still shown
            assert 0.1 * len(records) <= sum(shown) < 0.5 * len(records)
            before = (None, None, None)
            for r, kept in zip(records, shown):
                now = (r[4], r[5] & 1, r[7])  # state, stop, true label
                assert kept or (now == before and not r[5] & 2), r[:8]  # a change, a fault: shown
                before = now
    for ring in (by_objects, by_rows):
        ring.release(feed=True)


class _Keep:
    """A user's own sink: it gets Decision objects, as ever."""

    def __init__(self):
        self.got = []

    def publish(self, block, decisions):
        self.got.extend(decisions)

    def close(self):
        pass


@pytest.mark.parametrize("send, mine", [pytest.param("process", False, marks=needs_sender),
                                        pytest.param("process", True, marks=needs_sender), ("inline", False)])
def test_a_session_publishes_rows_to_the_ring_sinks_and_objects_only_to_a_users_own(stream, monkeypatch, send, mine):
    model, rec, n = stream
    clf = classifier(model)
    common = _common(clf, rec)
    ring = DecisionRing(labels=common["labels"], channels=common["channels"])
    rx = _receiver()
    sinks = [open_sink(f"udp://127.0.0.1:{rx.getsockname()[1]}?send={send}", **common, decision_ring=ring),
             open_sink("foxglove://127.0.0.1:0", **common, decision_ring=ring)]
    keep = _Keep()
    made = []
    real = DecisionBuffer.decisions
    monkeypatch.setattr(DecisionBuffer, "decisions", lambda self, *a: made.append(a) or real(self, *a))
    got: list = []
    done = threading.Event()

    def read():  # the controller, reading as the datagrams come
        while not done.is_set():
            time.sleep(0.002)
            _drain(rx, got)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    result = StreamSession(clf, _replay(model, rec, n), sinks=[*sinks, keep] if mine else sinks).run()
    monkeypatch.undo()
    deadline = time.monotonic() + 10
    while len(got) < len(result.run.decisions) and time.monotonic() < deadline:
        time.sleep(0.02)
    done.set()
    reader.join(5)
    rx.close()
    decisions = list(result.run.decisions)
    assert len(decisions) > 1000
    assert [(g.sequence, g.sample_index, g.state, g.stop, g.fault) for g in got] == [
        (k, d.index, d.label, d.stop, d.fault) for k, d in enumerate(decisions)]  # every decision, in order
    if mine:
        assert keep.got == decisions  # the user's sink: Decision objects, every one
    if send == "process":  # the view read every slot the feed's rows wrote (with nobody watching, inline: none)
        assert sinks[1].stats()["read"] == len(decisions)
        if not mine:
            assert made == []  # only ring sinks: no Decision object made on the decision thread


def _raw(rx) -> list[bytes]:
    out = []
    while True:
        try:
            out.append(rx.recv(4096))
        except BlockingIOError:
            return out


@pytest.mark.parametrize("send", [pytest.param("process", marks=needs_sender), "inline"])
def test_a_receiver_gets_the_same_bytes_from_the_rows_as_from_the_objects(stream, send):
    model, rec, n = stream
    clf = classifier(model)
    common = _common(clf, rec)
    receivers = [_receiver(), _receiver()]
    by_objects, by_rows = (open_sink(f"udp://127.0.0.1:{rx.getsockname()[1]}?send={send}", **common)
                           for rx in receivers)
    rows = DecisionBuffer(4096, len(common["labels"]), state_names=clf.state_names_, sources=clf.sources_)
    got: list[list[bytes]] = [[], []]
    published = 0
    for block in _blocks(model, rec, 7 * 600):
        if rows.free < clf.max_decisions(block.n_samples):
            rows.clear()
        first = rows.n
        m = clf.update_into(block, rows, block.labels)
        if m:
            by_objects.publish(block, rows.decisions(first, first + m))
            by_rows.publish_rows(block, rows, first, m)
            published += m
        for k, rx in enumerate(receivers):
            got[k].extend(_raw(rx))
    sinks = (by_objects, by_rows)

    def pending() -> bool:  # a sender process not done yet (a loaded machine starves it), or datagrams in flight
        accounted = [sum(s.stats()[k] for k in ("sent", "dropped", "refused", "errors", "lost")) for s in sinks]
        return min(accounted) < published or any(len(g) < s.stats()["sent"] for g, s in zip(got, sinks))

    deadline = time.monotonic() + 60
    while pending() and time.monotonic() < deadline:
        time.sleep(0.02)
        for k, rx in enumerate(receivers):
            got[k].extend(_raw(rx))
    for sink in (by_objects, by_rows):
        sink.close()
    for rx in receivers:
        rx.close()
    assert len(got[0]) > 500 and got[0] == got[1]  # datagram for datagram, byte for byte


def test_a_live_view_on_progress_costs_no_decision_object(stream, monkeypatch):
    """``phri stream``'s terminal view reads the run when it redraws (``on_progress``): with the UDP feed it makes
    no Decision object on the decision thread, and its latency window is the decisions' own."""
    from phri.cli.stream import _View

    model, rec, n = stream
    clf = classifier(model)
    common = _common(clf, rec)
    rx = _receiver()
    sink = open_sink(f"udp://127.0.0.1:{rx.getsockname()[1]}?send=inline", **common,
                     decision_ring=DecisionRing(labels=common["labels"], channels=common["channels"]))
    made, calls = [], []
    real = DecisionBuffer.decisions
    monkeypatch.setattr(DecisionBuffer, "decisions", lambda self, *a: made.append(a) or real(self, *a))
    result = StreamSession(clf, _replay(model, rec, n), sinks=[sink]).run(
        on_progress=lambda run: calls.append(len(run.decisions)))
    monkeypatch.undo()
    rx.close()
    assert made == [] and len(calls) >= result.run.n_blocks and calls[-1] == len(result.run.decisions) > 1000
    view = _View(clf, "replay", realtime=True)
    view.since = len(result.run.decisions) - 10
    shown = view.table(result.run)  # renders the newest ten decisions' latency without error
    assert shown.row_count > 5
    lat = result.run.decisions.latency_s(view.since)
    assert np.array_equal(lat, [d.latency_s for d in list(result.run.decisions)[-10:]])


class _RowSink:
    """A sink on a shared ring that says whether it wrote it (``wrote``), counting its calls."""

    def __init__(self, ring, wrote):
        self.decision_ring, self.wrote, self.calls = ring, wrote, 0

    def publish(self, block, decisions):
        raise AssertionError("no Decision objects for a rows sink")

    def publish_rows(self, block, rows, first, n):
        self.calls += 1
        return self.wrote

    def close(self):
        pass


@pytest.mark.parametrize("first_wrote", [True, False])
def test_the_session_calls_no_other_sink_of_a_ring_one_sink_wrote(first_wrote):
    from phri.online.session import _Sinks

    shared, other = object(), object()
    feed, view, alone = _RowSink(shared, first_wrote), _RowSink(shared, True), _RowSink(other, True)
    sinks = _Sinks([feed, alone, view])
    for _ in range(3):
        sinks.publish_rows(None, None, 0, 1)
    # the view is called only while the feed did not write their ring (a feed sending inline); a sink of another
    # ring always
    assert (feed.calls, alone.calls, view.calls) == (3, 3, 0 if first_wrote else 3)
