"""The UDP feed's sender process: where ``send=auto`` puts the send, the process off the stream's core and out of
a real-time class, every datagram delivered in order, and a killed sender that the feed survives (inline from
then on, the lost datagrams a gap in the sequence)."""

from __future__ import annotations

import os
import signal
import socket
import threading
import time

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.online import Decision
from phri.online.sinks import open_sink, read_datagram
from phri.online.sinks.udp import UdpSink
from phri.online.sinks.decision_ring import DecisionRing
from phri.online.sinks.shared_ring import SharedRing
from phri.online.sinks.udp_sender import SenderProcess, process_sender_supported

LABELS = ("idle", "cutting")
needs_sender = pytest.mark.skipif(not process_sender_supported(), reason="no sender process on this host")
needs_two_cpus = pytest.mark.skipif(len(getattr(os, "sched_getaffinity", lambda _: ())(0)) < 2,
                                    reason="needs two CPUs")


def _decision(i: int, *, stop: bool = False) -> Decision:
    return Decision(i / 1000.0, i, i, "idle", 0, np.array([0.75, 0.25]), False, stop, None, 1e-5)


def _receiver() -> socket.socket:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5.0)
    return rx


class _Pinned:
    """This process pinned to its lowest CPU for the block (a stream given its core), then as before."""

    def __enter__(self):
        self.everywhere = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {min(self.everywhere)})
        return min(self.everywhere)

    def __exit__(self, *exc):
        os.sched_setaffinity(0, self.everywhere)


@pytest.mark.parametrize("url, field", [("udp://127.0.0.1:9?send=thread", "send"),
                                        ("udp://127.0.0.1:9?sned=inline", "publish")])
def test_a_bad_send_option_is_refused_naming_it(url, field):
    with pytest.raises(PhriInputError, match=f"^{field}: got"):
        open_sink(url, labels=LABELS, channels=["fz_n"], sample_rate_hz=1e3)


@needs_sender
@needs_two_cpus
def test_auto_sends_inline_unpinned_and_from_a_sender_off_the_stream_core_when_pinned():
    with UdpSink("127.0.0.1", 9, labels=LABELS) as unpinned:
        assert unpinned.send == "inline"
    with _Pinned() as stream_core:
        pinned = UdpSink("127.0.0.1", 9, labels=LABELS)
    try:
        assert pinned.send == "process"
        sender_cores = os.sched_getaffinity(pinned._sender.pid)
        assert sender_cores and stream_core not in sender_cores
        assert os.sched_getscheduler(pinned._sender.pid) == os.SCHED_OTHER
    finally:
        pinned.close()


@needs_sender
@needs_two_cpus
def test_a_sender_forked_by_a_real_time_stream_leaves_its_core_at_once_one_priority_below():
    with _Pinned() as stream_core:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        except (OSError, AttributeError):
            pytest.skip("no real-time class here")
        try:
            sink = UdpSink("127.0.0.1", 9, labels=LABELS, send="process")
        finally:
            os.sched_setscheduler(0, *before)
    try:
        # set from the stream's side: a SCHED_FIFO child on the stream's core could not run to do it itself
        assert stream_core not in os.sched_getaffinity(sink._sender.pid)
        assert os.sched_getscheduler(sink._sender.pid) == os.SCHED_FIFO
        assert os.sched_getparam(sink._sender.pid).sched_priority == 9
    finally:
        sink.close()
    with _Pinned():  # a spinning sender (poll_s=0) never keeps a real-time class
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        try:
            ring = DecisionRing(labels=LABELS, channels=())
            spinner = SenderProcess(ring, socket.socket(socket.AF_INET, socket.SOCK_DGRAM), poll_s=0)
        finally:
            os.sched_setscheduler(0, *before)
    try:
        assert os.sched_getscheduler(spinner.pid) == os.SCHED_OTHER
    finally:
        spinner.close()
        ring.close()


@needs_sender
def test_every_datagram_arrives_in_order_and_close_sends_what_is_left():
    rx = _receiver()
    n, got = 3000, []
    reader = threading.Thread(target=lambda: got.extend(read_datagram(rx.recv(256)) for _ in range(n)))
    reader.start()
    sink = UdpSink("127.0.0.1", rx.getsockname()[1], labels=LABELS, send="process")
    for i in range(n):  # faster than the sender: it falls behind and catches up (a ring of 4,096)
        sink.publish(None, [_decision(i, stop=i % 97 == 0)])
        if i % 100 == 0:
            time.sleep(0.002)  # room for the reader thread
    sink.close()
    reader.join(10)
    rx.close()
    assert [g.sequence for g in got] == list(range(n))
    assert [g.stop for g in got] == [i % 97 == 0 for i in range(n)]
    assert sink.stats() == {"sent": n, "dropped": 0, "refused": 0, "errors": 0, "lost": 0, "sender_died": 0,
                            "send": "process"}


@needs_sender
def test_a_killed_sender_is_noticed_and_the_feed_goes_on_inline_with_a_gap_in_the_sequence():
    rx = _receiver()
    sink = UdpSink("127.0.0.1", rx.getsockname()[1], labels=LABELS, send="process")
    sink.publish(None, [_decision(0)])
    assert read_datagram(rx.recv(256)).sequence == 0
    os.kill(sink._sender.pid, signal.SIGKILL)
    time.sleep(0.2)
    with pytest.warns(RuntimeWarning, match="sender process died"):
        for i in range(1, 600):  # noticed within 256 datagrams
            sink.publish(None, [_decision(i)])
    assert sink.send == "inline"
    sink.close()
    got = []
    rx.settimeout(0.5)
    try:
        while True:
            got.append(read_datagram(rx.recv(256)).sequence)
    except socket.timeout:
        pass
    rx.close()
    stats = sink.stats()
    assert got == sorted(got) and got[-1] == 599  # the feed goes on, in order, to the last decision
    # the gap is what the dead sender left, counted (a datagram it sent just before it was killed may count as lost)
    gap = 599 - len(got)
    assert 1 <= gap <= 256 and stats["lost"] in (gap, gap + 1)
    assert stats["sender_died"] == 1 and stats["sent"] + stats["lost"] == 600


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_a_counter_written_by_another_process_is_never_read_half_written():
    """The shared words are whole 8-byte accesses: a counter counting up through 255 -> 256, 65,535 -> 65,536 never
    reads smaller than before (byte by byte, as ``struct`` does it, a read of 0x00FF -> 0x0100 can see 0x0000)."""
    ring = SharedRing(rings=[(1, (8,), 1)])
    pid = os.fork()
    if pid == 0:  # the writer
        try:
            for n in range(1, 1 << 17):
                ring.words[0] = n
        finally:
            os._exit(0)
    last, backwards, reads = 0, 0, 0
    while last < (1 << 17) - 1:
        n = ring.written()
        backwards += n < last
        last, reads = max(last, n), reads + 1
    os.waitpid(pid, 0)
    ring.close()
    assert backwards == 0 and reads > 1000
