"""A stream's decisions and per-block figures kept in chunks of preallocated arrays (what ``run_stream`` keeps).

A list of :class:`~phri.online.classifier.Decision` objects grows by an object (and its probability array)
per millisecond. :class:`DecisionLog` keeps the decisions in :class:`~phri.online.decision_buffer.DecisionBuffer`
chunks of ``chunk`` rows: the classifier writes into the newest chunk (:meth:`DecisionLog.room`), a new chunk
is allocated every ``chunk`` decisions (4096 by default: 4 s of a 1 kHz stream), and reading the log (a
summary, a log file, a sink) builds ``Decision`` objects on demand. It is a ``Sequence[Decision]``, so what read
``run.decisions`` as a list reads it unchanged. :class:`FloatLog` does the same for one float per block (the lag).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from phri.online.decision import FAULT_STATE
from phri.online.decision_buffer import (FAULT, LABEL, LATENCY_S, REASON, REASONS, STATE, TRUE_LABEL,
                                          DecisionBuffer, write_decision)

__all__ = ["DecisionLog", "FloatLog"]

CHUNK = 4096


class DecisionLog(Sequence):
    """Decisions in chunks of preallocated rows; ``Sequence[Decision]`` (each item a new object).

    Examples
    --------
    >>> from phri.online.classifier import Decision
    >>> log = DecisionLog(n_classes=2, state_names=("idle", "grinding"), sources=("", "context"), chunk=2)
    >>> for i in range(3):
    ...     log.append(Decision(time_s=i / 1000, index=i, sequence=i, state="grinding", label=1,
    ...                         probabilities=np.array([0.3, 0.7]), fault=False, stop=False, reason=None,
    ...                         latency_s=1e-5, source="context"), true_label=1)
    >>> len(log), log[-1].index, log.n_chunks, log.true_labels().tolist(), log.columns()["state"].tolist()
    (3, 2, 2, [1, 1, 1], ['grinding', 'grinding', 'grinding'])
    >>> log.latency_s(1).tolist()
    [1e-05, 1e-05]
    """

    def __init__(self, *, n_classes: int, state_names, sources, chunk: int = CHUNK):
        self.n_classes = int(n_classes)
        self.state_names = tuple(state_names)
        self.sources = tuple(sources)
        self.chunk = int(chunk)
        self._chunks: list[DecisionBuffer] = []
        self._n_before = 0  # decisions in the chunks before the newest (those are never written again)

    @classmethod
    def for_classifier(cls, classifier, chunk: int = CHUNK) -> DecisionLog:
        return cls(n_classes=len(classifier.classes_), state_names=classifier.state_names_,
                   sources=classifier.sources_, chunk=chunk)

    @property
    def n_chunks(self) -> int:
        return len(self._chunks)

    def room(self, n_rows: int) -> DecisionBuffer:
        """The newest chunk, with at least ``n_rows`` free (a new chunk when it has fewer: the only allocation)."""
        if not self._chunks or self._chunks[-1].free < n_rows:
            self._n_before += self._chunks[-1].n if self._chunks else 0
            self._chunks.append(DecisionBuffer(max(self.chunk, n_rows), self.n_classes, state_names=self.state_names,
                                               sources=self.sources))
        return self._chunks[-1]

    def append(self, decision, true_label: int = -1) -> None:
        """One :class:`~phri.online.classifier.Decision` object (a silent stream's stale fault, say)."""
        buf = self.room(1)
        fault = bool(decision.fault)
        p = np.zeros(self.n_classes) if decision.probabilities is None else np.asarray(decision.probabilities, float)
        write_decision(buf.values, buf.codes, buf.probabilities, buf.count, float(decision.time_s), int(decision.index),
                       int(decision.sequence), -1 if fault else self.state_names.index(decision.state),
                       int(decision.label), p, bool(decision.stop),
                       -1 if decision.reason is None else REASONS.index(decision.reason),
                       self.sources.index(decision.source) if decision.source in self.sources else 0,
                       float(decision.latency_s), int(true_label))

    def __len__(self) -> int:
        return self._n_before + self._chunks[-1].n if self._chunks else 0

    def _locate(self, i: int) -> tuple[DecisionBuffer, int]:
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"decision {i} of {n}")
        i %= n
        if i >= self._n_before:  # the newest chunk: where a live view reads
            return self._chunks[-1], i - self._n_before
        for c in self._chunks:
            if i < c.n:
                return c, i
            i -= c.n
        raise IndexError(i)  # pragma: no cover - unreachable

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        chunk, row = self._locate(int(i))
        return chunk.decision(row)

    def __iter__(self) -> Iterator:
        for c in self._chunks:
            for row in range(c.n):
                yield c.decision(row)

    def __eq__(self, other) -> bool:
        if isinstance(other, (DecisionLog, list, tuple)):
            return len(self) == len(other) and all(a == b for a, b in zip(self, other))
        return NotImplemented

    __hash__ = None  # mutable, as a list

    def _column(self, array: str, column: int) -> np.ndarray:
        parts = [getattr(c, array)[:c.n, column] for c in self._chunks]
        return np.concatenate(parts) if parts else np.zeros(0, np.float64 if array == "values" else np.int64)

    def latency_s(self, start: int = 0) -> np.ndarray:
        """The latency of decisions ``start`` on, ``(n - start,)`` (no Decision objects: a live view's window)."""
        parts, first = [], 0
        for c in self._chunks:
            if first + c.n > start:
                parts.append(c.values[max(start - first, 0):c.n, LATENCY_S])
            first += c.n
        return np.concatenate(parts) if parts else np.zeros(0)

    def true_labels(self) -> np.ndarray:
        """Each decision's true label (-1 where unknown) ``(n,)``."""
        return self._column("codes", TRUE_LABEL)

    def columns(self) -> dict[str, np.ndarray]:
        """The fields a summary reads, one array each (no Decision objects): ``latency_s``, ``fault``, ``label``,
        ``state`` (names, ``"fault"`` on a fault), ``reason`` (``FaultReason`` values, ``""`` where none)."""
        state, reason = self._column("codes", STATE), self._column("codes", REASON)
        fault = self._column("codes", FAULT).astype(bool)
        names = np.array([*self.state_names, FAULT_STATE], dtype=object)
        values = np.array([r.value for r in REASONS] + [""], dtype=object)
        return {"latency_s": self._column("values", LATENCY_S), "fault": fault, "label": self._column("codes", LABEL),
                "state": names[np.where(fault, len(self.state_names), state)], "reason": values[reason]}


class FloatLog(Sequence):
    """Floats appended one at a time into chunks of preallocated arrays (a ``Sequence[float]``).

    >>> lag = FloatLog(chunk=2)
    >>> for x in (0.5, 1.5, 2.5):
    ...     lag.append(x)
    >>> len(lag), lag[-1], lag[1], np.asarray(lag).tolist(), bool(FloatLog())
    (3, 2.5, 1.5, [0.5, 1.5, 2.5], False)
    """

    def __init__(self, chunk: int = CHUNK):
        self.chunk = int(chunk)
        self._chunks: list[np.ndarray] = []
        self._n_last = 0  # used rows of the newest chunk
        self._n_full = 0  # rows in the chunks before it

    def append(self, x: float) -> None:
        if not self._chunks or self._n_last == self._chunks[-1].size:
            self._n_full += self._n_last
            self._chunks.append(np.empty(self.chunk))
            self._n_last = 0
        self._chunks[-1][self._n_last] = x
        self._n_last += 1

    def __len__(self) -> int:
        return self._n_full + self._n_last

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        if not self._chunks:
            return np.zeros(0, dtype=dtype or float)
        out = np.concatenate(self._chunks[:-1] + [self._chunks[-1][:self._n_last]])
        return out if dtype is None else out.astype(dtype)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return np.asarray(self)[i].tolist()
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"value {i} of {n}")
        i %= n  # chunks before the newest are full: chunk i // chunk, row i % chunk
        return float(self._chunks[i // self.chunk][i % self.chunk])
