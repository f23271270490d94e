"""Record any source to a recording: ``phri record SOURCE_URL --seconds S -o out.h5``.

:func:`record_source` opens a source by its URL (any registered scheme: ``replay:``, ``netft://``,
``bag:``, a plug-in; :func:`phri.sensors.open_source`) and writes its samples as a phri recording: the
source's channels plus its ``status`` word, time from 0 at the first sample, and the true labels of a
source that has them (a replay of a labelled recording: its label names and each sample's label, so a
recorded replay can be trained and evaluated on). An ``.h5`` file is written
as the samples come (flushed every 0.5 s; Ctrl-C or a crash keeps it, :class:`RecordingLog`), a ``.csv``
at the end. The metadata say where the data came from (the URL, the options, a Net F/T's calibration)
and the sensor's range where the source knows it (the fault monitor's range when it is replayed).
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Mapping
from contextlib import nullcontext
from pathlib import Path
from typing import Any

from phri._progress import progress as _progress
from phri.contract import CONVENTION_KEY, wrench_convention_of
from phri.errors import PhriInputError
from phri.sensors.base import SampleSource

__all__ = ["RECORD_SUFFIXES", "RecordResult", "record_source"]

#: What ``out`` may be: ``.h5`` / ``.hdf5`` (written as it comes) or ``.csv`` (written at the end).
RECORD_SUFFIXES = (".h5", ".hdf5", ".csv")


@dataclasses.dataclass(frozen=True)
class RecordResult:
    """What :func:`record_source` recorded; ``stats`` are the source's counters (:class:`SourceStats` fields
    and, for a Net F/T, ``n_packets``).

    Examples
    --------
    >>> r = RecordResult(n_samples=700, elapsed_s=0.1, stats={"n_lost_packets": 0}, out=None, interrupted=False,
    ...                  source="replay:x.h5", sample_rate_hz=7000.0)
    >>> r.rows()[:2]
    [('samples', '700'), ('received rate (Hz)', '7000.0')]
    """

    n_samples: int
    elapsed_s: float
    stats: dict
    out: Path | None
    interrupted: bool
    source: str
    sample_rate_hz: float

    def rows(self) -> list[tuple[str, str]]:
        """The figures of the run as (name, value) rows: samples, received rate, the source's counters."""
        rate = self.n_samples / self.elapsed_s if self.elapsed_s > 0 else 0.0
        rows = [("samples", str(self.n_samples)), ("received rate (Hz)", f"{rate:.1f}")]
        names = {"n_packets": "datagrams", "n_lost_packets": "lost datagrams", "n_malformed": "malformed datagrams",
                 "n_out_of_order": "out-of-order datagrams", "n_status_faults": "samples with status faults"}
        rows += [(label, str(self.stats[key])) for key, label in names.items() if key in self.stats]
        return rows


def _stats(source: SampleSource) -> dict:
    stats = source.stats()
    fields = ("n_packets", "n_lost_packets", "n_malformed", "n_out_of_order", "n_status_faults")
    return {k: int(getattr(stats, k)) for k in fields if hasattr(stats, k)}


def _metadata(url: str, source: SampleSource, options: Mapping[str, Any]) -> dict:
    meta: dict[str, Any] = {"source": url, "scheme": url.split(":", 1)[0], "started_unix_s": time.time(),
                            "options": {k: v if isinstance(v, (bool, int, float)) else str(v) for k, v in options.items()}}
    cal = getattr(source, "calibration", None)
    if cal is not None and hasattr(cal, "counts_per_force"):  # a Net F/T: how its counts became newtons
        meta["sensor"] = "ATI Net F/T (RDT)"
        meta["calibration"] = {"counts_per_force": cal.counts_per_force, "counts_per_torque": cal.counts_per_torque,
                               "force_unit": cal.force_unit, "torque_unit": cal.torque_unit}
    sensor_range = getattr(source, "sensor_range", None)
    if sensor_range is not None:
        meta["sensor_range"] = dict(sensor_range)  # the fault monitor's range when this recording is replayed
    convention = wrench_convention_of(source)
    if convention is not None:  # the signs, declared (phri.contract): a model trained on others refuses the file
        meta[CONVENTION_KEY] = convention
    return meta


def _label_names(source: SampleSource) -> tuple[str, ...] | None:
    """The names a source's block ``labels`` index: a replay's recording's (``None``: the source has no labels)."""
    names = getattr(source, "label_names", None)
    recording = getattr(source, "recording", None)
    if names is None and recording is not None and getattr(recording, "labels", None) is not None:
        names = recording.label_names
    return None if names is None else tuple(str(n) for n in names)


def record_source(url: str, *, seconds: float | None = None, out: str | os.PathLike | None = None,
                  overwrite: bool = False, realtime: bool = True, idle_stop_s: float | None = 2.0,
                  source_options: Mapping[str, Any] | None = None,
                  progress: bool = False,
                  stop_when: Callable[[], bool] | None = None) -> RecordResult:
    """Record the source ``url`` for ``seconds`` (default: until it ends or is silent for ``idle_stop_s``).

    ``realtime`` (a replay at its pace; a sensor is always live): ``seconds`` of host time; ``realtime=False``
    (a replay as fast as it reads): ``seconds`` of data. With ``seconds`` given, a live source that goes
    silent is waited for until the time is up. ``out`` (``.h5``/``.hdf5``/``.csv``; ``None``: only count)
    is refused before connecting if it exists, unless ``overwrite``. ``source_options`` go to the scheme
    (``None`` values left out; a replay gets ``realtime`` and every channel). ``progress``: show it on stderr
    (:mod:`phri._progress`, samples against those ``seconds`` hold) once the source is open; ``stop_when()`` true ends the recording (Ctrl-C), kept.

    Raises :class:`~phri.errors.PhriInputError` on a bad ``seconds`` or ``out``, and when nothing arrived.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from phri.io import read_recording, write_recording
    >>> from phri.recording import Recording
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> rec = Recording(np.arange(300.0).reshape(100, 3), 100.0, ("a_n", "b_n", "c_n"))
    >>> _ = write_recording(rec, folder / "in.h5")
    >>> r = record_source(f"replay:{folder / 'in.h5'}", seconds=0.5, out=folder / "out.h5", realtime=False)
    >>> got = read_recording(folder / "out.h5")
    >>> r.n_samples, got.channels, got.samples[-1].tolist()
    (50, ('a_n', 'b_n', 'c_n', 'status'), [147.0, 148.0, 149.0, 0.0])
    """
    from phri.online.stream_log import RecordingLog
    from phri.sensors import iter_blocks, open_source, record_blocks

    if seconds is not None and not (seconds > 0 and seconds < float("inf")):
        raise PhriInputError("--seconds", seconds, "a positive number of seconds")
    path = None if out is None else Path(out)
    if path is not None:
        from phri._atomic import check_target

        if path.suffix.lower() not in RECORD_SUFFIXES:
            raise PhriInputError("--out", str(path), f"a file ending in {' or '.join(RECORD_SUFFIXES)}")
        check_target(path, overwrite=overwrite, field="--out")  # before connecting
    options = {k: v for k, v in (source_options or {}).items() if v is not None}
    source = open_source(url, realtime=realtime, channels=None, **options)
    try:
        rate = float(source.sample_rate_hz)
        meta = _metadata(url, source, options)
        label_names = _label_names(source)
        incremental = path is not None and path.suffix.lower() != ".csv"
        blocks: list = []
        n = 0
        target = None if seconds is None or realtime else round(seconds * rate)   # samples of data
        limits = {"duration_s": seconds if realtime else None, "n_samples": target,
                  "idle_stop_s": None if seconds is not None and realtime else idle_stop_s}
        writer = None
        interrupted = False
        t0 = time.perf_counter()
        total = round(seconds * rate) if seconds else getattr(getattr(source, "recording", None), "n_samples", 0)
        shown = _progress(f"recording {url}", total) if progress else nullcontext(None)
        try:
            with shown as advance:
                for block in iter_blocks(source, **limits):
                    if target is not None and n + block.n_samples > target:   # the data's seconds, exactly
                        block = dataclasses.replace(block, **{f: getattr(block, f)[:target - n] for f in
                                                              ("time_s", "samples", "sequence", "status")},
                                                    labels=None if block.labels is None else block.labels[:target - n])
                    if incremental:
                        if writer is None:
                            writer = RecordingLog(path, sample_rate_hz=rate, channels=block.channels, units=block.units,
                                                  metadata=meta, overwrite=overwrite, label_names=label_names)
                        writer.append(block)
                    else:
                        blocks.append(block)
                    n += block.n_samples
                    if advance is not None:
                        advance(block.n_samples, info=f"{n} samples, {_stats(source).get('n_lost_packets', 0)} lost")
                    if stop_when is not None and stop_when():
                        interrupted = True
                        break
        except KeyboardInterrupt:
            interrupted = True
        finally:
            stats = _stats(source)
            if writer is not None:
                writer.close(stats, complete=True)
        elapsed = time.perf_counter() - t0
    finally:
        source.close()
    if n == 0:
        raise PhriInputError("source", url, f"a source that streams (nothing arrived in {elapsed:.1f} s)")
    if path is not None and not incremental:
        from phri.io import write_recording

        write_recording(record_blocks(blocks, rate, metadata={**meta, **stats}, label_names=label_names), path,
                        overwrite=overwrite)
    return RecordResult(n_samples=n, elapsed_s=elapsed, stats=stats, out=path, interrupted=interrupted, source=url,
                        sample_rate_hz=rate)
