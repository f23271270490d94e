"""The controller's feed, ``udp://HOST:PORT``: one small datagram per decision, sent the moment it is made.

Layout, version 1 (little-endian, no padding; ``docs/deploy.md`` has the same as a C struct):

======  =====  ===========  ==================================================================
offset  bytes  type         field
======  =====  ===========  ==================================================================
0       4      char[4]      ``magic``: ``b"PHRD"``
4       1      uint8        ``version``: 1
5       1      uint8        ``flags``: bit 0 stop request, bit 1 fault
6       2      int16        ``state``: class index into the model's state names, -1 on a fault
8       8      uint64       ``sequence``: datagram counter of this feed, 0, 1, 2, ... (a gap: datagrams lost)
16      8      int64        ``sample_index``: stream position of the decision's newest sample (0 = first)
24      8      int64        ``sample_sequence``: that sample's sequence number (the sensor's counter)
32      8      float64      ``sample_time_s``: its time on the source's clock, s
40      8      float64      ``decision_time_s``: host monotonic clock when the decision was made, s
48      4      float32      ``latency_us``: from the block's arrival to the decision, us
52      1      uint8        ``fault_reason``: 0 none, else :data:`FAULT_CODES`
53      1      uint8        ``n_classes``: number of probabilities that follow
54      2      uint16       reserved, 0
56      4 * n  float32[n]   ``probabilities`` in state-index order; NaN on a fault
======  =====  ===========  ==================================================================

``decision_time_s`` is Python's ``time.perf_counter()``: ``CLOCK_MONOTONIC`` on Linux, so a reader
on the same host compares it with its own ``clock_gettime(CLOCK_MONOTONIC)`` to know a decision's age.

The socket is non-blocking and connected to the receiver. Each decision is one datagram, never
merged, batched or held back: a stop request leaves with its decision. Where it goes out from is the
URL's ``send`` option:

* ``send=process`` (the default where it can run, x86-64 with ``os.fork``, and the stream is pinned to
  its CPUs with others left, as ``phri stream --rt on`` does): the decision thread writes the datagram
  into a shared-memory ring and a sender process on another core sends it as it appears
  (:mod:`~phri.online.sinks.udp_sender`); the decision thread makes no system call for the feed. The
  ring is the stream's shared decision ring where the session hands one out (the live view reads the
  same slots: each decision written once for both, :mod:`~phri.online.sinks.decision_ring`). The
  sender busy-waits while decisions flow: it needs a core of its own, or the datagrams wait for the
  scheduler (``docs/deploy.md`` has the figures).
* ``send=inline`` (``udp://HOST:PORT?send=inline``; the default elsewhere): one ``send`` per decision in
  :meth:`UdpSink.publish`, on the decision thread, a system call that also wakes the receiver.

Either way the datagram is packed by one :class:`~phri.online.sinks.datagram.DatagramPacker` (the one definition
of the layout's field order) from the decision's row of the stream's DecisionBuffer (a Decision object goes through
the same row): with the sender process in that process, from the rows the decision thread copied into the ring;
inline on the decision thread. A full socket buffer (a slow receiver) drops that datagram and an ICMP
"port unreachable" (no receiver) is only counted; neither delays nor stops the stream (``stats()``).
"""

from __future__ import annotations

import math
import socket
import time
import warnings
from collections.abc import Sequence
from urllib.parse import parse_qs, urlsplit

from phri.errors import PhriInputError
from phri.online.decision_buffer import decision_row
from phri.online.sinks.base import register_sink
from phri.online.sinks.datagram import (FAULT, FAULT_CODES, HEADER, MAGIC, STOP, VERSION,  # noqa: F401 (the layout)
                                       DatagramPacker, DecisionDatagram, read_datagram)
from phri.online.sinks.decision_ring import DecisionRing
from phri.online.sinks.udp_sender import SenderProcess, process_sender_by_default, process_sender_supported
from phri.sensors.base import SampleBlock

__all__ = ["FAULT_CODES", "HEADER", "MAGIC", "SEND_MODES", "VERSION", "DecisionDatagram", "UdpSink", "open_udp",
           "parse_host_port", "read_datagram"]

_MAX_CLASSES = 255
#: Where a datagram is sent from: "process" (a sender process, via shared memory), "inline" (the decision thread).
SEND_MODES = ("auto", "process", "inline")
#: The decision thread checks that the sender process runs every this many datagrams (a power of two).
_ALIVE_EVERY = 256


class UdpSink:
    """Send every decision to ``(host, port)`` as one datagram (layout: this module's docstring).

    Parameters
    ----------
    host, port : the receiver (a controller); the socket is connected to it and non-blocking
    labels : the state names, in probability order (their number is ``n_classes``)
    decision_ring : the stream's shared :class:`~phri.online.sinks.decision_ring.DecisionRing`, written once per
        decision for this feed and the live view (``send=process`` only; without one, or if it has a feed
        already, the sink makes a ring of its own)
    send : ``"process"`` (a sender process on another core sends each datagram as it is written),
        ``"inline"`` (the decision thread sends it), or ``"auto"``: the first where it can run and the stream is
        pinned with CPUs left for it (:func:`~phri.online.sinks.udp_sender.process_sender_by_default`), else the
        second. :attr:`send` says which runs.

    Examples
    --------
    >>> import socket
    >>> rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); rx.bind(("127.0.0.1", 0)); rx.settimeout(5)
    >>> from phri.online import Decision
    >>> import numpy as np
    >>> sink = UdpSink("127.0.0.1", rx.getsockname()[1], labels=("idle", "cutting"))
    >>> d = Decision(0.001, 6, 6, "cutting", 1, np.array([0.25, 0.75]), False, False, None, 8e-6)
    >>> sink.publish(None, [d])
    >>> got = read_datagram(rx.recv(2048)); sink.close(); rx.close()
    >>> got.sequence, got.state, got.probabilities, round(got.latency_us, 3)
    (0, 1, (0.25, 0.75), 8.0)
    >>> sink.stats()["sent"]
    1
    """

    def __init__(self, host: str, port: int, *, labels: Sequence[str], send: str = "auto", decision_ring=None):
        if len(labels) > _MAX_CLASSES:
            raise PhriInputError("labels", len(labels), f"at most {_MAX_CLASSES} states (a uint8 in the datagram)")
        if send not in SEND_MODES:
            raise PhriInputError("send", send, f"one of {', '.join(SEND_MODES)}")
        if send == "process" and not process_sender_supported():
            raise PhriInputError("send", send, "inline on this host (a sender process needs x86-64, os.fork and a "
                                               "second CPU)")
        self.address = (host, port)
        self.n_classes = len(labels)
        try:
            family = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0][0]
            self._sock = socket.socket(family, socket.SOCK_DGRAM)
            self._sock.setblocking(False)
            self._sock.connect(self.address)
        except OSError as exc:
            raise PhriInputError("publish", f"udp://{host}:{port}", f"a reachable UDP address ({exc})") from None
        self._send = self._sock.send
        self._counts = dict.fromkeys(("sent", "dropped", "refused", "errors"), 0)  # the inline sends'
        self.n_sender_died = 0
        self._ring = self._sender = None
        # the inline datagram: packed on the decision thread by the one packer of the layout, from the decision's row
        self._packer = DatagramPacker(self.n_classes)
        self._buffer = bytearray(self._packer.size)  # what encode returns
        self._nan = (math.nan,) * self.n_classes
        self._sequence = 0  # the inline feed's next datagram number
        if send == "process" or (send == "auto" and process_sender_by_default()):
            ring = decision_ring
            if ring is None or ring.n_classes != self.n_classes or not ring.attach(feed=True):
                ring = DecisionRing(labels=labels, channels=(), capacity=4096)
                ring.attach(feed=True)
            self._ring, self._checked = ring, ring.n_written
            self._sender = SenderProcess(ring, self._sock)
        self.send = "process" if self._sender is not None else "inline"
        self._closed = False

    def encode(self, block: SampleBlock | None, d) -> bytearray:
        """Decision ``d`` as the next datagram of the feed (layout: the module docstring), in the sink's own
        buffer: valid until the next call. ``block`` is the block ``d`` came from (its arrival time)."""
        codes, time_s, latency_s, p = decision_row(d)
        decided_s = time.perf_counter() if block is None else block.receive_time_s + latency_s
        return self._pack(codes, time_s, latency_s, decided_s, self._nan if p is None else p)

    def _pack(self, codes, time_s: float, latency_s: float, decided_s: float, probabilities) -> bytearray:
        self._packer.pack(self._buffer, 0, self._sequence, codes, time_s, latency_s, decided_s, probabilities)
        self._sequence += 1
        return self._buffer

    def publish(self, block: SampleBlock | None, decisions: Sequence) -> None:
        """One datagram per decision, each sent at once; never blocks, never raises on the network."""
        if self._closed:
            raise RuntimeError("publish on a closed UdpSink")
        if self._sender is not None:  # each decision into the ring, once (another sink may have written them)
            self._ring.publish(block, decisions)
            self._check_sender()
            return
        for d in decisions:
            self._send_now(self.encode(block, d))

    def publish_rows(self, block: SampleBlock, rows, first: int, n: int) -> bool:
        """:meth:`publish` of rows ``first:first + n`` of a :class:`~phri.online.decision_buffer.DecisionBuffer`
        (the stream's chunked loop): with the sender process, the rows copied into the ring
        (:meth:`DecisionRing.publish_rows`, no Decision object; returns True: they are in :attr:`decision_ring`);
        inline, each row packed and sent (returns False)."""
        if self._closed:
            raise RuntimeError("publish on a closed UdpSink")
        if self._sender is None:
            receive_s = block.receive_time_s
            for row in range(first, first + n):
                time_s, latency_s = rows.values[row].tolist()
                self._send_now(self._pack(rows.codes[row].tolist(), time_s, latency_s, receive_s + latency_s,
                                          rows.probabilities[row].tolist()))
            return False
        ring = self._ring
        ring.publish_rows(block, rows, first, n)
        if ring.n_written - self._checked >= _ALIVE_EVERY:  # (_check_sender, inline: this runs every block)
            self._check_sender()
            return self._sender is not None  # (the sender died: inline from now on, the ring not written)
        return True

    @property
    def decision_ring(self) -> DecisionRing | None:
        """The ring this sink's ``publish_rows`` writes (None: it sends inline)."""
        return self._ring

    def _check_sender(self) -> None:
        """Every :data:`_ALIVE_EVERY` datagrams written: is the sender process still there (else send inline)?"""
        if self._ring.n_written - self._checked >= _ALIVE_EVERY:
            self._checked = self._ring.n_written
            if not self._sender.alive():
                self._sender_died()

    def _send_now(self, data) -> None:
        counts = self._counts
        try:
            self._send(data)
            counts["sent"] += 1
        except BlockingIOError:
            counts["dropped"] += 1
        except ConnectionRefusedError:
            counts["refused"] += 1
        except OSError:
            counts["errors"] += 1

    def _sender_died(self) -> None:
        """The sender process is gone: count what it did and what it left, then send inline from now on."""
        warnings.warn(f"udp://{self.address[0]}:{self.address[1]}: the sender process died; sending from the "
                      "decision thread from now on", RuntimeWarning, stacklevel=3)
        self.n_sender_died += 1
        self._take_sender_counts(left_unsent=True)
        self.send = "inline"

    def _take_sender_counts(self, *, left_unsent: bool) -> None:
        """End the sender process (it sends what is written first, if it runs) and keep its counts."""
        ring = self._ring
        self._sender.close()
        for name in self._counts:
            self._counts[name] += ring.count(name)
        self._counts["lost"] = self._counts.get("lost", 0) + ring.count("lost") + (
            ring.n_written - ring.count("read") if left_unsent else 0)
        self._sequence = ring.n_written  # an inline feed goes on with the next number
        ring.release(feed=True)
        self._ring = self._sender = None

    def stats(self) -> dict[str, int | str]:
        """Datagrams ``sent``, ``dropped`` (full buffer), ``refused`` (no receiver), failed otherwise (``errors``),
        ``lost`` (a sender process too far behind, or gone), ``sender_died``; and where they are sent from."""
        out = {**self._counts}
        out.setdefault("lost", 0)
        if self._ring is not None:
            for name in ("sent", "dropped", "refused", "errors", "lost"):
                out[name] += self._ring.count(name)
        return {**out, "sender_died": self.n_sender_died, "send": self.send}

    def close(self) -> None:
        """Have the sender process send what is written (then it exits), and close the socket."""
        if self._closed:
            return
        self._closed = True
        if self._sender is not None:
            self._take_sender_counts(left_unsent=False)
        self._sock.close()

    def __enter__(self) -> UdpSink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def parse_host_port(url: str, scheme: str, *, default_host: str | None = None,
                    default_port: int | None = None) -> tuple[str, int]:
    """``HOST`` and ``PORT`` of ``SCHEME://HOST:PORT`` (IPv6 in brackets); missing parts take the defaults."""
    parts = urlsplit(url)
    form = f"{scheme}://HOST:PORT"
    try:
        host, port = parts.hostname or default_host, parts.port if parts.port is not None else default_port
    except ValueError:
        raise PhriInputError("publish", url, f"{form} with a port 0-65535") from None
    if parts.scheme != scheme or not host or port is None or parts.path not in ("", "/"):
        raise PhriInputError("publish", url, form)
    return host, port


def open_udp(url: str, *, labels: Sequence[str], channels: Sequence[str], sample_rate_hz: float,
             decision_ring=None) -> UdpSink:
    """``udp://HOST:PORT[?send=process|inline]`` as an open :class:`UdpSink`; the scheme ``udp``
    (``decision_ring``: the stream's shared one, :mod:`~phri.online.sinks.decision_ring`)."""
    host, port = parse_host_port(url, "udp")
    if port == 0:
        raise PhriInputError("publish", url, "udp://HOST:PORT with the receiver's port (not 0)")
    query = parse_qs(urlsplit(url).query, keep_blank_values=True)
    unknown = sorted(set(query) - {"send"})
    if unknown:
        raise PhriInputError("publish", url, f"udp://HOST:PORT?send=process|inline (no option {unknown[0]!r})")
    send = query.get("send", ["auto"])[-1]
    return UdpSink(host, port, labels=labels, send=send, decision_ring=decision_ring)


register_sink("udp", open_udp, form="udp://HOST:PORT")
