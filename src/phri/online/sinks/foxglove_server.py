"""The live view, ``foxglove://HOST:PORT``: a Foxglove WebSocket server publishing the decisions' topics.

The server is foxglove-sdk's (``foxglove.start_server``), and it runs in a process of its own, the
*view process*, forked when the sink opens: the decision thread copies each block's decision rows into a
shared-memory ring (:class:`~phri.online.sinks.decision_ring.DecisionRing`; the stream's shared one, which the
controller's feed reads too, where the session hands one out: each block is copied once for both), and, while a
client is subscribed, the block's samples; it never formats, thins, logs, locks or waits. The view process reads
the ring every ``poll_s`` (5 ms), thins the decisions to ``view_rate_hz`` (100) per second of sample time, every
fault and change of state kept (:class:`~phri.online.sinks.topics.ViewThinning`, run on the decisions in the
order written), finds each shown decision's sample in its block's copy, formats the messages of
:mod:`phri.online.sinks.topics` and logs them to the server; its Python never takes the decision thread's
interpreter lock. A view process more than the ring's ``capacity`` (8,192 decisions, 8 s at 1 kHz) behind loses
the oldest (counted); a client that reads too slowly loses the oldest messages (the SDK's per-client backlog).
The probabilities and latency it shows are the feed's float32 ones.

The view process ignores Ctrl-C (the stream closes the sink, which drains the ring and stops the
server), drops a real-time scheduling class it inherited and runs at nice +10, runs the SDK's I/O on one thread
(``TOKIO_WORKER_THREADS``, default here 1) and exits when the stream's process does (its control pipe
closes). It runs on the CPUs the stream's process is not pinned to when the sink opens (on any, if the
stream is not pinned): pin the stream to its core first, then open the sink, and the view keeps off
that core. It needs ``os.fork`` (Linux, macOS); it freezes the objects it inherits
(``gc.freeze``), so that the stream's memory stays shared with it, not copied. The server binds ``127.0.0.1``
unless the URL names another interface (``foxglove://0.0.0.0:8765`` listens on every one); the port
defaults to 8765, and 0 takes a free one (:attr:`FoxgloveSink.port` says which). The SDK speaks the
WebSocket subprotocol ``foxglove.sdk.v1`` (the renamed ``foxglove.websocket.v1``, the same messages).
"""

from __future__ import annotations

import json
import math
import os
import select
import time
from collections.abc import Sequence

from phri.errors import PhriInputError
from phri.online.sinks.base import register_sink, require
from phri.online.sinks.forked import can_fork, detach_from_stream, end_process, settle_child
from phri.online.sinks.decision_ring import VIEW_COUNTS, DecisionRing
from phri.online.sinks.records import SHOWN
from phri.online.sinks.topics import TOPICS, DecisionTopics, ViewThinning
from phri.online.sinks.udp import parse_host_port
from phri.sensors.base import SampleBlock

__all__ = ["DEFAULT_PORT", "DEFAULT_VIEW_RATE_HZ", "FoxgloveSink", "open_foxglove"]

DEFAULT_PORT = 8765
#: Decisions per second of sample time the live view shows (plots need no more; every change is shown anyway).
DEFAULT_VIEW_RATE_HZ = 100.0
#: The view process lowers the ring's subscription word only after no client has watched for this long (a
#: client's subscriptions may lapse for a poll while it resubscribes; the decisions then still reach the ring).
UNSUBSCRIBE_AFTER_S = 1.0
_START_TIMEOUT_S = 60.0


class FoxgloveSink:
    """A Foxglove WebSocket server on ``host:port`` with the decisions' topics, served by a view process.

    Parameters
    ----------
    host : the interface to bind (default loopback only)
    port : TCP port; 0: a free one (:attr:`port`)
    labels, channels : the model's state names (probability order) and the source's channels
    name : the server's name, shown in Foxglove
    view_rate_hz : most decisions per second of sample time published (default 100; ``None``: every
        one). Faults, the decision after one and every change of state, stop request or true state
        are always published; the others are thinned to this rate (the MCAP log keeps all)
    capacity : decisions the ring holds for the view process (the oldest are lost beyond), when the sink makes
        its own ring
    poll_s : how often the view process reads the ring, s
    decision_ring : the stream's shared :class:`~phri.online.sinks.decision_ring.DecisionRing` (made for the
        same labels and channels); without one, or if it has a view already, the sink makes a ring of its own

    :attr:`view_pid` is the view process's id.

    Examples
    --------
    >>> sink = FoxgloveSink(port=0, labels=("idle", "cutting"), channels=("fz_n",))
    >>> sink.port > 0, sink.url.startswith("ws://127.0.0.1:"), sink.subscribed_topics()
    (True, True, set())
    >>> sink.close(); sink.stats()
    {'read': 0, 'skipped': 0, 'published': 0, 'lost': 0}
    """

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, *, labels: Sequence[str],
                 channels: Sequence[str], name: str = "phri", view_rate_hz: float | None = DEFAULT_VIEW_RATE_HZ,
                 capacity: int = 8192, poll_s: float = 0.005, decision_ring: DecisionRing | None = None):
        require("foxglove")
        if view_rate_hz is not None and not view_rate_hz > 0:
            raise PhriInputError("view_rate_hz", view_rate_hz, "a positive rate in Hz, or None for every decision")
        if not can_fork():
            raise PhriInputError("publish", f"foxglove://{host}:{port}", "a host with os.fork (Linux, macOS)")
        self.host = host
        ring = decision_ring
        if (ring is None or (ring.n_classes, ring.channels) != (len(labels), tuple(channels))
                or not ring.attach(view=True)):
            ring = DecisionRing(labels=labels, channels=channels, capacity=capacity)
            ring.attach(view=True)
        self.ring = ring
        # the thinning runs where the view reads (its process, which inherits it), never on the decision thread
        ring.thinning = None if view_rate_hz is None else ViewThinning(1.0 / view_rate_hz)
        control_r, self._control = os.pipe()
        self._reply, reply_w = os.pipe()
        view = {"host": host, "port": port, "name": name, "labels": list(labels), "channels": list(channels),
                "poll_s": float(poll_s), "min_interval_s": None if view_rate_hz is None else 1.0 / view_rate_hz}
        self._pid = self.view_pid = os.fork()
        if self._pid == 0:  # the view process: never returns
            os.close(self._control)
            os.close(self._reply)
            _serve(self.ring, control_r, reply_w, view)
        settle_child(self._pid)
        os.close(control_r)
        os.close(reply_w)
        started = self._message(_START_TIMEOUT_S)
        if "port" not in started:
            self._end()
            raise PhriInputError("publish", f"foxglove://{host}:{port}",
                                 f"an address the server can bind ({started.get('error', 'no view process')})")
        self.port = int(started["port"])
        self._final_stats: dict | None = None
        self._closed = False

    @property
    def url(self) -> str:
        """What to open in Foxglove (Open connection -> Foxglove WebSocket)."""
        return f"ws://{self.host}:{self.port}"

    def subscribed_topics(self) -> set[str]:
        """The topics a client has subscribed to (as the view process saw them at its last poll)."""
        mask = self.ring.subscribed
        return {topic for k, topic in enumerate(TOPICS) if mask >> k & 1}

    def stats(self) -> dict[str, int | str]:
        """What the view process did: decisions it ``read`` off the ring, ``skipped`` (thinned to the view rate),
        ``published``, ``lost`` (the ring overran); as of its last poll, complete after :meth:`close` (with
        ``error``, a message, if the view process failed)."""
        if self._final_stats is not None:
            return dict(self._final_stats)
        return {name: self.ring.view_count(name) for name in VIEW_COUNTS[1:]}

    def publish(self, block: SampleBlock | None, decisions: Sequence) -> None:
        """The decisions into the ring, once (another sink may have written them; the view's part only while a
        client is subscribed); never waits."""
        if self._closed:
            raise RuntimeError("publish on a closed FoxgloveSink")
        self.ring.publish(block, decisions)

    def publish_rows(self, block: SampleBlock, rows, first: int, n: int) -> bool:
        """:meth:`publish` of rows ``first:first + n`` of a :class:`~phri.online.decision_buffer.DecisionBuffer`
        (the stream's chunked loop: no Decision object made; :meth:`DecisionRing.publish_rows`). True: they are in
        :attr:`decision_ring` (the session then calls no other sink of that ring for them)."""
        if self._closed:
            raise RuntimeError("publish on a closed FoxgloveSink")
        self.ring.publish_rows(block, rows, first, n)
        return True

    @property
    def decision_ring(self) -> DecisionRing:
        """The ring this sink's ``publish_rows`` writes (the stream's shared one, or its own)."""
        return self.ring

    def _message(self, timeout_s: float) -> dict:
        """The view process's next message (one JSON line), or ``{}`` when none comes in ``timeout_s``."""
        data, deadline = b"", time.monotonic() + timeout_s
        while not data.endswith(b"\n"):
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._reply], [], [], left)[0]:
                return {}
            chunk = os.read(self._reply, 4096)
            if not chunk:
                return {}
            data += chunk
        return json.loads(data.split(b"\n", 1)[0])

    def _end(self) -> None:
        """Wait for the view process (killed if it does not finish); close the pipes and the ring."""
        end_process(self._pid)
        for fd in (self._control, self._reply):
            os.close(fd)
        self.ring.release(view=True)

    def close(self) -> None:
        """Drain the ring into the server, stop it and the view process (:meth:`stats` then says what it did)."""
        if not self._closed:
            self._closed = True
            try:
                os.write(self._control, b"c")
            except OSError:
                pass
            final = {name: self.ring.view_count(name) for name in VIEW_COUNTS[1:]}
            final.update(self._message(30.0))
            self._final_stats = final
            self._end()

    def __enter__(self) -> FoxgloveSink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _serve(ring: DecisionRing, control: int, reply: int, view: dict) -> None:
    """The view process: the server, and the ring read, thinned and published every ``poll_s`` until told to stop."""
    code = 0
    try:
        detach_from_stream(nice=10)  # where it shares a core with the stream, the stream goes first
        # the SDK's I/O runtime (tokio) would start one thread per core: one serves a live view
        os.environ.setdefault("TOKIO_WORKER_THREADS", "1")
        import foxglove

        context = foxglove.Context()
        try:
            server = foxglove.start_server(name=view["name"], host=view["host"], port=view["port"], context=context)
        except Exception as exc:  # the SDK raises a RuntimeError: address in use, unknown interface
            os.write(reply, (json.dumps({"error": str(exc)}) + "\n").encode())
            return
        topics = DecisionTopics(context, labels=view["labels"], channels=view["channels"])
        thinning = view["min_interval_s"] is not None  # the ring's records are thinned: show what they mark
        os.write(reply, (json.dumps({"port": int(server.port)}) + "\n").encode())
        counts = {"next": ring.view_count("next"), "read": 0, "skipped": 0, "published": 0, "lost": 0}
        watched_s = -math.inf
        while True:
            told = select.select([control], [], [], view["poll_s"])[0]
            mask, now = topics.subscribed(), time.monotonic()
            # a subscription at once, its end only when it lasts; written on a change only (the writer reads it)
            if (mask or now - watched_s > UNSUBSCRIBE_AFTER_S) and ring.subscribed != mask:
                ring.subscribed = mask
            if mask:
                watched_s = now
            _read(ring, topics, thinning, counts)
            if told:  # b"c": close (drain what came, then stop); b"": the stream's process is gone
                break
        _read(ring, topics, thinning, counts)
        topics.close()
        server.stop()
        counts.pop("next")
        os.write(reply, (json.dumps(counts) + "\n").encode())
    except BaseException as exc:  # noqa: BLE001 - the view process must end here, whatever happened
        code = 1
        try:
            os.write(reply, (json.dumps({"error": f"{type(exc).__name__}: {exc}"}) + "\n").encode())
        except OSError:
            pass
    finally:
        os._exit(code)  # never the parent's atexit handlers, buffers or finalisers


def _read(ring: DecisionRing, topics: DecisionTopics, thinning: bool, counts: dict) -> None:
    """In the view process: the decisions written since ``counts["next"]``, those the thinning kept
    (``thinning``; else all) published; the counts kept in the ring's header (the sink's :meth:`FoxgloveSink.stats`)."""
    written = ring.written()
    if written == counts["next"]:
        return
    if not ring.subscribed:  # nobody watches: no samples were copied, nothing to show
        counts["read"] += written - counts["next"]
        counts["next"] = written
    else:
        records, counts["next"], lost = ring.records(counts["next"])
        counts["read"] += len(records)
        counts["lost"] += lost
        if thinning:
            n = len(records)
            records = [r for r in records if r[5] & SHOWN]
            counts["skipped"] += n - len(records)
        if records:
            topics.publish_records(records)
            counts["published"] += len(records)
    ring.set_view_counts(**counts)


def open_foxglove(url: str, *, labels: Sequence[str], channels: Sequence[str], sample_rate_hz: float,
                  name: str = "phri", view_rate_hz: float | None = DEFAULT_VIEW_RATE_HZ,
                  decision_ring: DecisionRing | None = None) -> FoxgloveSink:
    """``foxglove://HOST:PORT`` (``foxglove://`` alone: 127.0.0.1:8765) as a started :class:`FoxgloveSink`
    (``decision_ring``: the stream's shared one, :mod:`~phri.online.sinks.decision_ring`)."""
    host, port = parse_host_port(url, "foxglove", default_host="127.0.0.1", default_port=DEFAULT_PORT)
    return FoxgloveSink(host, port, labels=labels, channels=channels, name=name, view_rate_hz=view_rate_hz,
                        decision_ring=decision_ring)


register_sink("foxglove", open_foxglove, form="foxglove://HOST:PORT")
