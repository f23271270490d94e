"""The UDP sink's datagrams, written into its reused buffer by one pack_into, are the documented version-1 layout
byte for byte: decisions with and without probabilities, faults, stop requests, a silent source's decision."""

from __future__ import annotations

import math
import socket
import struct

import numpy as np
import pytest

from phri.online import Decision, FaultReason
from phri.online.sinks import read_datagram
from phri.online.sinks.udp import FAULT_CODES, HEADER, MAGIC, VERSION, UdpSink
from phri.sensors import SampleBlock

LABELS = ("idle", "cutting_in", "cutting", "collaborative", "retract")


def reference(d: Decision, sequence: int, decision_time_s: float) -> bytes:
    """The layout of the module docstring and docs/deploy.md, field by field, the slow and plain way."""
    flags = (1 if d.stop else 0) | (2 if d.fault else 0)
    probabilities = [math.nan] * len(LABELS) if d.probabilities is None else list(d.probabilities)
    return (HEADER.pack(MAGIC, VERSION, flags, d.label, sequence, d.index, d.sequence, d.time_s, decision_time_s,
                        d.latency_s * 1e6, 0 if d.reason is None else FAULT_CODES[d.reason], len(LABELS), 0)
            + struct.pack(f"<{len(LABELS)}f", *probabilities))


def decisions() -> list[Decision]:
    rng = np.random.default_rng(3)
    p = rng.dirichlet(np.ones(len(LABELS)), size=4)
    return [
        Decision(0.001, 6, 106, "cutting", 2, p[0], False, False, None, 12.5e-6),
        Decision(0.002, 13, 113, "fault", -1, None, True, True, FaultReason.NON_FINITE, 9e-6),  # no probabilities
        Decision(0.003, 20, 120, "collaborative", 3, p[1], False, True, None, 30e-6),  # stop, not a fault
        Decision(0.004, 27, 127, "fault", -1, None, True, True, FaultReason.OLD_DATA, 0.0),
        Decision(0.005, 34, 134, "idle", 0, p[2], False, False, None, 1e-3),  # after faults: flags and NaN gone
        Decision(1e6, 2**40, 2**40 + 7, "retract", 4, p[3], False, False, None, 7e-6),  # large counters
    ]


@pytest.mark.parametrize("with_block", [True, False], ids=["block", "silent source"])
def test_every_datagram_is_the_reference_layout_byte_for_byte(with_block):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5.0)
    sink = UdpSink("127.0.0.1", rx.getsockname()[1], labels=LABELS)
    block = SampleBlock(np.zeros(1), np.zeros((1, 6)), np.zeros(1, np.int64), np.zeros(1, np.uint32), 812.25)
    sent = decisions()
    for d in sent:
        sink.publish(block if with_block else None, [d])
    got = [rx.recv(2048) for _ in sent]
    sink.close()
    rx.close()
    for k, (d, data) in enumerate(zip(sent, got)):
        # a silent source's decision is stamped with the clock when sent: take that one field from the datagram
        decided = 812.25 + d.latency_s if with_block else struct.unpack_from("<d", data, 40)[0]
        assert data == reference(d, k, decided), (k, d)
        assert read_datagram(data).sequence == k and read_datagram(data).stop == d.stop


def test_encode_reuses_one_buffer_and_counts_the_sequence():
    sink = UdpSink("127.0.0.1", 9, labels=LABELS)
    first = sink.encode(None, decisions()[0])
    snapshot = bytes(first)
    second = sink.encode(None, decisions()[1])
    sink.close()
    assert second is first and bytes(second) != snapshot  # valid until the next call, as documented
    assert read_datagram(snapshot).sequence == 0 and read_datagram(bytes(second)).sequence == 1
