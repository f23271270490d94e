"""Online (streaming) use of phri: state recognition on a live wrench stream, and its fault monitoring.

Streaming objects follow river's contract: ``update(...)`` changes state in place,
``state()`` / ``predict()`` have no side effects. See ``docs/online.md``.

* :mod:`~phri.online.faults` - :class:`FaultMonitor`: stale, NaN/inf, saturated, out-of-order, gapped, status faults;
* :mod:`~phri.online.classifier` - :class:`OnlineClassifier` and its :class:`Decision` s (or rows of a
  :class:`DecisionBuffer`: ``update_into``, allocation-free);
* :mod:`~phri.online.fast_path` - the inference paths (streaming features + NumPy LSTM, torch, the batch reference);
* :mod:`~phri.online.ring_buffer` - :class:`RingBuffer`, the model's window of the stream;
* :mod:`~phri.online.evaluate` - accuracy, reaction times, false human decisions, time to fault on continuous episodes;
* :mod:`~phri.online.demo` - :func:`online_demo`: a simulated Net F/T into the online classifier.
"""

from __future__ import annotations

from phri.online.classifier import FAULT_STATE, Decision, OnlineClassifier
from phri.online.decision_buffer import DecisionBuffer
from phri.online.faults import FaultConfig, FaultMonitor, FaultReason, FaultState, fault_config_for
from phri.online.ring_buffer import RingBuffer

__all__ = ["FaultConfig", "FaultMonitor", "FaultReason", "FaultState", "OnlineClassifier", "Decision", "DecisionBuffer",
           "FAULT_STATE", "RingBuffer", "fault_config_for"]
