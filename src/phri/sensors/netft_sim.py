"""A simulated ATI Net F/T: serves a recording's wrench over RDT (UDP), at real time.

The simulator answers the same requests as the sensor (start real-time or
buffered streaming, with a sample count or until stopped; stop; software bias)
and streams the recording's ``fx_n fy_n fz_n tx_nm ty_nm tz_nm`` as int32 counts
(``Calibration.to_counts``) to whoever sent the start request. Sample ``n`` of a
stream is sent when the host clock reaches ``start + n / rate_hz``; with
``rate_hz=0`` it sends as fast as it can (the receiver then drops what its
socket buffer cannot hold).

:class:`FaultInjection` makes it misbehave on purpose, by stream sample number
(0 = the first sample it ever sends): dropped datagrams, status fault words,
saturated counts, truncated (malformed) datagrams.
"""

from __future__ import annotations

import dataclasses
import math
import select
import socket
import threading
import time
from collections.abc import Callable, Mapping

import numpy as np

from phri.errors import PhriInputError
from phri.sensors.netft_protocol import RECORD_DTYPE, RECORD_SIZE, Calibration, RDTCommand, parse_request
from phri.recording import WRENCH_CHANNELS, Recording

__all__ = ["NetFTSimulator", "FaultInjection"]


@dataclasses.dataclass(frozen=True)
class FaultInjection:
    """Faults a :class:`NetFTSimulator` injects, by stream sample number.

    Parameters
    ----------
    drop_samples : the datagrams holding these samples are not sent (their sequence numbers are used up)
    drop_probability : each datagram is also dropped with this probability (seeded by ``seed``)
    status_words : ``{sample: status word}`` sent with those samples
    saturate_samples : these samples' six counts become ``saturation_counts``
    malformed_samples : the datagrams holding these samples are sent cut to 35 bytes

    Examples
    --------
    >>> FaultInjection(drop_samples=[3, 4], status_words={10: 0x80000000}).drop_samples
    frozenset({3, 4})
    """

    drop_samples: frozenset[int] = frozenset()
    drop_probability: float = 0.0
    status_words: Mapping[int, int] = dataclasses.field(default_factory=dict)
    saturate_samples: frozenset[int] = frozenset()
    saturation_counts: int = 2**31 - 1
    malformed_samples: frozenset[int] = frozenset()
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop_samples", "saturate_samples", "malformed_samples"):
            object.__setattr__(self, name, frozenset(int(i) for i in getattr(self, name)))
        object.__setattr__(self, "status_words", {int(k): int(v) for k, v in dict(self.status_words).items()})
        if not 0.0 <= self.drop_probability <= 1.0:
            raise PhriInputError("drop_probability", self.drop_probability, "a probability in [0, 1]")
        if any(not 0 <= v <= 0xFFFFFFFF for v in self.status_words.values()):
            raise PhriInputError("status_words", self.status_words, "status words in 0..2**32-1")


class NetFTSimulator:
    """Serve ``recording`` as a Net F/T on ``host:port`` (``port=0``: an ephemeral port, see ``address``).

    Parameters
    ----------
    recording : Recording with the six wrench channels
    host, port : where to listen; 127.0.0.1 by default
    rate_hz : output rate; ``None`` = the recording's own rate, 0 = as fast as possible
    loop : start over at the end of the recording (otherwise the stream ends there)
    calibration : counts per force/torque used to encode the wrench
    buffered_records_per_packet : records per datagram in buffered mode (the sensor's RDT buffer size)
    faults : :class:`FaultInjection`
    on_stream_start : called as ``f(host_time_s, first_sample, first_rdt_sequence)`` when streaming starts

    Examples
    --------
    >>> import numpy as np, socket
    >>> from phri.recording import Recording, WRENCH_CHANNELS
    >>> from phri.sensors.netft_protocol import encode_request, RDTCommand, RDTParser
    >>> rec = Recording(np.ones((5, 6)), 1000.0, WRENCH_CHANNELS)
    >>> with NetFTSimulator(rec, rate_hz=0) as sim:
    ...     s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.settimeout(2.0)
    ...     s.sendto(encode_request(RDTCommand.START_REALTIME, 2), sim.address)
    ...     records = [RDTParser().parse(s.recv(64)) for _ in range(2)]; s.close()
    8
    >>> [int(r.rdt_sequence[0]) for r in records], records[0].counts[0].tolist()
    ([1, 2], [1000000, 1000000, 1000000, 1000000, 1000000, 1000000])
    """

    def __init__(self, recording: Recording, *, host: str = "127.0.0.1", port: int = 0, rate_hz: float | None = None,
                 loop: bool = False, calibration: Calibration | None = None, buffered_records_per_packet: int = 10,
                 faults: FaultInjection | None = None,
                 on_stream_start: Callable[[float, int, int], None] | None = None):
        missing = [ch for ch in WRENCH_CHANNELS if ch not in recording.channels]
        if missing:
            raise PhriInputError("recording.channels", list(recording.channels), f"the wrench channels {list(WRENCH_CHANNELS)} (missing {missing})")
        if recording.n_samples == 0:
            raise PhriInputError("recording", recording, "a recording with at least one sample")
        rate = recording.sample_rate_hz if rate_hz is None else rate_hz
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate < 0:
            raise PhriInputError("rate_hz", rate_hz, "a rate in hertz >= 0 (0 = as fast as possible) or None")
        if not 1 <= buffered_records_per_packet <= 40:
            raise PhriInputError("buffered_records_per_packet", buffered_records_per_packet, "a whole number in 1..40")
        self.calibration = calibration or Calibration()
        self.rate_hz = float(rate)
        self.loop = bool(loop)
        self.buffered_records_per_packet = int(buffered_records_per_packet)
        self.faults = faults or FaultInjection()
        self.on_stream_start = on_stream_start
        self._counts = self.calibration.to_counts(recording.select(WRENCH_CHANNELS).samples).astype(np.int64)  # (n, 6)
        self._rng = np.random.default_rng(self.faults.seed)
        self._sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, port))
        self._sock.setblocking(False)
        self._thread: threading.Thread | None = None
        self._stop_event = threading.Event()
        # stream state
        self._streaming = False
        self._peer = None
        self._remaining: int | None = None
        self._records_per_packet = 1
        self._t0 = 0.0
        self._sent_in_stream = 0
        self._position = 0  # next recording row (counts across loops)
        self._bias = np.zeros(6, dtype=np.int64)
        self.finished = False
        # counters
        self.n_samples = 0  # stream samples produced (including dropped ones)
        self.rdt_sequence = 0  # of the last datagram produced
        self.n_packets_sent = 0
        self.n_packets_dropped = 0
        self.n_requests = 0
        self.n_malformed_requests = 0

    @property
    def address(self) -> tuple[str, int]:
        return self._sock.getsockname()[:2]

    @property
    def streaming(self) -> bool:
        """True while a stream is running (after a start request, until it ends or is stopped)."""
        return self._streaming

    # -- lifecycle ----------------------------------------------------------------------
    def start(self) -> NetFTSimulator:
        """Serve in a background thread."""
        if self._thread is None:
            self._thread = threading.Thread(target=self.serve_forever, name="netft-sim", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        self._stop_event.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._sock.close()

    def __enter__(self) -> NetFTSimulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def serve_forever(self, duration_s: float | None = None) -> None:
        """Answer requests and stream, until :meth:`close` (or ``duration_s`` seconds)."""
        t_end = None if duration_s is None else time.perf_counter() + duration_s
        sock = self._sock
        while not self._stop_event.is_set():
            now = time.perf_counter()
            if t_end is not None and now >= t_end:
                return
            if self._streaming and self.rate_hz > 0:
                next_due = self._t0 + (self._sent_in_stream + self._records_per_packet - 1) / self.rate_hz
                wait = min(max(next_due - now, 0.0), 0.05)
            else:
                wait = 0.0 if self._streaming else 0.05
            ready, _, _ = select.select([sock], [], [], wait)
            if ready:
                self._handle_requests()
            if self._streaming:
                self._send_due()

    # -- requests -----------------------------------------------------------------------
    def _handle_requests(self) -> None:
        while True:
            try:
                data, peer = self._sock.recvfrom(64)
            except (BlockingIOError, ConnectionRefusedError):
                return
            except OSError:
                return
            self.n_requests += 1
            request = parse_request(data)
            if request is None:
                self.n_malformed_requests += 1
                continue
            if request.command in (RDTCommand.START_REALTIME, RDTCommand.START_BUFFERED):
                self._records_per_packet = 1 if request.command == RDTCommand.START_REALTIME else self.buffered_records_per_packet
                self._peer = peer
                self._remaining = request.sample_count or None
                self._streaming = not self.finished
                self._t0 = time.perf_counter()
                self._sent_in_stream = 0
                if self.on_stream_start is not None:
                    self.on_stream_start(self._t0, self.n_samples, self.rdt_sequence + 1)
            elif request.command == RDTCommand.STOP:
                self._streaming = False
            elif request.command == RDTCommand.SET_SOFTWARE_BIAS:
                row = max(self._position - 1, 0) % self._counts.shape[0]
                self._bias = self._counts[row].copy()
            # START_MULTI_UNIT and RESET_THRESHOLD_LATCH are accepted and have no effect here

    # -- streaming ----------------------------------------------------------------------
    def _send_due(self) -> None:
        rpp = self._records_per_packet
        if self.rate_hz > 0:
            due = math.floor((time.perf_counter() - self._t0) * self.rate_hz) + 1 - self._sent_in_stream
            n_packets = min(due // rpp, 256)
        else:
            n_packets = 64
        if self._remaining is not None:
            n_packets = min(n_packets, math.ceil(self._remaining / rpp))
        if not self.loop:
            n_packets = min(n_packets, math.ceil((self._counts.shape[0] - self._position) / rpp))
        if n_packets <= 0:
            if not self.loop and self._position >= self._counts.shape[0]:
                self._streaming, self.finished = False, True
            return
        n = n_packets * rpp
        if self._remaining is not None:
            n = min(n, self._remaining)
        if not self.loop:
            n = min(n, self._counts.shape[0] - self._position)
        self._emit(n, rpp)
        self._sent_in_stream += n
        self._position += n
        if self._remaining is not None:
            self._remaining -= n
            if self._remaining <= 0:
                self._streaming = False
        if not self.loop and self._position >= self._counts.shape[0]:
            self._streaming, self.finished = False, True

    def _emit(self, n: int, rpp: int) -> None:
        """Build and send ``n`` samples, ``rpp`` per datagram (the last one may be shorter)."""
        rows = np.arange(self._position, self._position + n) % self._counts.shape[0]
        sample = self.n_samples + np.arange(n)  # stream sample numbers
        counts = self._counts[rows] - self._bias  # (n, 6)
        f = self.faults
        if f.saturate_samples:
            counts[np.isin(sample, list(f.saturate_samples))] = f.saturation_counts
        records = np.empty(n, dtype=RECORD_DTYPE)
        records["counts"] = np.clip(counts, -2**31, 2**31 - 1)
        records["ft_sequence"] = sample % 2**32
        status = np.zeros(n, dtype=np.int64)
        for k, word in f.status_words.items():
            if self.n_samples <= k < self.n_samples + n:
                status[k - self.n_samples] = word
        records["status"] = status
        n_packets = math.ceil(n / rpp)
        packet_seq = self.rdt_sequence + 1 + np.arange(n_packets)
        records["rdt_sequence"] = np.repeat(packet_seq, rpp)[:n] % 2**32
        data = records.tobytes()
        step = rpp * RECORD_SIZE
        for j in range(n_packets):
            first = j * rpp
            span = sample[first:first + rpp]
            drop = (f.drop_probability > 0 and self._rng.random() < f.drop_probability) or \
                (bool(f.drop_samples) and any(int(s) in f.drop_samples for s in span))
            if drop:
                self.n_packets_dropped += 1
                continue
            chunk = data[j * step:(j + 1) * step]
            if f.malformed_samples and any(int(s) in f.malformed_samples for s in span):
                chunk = chunk[:RECORD_SIZE - 1]
            try:
                self._sock.sendto(chunk, self._peer)
                self.n_packets_sent += 1
            except (BlockingIOError, ConnectionRefusedError):
                self.n_packets_dropped += 1  # the host could not take it: the same as a loss on the wire
            except OSError:
                self._streaming = False
                return
        self.n_samples += n
        self.rdt_sequence += n_packets
