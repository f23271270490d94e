"""The shared decision ring's claim / copy / re-check: a reader the writer laps while it copies counts those rows
lost and never returns torn ones; with a writer in another process racing a reader, every datagram and record
returned is a whole decision, and returned + lost is every decision written."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from phri.online.decision_buffer import DecisionBuffer
from phri.online.sinks.decision_ring import DecisionRing
from phri.online.sinks.datagram import read_datagram
from phri.sensors import SampleBlock

LABELS = ("idle", "cutting", "grinding")
CHANNELS = ("fz_n", "tz_nm")


def _rows(n: int) -> DecisionBuffer:
    """Rows whose every field follows from the row's number k: a torn row would not."""
    rows = DecisionBuffer(n, len(LABELS), state_names=LABELS, sources=("",))
    k = np.arange(n)
    rows.codes[:] = np.stack([k, 3 * k + 1, k % 3, k % 3, 0 * k, k % 2, -1 + 0 * k, 0 * k, k % 3], axis=1)
    rows.values[:] = np.stack([k * 1e-3, (k % 50) * 1e-6], axis=1)
    rows.probabilities[:] = np.stack([(k % 5) / 8, (k % 7) / 8, (k % 3) / 8], axis=1)
    rows.n = n
    return rows


def _block(k: int, m: int) -> SampleBlock:
    """The block of decisions ``k .. k + m - 1`` (one sample each, its values following from k)."""
    seq = 3 * np.arange(k, k + m) + 1
    return SampleBlock(np.arange(k, k + m) * 1e-3, np.stack([seq * 0.5, seq * -0.25], axis=1), seq,
                       np.zeros(m, np.uint32), float(k), labels=np.arange(k, k + m) % 3, channels=CHANNELS)


def _write(ring: DecisionRing, rows: DecisionBuffer, k: int, m: int) -> None:
    ring.publish_rows(_block(k, m), rows, k, m)


def _check_datagram(data: bytes) -> int:
    d = read_datagram(bytes(data))
    k = d.sequence
    assert (d.sample_index, d.sample_sequence, d.state, d.stop) == (k, 3 * k + 1, k % 3, bool(k % 2)), d
    assert d.sample_time_s == k * 1e-3 and d.probabilities == ((k % 5) / 8, (k % 7) / 8, (k % 3) / 8), d
    return k


def _check_record(r: tuple) -> int:
    k = r[0]
    assert (r[1], r[2], r[4], r[7], r[8:11]) == (3 * k + 1, k * 1e-3, k % 3, k % 3, ((k % 5) / 8, (k % 7) / 8,
                                                                                      (k % 3) / 8)), r
    assert r[11:] == ((3 * k + 1) * 0.5, (3 * k + 1) * -0.25), r  # its own sample, found in its block's copy
    return k


@pytest.mark.parametrize("more, lost", [(5, 0), (8, 2), (16, 10), (40, 10)])
def test_a_reader_lapped_while_it_copies_counts_the_rows_lost_and_returns_only_whole_ones(more, lost):
    ring = DecisionRing(labels=LABELS, channels=CHANNELS, capacity=16)
    ring.attach(feed=True)
    rows = _rows(100)
    for k in range(0, 10, 2):
        _write(ring, rows, k, 2)
    copy = ring.take

    def take_then_lapped(ring_index, column, k, n):  # the writer goes on while the reader copies its rows
        out = copy(ring_index, column, k, n)
        if (ring_index, column) == (0, 2):
            for j in range(10, 10 + more):
                _write(ring, rows, j, 1)
        return out

    ring.take = take_then_lapped
    got = [_check_datagram(d) for d in ring.pending()]
    ring.take = copy
    assert got == list(range(lost, 10)) and ring.count("lost") == lost and ring.count("read") == 10
    got = [_check_datagram(d) for d in ring.pending()]  # the reader goes on from where it was: the newest 16
    assert got == list(range(max(10, 10 + more - 16), 10 + more))
    ring.release(feed=True)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
@pytest.mark.parametrize("reader", ["feed", "view"])
def test_a_writer_in_another_process_racing_a_reader_never_hands_it_a_torn_decision(reader):
    n = 40000
    ring = DecisionRing(labels=LABELS, channels=CHANNELS, capacity=64)
    ring.attach(feed=reader == "feed", view=reader == "view")
    ring.subscribed = int(reader == "view")  # the view's client watches: the samples are copied too
    rows = _rows(n)
    pid = os.fork()
    if pid == 0:  # the writer, as fast as it goes, blocks of 1-3 decisions
        code = 1
        try:
            k = 0
            while k < n:
                m = min(1 + k % 3, n - k)
                _write(ring, rows, k, m)
                k += m
            code = 0
        finally:
            os._exit(code)
    got, lost, read = [], 0, 0
    while True:
        done = os.waitpid(pid, os.WNOHANG)[0] == pid
        if reader == "feed":
            got.extend(_check_datagram(d) for d in ring.pending())
        else:
            records, read, missed = ring.records(read)
            got.extend(_check_record(r) for r in records)
            lost += missed
        if done:
            break
        time.sleep(0.002)   # a reader polling slower than the writer writes: lapped on an idle machine too
    lost = ring.count("lost") if reader == "feed" else lost
    assert ring.written() == n and len(got) + lost == n  # every decision returned whole or counted lost
    assert got == sorted(set(got)) and len(got) > 1000 and got[-1] == n - 1 and lost > 0  # (it was lapped)
    ring.release(feed=reader == "feed", view=reader == "view")
