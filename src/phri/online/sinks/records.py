"""Decision records: each decision as one flat tuple of what the topics show, and the ring that carries them.

:class:`DecisionRecords` turns a block and its decisions into one tuple per decision (the fields of
:data:`FIELDS`, then the probabilities, then the decision's sample in the sink's channel order): the
MCAP log formats them at once, the live view (:mod:`~phri.online.sinks.foxglove_server`) packs them
into a :class:`RecordRing` on the decision thread and formats them in its own process.

:class:`RecordRing` is a single-producer, single-consumer ring of fixed-size records in an anonymous
shared memory map (``mmap.mmap(-1, ...)``: shared with a child made by ``os.fork``). The writer (the
decision thread) packs each record into its slot with one ``struct.pack_into`` and then bumps the
write counter; it never waits and never allocates a slot: a reader that falls more than
``capacity`` records behind loses the oldest (counted, ``n_lost``). Each record carries its own
number, so a reader skips a slot the writer has lapped. The counter and the records are plain
stores: a reader sees them in order on x86-64 (total store order); the ring carries the live view
only (the controller's feed has its own, :class:`~phri.online.sinks.udp_sender.DatagramRing`).
"""

from __future__ import annotations

import math
import mmap
import struct
from collections.abc import Sequence

from phri.online.sinks.base import StreamCursor
from phri.online.sinks.udp import FAULT_CODES
from phri.sensors.base import SampleBlock

__all__ = ["FIELDS", "HAS_SAMPLE", "DecisionRecords", "RecordRing"]

#: The leading fields of a record; the ``n_classes`` probabilities and the sample's channels follow.
FIELDS = ("index", "sequence", "time_s", "latency_s", "label", "flags", "reason_code", "truth")
STOP, FAULT, HAS_SAMPLE = 1, 2, 4  # flags: stop request, fault, the decision's sample is in the record
_HEAD = "qqddhBBh"


class DecisionRecords:
    """One record per decision: :data:`FIELDS`, the probabilities (NaN on a fault), the sample's values.

    ``truth`` is the block's true label at the decision's sample (-1: none); a channel of the sink
    that the block lacks is NaN.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.online import Decision
    >>> records = DecisionRecords(labels=("idle", "cutting"), channels=("fz_n",))
    >>> b = SampleBlock(np.array([0.5]), np.array([[12.5]]), np.array([3]), np.zeros(1, np.uint32), 0.0,
    ...                 labels=np.array([1]), channels=("fz_n",))
    >>> records.make(b, [Decision(0.5, 0, 3, "cutting", 1, np.array([0.25, 0.75]), False, False, None, 9e-6)])
    [(0, 3, 0.5, 9e-06, 1, 4, 0, 1, 0.25, 0.75, 12.5)]
    """

    def __init__(self, *, labels: Sequence[str], channels: Sequence[str]):
        self.labels = tuple(labels)
        self.channels = tuple(channels)
        self.format = struct.Struct("<" + _HEAD + "d" * (len(self.labels) + len(self.channels)))
        self._nan_probabilities = (math.nan,) * len(self.labels)
        self._no_sample = (math.nan,) * len(self.channels)
        self._columns: dict[tuple[str, ...], list[int]] = {}
        self.cursor = StreamCursor()

    def _values(self, block: SampleBlock, row: int) -> list[float]:
        """The block's sample ``row`` in this sink's channel order (NaN for a channel it lacks)."""
        values = block.samples[row].tolist()
        if block.channels == self.channels:
            return values
        cols = self._columns.get(block.channels)
        if cols is None:
            cols = self._columns[block.channels] = [block.channels.index(ch) if ch in block.channels else -1
                                                    for ch in self.channels]
        return [values[c] if c >= 0 else math.nan for c in cols]

    def make(self, block: SampleBlock | None, decisions: Sequence) -> list[tuple]:
        """The records of ``decisions`` (``block`` None: a silent source's stale fault, no sample)."""
        if block is None:
            rows, labels = [-1] * len(decisions), None
        else:
            rows, labels = self.cursor.rows(block, decisions), block.labels
        nan, codes = self._nan_probabilities, FAULT_CODES
        out = []
        for d, row in zip(decisions, rows):
            if row >= 0:
                flags, values, truth = HAS_SAMPLE, self._values(block, row), -1 if labels is None else labels.item(row)
            else:
                flags, values, truth = 0, self._no_sample, -1
            if d.stop:
                flags |= STOP
            if d.fault:
                flags |= FAULT
            p, reason = d.probabilities, d.reason
            out.append((d.index, d.sequence, d.time_s, d.latency_s, d.label, flags,
                        0 if reason is None else codes[reason], truth, *(nan if p is None else p.tolist()), *values))
        return out


class RecordRing:
    """``capacity`` records of ``records.format`` in shared memory: :meth:`put` on one side, :meth:`take` on the other.

    The header holds the write counter (the writer's) and a word the reader sets (:attr:`subscribed`:
    the live view's subscribed topics, so the writer packs nothing while nobody watches).

    Examples
    --------
    >>> import numpy as np
    >>> from phri.online import Decision
    >>> ring = RecordRing(DecisionRecords(labels=("idle", "cutting"), channels=("fz_n",)), capacity=2)
    >>> ring.subscribed = 1
    >>> ring.put(None, [Decision(0.001 * i, i, i, "idle", 0, np.array([1.0, 0.0]), False, False, None, 0.0)
    ...                 for i in range(3)])
    >>> [r[0] for r in ring.take()], ring.n_lost
    ([1, 2], 1)
    """

    _COUNTER = struct.Struct("<Q")
    _HEADER_BYTES = 64

    def __init__(self, records: DecisionRecords, *, capacity: int = 8192):
        self.records = records
        self.capacity = int(capacity)
        self._slot = struct.Struct("<Q" + records.format.format[1:])  # the record's number, then the record
        self._map = mmap.mmap(-1, self._HEADER_BYTES + self.capacity * self._slot.size)
        self.n_written = 0  # the writer's count (its own copy: it never reads the map)
        self._read = 0
        self.n_lost = 0

    @property
    def subscribed(self) -> int:
        """The reader's word: a bit per topic a client subscribed to (0: nobody watches)."""
        return self._COUNTER.unpack_from(self._map, 8)[0]

    @subscribed.setter
    def subscribed(self, mask: int) -> None:
        self._COUNTER.pack_into(self._map, 8, mask)

    def put(self, block: SampleBlock | None, decisions: Sequence) -> None:
        """Write the records of ``decisions`` (none while nobody is subscribed); never waits."""
        if not self.subscribed:
            if block is not None:
                self.records.cursor.rows(block, ())  # keep the stream position
            return
        pack, slot, n, w = self._slot.pack_into, self._slot.size, self.capacity, self.n_written
        for record in self.records.make(block, decisions):
            pack(self._map, self._HEADER_BYTES + (w % n) * slot, w, *record)
            w += 1
        self.n_written = w
        self._COUNTER.pack_into(self._map, 0, w)

    def take(self) -> list[tuple]:
        """The records written since the last call, oldest first (those the writer lapped are lost)."""
        written = self._COUNTER.unpack_from(self._map, 0)[0]
        first = max(self._read, written - self.capacity)
        self.n_lost += first - self._read
        unpack, slot, n = self._slot.unpack_from, self._slot.size, self.capacity
        got = [unpack(self._map, self._HEADER_BYTES + (k % n) * slot) for k in range(first, written)]
        lapped = self._COUNTER.unpack_from(self._map, 0)[0] - n  # slots below this were rewritten while read
        out = [r[1:] for k, r in zip(range(first, written), got) if r[0] == k and k >= lapped]
        self.n_lost += len(got) - len(out)
        self._read = written
        return out

    def close(self) -> None:
        self._map.close()
