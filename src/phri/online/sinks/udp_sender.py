"""The UDP feed's sender process: each decision's datagram packed and sent from another core as it is committed.

A ``send`` on a UDP socket is a system call that runs the network stack (on loopback the receiver's side too,
and its wake-up): on the 2-core virtual machine phri is tested on, 10-25 us at the median and hundreds of
microseconds at the 99th percentile, more than the rest of a decision (``benchmarks/bench_sinks.py``). With
``send=process`` the decision thread makes no system call and packs nothing: it copies the block's decision rows
into the shared decision ring (:class:`~phri.online.sinks.decision_ring.DecisionRing`, the stream's shared one
where the live view is on too) and commits its counter. The *sender process*, forked when the sink opens and
moved off the cores the stream is pinned to (:mod:`~phri.online.sinks.forked`), polls that counter (every
``poll_s``, 50 us, or spinning with ``poll_s=0``) and, for each decision committed, packs its version-1 datagram
from the row (:meth:`~phri.online.sinks.ring_reads.RingReads.pending`) and sends it: one datagram per decision,
in order, never merged, batched or held back. A committed decision (a stop request too) leaves within one poll
plus the packing (a few microseconds a decision); ``park_after_s`` (50 ms) after the last one the process rests
between polls of ``park_poll_s`` (1 ms): the first decision after a pause of the stream leaves within that poll.

The sender copies the rows, checks that the writer did not rewrite them meanwhile (the claim words of
:mod:`~phri.online.sinks.shared_ring`), and only then packs and sends. A sender more than the ring's ``capacity``
(4,096 decisions for the feed's own ring, 8,192 for the stream's shared one) behind loses the oldest (counted,
``lost``); the writer never waits. The shared words are plain stores, seen in order on x86-64 (total store order):
the sender process is used there only, and ``send=inline`` (packed and sent on the decision thread) everywhere
else. The process's own counts (sent, dropped, refused, errors, lost) sit in the ring's header, in a cache line of
their own; the decision thread checks every 256 decisions that the process still runs, and if it died, sends
inline from then on (counted, ``sender_died``; the datagrams it had not sent are the gap a reader sees in the
sequence).
"""

from __future__ import annotations

import os
import platform
import select
import socket
import time

from phri.online.sinks.forked import can_fork, detach_from_stream, end_process, other_cores, settle_child
from phri.online.sinks.ring_reads import COUNTS

__all__ = ["COUNTS", "SenderProcess", "process_sender_by_default", "process_sender_supported"]

#: How long the sender process waits between two looks at the ring, s (0: it spins).
POLL_S = 5e-5


def process_sender_supported() -> bool:
    """Whether ``send=process`` can run here: ``os.fork``, x86-64's store order and more than one CPU."""
    return can_fork() and platform.machine().lower() in ("x86_64", "amd64") and (os.cpu_count() or 1) > 1


def process_sender_by_default() -> bool:
    """Whether ``send=auto`` takes the sender process: where it can run and the stream is pinned to some CPUs
    with others left for it (a deployment that gives its stream a core). Unpinned, the busy sender would
    compete with the stream for the scheduler's cores; there the decision thread sends (``inline``)."""
    return process_sender_supported() and bool(other_cores())


class SenderProcess:
    """The forked process that sends the datagrams of ``ring`` (a
    :class:`~phri.online.sinks.decision_ring.DecisionRing` the sink attached to as its feed) on ``sock`` (a
    connected, non-blocking socket).

    ``alive()`` says whether it runs; ``close()`` has it send what is left, then waits for it.

    Examples
    --------
    >>> from phri.online import Decision
    >>> from phri.online.sinks.decision_ring import DecisionRing
    >>> from phri.online.sinks.datagram import read_datagram
    >>> import numpy as np
    >>> rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); rx.bind(("127.0.0.1", 0)); rx.settimeout(5)
    >>> tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); tx.connect(rx.getsockname()); tx.setblocking(False)
    >>> ring = DecisionRing(labels=("idle", "cutting"), channels=(), capacity=8); ring.attach(feed=True)
    True
    >>> sender = SenderProcess(ring, tx)
    >>> ring.publish(None, [Decision(0.5, 0, 3, "cutting", 1, np.array([0.25, 0.75]), False, True, None, 9e-6)])
    >>> got = read_datagram(rx.recv(64)); got.sequence, got.state, got.stop
    (0, 1, True)
    >>> sender.close(); ring.count("sent"), sender.alive()
    (1, False)
    >>> ring.release(feed=True)
    """

    def __init__(self, ring, sock: socket.socket, *, poll_s: float = POLL_S,
                 park_after_s: float = 0.05, park_poll_s: float = 1e-3):
        self.ring = ring
        control_r, self._control = os.pipe()
        self.pid = os.fork()
        if self.pid == 0:  # the sender process: never returns
            os.close(self._control)
            _send_loop(ring, sock, control_r, poll_s, park_after_s, park_poll_s)
        settle_child(self.pid, real_time_below=poll_s > 0)
        os.close(control_r)
        self._running = True

    def alive(self) -> bool:
        """Whether the process still runs (a system call: the decision thread asks every few hundred datagrams)."""
        if self._running:
            try:
                self._running = os.waitpid(self.pid, os.WNOHANG) == (0, 0)
            except ChildProcessError:  # reaped by someone else (SIGCHLD ignored): gone
                self._running = False
        return self._running

    def close(self) -> None:
        """Tell the process to send what is in the ring and exit; wait for it (killed after 10 s)."""
        if self._control < 0:
            return
        try:
            os.write(self._control, b"c")
        except OSError:
            pass
        end_process(self.pid)
        os.close(self._control)
        self._control = -1
        self._running = False


def _send_loop(ring, sock: socket.socket, control: int, poll_s: float, park_after_s: float,
               park_poll_s: float):
    """The sender process: send each new decision's datagram; between them wait ``poll_s`` (0: spin), ``park_poll_s`` once
    ``park_after_s`` passed without one."""
    code = 0
    try:
        detach_from_stream(nice=0, real_time=poll_s > 0)  # on the controller's path; never spins in real time
        send, written, clock = sock.send, ring.written, time.perf_counter
        yield_now = getattr(os, "sched_yield", lambda: None)
        counts = dict.fromkeys(("sent", "dropped", "refused", "errors"), 0)
        last_s, spins, closing = clock(), 0, False
        while True:
            if written() != ring.count("read"):
                for data in ring.pending():
                    try:
                        send(data)
                        counts["sent"] += 1
                    except BlockingIOError:  # the socket's buffer is full: a slow receiver
                        counts["dropped"] += 1
                    except ConnectionRefusedError:  # ICMP port unreachable: nobody listens
                        counts["refused"] += 1
                    except OSError:
                        counts["errors"] += 1
                ring.set_counts(**counts)
                last_s = clock()
                continue
            if closing:
                break
            wait_s = park_poll_s if clock() - last_s > park_after_s else poll_s
            if wait_s == 0:  # spinning: the control pipe now and then, other processes on this core first
                yield_now()
                spins += 1
                if spins & 4095:
                    continue
            if select.select([control], [], [], wait_s)[0]:
                closing = True  # b"c": close; b"": the stream's process is gone. Send what is left first
    except BaseException:  # noqa: BLE001 - the sender process must end here, whatever happened
        code = 1
    finally:
        os._exit(code)  # never the parent's atexit handlers, buffers or finalisers
