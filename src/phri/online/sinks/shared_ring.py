"""Rings of fixed-size rows in shared memory, one writer and several readers: claim, copy, commit; copy, re-check.

The decision thread writes, a sink's own processes (the UDP feed's sender, the live view's) read, each
with its own read counter; the memory is an anonymous shared map (``mmap.mmap(-1, ...)``), shared with a
child made by ``os.fork``. The writer never waits and never looks at a reader: a reader more than a ring's
``capacity`` rows behind loses the oldest.

A :class:`SharedRing` holds a few *rings* (:data:`WRITER_WORDS` says which words count each), each ``capacity``
rows of one or more *columns* (fixed byte widths: a row of the stream's
:class:`~phri.online.decision_buffer.DecisionBuffer` is three columns, its codes, times and probabilities). The
protocol, with no per-row stamp:

1. the writer *claims* rows ``k .. k + n - 1``: it stores ``k + n`` in the ring's claim word;
2. copies the rows in (a byte copy per column);
3. *commits*: stores ``k + n`` in the commit word (a ring that has one: its rows are then readable).

A reader loads the commit word, copies the rows it wants below it, and only then loads the claim word again:
row ``r`` of its copy is whole if ``r >= claim - capacity``; an older one may have been overwritten while it was
copied (*lapped*) and is counted lost, never returned. Why that is enough, for any number of readers (none
writes anything the writer reads): every row the writer may have been storing during the copy is below the
claim it had stored *before* those stores; if the reader's copy saw any byte of a store to row ``r + capacity``
(the next use of ``r``'s memory), it saw it after the writer's claim ``>= r + capacity + 1`` was stored, so its
later load of the claim sees at least that, and ``r < claim - capacity``: counted lost. A row the reader's copy
did not see rewritten is the one committed. Readers keep their own counters and write only their own words.
Why a claim word beside the commit counter: the commit counter alone says which rows are finished, not which
ones the writer is overwriting now (a block of any size may be in flight beyond it); the claim says exactly that,
for one more store per ring, and the reader's window stays the whole ``capacity``. A stamp per row (the seqlock
this replaces) cost a store before and after every row and a load of each on the reader's side.

This needs stores seen in program order and loads done in program order, which x86-64 gives (total store
order): phri forks these readers there only, or for the live view, which shows, never acts. Every word the
sides share is a whole, aligned 8-byte word read and written in one access (a ``memoryview`` cast to ``"Q"``;
``struct`` would copy it byte by byte, and a reader could see half of a counter being written: a counter read as
0 made the feed send 750 datagrams again). The header holds :data:`HEADER_WORDS` words, a 64-byte cache line per
side: the writer's (:data:`WRITER_WORDS`), the readers' (:data:`READER_WORDS`); a reader that writes its words
after each poll never makes the writer's next store wait for the line to come back (false sharing).
"""

from __future__ import annotations

import mmap
from collections.abc import Sequence

__all__ = ["HEADER_WORDS", "READER_WORDS", "WRITER_WORDS", "SharedRing"]

#: Header words, 8 bytes each, in four 64-byte lines: words 0-7 the writer's (:data:`WRITER_WORDS`), the others
#: the readers' (:data:`READER_WORDS`).
HEADER_WORDS = 32
#: The writer's words: the decisions committed (word 0), then the claim words of the rings and the blocks'
#: commit word (:mod:`~phri.online.sinks.decision_ring` names them).
WRITER_WORDS = range(8)
#: The first word of each reader's line.
READER_WORDS = (8, 16, 24)
_WORD = 8


class SharedRing:
    """``rings`` (each ``(capacity, (column bytes, ...), claim word)``) in one shared map after a header of counters.

    :meth:`put` copies rows in (wrapping at the ring's end), :meth:`take` copies them out; the claim and commit
    words are the caller's (this module's docstring has the protocol).

    Examples
    --------
    >>> ring = SharedRing(rings=[(2, (4,), 1)])  # one ring of 2 rows of 4 bytes, claimed in word 1
    >>> for k in range(3):
    ...     ring.words[1] = k + 1; ring.put(0, 0, k, bytes([k]) * 4); ring.words[0] = k + 1
    >>> ring.take(0, 0, 1, 2), ring.lapped(0, 0), ring.lapped(0, 1)  # row 0 is gone (its memory holds row 2)
    (b'\\x01\\x01\\x01\\x01\\x02\\x02\\x02\\x02', True, False)
    """

    def __init__(self, *, rings: Sequence[tuple[int, Sequence[int], int]]):
        layout, at = [], HEADER_WORDS * _WORD
        for capacity, columns, claim in rings:
            if capacity < 1:
                raise ValueError(f"capacity: got {capacity}, expected at least 1 row")
            cols = []
            for width in columns:
                cols.append((at, int(width)))
                at += -(-int(capacity) * int(width) // 64) * 64  # each column on its own cache lines
            layout.append((int(capacity), tuple(cols), int(claim)))
        self._map = mmap.mmap(-1, max(at, 1))
        self._view = memoryview(self._map)
        for page in range(0, len(self._map), mmap.PAGESIZE):  # each page touched now, not on the decision thread:
            self._view[page] = 0  # a first store to a page of a fresh map is a page fault (microseconds)
        self.words = self._view[:HEADER_WORDS * _WORD].cast("Q")
        self.rings = tuple(layout)
        #: each ring's columns as (memoryview of the column's bytes, bytes per row), for a writer's hot path
        self.columns = tuple(tuple((self._view[a:a + cap * w], w) for a, w in cols) for cap, cols, _ in layout)

    def put(self, ring: int, column: int, k: int, data) -> None:
        """Rows ``k, k + 1, ...`` of ``ring``'s ``column`` from ``data`` (bytes, whole rows), wrapping at the end."""
        cap = self.rings[ring][0]
        dst, width = self.columns[ring][column]
        n = len(data) // width if width else 0
        slot = k % cap
        head = min(n, cap - slot)
        dst[slot * width:(slot + head) * width] = data[:head * width]
        if head < n:  # (a block of more rows than the ring holds keeps its newest)
            rest = min(n - head, cap)
            src = memoryview(data)[(n - rest) * width:n * width]
            first = (k + n - rest) % cap
            split = min(rest, cap - first)
            dst[first * width:(first + split) * width] = src[:split * width]
            dst[:(rest - split) * width] = src[split * width:]

    def take(self, ring: int, column: int, k: int, n: int) -> bytes:
        """A copy of rows ``k .. k + n - 1`` of ``ring``'s ``column`` (``n <= capacity``), unchecked: see :meth:`lapped`."""
        cap = self.rings[ring][0]
        src, width = self.columns[ring][column]
        slot = k % cap
        if slot + n <= cap:
            return bytes(src[slot * width:(slot + n) * width])
        return bytes(src[slot * width:]) + bytes(src[:(slot + n - cap) * width])

    def lapped(self, ring: int, k: int) -> bool:
        """Whether row ``k`` of ``ring`` may have been rewritten since it was committed: called after the copy."""
        cap, _, claim = self.rings[ring]
        return k < self.words[claim] - cap

    def written(self) -> int:
        """The writer's count of committed decisions (word 0), as a reader sees it."""
        return self.words[0]

    def close(self) -> None:
        self.columns = ()
        for view in (self.words, self._view):
            view.release()
        self._map.close()
