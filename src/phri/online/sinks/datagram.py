"""The controller feed's datagram, version 1: its layout (:mod:`~phri.online.sinks.udp`'s docstring, the C struct in
``docs/deploy.md``), the fault reason codes, and the reference reader :func:`read_datagram`.

One module for the layout: :class:`DatagramPacker` is the one definition of its field order, packing a decision from
its row of the stream's :class:`~phri.online.decision_buffer.DecisionBuffer` (a Decision object goes through the same
row, :func:`~phri.online.decision_buffer.decision_row`). The UDP feed's sender process packs with it from the shared
decision ring (:mod:`~phri.online.sinks.decision_ring`), an inline feed (:mod:`~phri.online.sinks.udp`) on the
decision thread, and the live view reads its records back from the same bytes.
"""

from __future__ import annotations

import dataclasses
import math  # noqa: F401 (the doctest's NaN)
import struct

from phri.errors import PhriInputError
from phri.online.decision_buffer import REASONS
from phri.online.faults import FaultReason

__all__ = ["FAULT", "FAULT_CODES", "HEADER", "MAGIC", "STOP", "VERSION", "DatagramPacker", "DecisionDatagram",
           "read_datagram"]

MAGIC = b"PHRD"
VERSION = 1
#: The fixed part of a datagram (56 bytes); ``n_classes`` float32 probabilities follow.
HEADER = struct.Struct("<4sBBhQqqddfBBH")
STOP, FAULT = 1, 2
#: Fault reason codes of version 1. Fixed: a new reason gets a new number, never a used one.
FAULT_CODES: dict[FaultReason, int] = {
    FaultReason.NO_DATA: 1, FaultReason.STALE: 2, FaultReason.NON_FINITE: 3, FaultReason.SATURATED: 4,
    FaultReason.SENSOR_STATUS: 5, FaultReason.OUT_OF_ORDER: 6, FaultReason.SEQUENCE_GAP: 7,
    FaultReason.MODEL_OUTPUT: 8, FaultReason.FROZEN: 9, FaultReason.OLD_DATA: 10,
}
_REASONS = {code: reason for reason, code in FAULT_CODES.items()}
#: A DecisionBuffer's reason code (-1: none, else the index into REASONS), plus one, as the datagram's fault code.
_CODE_OF = (0, *(FAULT_CODES[reason] for reason in REASONS))


class DatagramPacker:
    """Version-1 datagrams of ``n_classes`` probabilities (``size`` bytes), packed from a decision's row.

    :meth:`pack` takes the row as a :class:`~phri.online.decision_buffer.DecisionBuffer` holds it: its ``codes``
    (index, sequence, state, label, fault, stop, reason, source, true label), ``time_s``, ``latency_s`` and
    probabilities, with the feed's ``sequence`` number and the decision's host time ``decided_s``.

    Examples
    --------
    >>> packer = DatagramPacker(2)
    >>> out = bytearray(packer.size)
    >>> packer.pack(out, 0, 7, (300, 300, 1, 1, 0, 1, -1, 0, 1), 0.0429, 11e-6, 812.5, (0.25, 0.75))
    >>> d = read_datagram(bytes(out)); d.sequence, d.state, d.stop, d.reason, d.probabilities
    (7, 1, True, None, (0.25, 0.75))
    """

    def __init__(self, n_classes: int):
        self.n_classes = int(n_classes)
        self.size = HEADER.size + 4 * self.n_classes
        self._pack = struct.Struct(HEADER.format + f"{self.n_classes}f").pack_into

    def pack(self, into, offset: int, sequence: int, codes, time_s: float, latency_s: float, decided_s: float,
             probabilities) -> None:
        """One datagram into ``into`` at ``offset`` (the layout: :mod:`~phri.online.sinks.udp`)."""
        index, seq, _, label, fault, stop, reason, _, _ = codes
        self._pack(into, offset, MAGIC, VERSION, (STOP if stop else 0) | (FAULT if fault else 0), label, sequence,
                   index, seq, time_s, decided_s, latency_s * 1e6, _CODE_OF[reason + 1], self.n_classes, 0,
                   *probabilities)


@dataclasses.dataclass(frozen=True)
class DecisionDatagram:
    """One decision as a controller reads it off the feed (:func:`read_datagram`). Times in s.

    Examples
    --------
    >>> d = DecisionDatagram(version=1, sequence=41, state=-1, stop=True, fault=True, reason=FaultReason.SATURATED,
    ...                      sample_index=300, sample_sequence=300, sample_time_s=0.0429, decision_time_s=812.5,
    ...                      latency_us=11.0, probabilities=(math.nan, math.nan))
    >>> d.stop, d.reason.value
    (True, 'saturated')
    """

    version: int
    sequence: int
    state: int
    stop: bool
    fault: bool
    reason: FaultReason | None
    sample_index: int
    sample_sequence: int
    sample_time_s: float
    decision_time_s: float
    latency_us: float
    probabilities: tuple[float, ...]


def read_datagram(data: bytes) -> DecisionDatagram:
    """Decode one datagram of the feed (the reference reader). Raises :class:`PhriInputError` naming the field.

    >>> read_datagram(b"PHRX" + bytes(52))
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: magic: got b'PHRX', expected b'PHRD' (a phri decision datagram)
    """
    if len(data) < HEADER.size:
        raise PhriInputError("datagram", f"{len(data)} bytes", f"at least the {HEADER.size}-byte header")
    (magic, version, flags, state, sequence, index, seq, t, t_decided, latency_us, code, n,
     _) = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise PhriInputError("magic", magic, f"{MAGIC!r} (a phri decision datagram)")
    if version != VERSION:
        raise PhriInputError("version", version, f"{VERSION} (this reader's layout)")
    if len(data) != HEADER.size + 4 * n:
        raise PhriInputError("datagram", f"{len(data)} bytes", f"{HEADER.size + 4 * n} bytes for {n} classes")
    if code and code not in _REASONS:
        raise PhriInputError("fault_reason", code, f"a code of {sorted(_REASONS)}")
    probabilities = struct.unpack_from(f"<{n}f", data, HEADER.size)
    return DecisionDatagram(version, sequence, state, bool(flags & STOP), bool(flags & FAULT), _REASONS.get(code),
                            index, seq, t, t_decided, latency_us, probabilities)
