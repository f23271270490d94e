"""Preallocated storage of online decisions: what :meth:`OnlineClassifier.update_into` writes, allocation-free.

A :class:`~phri.online.classifier.Decision` is a Python object (with its probability array): making one per
millisecond is an allocation per decision. :class:`DecisionBuffer` holds ``capacity`` decisions as columns of
preallocated arrays; the classifier writes each decision into the next free row, and
:meth:`DecisionBuffer.decision` builds the ``Decision`` of a row when someone wants one (a log, a sink, a
summary), off the 1 ms path.

Layout: ``values`` ``(capacity, 2)`` float64 (time_s, latency_s), ``codes`` ``(capacity, 9)`` int64 (index,
sequence, state, label, fault, stop, reason, source, true label), ``probabilities`` ``(capacity, n_classes)``
float64 (NaN on a fault). ``state`` indexes ``state_names`` (-1: ``"fault"``), ``reason`` :data:`REASONS`
(-1: none), ``source`` ``sources``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from phri.errors import PhriInputError
from phri.online.decision import FAULT_STATE, Decision
from phri.online.faults import FaultReason

__all__ = ["REASONS", "DecisionBuffer", "decision_row"]

#: ``reason`` code -> :class:`~phri.online.faults.FaultReason` (the enum's order).
REASONS = tuple(FaultReason)
# columns of DecisionBuffer.codes / .values
INDEX, SEQUENCE, STATE, LABEL, FAULT, STOP, REASON, SOURCE, TRUE_LABEL = range(9)
TIME_S, LATENCY_S = 0, 1


@njit(cache=True, nogil=True)
def write_decision(values, codes, probabilities, count, time_s, index, sequence, state, label, p, stop, reason, source,
                   latency_s, true_label):  # pragma: no cover - compiled
    """One decision into the next free row, ``count[0]`` (then one more); ``state < 0`` is a fault (``p``
    ignored, probabilities NaN)."""
    row = count[0]
    count[0] = row + 1
    values[row, TIME_S] = time_s
    values[row, LATENCY_S] = latency_s
    codes[row, INDEX] = index
    codes[row, SEQUENCE] = sequence
    codes[row, STATE] = state
    codes[row, LABEL] = label
    codes[row, FAULT] = 1 if state < 0 else 0
    codes[row, STOP] = 1 if stop else 0
    codes[row, REASON] = reason
    codes[row, SOURCE] = source
    codes[row, TRUE_LABEL] = true_label
    for k in range(probabilities.shape[1]):
        probabilities[row, k] = np.nan if state < 0 else p[k]


def decision_row(d, true_label: int = -1) -> tuple[tuple, float, float, tuple]:
    """Decision ``d`` as a row of this layout: ``(codes, time_s, latency_s, probabilities)``, the codes a tuple of
    nine ints, the probabilities a tuple (None on a fault: the buffer's row holds NaN). ``state`` is written as the decision's ``label`` and ``source`` as
    0 (a row made from an object; the decision sinks read neither: :mod:`phri.online.sinks.datagram`).

    >>> d = Decision(0.5, 0, 3, "cutting", 1, np.array([0.25, 0.75]), False, True, None, 9e-6)
    >>> decision_row(d, 1)
    ((0, 3, 1, 1, 0, 1, -1, 0, 1), 0.5, 9e-06, (0.25, 0.75))
    """
    p, reason = d.probabilities, d.reason
    codes = (d.index, d.sequence, d.label, d.label, 1 if d.fault else 0, 1 if d.stop else 0,
             -1 if reason is None else REASONS.index(reason), 0, true_label)
    return codes, d.time_s, d.latency_s, (None if p is None else tuple(p.tolist()))


class DecisionBuffer:
    """``capacity`` decisions in preallocated arrays (see the module docstring); ``n`` of them written.

    Parameters
    ----------
    capacity : rows
    n_classes : probabilities per decision
    state_names : the state of each state code (the classifier's ``state_names_``)
    sources : the ``Decision.source`` of each source code (the classifier's ``sources_``)

    Examples
    --------
    >>> buf = DecisionBuffer(4, 2, state_names=("idle", "grinding"), sources=("", "context"))
    >>> write_decision(buf.values, buf.codes, buf.probabilities, buf.count, 0.001, 6, 6, 1, 1, np.array([0.2, 0.8]),
    ...                False, -1, 1, 2e-5, -1)
    >>> d = buf.decision(0)
    >>> d.state, d.probabilities.tolist(), d.source, len(buf), buf.free
    ('grinding', [0.2, 0.8], 'context', 1, 3)
    """

    def __init__(self, capacity: int, n_classes: int, *, state_names, sources):
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 1:
            raise PhriInputError("capacity", capacity, "a positive whole number of decisions")
        self.capacity = int(capacity)
        self.state_names = tuple(state_names)
        self.sources = tuple(sources)
        self.values = np.zeros((self.capacity, 2))
        self.codes = np.zeros((self.capacity, 9), dtype=np.int64)
        self.probabilities = np.full((self.capacity, int(n_classes)), np.nan)
        self.count = np.zeros(1, dtype=np.int64)  # rows written (an array: the writer counts without boxing ints)

    @property
    def n(self) -> int:
        """Rows written."""
        return int(self.count[0])

    @n.setter
    def n(self, value: int) -> None:
        self.count[0] = value

    def __len__(self) -> int:
        return self.n

    @property
    def free(self) -> int:
        """Rows not yet written."""
        return self.capacity - self.n

    def clear(self) -> None:
        """Forget the decisions (the memory stays)."""
        self.count[0] = 0

    def decision(self, row: int):
        """The :class:`~phri.online.classifier.Decision` of ``row`` (a new object)."""
        if not -self.n <= row < self.n:
            raise IndexError(f"decision {row} of {self.n}")
        row = row % self.n
        c = self.codes[row]
        fault = bool(c[FAULT])
        state = int(c[STATE])
        reason = int(c[REASON])
        return Decision(time_s=float(self.values[row, TIME_S]), index=int(c[INDEX]), sequence=int(c[SEQUENCE]),
                        state=FAULT_STATE if fault else self.state_names[state], label=int(c[LABEL]),
                        probabilities=None if fault else self.probabilities[row].copy(), fault=fault,
                        stop=bool(c[STOP]), reason=None if reason < 0 else REASONS[reason],
                        latency_s=float(self.values[row, LATENCY_S]), source=self.sources[int(c[SOURCE])])

    def decisions(self, start: int = 0, stop: int | None = None) -> list:
        """The decisions of rows ``start:stop`` (default all written), as new objects."""
        stop = self.n if stop is None else stop
        return [self.decision(i) for i in range(start, stop)]
