"""The shared decision ring: each block's decision rows copied once, on the decision thread, for every forked sink.

The controller's feed (:mod:`~phri.online.sinks.udp`, ``send=process``) and the live view
(:mod:`~phri.online.sinks.foxglove_server`) each have a process of their own. What the decision thread does for
them is the least it can: after a model update (~60 us, which evicts the caches) every Python object it touches
costs cache misses (``benchmarks/bench_sink_parts.py``), so it does no per-decision, per-field work for them at
all. Per *block* it copies the block's rows as :class:`~phri.online.decision_buffer.DecisionBuffer` holds them
(its ``codes``, ``values`` and ``probabilities``: three byte copies of ``n`` rows each), one 64-byte block row
(where the decisions start, how many, the block's arrival time, where its samples are) and, only while a view
client watches, the block's samples and sequence numbers (two byte copies), into the rings of a
:class:`~phri.online.sinks.shared_ring.SharedRing`, claimed before and committed after (four or five whole-word
stores). Everything else happens in the
readers' processes (:class:`~phri.online.sinks.ring_reads.RingReads`): the UDP sender packs each decision's
version-1 datagram from its row (:class:`~phri.online.sinks.datagram.DatagramPacker`, byte for byte what an
inline feed sends; ``sequence`` is the decision's number in the ring), and the view process finds each shown
decision's sample, runs the thinning (:attr:`DecisionRing.thinning`, a
:class:`~phri.online.sinks.topics.ViewThinning`: every change of state, stop and fault still shown) and formats.

The rings, and the writer's words of the header (the protocol: :mod:`~phri.online.sinks.shared_ring`):

=========  ==================  =================================================  ==========================
ring       rows                columns (bytes per row)                            claimed / committed in
=========  ==================  =================================================  ==========================
decisions  ``capacity``        codes (9 int64), time_s + latency_s (2 float64),   word 1 / word 0
                               probabilities (``n_classes`` float64)
blocks     ``capacity``        :data:`BLOCK_ROW`                                  word 3 / word 2
samples    8 x ``capacity``    the sample (float64 per channel), its sequence     word 4 / (the block row)
=========  ==================  =================================================  ==========================

A reader's words: the feed's counts in word 8 on (:data:`~phri.online.sinks.udp_sender.COUNTS`), the view's
subscribed topics in word 16 (written when they change; the writer reads it every block), the view's counts from
word 24 (:data:`VIEW_COUNTS`), each in a cache line of its own. While no client is subscribed no sample is copied
(and the view shows nothing); with no feed reader either, nothing is written.

Two ways in, one row layout: :meth:`DecisionRing.publish_rows` takes a block's rows of the stream's
DecisionBuffer (``phri stream``'s chunked loop: ``run_stream(..., on_rows=...)``; no Decision object is made);
:meth:`DecisionRing.publish` takes Decision objects and writes them as rows first
(:func:`~phri.online.decision_buffer.decision_row`), so the field order of the datagram lives in one place, the
packer. :func:`phri.online.session.open_stream_session` makes one ring for the stream's sinks and hands it to
each opener that takes ``decision_ring`` (the feed's and the view's); each sink's ``publish`` calls the ring's,
which writes a block the first time it is given it and returns at once the second time. The ring serves one
feed and one view: a second sink of the same kind gets a ring of its own, as does a sink opened without one. A
user's own sink never sees the ring.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from phri.online.decision_buffer import DecisionBuffer, decision_row
from phri.online.sinks.base import StreamCursor
from phri.online.sinks.ring_reads import BLOCK_ROW, SILENT, WATCHED, RingReads
from phri.online.sinks.shared_ring import READER_WORDS, SharedRing
from phri.sensors.base import SampleBlock

__all__ = ["BLOCK_ROW", "VIEW_COUNTS", "DecisionRing"]

#: The view process's words, in the ring's header from word 24 on, in this order: the decision it reads next,
#: then its counts (decisions read, thinned out, published; lost: the writer lapped them).
VIEW_COUNTS = ("next", "read", "skipped", "published", "lost")
_MASK_WORD = READER_WORDS[1]  # the view's subscribed topics, a line of its own: the writer reads it every block
_VIEW_WORD = READER_WORDS[2]  # the view's VIEW_COUNTS, written every poll
_SAMPLES_PER_DECISION = 8  # the samples ring's rows per decision row (blocks of 7 samples a decision at 7 kHz)


class DecisionRing(RingReads, SharedRing):
    """``capacity`` decisions in shared memory, as DecisionBuffer rows, with their blocks and (watched) samples.

    ``labels`` are the state names (``n_classes`` probabilities), ``channels`` the sample's channels the view
    shows. :meth:`publish_rows` (or :meth:`publish`) on the decision thread; a feed's sender reads
    :meth:`pending` (the datagrams), a view :meth:`records`. :meth:`attach` / :meth:`release` count the sinks
    that use it: the last one out closes it.

    Examples
    --------
    >>> from phri.online import Decision
    >>> from phri.online.sinks.udp import read_datagram
    >>> ring = DecisionRing(labels=("idle", "cutting"), channels=("fz_n",), capacity=4)
    >>> ring.attach(feed=True)
    True
    >>> b = SampleBlock(np.array([0.5]), np.array([[12.5]]), np.array([3]), np.zeros(1, np.uint32), 0.0,
    ...                 labels=np.array([1]), channels=("fz_n",))
    >>> ds = [Decision(0.5, 0, 3, "cutting", 1, np.array([0.25, 0.75]), False, False, None, 9e-6)]
    >>> ring.publish(b, ds); ring.publish(b, ds)  # a second sink given the same decisions: written once
    >>> [read_datagram(bytes(d)).state for d in ring.pending()], ring.n_written
    ([1], 1)
    >>> ring.subscribed = 1  # a view's client watches: the block's samples are copied too
    >>> ring.publish(b, [Decision(0.5, 0, 3, "idle", 0, np.array([0.5, 0.5]), False, False, None, 9e-6)])
    >>> [r[:8] for r in ring.records(1)[0]]  # index, sequence, time_s, latency_s, label, flags (sample, shown), reason, truth
    [(0, 3, 0.5, 9e-06, 0, 12, 0, 1)]
    >>> ring.release()
    """

    def __init__(self, *, labels: Sequence[str], channels: Sequence[str], capacity: int = 8192):
        n, c = len(labels), len(channels)
        self.row_bytes = (9 * 8, 2 * 8, n * 8)  # a DecisionBuffer row's codes, values, probabilities
        n_samples = _SAMPLES_PER_DECISION * int(capacity) if c else 1
        SharedRing.__init__(self, rings=[(capacity, self.row_bytes, 1), (capacity, (BLOCK_ROW.size,), 3),
                             (n_samples, (8 * c, 8), 4)])
        self.capacity, self.n_samples_capacity = int(capacity), n_samples
        self.n_classes, self.channels, self.labels = n, tuple(channels), tuple(labels)
        RingReads.__init__(self)
        #: The live view's thinning (:class:`~phri.online.sinks.topics.ViewThinning`), run where the view reads
        #: (:meth:`records`, in its process); None: every decision shown (set by the view sink)
        self.thinning = None
        self.n_written = self.n_blocks = self.n_sampled = 0  # the writer's counts (its own: it never reads them back)
        self._cursor = StreamCursor()  # the stream position of the next block's first sample
        self._last = None  # the newest Decision written: the same list given again is not written twice
        self._last_rows, self._last_first = None, -1  # the same for rows (publish_rows)
        self._src_rows, self._src = None, ()  # the DecisionBuffer written last and its columns' bytes
        self._scratch = DecisionBuffer(64, n, state_names=self.labels, sources=("",))  # Decision objects as rows
        self._columns_of: dict[tuple[str, ...], tuple[list[int], list[int]]] = {}
        self.has_feed = self.has_view = False
        self._holders = 0
        # what a write reads, in one tuple: one attribute load, not a dozen scattered dictionary look-ups
        (codes, wc), (values, wv), (probs, wp) = self.columns[0]
        (samples, ws), (sequences, _) = self.columns[2]
        self._hot = (self.words, self.capacity, codes, values, probs, wc, wv, wp, self.columns[1][0][0],
                     BLOCK_ROW.pack_into, self._cursor, samples, sequences, ws, n_samples)

    # -- who uses it --------------------------------------------------------------------------------------
    def attach(self, *, feed: bool = False, view: bool = False) -> bool:
        """Count a sink in (``feed``: it sends the datagrams, ``view``: it reads the records); False (nothing
        counted) if the ring has that reader already: the sink then makes a ring of its own. A reader starts at
        the next decision written."""
        if (feed and self.has_feed) or (view and self.has_view):
            return False
        if feed:
            self.has_feed = True
            self.set_counts(read=self.n_written)
            self.hint("feed", self.n_blocks)
        if view:
            self.has_view = True
            self.set_view_counts(next=self.n_written)
            self.hint("view", self.n_blocks)
        self._holders += 1
        return True

    @property
    def attached(self) -> bool:
        """Whether a sink counted itself in (:meth:`attach`) and has not released the ring yet."""
        return self._holders > 0

    def release(self, *, feed: bool = False, view: bool = False) -> None:
        """A sink is done with the ring (``feed``, ``view``: the reader it was; its part is no longer written);
        the last one out closes it."""
        self.has_feed &= not feed
        self.has_view &= not view
        if view:
            self.thinning = None
        self._holders -= 1
        if self._holders <= 0:
            self.close()

    def close(self) -> None:
        self._hot, self._src, self._src_rows = (), (), None  # (views of the map: gone before it closes)
        super().close()

    # -- the decision thread ------------------------------------------------------------------------------
    @property
    def subscribed(self) -> int:
        """The view's word: a bit per topic a client subscribed to (0: nobody watches, no sample copied)."""
        return self.words[_MASK_WORD]

    @subscribed.setter
    def subscribed(self, mask: int) -> None:
        self.words[_MASK_WORD] = mask

    def publish_rows(self, block: SampleBlock | None, rows: DecisionBuffer, first: int, n: int, *,
                     decided_s: float = math.nan) -> None:
        """Copy rows ``first:first + n`` of ``rows`` (the decisions ``block`` produced) into the ring, with the
        block; never waits. Rows written already (another sink's call) are not written again. (``block`` None and
        ``decided_s``, the host time of the decisions: a silent source's stale fault, from :meth:`publish`.)"""
        if n <= 0 or (rows is self._last_rows and first == self._last_first):
            return
        self._last_rows, self._last_first = rows, first
        # every name a local: after a model update each object touched is a cache miss or several
        words, cap, codes, values, probs, wc, wv, wp, blocks, pack, cursor, samples, sequences, ws, n_s = self._hot
        watched = words[_MASK_WORD]
        if not watched and not self.has_feed:
            if block is not None:
                cursor.n_samples += block.n_samples  # keep the stream position
            return
        if rows is not self._src_rows:  # a new chunk of the run's rows: its columns as bytes, once
            self._src_rows = rows
            self._src = tuple(memoryview(a).cast("B") for a in (rows.codes, rows.values, rows.probabilities))
        src_codes, src_values, src_probs = self._src
        # claim, copy, commit (shared_ring's protocol): the rows, the samples, the block row
        k, j = self.n_written, self.n_blocks
        words[1], words[3] = k + n, j + 1
        slot = k % cap
        if slot + n <= cap:
            codes[slot * wc:(slot + n) * wc] = src_codes[first * wc:(first + n) * wc]
            values[slot * wv:(slot + n) * wv] = src_values[first * wv:(first + n) * wv]
            probs[slot * wp:(slot + n) * wp] = src_probs[first * wp:(first + n) * wp]
        else:  # the ring's end: each column in two parts
            for column, (data, w) in enumerate(zip(self._src, (wc, wv, wp))):
                self.put(0, column, k, data[first * w:(first + n) * w])
        s0, m, base, flags = -1, 0, cursor.n_samples, WATCHED if watched else 0
        if block is None:
            receive_s, flags = math.nan, flags | SILENT
        else:
            receive_s, m = block.receive_time_s, block.samples.shape[0]
            cursor.n_samples = base + m
            if watched and ws and 0 < m <= n_s:  # the view's samples, only while a client watches
                s0 = self.n_sampled
                words[4] = s0 + m  # claim
                at = s0 % n_s
                x = block.samples if block.channels == self.channels else self._in_ring_order(block)
                # (tobytes: a new array's buffer export, what a memoryview of it needs, costs twice as much cold)
                if at + m <= n_s:
                    samples[at * ws:(at + m) * ws] = x.tobytes()
                    sequences[at * 8:(at + m) * 8] = block.sequence.tobytes()
                else:
                    self.put(2, 0, s0, x.tobytes())
                    self.put(2, 1, s0, block.sequence.tobytes())
                self.n_sampled = s0 + m
        pack(blocks, (j % cap) * 64, k, n, s0, m, base, flags, receive_s, decided_s)
        words[2] = j + 1  # commit the block, then its decisions (a reader loads word 0 first, then word 2)
        words[0] = k + n
        self.n_written, self.n_blocks = k + n, j + 1

    def publish(self, block: SampleBlock | None, decisions: Sequence, *, again: bool = False) -> None:
        """Write ``decisions`` (Decision objects; ``block``: where they came from, None for a silent source's stale
        fault) as rows (:meth:`publish_rows`), unless these were written already (another sink's call; ``again``:
        written anyway)."""
        if not decisions or (decisions[-1] is self._last and not again):
            return
        self._last = decisions[-1]
        if not self.words[_MASK_WORD] and not self.has_feed:
            if block is not None:
                self._cursor.n_samples += block.n_samples
            return
        n = len(decisions)
        if self._scratch.capacity < n:
            self._scratch = DecisionBuffer(n, self.n_classes, state_names=self.labels, sources=("",))
        rows = self._scratch
        if block is None:
            truths = [-1] * n
        else:  # the true label at each decision's sample, as the classifier writes it into its own rows
            base = self._cursor.n_samples
            at = self._cursor.rows(block, decisions)
            self._cursor.n_samples = base
            truths = [-1 if r < 0 or block.labels is None else block.labels.item(r) for r in at]
        for i, (d, truth) in enumerate(zip(decisions, truths)):
            codes, time_s, latency_s, p = decision_row(d, truth)
            rows.codes[i], rows.values[i] = codes, (time_s, latency_s)
            rows.probabilities[i] = math.nan if p is None else p
        self._last_rows = None  # (the scratch rows again: written, not taken for another sink's call)
        self.publish_rows(block, rows, 0, n, decided_s=time.perf_counter() if block is None else math.nan)

    def _in_ring_order(self, block: SampleBlock) -> np.ndarray:
        """The block's samples in the ring's channel order (NaN for a channel the block lacks)."""
        cols = self._columns_of.get(block.channels)
        if cols is None:
            mine = [i for i, ch in enumerate(self.channels) if ch in block.channels]
            cols = self._columns_of[block.channels] = (mine, [block.channels.index(self.channels[i]) for i in mine])
        out = np.full((block.samples.shape[0], len(self.channels)), math.nan)
        out[:, cols[0]] = block.samples[:, cols[1]]
        return out

    # -- the view's words ---------------------------------------------------------------------------------
    def view_count(self, name: str) -> int:
        """One of the view's :data:`VIEW_COUNTS`, as it last wrote them (its ``next`` is where it reads next)."""
        return self.words[_VIEW_WORD + VIEW_COUNTS.index(name)]

    def set_view_counts(self, **counts: int) -> None:
        for name, value in counts.items():
            self.words[_VIEW_WORD + VIEW_COUNTS.index(name)] = value
