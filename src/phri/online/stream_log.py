"""Logs written while the stream runs: chunked HDF5, flushed at least every second, readable after a crash.

:class:`AppendLog` is the mechanism: resizable chunked datasets (Fletcher32 checksums), appended to from
memory and flushed to disk every ``flush_s`` (0.5 s by default) in HDF5's single-writer mode (SWMR),
so that the file on disk is valid at every moment. Ctrl-C (``KeyboardInterrupt``) or any exception
closes it cleanly with everything appended so far; ``kill -9`` or a power cut keeps everything up to
the last flush (at most ``flush_s`` is lost), and the file still opens. A clean :meth:`AppendLog.close`
marks it ``complete`` and adds the run's summary.

The file appears at its path at once, with no rows yet, so an existing file is refused (or, with
``overwrite``, replaced) before the stream starts. Two layouts use it:

* :class:`StreamLog` (``format = "phri.online.stream_log"``), what ``phri grinding stream --log`` writes:
  ``/stream`` (``time_s``, ``wrench`` ``(n, n_channels)``, ``sequence``, ``status``, ``receive_time_s``) and
  ``/decisions`` (``time_s``, ``index``, ``sequence``, ``label``, ``probabilities`` ``(n, n_classes)``,
  ``fault``, ``stop``, ``reason``, ``latency_s``, ``true_label``); read it with :func:`read_stream_log`;
* :class:`RecordingLog` (``format = "phri.recording"``), what ``phri netft-read --log FILE.h5`` writes: a
  recording any phri command reads (:func:`phri.io.read_recording`), the blocks' channels plus ``status``.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Self

import numpy as np

from phri._atomic import atomic_path, check_target
from phri.errors import PhriInputError
from phri.recording import UNLABELLED

__all__ = ["LOG_FORMAT", "AppendLog", "RecordingLog", "StreamLog", "read_stream_log"]

LOG_FORMAT = "phri.online.stream_log"
_CHUNK_ROWS = 4096


class AppendLog:
    """Append-only HDF5 tables, flushed to disk every ``flush_s`` seconds and valid after a crash.

    Parameters
    ----------
    path : the file; an existing one is refused unless ``overwrite``
    columns : ``{"group/name": (dtype, trailing shape)}``, e.g. ``{"stream/wrench": ("f8", (6,))}``
    attrs : file attributes (JSON-encoded when not a str or number)
    flush_s : longest time between flushes, s

    Examples
    --------
    >>> import tempfile, pathlib, h5py
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "t.h5"
    >>> with AppendLog(path, {"x": ("f8", (2,))}, attrs={"format": "demo"}) as log:
    ...     log.append({"x": np.ones((3, 2))})
    ...     log.append({"x": np.zeros((1, 2))})
    >>> with h5py.File(path, "r") as f:
    ...     f["x"].shape, bool(f.attrs["complete"])
    ((4, 2), True)
    """

    def __init__(self, path: str | os.PathLike, columns: Mapping[str, tuple[str, tuple[int, ...]]], *,
                 attrs: Mapping[str, Any] | None = None, overwrite: bool = False, flush_s: float = 0.5):
        import h5py

        if not (isinstance(flush_s, (int, float)) and 0 < flush_s <= 1.0):
            raise PhriInputError("flush_s", flush_s, "a time in (0, 1] s (a log is flushed at least every second)")
        self.path = check_target(path, overwrite=overwrite, field="log")
        self.columns = {name: (np.dtype(dtype), tuple(shape)) for name, (dtype, shape) in columns.items()}
        self.flush_s = float(flush_s)
        with atomic_path(self.path, overwrite=overwrite) as tmp, h5py.File(tmp, "w", libver="latest") as f:
            for key, value in {**(attrs or {}), "complete": False}.items():
                f.attrs[key] = value if isinstance(value, (str, int, float, bool, np.bool_)) else json.dumps(value, default=str)
            for name, (dtype, shape) in self.columns.items():
                rows = max(1, _CHUNK_ROWS // max(1, int(np.prod(shape))))
                f.create_dataset(name, shape=(0, *shape), maxshape=(None, *shape), dtype=dtype,
                                 chunks=(rows, *shape), fletcher32=True)
        self._file = h5py.File(self.path, "r+", libver="latest")
        self._file.swmr_mode = True  # from here on the file on disk is valid at every flush
        self._datasets = {name: self._file[name] for name in self.columns}
        self._pending: dict[str, list[np.ndarray]] = {name: [] for name in self.columns}
        self._last_flush = time.monotonic()
        self.n_rows = dict.fromkeys(self.columns, 0)
        self.closed = False

    def append(self, rows: Mapping[str, np.ndarray]) -> None:
        """Queue rows of some columns; they reach the disk at the next flush (at most ``flush_s`` later)."""
        for name, values in rows.items():
            dtype, shape = self.columns[name]
            values = np.asarray(values, dtype=dtype)
            if values.shape[1:] != shape:
                raise PhriInputError(name, f"rows of shape {values.shape[1:]}", f"rows of shape {shape}")
            if values.shape[0]:
                self._pending[name].append(values)
        if time.monotonic() - self._last_flush >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        """Write every queued row and flush the file (valid on disk from here on)."""
        for name, parts in self._pending.items():
            if parts:
                values = np.concatenate(parts)
                ds, n = self._datasets[name], self.n_rows[name]
                ds.resize(n + values.shape[0], axis=0)
                ds[n:] = values
                self.n_rows[name] = n + values.shape[0]
                parts.clear()
        self._file.flush()
        self._last_flush = time.monotonic()

    def close(self, attrs: Mapping[str, Any] | None = None, *, complete: bool = True) -> Path:
        """Flush, close, and (re-opened outside SWMR, which adds no attributes) set ``complete`` and ``attrs``."""
        import h5py

        if self.closed:
            return self.path
        try:
            self.flush()
        finally:
            self._file.close()
            self.closed = True
        with h5py.File(self.path, "r+") as f:
            for key, value in (attrs or {}).items():
                f.attrs[key] = value if isinstance(value, (str, int, float, bool, np.bool_)) else json.dumps(value, default=str)
            f.attrs["complete"] = bool(complete)
        return self.path

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # Ctrl-C or an error: keep everything appended so far, marked as not complete
        self.close(complete=exc_type is None)


class StreamLog:
    """The log of one online run: raw stream and decisions, appended block by block (see the module docstring).

    ``metadata`` (model, source, hop, fault config, ...) is written at the start; :meth:`close` adds the
    run's summary to it.
    """

    def __init__(self, path: str | os.PathLike, *, channels: Sequence[str], label_names: Sequence[str],
                 n_classes: int, metadata: Mapping[str, Any] | None = None, overwrite: bool = False,
                 flush_s: float = 0.5):
        n_ch, self.n_classes = len(channels), int(n_classes)
        self.metadata = dict(metadata or {})
        self.log = AppendLog(path, {
            "stream/time_s": ("f8", ()), "stream/wrench": ("f8", (n_ch,)), "stream/sequence": ("i8", ()),
            "stream/status": ("u4", ()), "stream/receive_time_s": ("f8", ()),
            "decisions/time_s": ("f8", ()), "decisions/index": ("i8", ()), "decisions/sequence": ("i8", ()),
            "decisions/label": ("i8", ()), "decisions/probabilities": ("f8", (self.n_classes,)),
            "decisions/fault": ("?", ()), "decisions/stop": ("?", ()), "decisions/reason": ("S16", ()),
            "decisions/latency_s": ("f8", ()), "decisions/true_label": ("i8", ())},
            attrs={"format": LOG_FORMAT, "format_version": 2, "metadata": self.metadata,
                   "label_names": list(label_names), "channels": list(channels)},
            overwrite=overwrite, flush_s=flush_s)
        self.path = self.log.path

    def append(self, block=None, decisions: Sequence = (), true_labels: Sequence[int] = ()) -> None:
        """One block of the stream (a :class:`~phri.sensors.base.SampleBlock`) and/or the decisions it gave."""
        rows: dict[str, np.ndarray] = {}
        if block is not None and block.n_samples:
            rows.update({"stream/time_s": block.time_s, "stream/wrench": block.samples, "stream/sequence": block.sequence,
                         "stream/status": block.status,
                         "stream/receive_time_s": np.full(block.n_samples, block.receive_time_s)})
        if decisions:
            probs = np.full((len(decisions), self.n_classes), np.nan)
            for i, d in enumerate(decisions):
                if d.probabilities is not None:
                    probs[i] = d.probabilities
            rows.update({
                "decisions/time_s": [d.time_s for d in decisions], "decisions/index": [d.index for d in decisions],
                "decisions/sequence": [d.sequence for d in decisions], "decisions/label": [d.label for d in decisions],
                "decisions/probabilities": probs, "decisions/fault": [d.fault for d in decisions],
                "decisions/stop": [d.stop for d in decisions],
                "decisions/reason": [(d.reason.value if d.reason is not None else "") for d in decisions],
                "decisions/latency_s": [d.latency_s for d in decisions],
                "decisions/true_label": list(true_labels) if len(true_labels) else [-1] * len(decisions)})
        self.log.append(rows)

    def close(self, summary: Mapping[str, Any] | None = None, *, complete: bool = True) -> Path:
        return self.log.close({"metadata": {**self.metadata, "summary": dict(summary or {})}}, complete=complete)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(complete=exc_type is None)  # a no-op after close(); on Ctrl-C or an error: kept, not complete


class RecordingLog:
    """A stream logged as a phri recording (``/samples`` = the blocks' channels + ``status``), block by block.

    Time starts at 0 at the first sample; a sample whose time is not after every earlier one (out of
    order) is left out, since a recording's time must increase (``metadata["n_out_of_order_dropped"]``).
    With ``label_names`` the blocks' ``labels`` (indices into them; -1 unlabelled, also for a block without
    labels) are kept as the recording's labels: a recorded replay can be trained and evaluated on.

    >>> import tempfile, pathlib
    >>> from phri.io import read_recording
    >>> from phri.sensors import SampleBlock
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "r.h5"
    >>> b = SampleBlock(np.array([1.0, 1.001, 1.0005]), np.ones((3, 6)), np.array([0, 2, 1]), np.zeros(3, np.uint32), 0.0)
    >>> with RecordingLog(path, sample_rate_hz=1000.0, channels=b.channels, units=b.units) as log:
    ...     log.append(b)
    >>> rec = read_recording(path)
    >>> rec.n_samples, rec.channels[-1], rec.time_s.tolist(), rec.metadata["n_out_of_order_dropped"]
    (2, 'status', [0.0, 0.001], 1)
    """

    def __init__(self, path: str | os.PathLike, *, sample_rate_hz: float, channels: Sequence[str],
                 units: Sequence[str], metadata: Mapping[str, Any] | None = None, overwrite: bool = False,
                 flush_s: float = 0.5, label_names: Sequence[str] | None = None):
        self.metadata = dict(metadata or {})
        self.labelled = label_names is not None
        columns = {"samples": ("f8", (len(channels) + 1,)), "time_s": ("f8", ()), "episode": ("i8", ())}
        if self.labelled:
            columns["labels"] = ("i8", ())
        self.log = AppendLog(path, columns,
                             attrs={"format": "phri.recording", "format_version": 1, "sample_rate_hz": float(sample_rate_hz),
                                    "channels": [*channels, "status"], "units": [*units, ""],
                                    "label_names": None if label_names is None else [str(n) for n in label_names],
                                    "metadata": self.metadata},
                             overwrite=overwrite, flush_s=flush_s)
        self.path = self.log.path
        self._t0: float | None = None
        self._newest = -np.inf
        self.n_out_of_order = 0

    def append(self, block) -> None:
        t = np.asarray(block.time_s, dtype=np.float64)
        if not t.size:
            return
        if self._t0 is None:
            self._t0 = float(t[0])
        keep = t > np.maximum.accumulate(np.concatenate([[self._newest], t]))[:-1]
        self._newest = max(self._newest, float(t.max()))
        self.n_out_of_order += int((~keep).sum())
        samples = np.column_stack([block.samples, np.asarray(block.status, np.float64)])[keep]
        rows = {"samples": samples, "time_s": t[keep] - self._t0, "episode": np.zeros(int(keep.sum()), np.int64)}
        if self.labelled:
            labels = block.labels if getattr(block, "labels", None) is not None else np.full(t.size, UNLABELLED)
            rows["labels"] = np.asarray(labels, np.int64)[keep]
        self.log.append(rows)

    def close(self, metadata: Mapping[str, Any] | None = None, *, complete: bool = True) -> Path:
        meta = {**self.metadata, **(metadata or {}), "n_out_of_order_dropped": self.n_out_of_order}
        return self.log.close({"metadata": meta}, complete=complete)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(complete=exc_type is None)  # a no-op after close(); on Ctrl-C or an error: kept, not complete


def read_stream_log(path: str | os.PathLike) -> dict:
    """A stream log as ``{"stream": {...}, "decisions": {...}, "metadata", "label_names", "complete"}``.

    Reads a log whose writer was interrupted or killed too (``complete`` is then False).
    """
    import h5py

    p = Path(path)
    try:
        f = h5py.File(p, "r", swmr=True)  # swmr: also a file whose writer was killed mid-run
    except (OSError, FileNotFoundError) as exc:
        raise PhriInputError("path", str(p), f"a readable stream log ({exc})") from None
    with f:
        if f.attrs.get("format") != LOG_FORMAT:
            raise PhriInputError("path", str(p), f"a stream log (format {LOG_FORMAT!r})")
        out = {name: {k: f[name][k][()] for k in f[name]} for name in ("stream", "decisions")}
        out["metadata"] = json.loads(f.attrs["metadata"])
        out["label_names"] = tuple(json.loads(f.attrs["label_names"]))
        out["complete"] = bool(f.attrs.get("complete", True))
    return out
