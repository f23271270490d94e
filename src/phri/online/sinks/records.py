"""Decision records: each decision as one flat tuple of what the topics show.

:class:`DecisionRecords` turns a block and its decisions into one tuple per decision (the fields of
:data:`FIELDS`, then the probabilities, then the decision's sample in the sink's channel order): the
MCAP log formats them at once; the live view (:mod:`~phri.online.sinks.foxglove_server`) reads the same
tuples, made in its own process from the rows the decision thread copied into the shared decision ring
(:meth:`~phri.online.sinks.ring_reads.RingReads.records`), and formats them there.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

from phri.online.sinks.base import StreamCursor
from phri.online.sinks.datagram import FAULT_CODES
from phri.sensors.base import SampleBlock

__all__ = ["FIELDS", "HAS_SAMPLE", "SHOWN", "DecisionRecords"]

#: The leading fields of a record; the ``n_classes`` probabilities and the sample's channels follow.
FIELDS = ("index", "sequence", "time_s", "latency_s", "label", "flags", "reason_code", "truth")
#: flags: stop request, fault, the decision's sample is in the record, the live view shows it (the decision
#: ring's records: the view's thinning kept it)
STOP, FAULT, HAS_SAMPLE, SHOWN = 1, 2, 4, 8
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

    def values(self, block: SampleBlock, row: int) -> list[float]:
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
            truth = -1 if row < 0 or labels is None else labels.item(row)
            if row >= 0:
                flags, values = HAS_SAMPLE, self.values(block, row)
            else:
                flags, values = 0, self._no_sample
            if d.stop:
                flags |= STOP
            if d.fault:
                flags |= FAULT
            p, reason = d.probabilities, d.reason
            out.append((d.index, d.sequence, d.time_s, d.latency_s, d.label, flags,
                        0 if reason is None else codes[reason], truth, *(nan if p is None else p.tolist()), *values))
        return out
