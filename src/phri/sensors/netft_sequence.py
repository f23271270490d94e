"""Net F/T datagram numbering: :class:`SequenceTracker` unwraps the 32-bit ``rdt_sequence``, counts lost and
out-of-order datagrams and rejects those that cannot belong to the stream (used by :class:`~phri.sensors.netft.NetFTClient`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["SequenceTracker"]


class SequenceTracker:
    """Unwraps 32-bit ``rdt_sequence`` numbers, counts lost and out-of-order datagrams, rejects implausible ones.

    A forward step of ``k`` (1 <= k <= ``max_step``) from the newest datagram counts ``k - 1`` lost; a step
    of 0 or back by at most ``max_back`` counts one out-of-order datagram (delivered, not counted as lost).
    Any other step cannot come from the sensor's stream (a corrupted or foreign datagram: one random
    datagram's sequence is almost surely billions away): the datagram is *rejected* (``-1``, counted in
    ``n_rejected``) and the counters stay where they were, so the next good datagram continues the stream.
    Only when ``resync_after`` such datagrams in a row agree with each other (a restarted sensor) does the
    tracker follow them; it then leaves a step of 2, so the stream shows a gap there.

    >>> t = SequenceTracker()
    >>> t.update(np.array([1, 2, 5, 4, 6], dtype=np.uint32)).tolist(), t.n_lost, t.n_out_of_order
    ([1, 2, 5, 4, 6], 2, 1)
    >>> SequenceTracker().update(np.array([2**32 - 2, 2**32 - 1, 0, 1], dtype=np.uint32)).tolist()  # wraps
    [4294967294, 4294967295, 4294967296, 4294967297]
    >>> t = SequenceTracker()
    >>> t.update(np.array([7, 8, 3_000_000_000, 9], dtype=np.uint32)).tolist(), t.n_lost, t.n_rejected
    ([7, 8, -1, 9], 0, 1)
    """

    def __init__(self, *, max_step: int = 2**20, max_back: int = 1024, resync_after: int = 3) -> None:
        self.max_step = int(max_step)  # 2**20 datagrams: 2.5 min of loss at 7 kHz
        self.max_back = int(max_back)
        self.resync_after = int(resync_after)
        self.newest: int | None = None  # unwrapped sequence of the newest datagram so far
        self._raw = 0  # its rdt_sequence as sent (mod 2**32)
        self._candidate: tuple[int, int] | None = None  # (raw sequence, count) of implausible datagrams in a row
        self.n_lost = 0
        self.n_out_of_order = 0
        self.n_rejected = 0
        self.n_resyncs = 0

    def update(self, packet_sequence: np.ndarray) -> np.ndarray:
        """Unwrapped int64 sequence of each datagram, shape (n_packets,); ``-1`` for a rejected one."""
        newest = self.newest
        if packet_sequence.size > 64 and newest is not None:
            seq = packet_sequence.astype(np.int64)
            steps = np.empty_like(seq)
            steps[0] = seq[0] - self._raw
            np.subtract(seq[1:], seq[:-1], out=steps[1:])
            steps %= 2**32
            if steps.min() >= 1 and steps.max() <= self.max_step:  # all plausibly forward: the usual case, vectorised
                out = newest + np.cumsum(steps)
                self.n_lost += int(steps.sum()) - steps.size
                self.newest, self._raw, self._candidate = int(out[-1]), int(seq[-1]), None
                return out
        out = []  # a short block: plain Python is faster than numpy here
        for s in packet_sequence.tolist():
            if newest is None:
                newest, self._raw = s, s
                out.append(s)
                continue
            step = (s - self._raw) % 2**32
            if step >= 2**31:
                step -= 2**32
            if 1 <= step <= self.max_step:
                self.n_lost += step - 1
                newest += step
                self._raw, self._candidate = s, None
                out.append(newest)
            elif -self.max_back <= step <= 0:
                self.n_out_of_order += 1
                out.append(newest + step)
            elif self._follows_candidate(s):
                self.n_resyncs += 1  # the sensor's numbering moved for good (restart): follow it, leaving a gap
                newest += 2
                self._raw, self._candidate = s, None
                out.append(newest)
            else:
                self.n_rejected += 1
                out.append(-1)
        self.newest = newest
        return np.array(out, dtype=np.int64)

    def _follows_candidate(self, s: int) -> bool:
        """Count ``s`` as one more implausible datagram; True once ``resync_after`` in a row agree."""
        c = self._candidate
        count = c[1] + 1 if c is not None and 1 <= (s - c[0]) % 2**32 <= self.resync_after + 1 else 1
        self._candidate = (s, count)
        return count >= self.resync_after
