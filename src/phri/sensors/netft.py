"""A client for the ATI Net F/T over RDT (UDP): start, stop, bias, and blocks of wrench samples.

The client sends requests from one UDP socket connected to the sensor, so only
the sensor's datagrams are read. Each :meth:`NetFTClient.read_block` waits for
one datagram (up to a timeout), then drains every datagram already queued, and
decodes them all in one numpy pass — at 7 kHz a reader that wakes every
millisecond gets about 7 records per call.

Sample numbering: in real-time mode every datagram holds one record and
``rdt_sequence`` counts datagrams; in buffered mode (``records_per_packet > 1``)
the records of one datagram share its ``rdt_sequence``. A block's ``sequence`` is
``unwrapped rdt_sequence * records_per_packet + index in the datagram``, so one
lost datagram shows as a step of ``records_per_packet + 1``. ``time_s`` is
``sequence / rate_hz`` measured from the first sample received, anchored at the
host time that sample arrived.

The module registers the scheme ``netft://HOST[:PORT]`` (:func:`open_netft`), so
``phri.sensors.open_source("netft://192.168.1.1", calibration="netftapi2.xml")``
opens a started client.
"""

from __future__ import annotations

import dataclasses
import os
import re
import select
import socket
import time
from collections.abc import Iterator

import numpy as np

from phri.contract import declared_convention
from phri.errors import PhriInputError
from phri.recording import WRENCH_CHANNELS, WRENCH_UNITS
from phri.sensors.base import SampleBlock, SourceStats, iter_blocks, register_scheme
from phri.sensors.netft_protocol import (
    RDT_PORT,
    RECORD_SIZE,
    Calibration,
    RDTCommand,
    RDTParser,
    RDTRecords,
    calibration_from,
    encode_request,
)
from phri.sensors.netft_sequence import SequenceTracker

__all__ = ["NetFTClient", "NetFTStats", "SequenceTracker", "open_netft", "parse_netft_url"]

_MAX_DATAGRAM = 2048  # a larger datagram is cut to this and counted malformed
_URL = re.compile(r"^netft://(?P<host>\[[0-9a-fA-F:.]+\]|[A-Za-z0-9._-]+)(?::(?P<port>\d{1,5}))?/?$")


def parse_netft_url(url: str) -> tuple[str, int]:
    """``netft://HOST[:PORT]`` to ``(host, port)``; the port defaults to 49152.

    >>> parse_netft_url("netft://192.168.1.1"), parse_netft_url("netft://localhost:50000")
    (('192.168.1.1', 49152), ('localhost', 50000))
    """
    m = _URL.match(url)
    port = int(m["port"]) if m and m["port"] else RDT_PORT
    if not m or not 0 < port < 65536:
        raise PhriInputError("source", url, "netft://HOST[:PORT] with a port in 1..65535")
    return m["host"].strip("[]"), port


@dataclasses.dataclass(frozen=True)
class NetFTStats(SourceStats):
    """Counters of a client's stream (see :meth:`NetFTClient.stats`).

    A packet is a datagram: ``n_lost_packets`` counts datagrams missing from the ``rdt_sequence``,
    a malformed one included (its sample cannot be read); ``n_malformed`` the datagrams of a wrong
    length and those whose ``rdt_sequence`` cannot belong to the stream (rejected, see
    :class:`SequenceTracker`); ``n_packets`` every datagram received; ``n_samples`` (also
    ``n_records``) the records delivered; ``n_status_faults`` the delivered records with a non-zero
    status word.
    """

    n_packets: int = 0

    @property
    def n_records(self) -> int:
        return self.n_samples


class NetFTClient:
    """Read an ATI Net F/T (or :class:`~phri.sensors.netft_sim.NetFTSimulator`) over RDT.

    Parameters
    ----------
    host, port : the sensor's address (RDT port 49152)
    calibration : :class:`Calibration`; counts per force/torque of the sensor's active calibration
    rate_hz : the RDT output rate set on the sensor (its web page, "RDT output rate"); used for ``time_s``
    records_per_packet : 1 for real-time streaming; more for buffered streaming (the sensor's RDT buffer size)
    timeout_s : default wait of :meth:`read_block` for the first datagram
    max_packets : at most this many datagrams are drained into one block
    receive_buffer_bytes : requested socket receive buffer (the kernel may grant less)
    wrench_convention : the wrench's sign convention (:mod:`phri.contract`) as this sensor reports it, which
        depends on the tool transform set in the sensor: a model trained on another refuses the source. Default
        ``None``: undeclared, taken as it is.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.recording import Recording, WRENCH_CHANNELS
    >>> from phri.sensors.netft_sim import NetFTSimulator
    >>> rec = Recording(np.tile([1.0, 2, 3, 0.1, 0.2, 0.3], (70, 1)), 7000.0, WRENCH_CHANNELS)
    >>> with NetFTSimulator(rec) as sim, NetFTClient(*sim.address) as client:
    ...     client.start(sample_count=10)
    ...     blocks = list(client.blocks(n_samples=10, idle_stop_s=1.0))
    >>> np.concatenate([b.samples for b in blocks])[-1].round(6).tolist()
    [1.0, 2.0, 3.0, 0.1, 0.2, 0.3]
    >>> client.stats().n_records, client.stats().n_lost_packets
    (10, 0)
    """

    def __init__(self, host: str, port: int = RDT_PORT, *, calibration: Calibration | None = None,
                 rate_hz: float = 7000.0, records_per_packet: int = 1, timeout_s: float = 0.1,
                 max_packets: int = 1024, receive_buffer_bytes: int = 4 * 2**20,
                 wrench_convention: str | None = None):
        if isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 65536:
            raise PhriInputError("port", port, "a UDP port in 1..65535")
        if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)) or not np.isfinite(rate_hz) or rate_hz <= 0:
            raise PhriInputError("rate_hz", rate_hz, "a positive RDT output rate in hertz")
        if isinstance(records_per_packet, bool) or not isinstance(records_per_packet, int) or not 1 <= records_per_packet <= 40:
            raise PhriInputError("records_per_packet", records_per_packet, "a whole number in 1..40")
        if not (isinstance(timeout_s, (int, float)) and timeout_s > 0):
            raise PhriInputError("timeout_s", timeout_s, "a positive number of seconds")
        self.host, self.port = host, port
        self.wrench_convention = declared_convention(None, wrench_convention)
        self.calibration = calibration or Calibration()
        sensor_rate = self.calibration.rdt_rate_hz
        if sensor_rate is not None and not np.isclose(sensor_rate, rate_hz, rtol=1e-6, atol=0.0):
            raise PhriInputError("rate_hz", rate_hz, f"the RDT output rate set on the sensor, {sensor_rate:g} Hz "
                                 "(comrdtrate in its netftapi2.xml)")
        self.sample_rate_hz = float(rate_hz)
        self.channels = WRENCH_CHANNELS
        self.records_per_packet = records_per_packet
        self.timeout_s = float(timeout_s)
        self.max_packets = int(max_packets)
        self.receive_buffer_bytes = int(receive_buffer_bytes)
        self.parser = RDTParser()
        self.tracker = SequenceTracker()
        self.n_status_faults = 0
        self._n_rejected_records = 0
        self._sock: socket.socket | None = None
        self._anchor: tuple[int, float] | None = None  # (sequence, host time) of the first sample
        self._closed = False
        self._scale = self.calibration.scale_si

    # -- connection ---------------------------------------------------------------------
    def open(self) -> NetFTClient:
        if self._sock is None:
            try:
                infos = socket.getaddrinfo(self.host, self.port, type=socket.SOCK_DGRAM)
            except socket.gaierror as exc:
                raise PhriInputError("host", self.host, f"a resolvable host name or IP address ({exc})") from None
            family, _, _, _, address = infos[0]
            sock = socket.socket(family, socket.SOCK_DGRAM)
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.receive_buffer_bytes)
            except OSError:
                pass  # a smaller buffer only means earlier drops under load
            sock.connect(address)
            sock.setblocking(False)  # waits go through poll, so that draining costs no extra syscalls
            self._poll = select.poll()
            self._poll.register(sock.fileno(), select.POLLIN)
            self._buffer = bytearray(self.max_packets * _MAX_DATAGRAM + _MAX_DATAGRAM)
            self._view = memoryview(self._buffer)
            self._sock = sock
            self._closed = False
        return self

    def close(self) -> None:
        if self._sock is not None:
            try:
                self._sock.send(encode_request(RDTCommand.STOP))
            except OSError:
                pass
            self._poll.unregister(self._sock.fileno())
            self._view.release()
            self._sock.close()
            self._sock = None
        self._closed = True

    def __enter__(self) -> NetFTClient:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def exhausted(self) -> bool:
        return self._closed

    @property
    def sensor_range(self) -> dict[str, float] | None:
        """The calibration's rated range per wrench channel, N and N*m (``cfgmr``), or ``None``."""
        r = self.calibration.range_si
        return None if r is None else dict(zip(WRENCH_CHANNELS, r.tolist()))

    def _send(self, command: int, sample_count: int = 0) -> None:
        if self._sock is None:
            self.open()
        request = encode_request(command, sample_count)
        try:
            self._sock.send(request)
        except ConnectionRefusedError:  # an ICMP error left by an earlier datagram; this one may get through
            self._sock.send(request)

    # -- commands -----------------------------------------------------------------------
    def start(self, sample_count: int = 0) -> None:
        """Start streaming (real-time, or buffered when ``records_per_packet > 1``); 0 = until stopped."""
        mode = RDTCommand.START_REALTIME if self.records_per_packet == 1 else RDTCommand.START_BUFFERED
        self._send(mode, sample_count)

    def stop(self) -> None:
        """Stop streaming (datagrams already in flight may still arrive)."""
        self._send(RDTCommand.STOP)

    def bias(self) -> None:
        """Software bias: the sensor subtracts its current reading from what follows."""
        self._send(RDTCommand.SET_SOFTWARE_BIAS)

    # -- data ---------------------------------------------------------------------------
    def _receive(self, timeout_s: float) -> tuple[list[int], float] | None:
        """Datagrams into the receive buffer, back to back: records per accepted datagram, and arrival time."""
        sock, view, parser = self._sock, self._view, self.parser
        try:
            n = sock.recv_into(view, _MAX_DATAGRAM)
        except (BlockingIOError, ConnectionRefusedError):  # refused: ICMP port unreachable, nobody listening (yet)
            if timeout_s <= 0 or not self._poll.poll(1e3 * timeout_s):
                return None
            try:
                n = sock.recv_into(view, _MAX_DATAGRAM)
            except (BlockingIOError, ConnectionRefusedError):
                return None
        now = time.perf_counter()
        sizes: list[int] = []
        offset = 0
        for _ in range(self.max_packets):
            if parser.accept(n):
                sizes.append(n // RECORD_SIZE)
                offset += n
            try:
                n = sock.recv_into(view[offset:], _MAX_DATAGRAM)
            except (BlockingIOError, ConnectionRefusedError):
                break
        return sizes, now

    def read_block(self, timeout_s: float | None = None) -> SampleBlock | None:
        """Every datagram that arrives within ``timeout_s`` (default ``self.timeout_s``), as one block.

        The block holds the first datagram and every one queued behind it (up to ``max_packets``);
        ``timeout_s=0`` takes only what is already queued. ``None`` when nothing (well formed) arrived.
        """
        if self._sock is None:
            self.open()
        got = self._receive(self.timeout_s if timeout_s is None else timeout_s)
        if got is None or not got[0]:
            return None
        sizes, now = got
        return self._block(self.parser.decode(self._buffer, sizes), sizes, now)

    def _block(self, records: RDTRecords, sizes: list[int], now: float) -> SampleBlock | None:
        n = records.n_records
        resyncs = self.tracker.n_resyncs
        if n == len(sizes):  # one record per datagram (real-time mode)
            packet_seq = self.tracker.update(records.rdt_sequence, now)
            keep = packet_seq >= 0
            sequence = packet_seq * self.records_per_packet
        else:  # the records of one datagram share its rdt_sequence: unwrap per datagram
            first = np.cumsum([0] + sizes[:-1])
            packet_seq = self.tracker.update(records.rdt_sequence[first], now)
            keep = np.repeat(packet_seq >= 0, sizes)
            sequence = np.repeat(packet_seq * self.records_per_packet - first, sizes) + np.arange(n)
        counts, status = records.counts, records.status
        if not keep.all():  # rejected datagrams (not from this stream) give no sample
            self._n_rejected_records += int(n - keep.sum())
            sequence, counts, status = sequence[keep], counts[keep], status[keep]
            if not keep.any():
                return None
        if self._anchor is None:
            self._anchor = (int(sequence[-1]), now)
        elif self.tracker.n_resyncs != resyncs:  # the numbering moved (restart, long loss): times start again now
            self._anchor = (self.tracker.resynced_at * self.records_per_packet, now)
        seq0, t0 = self._anchor
        time_s = t0 + (sequence - seq0) / self.sample_rate_hz
        if status.any():
            self.n_status_faults += int(np.count_nonzero(status))
        wrench = counts * self._scale  # (n, 6) N and N*m
        return SampleBlock(time_s=time_s, samples=wrench, sequence=sequence, status=status, receive_time_s=now,
                           channels=WRENCH_CHANNELS, units=WRENCH_UNITS)

    def blocks(self, *, n_samples: int | None = None, duration_s: float | None = None,
               idle_stop_s: float | None = 1.0) -> Iterator[SampleBlock]:
        """Blocks until ``n_samples`` were received, ``duration_s`` passed, or nothing came for ``idle_stop_s``."""
        return iter_blocks(self, timeout_s=self.timeout_s, idle_stop_s=idle_stop_s, n_samples=n_samples,
                           duration_s=duration_s)

    def __iter__(self) -> Iterator[SampleBlock]:
        return self.blocks()

    def stats(self) -> NetFTStats:
        """Counters of the stream so far."""
        return NetFTStats(n_samples=self.parser.n_records - self._n_rejected_records, n_lost_packets=self.tracker.n_lost,
                          n_malformed=self.parser.n_malformed + self.tracker.n_rejected,
                          n_out_of_order=self.tracker.n_out_of_order,
                          n_status_faults=self.n_status_faults, n_packets=self.parser.n_packets)


def open_netft(url: str, *, calibration: Calibration | str | os.PathLike | None = None,
               counts_per_force: float | None = None, counts_per_torque: float | None = None,
               rate_hz: float = 7000.0, records_per_packet: int = 1, timeout_s: float = 0.1,
               bias: bool = False, wrench_convention: str | None = None) -> NetFTClient:
    """``netft://HOST[:PORT]`` as an open, streaming :class:`NetFTClient`; the scheme ``netft``.

    ``calibration`` is a :class:`Calibration` or a saved ``netftapi2.xml``; or give the counts
    (see :func:`~phri.sensors.netft_protocol.calibration_from`). ``bias`` sends a software bias
    before streaming starts (only with nothing touching the tool). ``wrench_convention``: the sign convention
    this sensor reports in (:mod:`phri.contract`; it knows none itself).
    """
    host, port = parse_netft_url(url)
    client = NetFTClient(host, port, rate_hz=rate_hz, records_per_packet=records_per_packet, timeout_s=timeout_s,
                         wrench_convention=wrench_convention,
                         calibration=calibration_from(calibration, counts_per_force=counts_per_force,
                                                      counts_per_torque=counts_per_torque))
    client.open()
    if bias:
        client.bias()
    client.start()
    return client


register_scheme("netft", open_netft, form="netft://HOST[:PORT]")
