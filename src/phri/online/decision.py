"""One output of the online classifier: :class:`Decision`, a state or a fault (see :mod:`phri.online.classifier`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from phri.online.faults import FaultReason

__all__ = ["FAULT_STATE", "START_UP_SOURCE", "Decision"]

FAULT_STATE = "fault"
#: ``Decision.source`` of a decision the start-up model made.
START_UP_SOURCE = "start_up"


@dataclasses.dataclass(frozen=True, eq=False)
class Decision:
    """One output of the online classifier.

    Attributes
    ----------
    time_s : time of the newest sample used (the source's clock), s
    index : stream position of that sample (0 = first sample received)
    sequence : its sequence number
    state : a label name of the model, or ``"fault"``
    label : the class (index into the model's label names), -1 on fault
    probabilities : ``(n_classes,)`` in ``classes`` order; ``None`` on fault
    fault, stop : fault output and stop request
    reason : :class:`~phri.online.faults.FaultReason` of a fault decision
    latency_s : host time from the block's arrival to this decision
    source : which model made it: the state model's kind (``"context"``, ``"lstm"``, ...), ``"start_up"`` (the
        start-up model, while the main window is not clean), ``"contact_detector"`` (the human-contact detector
        said contact), ``""`` on a fault

    Examples
    --------
    >>> d = Decision(time_s=0.001, index=6, sequence=6, state=FAULT_STATE, label=-1, probabilities=None, fault=True,
    ...              stop=True, reason=FaultReason.NO_DATA, latency_s=0.0)
    >>> d.stop, d.reason.value
    (True, 'no_data')
    """

    time_s: float
    index: int
    sequence: int
    state: str
    label: int
    probabilities: np.ndarray | None
    fault: bool
    stop: bool
    reason: FaultReason | None
    latency_s: float
    source: str = ""

    def __eq__(self, other) -> bool:
        """Equal fields (probabilities element by element): a decision read back from a
        :class:`~phri.online.decision_buffer.DecisionBuffer` equals the one handed to a sink."""
        if not isinstance(other, Decision):
            return NotImplemented
        fields = ("time_s", "index", "sequence", "state", "label", "fault", "stop", "reason", "latency_s", "source")
        if any(getattr(self, f) != getattr(other, f) for f in fields):
            return False
        a, b = self.probabilities, other.probabilities
        return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))

    def __hash__(self) -> int:
        return hash((self.index, self.sequence, self.state, self.time_s))
