"""Sample sources: the block interface shared by a live sensor and a recording replay.

A sample source hands out :class:`SampleBlock` s, a few consecutive wrench
samples each, in the order they were measured. :class:`RecordingReplay` replays a
recording (from memory or an HDF5/CSV file) at real time or as fast as possible;
:class:`phri.io.netft_client.NetFTClient` reads an ATI Net F/T. The online
classifier and the fault monitor take either.

``open_source("netft://HOST[:PORT]")`` / ``open_source("replay:FILE")`` open one
from a command-line string.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Iterator
from typing import Protocol, runtime_checkable

import numpy as np

from phri.errors import PhriInputError
from phri.recording import WRENCH_CHANNELS, Recording

__all__ = ["SampleBlock", "SampleSource", "RecordingReplay", "open_source", "iter_blocks"]


@dataclasses.dataclass(frozen=True, eq=False)
class SampleBlock:
    """Consecutive wrench samples from a source.

    Attributes
    ----------
    time_s : float64, shape (n,)
        Sample times on the source's clock, seconds (sensor: from the sequence number and the rate).
    wrench : float64, shape (n, 6)
        ``fx_n fy_n fz_n tx_nm ty_nm tz_nm`` (the recording shape convention, ``(n_samples, n_channels)``).
    sequence : int64, shape (n,)
        Sample counter; consecutive samples differ by exactly 1, a larger step means samples were lost.
    status : uint32, shape (n,)
        Sensor status word per sample, 0 when healthy.
    receive_time_s : float
        Host clock (``time.perf_counter``) when the block's first datagram was read (the
        client then drains what else is queued, which may have arrived a little later).
    labels : int64, shape (n,), optional
        Ground-truth label per sample (replays of labelled recordings only).

    Examples
    --------
    >>> import numpy as np
    >>> b = SampleBlock(time_s=np.array([0.0, 0.001]), wrench=np.zeros((2, 6)), sequence=np.array([0, 1]),
    ...                 status=np.zeros(2, np.uint32), receive_time_s=0.0)
    >>> b.n_samples
    2
    """

    time_s: np.ndarray
    wrench: np.ndarray
    sequence: np.ndarray
    status: np.ndarray
    receive_time_s: float
    labels: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return self.wrench.shape[0]


@runtime_checkable
class SampleSource(Protocol):
    """What the online classifier reads from: a sensor client or a replay."""

    sample_rate_hz: float

    def read_block(self, timeout_s: float | None = None) -> SampleBlock | None:
        """The next block, or ``None`` if nothing arrived within ``timeout_s``."""

    @property
    def exhausted(self) -> bool:
        """True once the source will produce no more samples."""

    def close(self) -> None:
        """Release the source (socket, file)."""


def iter_blocks(source: SampleSource, *, timeout_s: float = 0.1, idle_stop_s: float | None = 1.0) -> Iterator[SampleBlock]:
    """Blocks of ``source`` until it is exhausted or nothing arrived for ``idle_stop_s`` seconds."""
    idle_since = time.perf_counter()
    while not source.exhausted:
        block = source.read_block(timeout_s)
        now = time.perf_counter()
        if block is None:
            if idle_stop_s is not None and now - idle_since > idle_stop_s:
                return
            continue
        idle_since = now
        yield block


def _continuous_time(rec: Recording) -> np.ndarray:
    """The recording's times, shifted so that they keep increasing across episode boundaries."""
    t = rec.time_s
    if t.size < 2:
        return t.copy()
    steps = np.diff(t)
    steps = np.where(steps > 0, steps, 1.0 / rec.sample_rate_hz)
    return np.concatenate([[t[0]], t[0] + np.cumsum(steps)])


class RecordingReplay:
    """Replay a recording's wrench channels as sample blocks.

    Parameters
    ----------
    recording : Recording or path of an HDF5/CSV recording (read with :func:`phri.io.read_recording`)
    realtime : bool
        True: a block is handed out only once its newest sample's time has come (host clock);
        False: as fast as the reader asks.
    block_size : int
        Samples per block (7 = 1 ms at 7 kHz).
    loop : bool
        Start over at the end, times and sequence numbers continuing.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.recording import Recording, WRENCH_CHANNELS
    >>> rec = Recording(np.arange(60.0).reshape(10, 6), 1000.0, WRENCH_CHANNELS)
    >>> replay = RecordingReplay(rec, realtime=False, block_size=4)
    >>> [b.sequence.tolist() for b in iter_blocks(replay)]
    [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    >>> replay.exhausted
    True
    """

    def __init__(self, recording: Recording | str | os.PathLike, *, realtime: bool = True, block_size: int = 7,
                 loop: bool = False):
        if not isinstance(recording, Recording):
            from phri.io import read_recording
            recording = read_recording(recording)
        missing = [ch for ch in WRENCH_CHANNELS if ch not in recording.channels]
        if missing:
            raise PhriInputError("recording.channels", list(recording.channels), f"the wrench channels {list(WRENCH_CHANNELS)} (missing {missing})")
        if isinstance(block_size, bool) or not isinstance(block_size, (int, np.integer)) or block_size < 1:
            raise PhriInputError("block_size", block_size, "a positive whole number of samples")
        if recording.n_samples == 0:
            raise PhriInputError("recording", recording, "a recording with at least one sample")
        self.recording = recording
        self.realtime = bool(realtime)
        self.block_size = int(block_size)
        self.loop = bool(loop)
        self.sample_rate_hz = recording.sample_rate_hz
        self._wrench = recording.select(WRENCH_CHANNELS).samples
        self._time = _continuous_time(recording)
        # one sample period after the last sample, so that a loop continues on the same grid
        self._period_s = float(self._time[-1] - self._time[0]) + 1.0 / recording.sample_rate_hz
        self._next = 0  # index of the next sample, counting across loops
        self._t0_host: float | None = None

    @property
    def exhausted(self) -> bool:
        return not self.loop and self._next >= self.recording.n_samples

    def read_block(self, timeout_s: float | None = None) -> SampleBlock | None:
        if self.exhausted:
            return None
        n_rec = self.recording.n_samples
        start = self._next
        stop = start + self.block_size if self.loop else min(start + self.block_size, n_rec)
        if self.loop:
            stop = min(stop, (start // n_rec + 1) * n_rec)  # a block never spans the wrap-around
        lap, i0 = divmod(start, n_rec)
        idx = np.arange(i0, i0 + (stop - start))
        time_s = self._time[idx] + lap * self._period_s
        if self.realtime:
            now = time.perf_counter()
            if self._t0_host is None:
                self._t0_host = now - (time_s[0] - self._time[0])
            due = self._t0_host + (time_s[-1] - self._time[0])
            wait = due - now
            if wait > 0:
                if timeout_s is not None and wait > timeout_s:
                    time.sleep(timeout_s)
                    return None
                time.sleep(wait)
        self._next = stop
        labels = None if self.recording.labels is None else self.recording.labels[idx]
        return SampleBlock(time_s=time_s, wrench=self._wrench[idx], sequence=np.arange(start, stop, dtype=np.int64),
                           status=np.zeros(stop - start, dtype=np.uint32), receive_time_s=time.perf_counter(),
                           labels=labels)

    def close(self) -> None:
        self._next = self.recording.n_samples
        self.loop = False

    def __iter__(self) -> Iterator[SampleBlock]:
        return iter_blocks(self, idle_stop_s=None)

    def __enter__(self) -> RecordingReplay:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_source(spec: str, **kwargs) -> SampleSource:
    """Open ``netft://HOST[:PORT]`` (a :class:`~phri.io.netft_client.NetFTClient`) or ``replay:FILE``.

    Keyword arguments go to the source's constructor.

    >>> open_source("serial:/dev/ttyUSB0")
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: source: got 'serial:/dev/ttyUSB0', expected netft://HOST[:PORT] or replay:FILE
    """
    if spec.startswith("replay:"):
        return RecordingReplay(spec[len("replay:"):], **kwargs)
    if spec.startswith("netft://"):
        from phri.io.netft_client import NetFTClient, parse_netft_url
        host, port = parse_netft_url(spec)
        client = NetFTClient(host, port, **kwargs)
        client.open()
        client.start()
        return client
    raise PhriInputError("source", spec, "netft://HOST[:PORT] or replay:FILE")
