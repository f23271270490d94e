"""The topics phri publishes for Foxglove and PlotJuggler: names, JSON schemas, and the messages of each decision.

One :class:`DecisionTopics` serves the live server (``foxglove://``) and the MCAP log (``mcap:``): it
creates the channels in a ``foxglove.Context``, and whatever is attached to that context (a WebSocket
server, an MCAP writer) gets the same topics with the same schemas. Every message is JSON with a
JSON schema (``jsonschema``), which Foxglove's plots, state transitions and raw-message panels render.
Each message carries ``timestamp`` (``{sec, nsec}``, the decision's sample time on the source's clock),
and is logged at that time.

=================== ============================================ =================================
topic               one message per                              fields
=================== ============================================ =================================
``/phri/wrench``    decision (the decision's newest sample)      ``index``, ``sequence``, one number
                                                                 per channel (``fx_n`` ... ``tz_nm``)
``/phri/state``     decision                                     ``index``, ``state`` (a name or
                                                                 ``fault``), ``label`` (-1 fault),
                                                                 ``stop``, ``fault``, ``reason``,
                                                                 ``latency_us``, ``probabilities``
                                                                 (name -> p; absent on a fault)
``/phri/faults``    fault decision, and the first state after    ``index``, ``fault``, ``stop``,
                    faults                                       ``reason``, ``n_fault_decisions``
``/phri/truth``     decision of a labelled replay                ``index``, ``state``, ``label``,
                                                                 ``agrees`` (the decision's state)
=================== ============================================ =================================

A value that is not finite (a NaN sample) is ``null``: JSON has no NaN.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence

from phri.online.sinks.records import FAULT, HAS_SAMPLE, STOP, DecisionRecords
from phri.online.sinks.datagram import FAULT_CODES
from phri.sensors.base import SampleBlock

__all__ = ["TOPICS", "DecisionTopics", "schemas", "ViewThinning"]

TOPICS = ("/phri/wrench", "/phri/state", "/phri/faults", "/phri/truth")
_TIME = {"type": "object", "title": "time", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_NUMBER = {"type": ["number", "null"]}
_REASON = {"type": "string", "description": "the FaultReason of a fault decision, '' otherwise"}


def _schema(title: str, properties: dict) -> dict:
    return {"type": "object", "title": title,
            "properties": {"timestamp": _TIME, "index": {"type": "integer", "description": "stream position"},
                           **properties}}


def schemas(labels: Sequence[str], channels: Sequence[str]) -> dict[str, dict]:
    """The JSON schema of each topic, for a model's state names and a source's channels.

    >>> s = schemas(["idle", "cutting"], ["fz_n"])
    >>> sorted(s["/phri/state"]["properties"]["probabilities"]["properties"]), list(s["/phri/wrench"]["properties"])[-1]
    (['cutting', 'idle'], 'fz_n')
    """
    probabilities = {"type": "object", "properties": {name: {"type": "number"} for name in labels}}
    state = {"type": "string", "enum": [*labels, "fault"]}
    return {
        "/phri/wrench": _schema("phri.Wrench", {"sequence": {"type": "integer"},
                                                **{ch: {**_NUMBER, "description": ch} for ch in channels}}),
        "/phri/state": _schema("phri.State", {"state": state, "label": {"type": "integer"}, "stop": {"type": "boolean"},
                                              "fault": {"type": "boolean"}, "reason": _REASON,
                                              "latency_us": {"type": "number",
                                                             "description": "block arrival to decision, us"},
                                              "probabilities": probabilities}),
        "/phri/faults": _schema("phri.Fault", {"fault": {"type": "boolean"}, "stop": {"type": "boolean"},
                                               "reason": _REASON, "n_fault_decisions": {"type": "integer"}}),
        "/phri/truth": _schema("phri.Truth", {"state": {"type": "string", "enum": list(labels)},
                                              "label": {"type": "integer"}, "agrees": {"type": "boolean"}}),
    }


class ViewThinning:
    """The live view's thinning: keep a decision if it is a fault, follows one, changes the decided state, the
    stop request or the true state, or comes ``min_interval_s`` of sample time after the last one kept. Every
    change reaches the timeline; the plots get at most ``1 / min_interval_s`` points per second of data.

    The live view runs it in its own process, on the decisions it reads off the shared decision ring in the
    order they were written (:meth:`~phri.online.sinks.ring_reads.RingReads.records`): a decision it drops is
    read but not shown; the decision thread never runs it.

    >>> thin = ViewThinning(0.01)
    >>> [thin.keep(0, False, False, 0, t) for t in (0.0, 0.001, 0.002, 0.011)]
    [True, False, False, True]
    >>> thin.keep(1, False, False, 0, 0.012), thin.keep(-1, True, True, 0, 0.013), thin.keep(1, False, False, 0, 0.014)
    (True, True, True)
    >>> thin.n_skipped
    2
    """

    def __init__(self, min_interval_s: float):
        self.min_interval_s = float(min_interval_s)
        self._next_s = -math.inf
        self._shown = (None, None, None)  # (state, stop, true state) of the newest decision kept
        self._faulted = False
        self.n_skipped = 0

    def keep(self, label: int, stop: bool, fault: bool, truth: int, time_s: float) -> bool:
        """Whether this decision is shown (and the thinning's state moved on), else counted as skipped."""
        shown = (label, stop, truth)
        if fault or self._faulted or shown != self._shown or time_s >= self._next_s:
            self._shown, self._next_s, self._faulted = shown, time_s + self.min_interval_s, fault
            return True
        self.n_skipped += 1
        return False


class DecisionTopics:
    """The channels of :data:`TOPICS` in ``context`` (a ``foxglove.Context``), and what each decision puts on them.

    A block's decisions become records first (:class:`~phri.online.sinks.records.DecisionRecords`: the
    MCAP log in :meth:`publish`; the live view reads them from its ring in another process and calls
    :meth:`publish_records`). Messages are formatted from templates made once: a record costs one string
    format and one ``log`` per topic, and nothing for a topic that no client subscribed to and no file
    takes. ``publish`` never raises for lack of a receiver. Every record is published: the live view thins
    its records first (:class:`ViewThinning`), the MCAP log keeps them all.

    Examples
    --------
    >>> import foxglove
    >>> import numpy as np
    >>> from phri.online import Decision
    >>> topics = DecisionTopics(foxglove.Context(), labels=("idle", "cutting"), channels=("fz_n",))
    >>> b = SampleBlock(np.array([0.5]), np.array([[12.5]]), np.array([3]), np.zeros(1, np.uint32), 0.0,
    ...                 labels=np.array([1]), channels=("fz_n",))
    >>> d = Decision(0.5, 0, 3, "cutting", 1, np.array([0.25, 0.75]), False, False, None, 9e-6)
    >>> [json.loads(m) for m in topics.messages(b, [d])["/phri/state"]]
    [{'timestamp': {'sec': 0, 'nsec': 500000000}, 'index': 0, 'state': 'cutting', 'label': 1, 'stop': False,
      'fault': False, 'reason': '', 'latency_us': 9.0, 'probabilities': {'idle': 0.25, 'cutting': 0.75}}]
    >>> [json.loads(m) for m in topics.messages(b, [d])["/phri/truth"]]
    [{'timestamp': {'sec': 0, 'nsec': 500000000}, 'index': 0, 'state': 'cutting', 'label': 1, 'agrees': True}]
    """

    def __init__(self, context, *, labels: Sequence[str], channels: Sequence[str]):
        from phri.online.sinks.base import require

        foxglove = require("foxglove")
        self.labels = tuple(labels)
        self.channels = tuple(channels)
        self.records = DecisionRecords(labels=self.labels, channels=self.channels)
        self._channels = {topic: foxglove.Channel(topic, schema=schema, context=context)
                          for topic, schema in schemas(self.labels, self.channels).items()}
        self._names = [json.dumps(name) for name in self.labels]
        self._reasons = {code: reason.value for reason, code in FAULT_CODES.items()}
        self._n = len(self.labels)
        # one %-format per message (%.7g: a float32's digits, what the classifier sees; repr is 3x slower)
        self._wrench = '"sequence":%d,' + ",".join(f"{json.dumps(ch)}:%.7g" for ch in self.channels) + "}"
        self._state = ('"state":%s,"label":%d,"stop":%s,"fault":false,"reason":"","latency_us":%.2f,"probabilities":{'
                       + ",".join(f"{n}:%.6g" for n in self._names) + "}}")
        self._fault = '"state":"fault","label":-1,"stop":true,"fault":true,"reason":"%s","latency_us":%.2f}'
        self._faulted = False
        self.n_fault_decisions = 0

    def subscribed(self) -> int:
        """A bit per topic of :data:`TOPICS` (in order) that a client subscribed to or a file takes."""
        return sum(1 << k for k, channel in enumerate(self._channels.values()) if channel.has_sinks())

    def _wrench_message(self, head: str, sequence: int, values: Sequence[float]) -> bytes:
        if all(map(math.isfinite, values)):
            return (head + self._wrench % (sequence, *values)).encode()
        # JSON has no NaN: a non-finite sample (a fault) is null
        msg = {**json.loads(head[:-1] + "}"), "sequence": sequence,
               **{ch: v if math.isfinite(v) else None for ch, v in zip(self.channels, values)}}
        return json.dumps(msg, separators=(",", ":")).encode()

    def messages(self, block: SampleBlock | None, decisions: Sequence) -> dict[str, list[bytes]]:
        """The messages of ``decisions`` per topic (what :meth:`publish` logs), without logging them."""
        out: dict[str, list[bytes]] = {topic: [] for topic in TOPICS}
        self._each(self.records.make(block, decisions), lambda topic, msg, ns: out[topic].append(msg), set(TOPICS))
        return out

    def publish(self, block: SampleBlock | None, decisions: Sequence) -> None:
        """Log the messages of ``decisions`` on the channels, each at its sample time."""
        self.publish_records(self.records.make(block, decisions))

    def publish_records(self, records: Sequence[tuple]) -> None:
        """Log the messages of these records (:class:`~phri.online.sinks.records.DecisionRecords`).

        A topic nobody takes (no client subscribed, no file) is not even formatted."""
        logs = {topic: channel.base.log for topic, channel in self._channels.items() if channel.has_sinks()}
        if logs:  # the SDK's own log, without its Python wrapper's checks: the messages are JSON bytes
            self._each(records, lambda topic, msg, ns: logs[topic](msg, ns), set(logs))

    def _each(self, records: Sequence[tuple], emit: Callable[[str, bytes, int], None], wanted: set[str]) -> None:
        wrench, truth = "/phri/wrench" in wanted, "/phri/truth" in wanted
        state, faults = "/phri/state" in wanted, "/phri/faults" in wanted
        n = self._n
        for r in records:
            index, sequence, time_s, latency_s, label, flags, code, k = r[:8]
            stop, fault = bool(flags & STOP), bool(flags & FAULT)
            ns = int(time_s * 1e9) if time_s > 0 else 0
            head = '{"timestamp":{"sec":%d,"nsec":%d},"index":%d,' % (ns // 1_000_000_000, ns % 1_000_000_000, index)
            if wrench and flags & HAS_SAMPLE:
                emit("/phri/wrench", self._wrench_message(head, sequence, r[8 + n:]), ns)
            if state:
                if fault:
                    msg = head + self._fault % (self._reasons.get(code, ""), latency_s * 1e6)
                else:  # probabilities finite: a non-finite model output is a fault decision
                    msg = head + self._state % (self._names[label], label, "true" if stop else "false",
                                                latency_s * 1e6, *r[8:8 + n])
                emit("/phri/state", msg.encode(), ns)
            if fault or self._faulted:
                self.n_fault_decisions += fault
                self._faulted = fault
                if faults:
                    emit("/phri/faults", ('%s"fault":%s,"stop":%s,"reason":"%s","n_fault_decisions":%d}' % (
                        head, "true" if fault else "false", "true" if stop else "false",
                        self._reasons.get(code, ""), self.n_fault_decisions)).encode(), ns)
            if truth and 0 <= k < n:
                emit("/phri/truth", ('%s"state":%s,"label":%d,"agrees":%s}' % (
                    head, self._names[k], k, "true" if k == label else "false")).encode(), ns)

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
