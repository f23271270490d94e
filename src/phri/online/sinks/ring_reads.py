"""Reading the shared decision ring, in the readers' processes: the feed's datagrams, the live view's records.

The decision thread only copies rows (:mod:`~phri.online.sinks.decision_ring`); the work per decision happens
here, in the process that needs it. A read copies the committed rows from where the reader is (decisions, their
block rows, for the view the blocks' samples), then checks the claim words (the protocol of
:mod:`~phri.online.sinks.shared_ring`): a decision whose row, block row or samples the writer may have rewritten
meanwhile is counted lost, never returned. What is returned is then turned into

* the feed's datagrams (:meth:`RingReads.pending`): each decision packed by
  :class:`~phri.online.sinks.datagram.DatagramPacker`, its ``sequence`` the decision's number in the ring, its
  ``decision_time_s`` the block's arrival plus the decision's latency (a silent source's stale fault: the host
  time it was written at): byte for byte the datagram an inline feed sends;
* the view's records (:meth:`RingReads.records`, those of :class:`~phri.online.sinks.records.DecisionRecords`,
  read back from the same datagram bytes: the float32 probabilities and latency the feed sends), thinned here
  by the view's :class:`~phri.online.sinks.topics.ViewThinning` in the order written; a shown decision gets its
  sample, found in its block's copied samples as :class:`~phri.online.sinks.base.StreamCursor` finds it.

Each reader keeps where it is in its own header words (the feed's ``read``, the view's ``next``) and, in its own
process, the block it reached (:meth:`RingReads.hint`): the next read starts there without a search.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from phri.online.sinks.base import sequence_row
from phri.online.sinks.datagram import HEADER, DatagramPacker
from phri.online.sinks.records import HAS_SAMPLE, SHOWN
from phri.online.sinks.shared_ring import READER_WORDS

__all__ = ["BLOCK_ROW", "COUNTS", "SILENT", "WATCHED", "RingReads"]

#: A block's row: its first decision's number, its decisions, its first sample's row in the samples ring (-1: none
#: copied), its samples, the stream position of its first sample, flags (:data:`WATCHED`, :data:`SILENT`), its
#: arrival time (``receive_time_s``) and the host time its decisions were made at (NaN: arrival + latency).
BLOCK_ROW = struct.Struct("<qqqqqqdd")
#: Block flags: the view watched when it was written (its true labels count); no block (a silent source's fault).
WATCHED, SILENT = 1, 2
#: The feed sender's counts, in the ring's header from word 8 on, in this order.
COUNTS = ("read", "sent", "dropped", "refused", "errors", "lost")
_CODES, _VALUES = struct.Struct("<9q"), struct.Struct("<2d")


class RingReads:
    """The readers' half of :class:`~phri.online.sinks.decision_ring.DecisionRing` (which sets the layout)."""

    def __init__(self) -> None:
        n = self.n_classes
        self._packer = DatagramPacker(n)
        self._out = bytearray(self._packer.size)  # the feed's datagram, valid until the next
        self._datagram = memoryview(self._out)
        self._unpack = struct.Struct(HEADER.format + f"{n}f").unpack_from
        self._probabilities = struct.Struct(f"<{n}d")
        self._nan_sample = (math.nan,) * len(self.channels)
        self._hints = {"feed": 0, "view": 0}

    # -- the feed -----------------------------------------------------------------------------------------
    def count(self, name: str) -> int:
        """One of the feed sender's :data:`COUNTS`, as it last wrote them."""
        return self.words[READER_WORDS[0] + COUNTS.index(name)]

    def set_counts(self, **counts: int) -> None:
        for name, value in counts.items():
            self.words[READER_WORDS[0] + COUNTS.index(name)] = value

    def pending(self):
        """Yield, oldest first, the datagram of each decision written since the feed's last one (valid until the
        next); decisions the writer lapped are skipped and counted ``lost``. Moves the feed's ``read``."""
        items, lost, written = self.read(self.count("read"), "feed")
        pack, out, datagram = self._packer.pack, self._out, self._datagram
        for k, codes, (time_s, latency_s), p, block, _ in items:
            decided_s = block[7] if block[7] == block[7] else block[6] + latency_s  # NaN: arrival + latency
            pack(out, 0, k, codes, time_s, latency_s, decided_s, p)
            yield datagram
        self.set_counts(read=written, lost=self.count("lost") + lost)

    # -- the view -----------------------------------------------------------------------------------------
    def records(self, read: int) -> tuple[list[tuple], int, int]:
        """The decisions from ``read`` on as records (those of :class:`~phri.online.sinks.records.DecisionRecords`:
        the view's topics format them), thinned by :attr:`thinning`; where to read next; how many were lost."""
        items, lost, written = self.read(read, "view", samples=True)
        pack, out, unpack, nan = self._packer.pack, self._out, self._unpack, self._nan_sample
        keep = self.thinning.keep if self.thinning is not None else None
        n, records = self.n_classes, []
        for k, codes, (time_s, latency_s), p, block, sampled in items:
            decided_s = block[7] if block[7] == block[7] else block[6] + latency_s
            pack(out, 0, k, codes, time_s, latency_s, decided_s, p)
            r = unpack(out)  # magic, version, flags, state, sequence, index, sample sequence, t, t_decided,
            # latency_us, code, n, 0, probabilities...
            flags, label, truth, values = r[2], r[3], -1, nan
            if block[5] & WATCHED:
                if block[5] & SILENT:
                    flags |= SHOWN
                elif keep is None or keep(label, codes[5], codes[4], codes[8], time_s):
                    row = -1
                    if sampled is not None:
                        sequence, samples = sampled
                        row = codes[0] - block[4]
                        if not (0 <= row < sequence.shape[0] and sequence.item(row) == codes[1]):
                            row = sequence_row(sequence, codes[1])
                    flags |= SHOWN
                    if row >= 0:
                        truth, values, flags = codes[8], samples[row].tolist(), flags | HAS_SAMPLE
                else:  # thinned out: its true label, no sample
                    truth = codes[8]
            records.append((r[5], r[6], r[7], r[9] * 1e-6, label, flags, r[10], truth, *r[13:13 + n], *values))
        return records, written, lost

    # -- both ---------------------------------------------------------------------------------------------
    def hint(self, reader: str, block: int) -> None:
        """Where ``reader`` ("feed", "view") starts its search for its next block (its process's own note)."""
        self._hints[reader] = block

    def read(self, read: int, reader: str, *, samples: bool = False) -> tuple[list[tuple], int, int]:
        """The committed decisions from number ``read`` on, checked after the copy: a list of ``(number, codes,
        (time_s, latency_s), probabilities, block row, (sequence, samples) or None)``; how many were lost; where to
        read next."""
        words, cap = self.words, self.capacity
        written = words[0]  # first the decisions committed, then the blocks: a block is committed before its rows
        if read >= written:
            return [], 0, written
        n_blocks = words[2]
        first = max(read, written - cap)
        j = self._block_of(first, self._hints.get(reader, 0), n_blocks)
        blocks = list(BLOCK_ROW.iter_unpack(self.take(1, 0, j, n_blocks - j))) if j < n_blocks else []
        n = written - first
        codes = list(_CODES.iter_unpack(self.take(0, 0, first, n)))
        values = list(_VALUES.iter_unpack(self.take(0, 1, first, n)))
        probabilities = list(self._probabilities.iter_unpack(self.take(0, 2, first, n)))
        sampled = {}
        if samples:
            c = len(self.channels)
            for b in blocks:
                if b[2] >= 0 and b[0] < written:
                    x = np.frombuffer(self.take(2, 0, b[2], b[3]), np.float64).reshape(b[3], c)
                    sampled[b[0]] = (np.frombuffer(self.take(2, 1, b[2], b[3]), np.int64), x)
        # the check, after every copy: what the writer may have been rewriting meanwhile is lost
        ok_from = words[1] - cap
        block_ok_from, sample_ok_from = words[3] - cap, words[4] - self.n_samples_capacity
        out, next_block = [], n_blocks
        for i, b in enumerate(blocks):
            k0, m = b[0], b[1]
            if k0 >= written:  # a block committed after the decisions this read saw
                next_block = j + i
                break
            if j + i < block_ok_from:
                continue
            seen = sampled.get(k0)
            if seen is not None and b[2] < sample_ok_from:
                continue
            for k in range(max(k0, first, ok_from), min(k0 + m, written)):
                out.append((k, codes[k - first], values[k - first], probabilities[k - first], b, seen))
        self._hints[reader] = next_block
        return out, written - read - len(out), written

    def _block_of(self, k: int, hint: int, n_blocks: int) -> int:
        """The block that decision ``k`` belongs to (the oldest block still whole if ``k`` is older): the hint if it
        is, else by bisection over the block rows (their first decisions rise)."""
        cap, rows = self.capacity, self.columns[1][0][0]
        lo = max(0, self.words[3] - cap)  # below the claim's reach: a row the writer may be rewriting right now
        if lo <= hint < n_blocks:
            k0, m = BLOCK_ROW.unpack_from(rows, (hint % cap) * 64)[:2]
            if k0 <= k < k0 + m:
                return hint
        hi = n_blocks - 1
        while lo < hi:  # the last block whose first decision is at or before k
            mid = (lo + hi + 1) // 2
            if BLOCK_ROW.unpack_from(rows, (mid % cap) * 64)[0] <= k:
                lo = mid
            else:
                hi = mid - 1
        return lo
