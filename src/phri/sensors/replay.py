"""Replay of a recording as a sample source (scheme ``replay:FILE``).

:class:`RecordingReplay` hands out a recording's channels (default the wrench) as
:class:`~phri.sensors.base.SampleBlock` s, at real time or as fast as they are
asked for; ``open_source("replay:FILE")`` opens one on an HDF5/CSV file.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator, Sequence

import numpy as np

from phri.contract import declared_convention, wrench_convention_of
from phri.errors import PhriInputError
from phri.recording import WRENCH_CHANNELS, Recording
from phri.sensors.base import SampleBlock, SourceStats, iter_blocks, register_scheme, sensor_range_of

__all__ = ["RecordingReplay", "open_replay"]


def _continuous_time(rec: Recording) -> np.ndarray:
    """The recording's times, shifted so that they keep increasing across episode boundaries."""
    t = rec.time_s
    if t.size < 2:
        return t.copy()
    steps = np.diff(t)
    steps = np.where(steps > 0, steps, 1.0 / rec.sample_rate_hz)
    return np.concatenate([[t[0]], t[0] + np.cumsum(steps)])


def _labels_by_name(rec: Recording, label_names: Sequence[str] | None) -> np.ndarray | None:
    """The recording's labels as indices into ``label_names`` (matched by name; -1 stays unlabelled)."""
    if rec.labels is None or label_names is None:
        return rec.labels
    names = [str(n) for n in label_names]
    used = sorted({int(k) for k in np.unique(rec.labels) if k >= 0})
    if unknown := [rec.label_names[k] for k in used if rec.label_names[k] not in names]:
        raise PhriInputError("recording.label_names", unknown, f"states the model knows: {names}")
    lookup = np.array([names.index(n) if n in names else -1 for n in rec.label_names] + [-1], dtype=np.int64)
    return lookup[rec.labels]           # label -1 (unlabelled) picks the appended -1


class RecordingReplay:
    """Replay a recording's channels (default the wrench) as sample blocks.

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
    channels : sequence of str, or None
        The recording's channels to replay, in this order (default ``fx_n fy_n fz_n tx_nm ty_nm tz_nm``);
        ``None``: every channel but a ``status`` word (what ``phri record`` writes beside the data).
    label_names : sequence of str, optional
        The class names the blocks' ``labels`` index (a model's ``label_names_``): the recording's
        labels are mapped onto them **by name**, whatever order the recording lists its names in
        (a CSV lists them as they first appear). A state not among them is an error.
        Default: the recording's own label names.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.recording import Recording, WRENCH_CHANNELS
    >>> rec = Recording(np.arange(60.0).reshape(10, 6), 1000.0, WRENCH_CHANNELS)
    >>> replay = RecordingReplay(rec, realtime=False, block_size=4)
    >>> [b.sequence.tolist() for b in iter_blocks(replay)]
    [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    >>> replay.exhausted, replay.stats().n_samples
    (True, 10)
    >>> rec = Recording(np.zeros((3, 6)), 1000.0, WRENCH_CHANNELS, labels=[0, 1, 1], label_names=["cut", "idle"])
    >>> next(iter(RecordingReplay(rec, realtime=False, label_names=["idle", "cut"]))).labels.tolist()
    [1, 0, 0]
    """

    def __init__(self, recording: Recording | str | os.PathLike, *, realtime: bool = True, block_size: int = 7,
                 loop: bool = False, channels: Sequence[str] | None = WRENCH_CHANNELS,
                 label_names: Sequence[str] | None = None, wrench_convention: str | None = None):
        if not isinstance(recording, Recording):
            from phri.io import read_recording
            recording = read_recording(recording)
        channels = tuple(ch for ch in recording.channels if ch != "status") if channels is None else tuple(channels)
        missing = [ch for ch in channels if ch not in recording.channels]
        if missing:
            what = "the wrench channels" if channels == WRENCH_CHANNELS else "the channels"
            raise PhriInputError("recording.channels", list(recording.channels), f"{what} {list(channels)} (missing {missing})")
        if isinstance(block_size, bool) or not isinstance(block_size, (int, np.integer)) or block_size < 1:
            raise PhriInputError("block_size", block_size, "a positive whole number of samples")
        if recording.n_samples == 0:
            raise PhriInputError("recording", recording, "a recording with at least one sample")
        self.recording = recording
        self._convention = declared_convention(wrench_convention_of(recording), wrench_convention, where="recording")
        self._labels = _labels_by_name(recording, label_names)
        self.realtime = bool(realtime)
        self.block_size = int(block_size)
        self.loop = bool(loop)
        self.sample_rate_hz = recording.sample_rate_hz
        self.channels = channels
        selected = recording.select(channels)
        self._samples = selected.samples
        self._units = selected.units
        self._time = _continuous_time(recording)
        # one sample period after the last sample, so that a loop continues on the same grid
        self._period_s = float(self._time[-1] - self._time[0]) + 1.0 / recording.sample_rate_hz
        self._next = 0  # index of the next sample, counting across loops
        self._n_delivered = 0
        self._t0_host: float | None = None

    @property
    def exhausted(self) -> bool:
        return not self.loop and self._next >= self.recording.n_samples

    @property
    def wrench_convention(self) -> str | None:
        """The convention the recording declares (:func:`phri.contract.wrench_convention_of`), else the one given
        for it (``wrench_convention=``), or ``None``."""
        return self._convention

    @property
    def sensor_range(self) -> dict[str, float] | None:
        """The recording's sensor range per channel (:func:`~phri.sensors.base.sensor_range_of`), or ``None``."""
        return sensor_range_of(self.recording.metadata)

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
        self._n_delivered += stop - start
        labels = None if self._labels is None else self._labels[idx]
        return SampleBlock(time_s=time_s, samples=self._samples[idx], sequence=np.arange(start, stop, dtype=np.int64),
                           status=np.zeros(stop - start, dtype=np.uint32), receive_time_s=time.perf_counter(),
                           labels=labels, channels=self.channels, units=self._units)

    def stats(self) -> SourceStats:
        """Samples handed out so far (a replay loses nothing)."""
        return SourceStats(n_samples=self._n_delivered)

    def close(self) -> None:
        self._next = self.recording.n_samples
        self.loop = False

    def __iter__(self) -> Iterator[SampleBlock]:
        return iter_blocks(self, idle_stop_s=None)

    def __enter__(self) -> RecordingReplay:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_replay(url: str, *, realtime: bool = True, block_size: int = 7, loop: bool = False,
                channels: Sequence[str] | None = WRENCH_CHANNELS, label_names: Sequence[str] | None = None,
                wrench_convention: str | None = None) -> RecordingReplay:
    """``replay:FILE`` (an HDF5/CSV recording) as a :class:`RecordingReplay`; the scheme ``replay``."""
    return RecordingReplay(url.split(":", 1)[1], realtime=realtime, block_size=block_size, loop=loop, channels=channels,
                           label_names=label_names, wrench_convention=wrench_convention)


register_scheme("replay", open_replay, form="replay:FILE")
