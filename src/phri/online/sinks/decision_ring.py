"""The shared decision ring: each decision written once, on the decision thread, for every forked sink to read.

The controller's feed (:mod:`~phri.online.sinks.udp`, ``send=process``) and the live view
(:mod:`~phri.online.sinks.foxglove_server`) each have a process of their own that does their work off
the decision thread. What the decision thread still does for them is write each decision into shared
memory, and that costs what it touches: after a model update (~60 us, which evicts the caches) a
``publish`` that builds a record costs 5-10 us where the same call in a tight loop costs 1-2 us, and two
sinks each building their own record cost it twice (``benchmarks/bench_sink_parts.py``). So both read one
ring: a :class:`DecisionRing` slot holds

* the decision's datagram, byte for byte as the feed sends it (version-1 layout of
  :mod:`~phri.online.sinks.udp`; its ``sequence`` is the slot's number), then
* what the live view needs besides: the true label at the decision's sample (int16, -1: none), a flag
  byte (bit 0: the sample follows; bit 1: the view shows the decision) and the sample, ``n_channels`` float64
  in the ring's channel order.

One ``struct.pack_into`` per decision writes the slot behind its stamp
(:class:`~phri.online.sinks.shared_ring.SharedRing`, a seqlock safe for several readers: each keeps its own
read counter). The feed's sender process sends the datagram prefix of each slot as it appears
(:class:`~phri.online.sinks.udp_sender.DatagramRing`, whose counts sit in header words 8-13); the view process
reads every slot (:meth:`DecisionRing.records`) and formats those marked shown, and keeps its
subscribed topics in word 16 (written when they change; the writer reads it every decision) and its counts in
words 24-28 (written every poll), each in a cache line of its own. While no client is subscribed the view part
is not written (flag 0, true label -1); with no feed reader either, nothing is. The view's thinning
(:attr:`DecisionRing.thinning`, a :class:`~phri.online.sinks.topics.ViewThinning` the view sink sets) runs
here, as each decision is written: a decision it drops gets its true label but no sample and no shown flag, so
most decisions cost the writer the datagram part only (100 of 1,000 per second are shown at the default rate,
and every change of state, stop and fault).

Two ways in, the same bytes: :meth:`DecisionRing.publish` takes a block's Decision objects;
:meth:`DecisionRing.publish_rows` takes them as rows of a :class:`~phri.online.decision_buffer.DecisionBuffer`
(``phri stream``'s chunked loop: ``run_stream(..., on_rows=...)``), so no Decision object is made for the
ring's sinks at all: after a model update that object was the dearest part of their cost
(``benchmarks/bench_sink_parts.py``).

:func:`phri.online.session.open_stream_session` makes one ring for the stream's sinks and hands it to each
opener that takes ``decision_ring`` (the feed's and the view's); each sink's ``publish`` calls
:meth:`DecisionRing.publish` (its ``publish_rows``, :meth:`DecisionRing.publish_rows`), which writes a block's
decisions the first time it is given them and returns at once the second time. The ring serves one feed and one view: a second sink of the same kind
(two ``udp://`` URLs) gets a ring of its own, as does a sink opened without one. A user's own sink
never sees the ring.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Sequence

from phri.online.decision_buffer import REASONS
from phri.online.sinks.base import StreamCursor
from phri.online.sinks.records import HAS_SAMPLE, SHOWN, DecisionRecords
from phri.online.sinks.shared_ring import BUSY, READER_WORDS
from phri.online.sinks.datagram import FAULT, FAULT_CODES, HEADER, MAGIC, STOP, VERSION
from phri.online.sinks.udp_sender import DatagramRing
from phri.sensors.base import SampleBlock

__all__ = ["VIEW_COUNTS", "DecisionRing"]

#: The view process's words, in the ring's header from word 24 on, in this order: the slot it reads next, then
#: its counts (decisions read, thinned out, published; lost: the writer lapped them).
VIEW_COUNTS = ("next", "read", "skipped", "published", "lost")
_MASK_WORD = READER_WORDS[1]  # the view's subscribed topics, a line of its own: the writer reads it every decision
_VIEW_WORD = READER_WORDS[2]  # the view's VIEW_COUNTS, written every poll
_SAMPLE, _SHOWN = 1, 2  # the view part's flag byte: the sample follows; the view shows the decision (its thinning)
#: A DecisionBuffer's reason code (-1: none, else the index into REASONS), plus one, as the datagram's fault code.
_CODE_OF = (0, *(FAULT_CODES[reason] for reason in REASONS))


class DecisionRing(DatagramRing):
    """``capacity`` decisions in shared memory, each a datagram of the feed then the live view's part.

    ``labels`` are the state names (``n_classes`` probabilities), ``channels`` the sample's channels the view
    shows. :meth:`publish` on the decision thread; a feed's sender reads :meth:`pending` (the datagrams), a
    view :meth:`records`. :meth:`attach` / :meth:`release` count the sinks that use it: the last one out
    closes it.

    Examples
    --------
    >>> import numpy as np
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
    >>> ring.subscribed = 1  # a view's client watches: the view part is written too
    >>> ring.publish(b, [Decision(0.5, 0, 3, "idle", 0, np.array([0.5, 0.5]), False, False, None, 9e-6)])
    >>> [r[:8] for r in ring.records(1)[0]]  # index, sequence, time_s, latency_s, label, flags (sample, shown), reason, truth
    [(0, 3, 0.5, 9e-06, 0, 12, 0, 1)]
    >>> ring.release()
    """

    def __init__(self, *, labels: Sequence[str], channels: Sequence[str], capacity: int = 8192):
        n, c = len(labels), len(channels)
        self.datagram_bytes = HEADER.size + 4 * n
        tail = f"<BhQqqddfBBH{n}fhB"  # the datagram from offset 5 on (after the prefix), the true label, the flag
        self._short = struct.Struct(tail)
        self._full = struct.Struct(tail + "d" * c)
        super().__init__(size=5 + self._full.size, capacity=capacity, prefix=MAGIC + bytes([VERSION]),
                         send_bytes=self.datagram_bytes)
        self._record = struct.Struct("<5x" + self._full.format[1:])  # the view's decode of a whole slot
        self.n_classes, self.channels = n, tuple(channels)
        self._values = DecisionRecords(labels=labels, channels=channels)  # the channel order and stream cursor
        self._nan = (math.nan,) * n
        self._no_sample = (-1, _SHOWN, *(math.nan,) * c)  # the view part without a sample (a stale fault)
        #: The live view's thinning (:class:`~phri.online.sinks.topics.ViewThinning`), run here, at write time:
        #: a decision it drops gets no sample (and no view flag); None: every decision shown (set by the view sink)
        self.thinning = None
        self.n_written = 0  # the writer's count (its own copy: it never reads word 0 back)
        self._last = None  # the newest decision written: the same list given again is not written twice
        self._last_rows, self._last_first = None, -1  # the same for rows (publish_rows)
        self.has_feed = self.has_view = False
        self._holders = 0
        # what publish reads, in one tuple: one attribute load, not a dozen scattered dictionary look-ups
        self._hot = (self._stamps, self._map, self.stride_bytes, self.header_bytes + 13, self.stride_bytes // 8,
                     self._nan, n, FAULT_CODES, self._short.pack_into, self._full.pack_into, self._no_sample)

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
        if view:
            self.has_view = True
            self.set_view_counts(next=self.n_written)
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

    # -- the decision thread ------------------------------------------------------------------------------
    @property
    def subscribed(self) -> int:
        """The view's word: a bit per topic a client subscribed to (0: nobody watches, the view part not written)."""
        return self.words[_MASK_WORD]

    @subscribed.setter
    def subscribed(self, mask: int) -> None:
        self.words[_MASK_WORD] = mask

    def publish(self, block: SampleBlock | None, decisions: Sequence, *, again: bool = False) -> None:
        """Write each of ``decisions`` into the next slot (``block``: where they came from, None for a silent
        source's stale fault), unless these decisions were written already (another sink's call; ``again``:
        written anyway); never waits."""
        if not decisions or (decisions[-1] is self._last and not again):
            return
        self._last = decisions[-1]
        view = self.words[_MASK_WORD]
        if not view:
            if block is not None:
                self._values.cursor.n_samples += block.n_samples  # keep the stream position
            if not self.has_feed:
                return
        # one function, every name a local: after a model update each object touched is a cache miss or several.
        # Slot k's stamp is word k * words of the slots, its body from byte at + k * stride (after stamp, prefix)
        stamps, into, stride, at, words, nan, n, codes, short, full, no_sample = self._hot
        k, cap, pack = self.n_written, self.capacity, short
        if view:
            pack, extra = full, no_sample
        else:
            extra = (-1, 0)
        decided_s = time.perf_counter() if block is None else None
        rows = view and block is not None
        if rows:  # the view part: the true label and the sample, found as StreamCursor.rows does
            cursor, keep = self._values.cursor, self.thinning and self.thinning.keep
            first, m, sequence, labels, samples = cursor.n_samples, block.samples.shape[0], block.sequence.item, \
                block.labels, block.samples
            cursor.n_samples = first + m
            same = block.channels == self.channels
        for d in decisions:
            if rows:
                row = d.index - first
                if not (0 <= row < m and sequence(row) == d.sequence):
                    row = cursor.find(block, d)
                truth = -1 if row < 0 or labels is None else labels.item(row)
                if keep and not keep(d.label, d.stop, d.fault, truth, d.time_s):  # thinned out: no sample
                    pack, extra = short, (truth, 0)
                else:
                    pack, extra = full, no_sample if row < 0 else (truth, _SHOWN | _SAMPLE, *(
                        samples[row].tolist() if same else self._values.values(block, row)))
            p, reason = d.probabilities, d.reason
            slot = k % cap  # offsets by arithmetic: no per-slot object to fetch
            stamps[slot * words] = BUSY  # the seqlock of SharedRing.begin / end, inline
            pack(into, at + slot * stride, (STOP if d.stop else 0) | (FAULT if d.fault else 0), d.label, k, d.index,
                 d.sequence, d.time_s, decided_s or block.receive_time_s + d.latency_s, d.latency_s * 1e6,
                 0 if reason is None else codes[reason], n, 0, *(nan if p is None else p.tolist()), *extra)
            stamps[slot * words] = k
            k += 1
        self.n_written = k
        self.words[0] = k  # commit

    def publish_rows(self, block: SampleBlock, rows, first: int, n: int) -> None:
        """Write rows ``first:first + n`` of ``rows`` (a :class:`~phri.online.decision_buffer.DecisionBuffer`: the
        decisions ``block`` produced) into the next slots, byte for byte what :meth:`publish` writes for their
        Decision objects; no object is made. Rows written already (another sink's call) are not written again."""
        if n <= 0 or (rows is self._last_rows and first == self._last_first):
            return
        self._last_rows, self._last_first = rows, first
        view = self.words[_MASK_WORD]
        if not view and not self.has_feed:
            self._values.cursor.n_samples += block.n_samples  # keep the stream position
            return
        stamps, into, stride, at, words, _, n_classes, _, short, full, no_sample = self._hot
        k, cap, end, pack = self.n_written, self.capacity, first + n, short
        codes, times = rows.codes[first:end].tolist(), rows.values[first:end].tolist()  # a list per row, each
        probabilities, receive_s, reasons = rows.probabilities[first:end].tolist(), block.receive_time_s, _CODE_OF
        extra = (-1, 0)
        if view:
            cursor, keep = self._values.cursor, self.thinning and self.thinning.keep
            base, m, sequence, samples = cursor.n_samples, block.samples.shape[0], block.sequence.item, block.samples
            cursor.n_samples = base + m
            same = block.channels == self.channels
        for (index, seq, _, label, fault, stop, reason, _, truth), (time_s, latency_s), p in zip(codes, times,
                                                                                                 probabilities):
            if view:
                if keep and not keep(label, stop, fault, truth, time_s):  # thinned out: no sample to find
                    pack, extra = short, (truth, 0)
                else:
                    row = index - base
                    if not (0 <= row < m and sequence(row) == seq):
                        row = StreamCursor.find_sequence(block, seq)
                    pack, extra = full, no_sample if row < 0 else (truth, _SHOWN | _SAMPLE, *(
                        samples[row].tolist() if same else self._values.values(block, row)))
            slot = k % cap
            stamps[slot * words] = BUSY
            pack(into, at + slot * stride, (STOP if stop else 0) | (FAULT if fault else 0), label, k, index, seq,
                 time_s, receive_s + latency_s, latency_s * 1e6, reasons[reason + 1], n_classes, 0, *p, *extra)
            stamps[slot * words] = k
            k += 1
        self.n_written = k
        self.words[0] = k  # commit

    # -- the view -----------------------------------------------------------------------------------------
    def view_count(self, name: str) -> int:
        """One of the view's :data:`VIEW_COUNTS`, as it last wrote them (its ``read`` is where it reads next)."""
        return self.words[_VIEW_WORD + VIEW_COUNTS.index(name)]

    def set_view_counts(self, **counts: int) -> None:
        for name, value in counts.items():
            self.words[_VIEW_WORD + VIEW_COUNTS.index(name)] = value

    def records(self, read: int) -> tuple[list[tuple], int, int]:
        """The decisions from slot ``read`` on as records (those of
        :class:`~phri.online.sinks.records.DecisionRecords`: the view's topics format them), where to read next,
        and how many were lost (the writer lapped them)."""
        written = self.written()
        first = max(read, written - self.capacity)
        lost = first - read
        unpack, copy, n, out = self._record.unpack_from, bytearray(self.slot_bytes), self.n_classes, []
        for k in range(first, written):
            if not self.copy_slot(k, copy):  # rewritten before or while read
                lost += 1
                continue
            r = unpack(copy)  # flags, state, sequence, index, sample sequence, t, t_decided, latency_us, code, n, 0,
            # probabilities..., truth, sample flag, values...
            flags = r[0] | (HAS_SAMPLE if r[12 + n] & _SAMPLE else 0) | (SHOWN if r[12 + n] & _SHOWN else 0)
            out.append((r[3], r[4], r[5], r[7] * 1e-6, r[1], flags, r[8], r[11 + n], *r[11:11 + n], *r[13 + n:]))
        return out, written, lost
