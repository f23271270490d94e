"""Run an online classifier on a live source: the loop, its statistics and its log.

:func:`run_stream` reads a :class:`~phri.sensors.base.SampleSource` (a Net F/T client
or a replay) block by block into an :class:`~phri.online.OnlineClassifier` until
the source ends, ``seconds`` pass, or nothing arrives for ``idle_stop_s``; while
the source is silent it polls ``predict(now_s)``, so a dead sensor turns into a
stale fault. It returns a :class:`StreamRun` with the decisions and the numbers the
CLI shows: input rate, decision latency, lag behind the sample clock, lost
packets, fault counts. With ``keep_stream`` the raw blocks are kept for
:func:`write_stream_log` (HDF5, written atomically).
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np

from phri._atomic import atomic_path
from phri.models.metrics import accuracy
from phri.online.classifier import Decision, OnlineClassifier
from phri.online.faults import FaultReason
from phri.sensors.base import SampleSource

__all__ = ["StreamRun", "run_stream", "write_stream_log", "read_stream_log", "LOG_FORMAT"]

LOG_FORMAT = "phri.online.stream_log"


@dataclasses.dataclass
class StreamRun:
    """What one run of :func:`run_stream` saw. Times in s; ``lag_s`` per block (see :func:`run_stream`).

    Examples
    --------
    >>> run = StreamRun()
    >>> run.summary()["n_decisions"], run.input_rate_hz
    (0, 0.0)
    """

    decisions: list[Decision] = dataclasses.field(default_factory=list)
    true_labels: list[int] = dataclasses.field(default_factory=list)  # per decision; -1 where unknown
    blocks: list = dataclasses.field(default_factory=list)
    lag_s: list[float] = dataclasses.field(default_factory=list)
    n_samples: int = 0
    n_blocks: int = 0
    n_stale_polls: int = 0
    elapsed_s: float = 0.0
    first_block_s: float | None = None  # host time of the first and the newest block
    last_block_s: float | None = None
    lost_packets: int = 0
    malformed_packets: int = 0
    blocks_first_n: int = 0

    @property
    def active_s(self) -> float:
        """Host time from the first block to the newest one."""
        return 0.0 if self.first_block_s is None else self.last_block_s - self.first_block_s

    @property
    def input_rate_hz(self) -> float:
        """Samples per second while data came (the first block's samples not counted)."""
        n = self.n_samples - (self.blocks_first_n if self.n_blocks else 0)
        return n / self.active_s if self.active_s > 0 else 0.0

    def summary(self) -> dict:
        """JSON-ready totals: rates, latency and lag percentiles, states and faults."""
        lat = np.array([d.latency_s for d in self.decisions]) * 1e6
        lag = np.array(self.lag_s) * 1e3
        states = Counter(d.state for d in self.decisions)
        reasons = Counter(d.reason.value for d in self.decisions if d.fault and d.reason is not None)
        out = {"n_samples": self.n_samples, "n_blocks": self.n_blocks, "n_decisions": len(self.decisions),
               "elapsed_s": self.elapsed_s, "input_rate_hz": self.input_rate_hz,
               "active_s": self.active_s,
               "decision_rate_hz": self.input_rate_hz * len(self.decisions) / max(self.n_samples, 1),
               "latency_us": _pcts(lat), "lag_ms": _pcts(lag), "lost_packets": self.lost_packets,
               "malformed_packets": self.malformed_packets, "states": dict(states), "fault_reasons": dict(reasons),
               "stale_polls": self.n_stale_polls}
        if len(lag) > 20:  # backlog growth: lag over the last tenth of the run minus over the first tenth
            k = max(1, len(lag) // 10)
            out["lag_growth_ms"] = float(np.median(lag[-k:]) - np.median(lag[:k]))
        y = np.array(self.true_labels)
        scored = np.array([not d.fault for d in self.decisions]) & (y >= 0) if y.size else y
        if y.size and scored.any():
            got = np.array([d.label for d in self.decisions])
            out["accuracy"] = accuracy(y[scored], got[scored])
        return out


def _pcts(x: np.ndarray) -> dict:
    if x.size == 0:
        return {"p50": None, "p99": None, "max": None}
    return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(x.max())}


def _source_counters(source: SampleSource) -> tuple[int, int]:
    stats = source.stats()
    return int(stats.n_lost_packets), int(stats.n_malformed)


def run_stream(classifier: OnlineClassifier, source: SampleSource, *, seconds: float | None = None, idle_stop_s: float | None = 1.0,
               keep_stream: bool = False, poll_s: float = 0.002,
               on_block: Callable[[StreamRun, list[Decision]], None] | None = None) -> StreamRun:
    """Read ``source`` into ``classifier`` (not reset: call ``classifier.reset()`` to start fresh).

    ``lag_s`` of a block is how far the host clock has run ahead of the source's
    sample clock since the first block: ``(now - now_0) - (t_newest - t_0)``;
    it stays flat when the loop keeps up and grows with a backlog. ``on_block`` is
    called after each block (and each silent poll) with the run so far and the new decisions.
    """
    run = StreamRun()
    start = time.perf_counter()
    end = None if seconds is None else start + seconds
    idle_since = start
    anchor: tuple[float, float] | None = None
    while not source.exhausted:
        now = time.perf_counter()
        if end is not None and now >= end:
            break
        block = source.read_block(poll_s if end is None else max(min(poll_s, end - now), 1e-4))
        now = time.perf_counter()
        if block is None:
            d = classifier.predict(now_s=now)
            if d is not None and d.reason is FaultReason.STALE:
                run.n_stale_polls += 1
                if not run.decisions or run.decisions[-1].reason is not FaultReason.STALE:
                    run.decisions.append(d)  # the stream went silent: one stale fault decision (stop)
                    run.true_labels.append(-1)
                    if on_block is not None:
                        on_block(run, [d])
            if idle_stop_s is not None and now - idle_since > idle_stop_s:
                break
            continue
        idle_since = now
        out = classifier.update(block)
        done = time.perf_counter()
        if anchor is None:
            anchor = (done, float(block.time_s[-1]))
            run.first_block_s, run.blocks_first_n = now, block.n_samples
        run.last_block_s = now
        run.lag_s.append((done - anchor[0]) - (float(block.time_s[-1]) - anchor[1]))
        run.decisions.extend(out)
        if block.labels is not None:
            first = classifier.n_samples_ - block.n_samples
            run.true_labels.extend(int(block.labels[d.index - first]) for d in out)
        else:
            run.true_labels.extend([-1] * len(out))
        run.n_samples += block.n_samples
        run.n_blocks += 1
        if keep_stream:
            run.blocks.append(block)
        run.lost_packets, run.malformed_packets = _source_counters(source)
        if on_block is not None:
            on_block(run, out)
    run.elapsed_s = time.perf_counter() - start
    run.lost_packets, run.malformed_packets = _source_counters(source)
    return run


def write_stream_log(run: StreamRun, path: str | os.PathLike, *, metadata: dict | None = None,
                     label_names: tuple[str, ...] = (), overwrite: bool = False) -> Path:
    """The raw stream (``/stream``) and the decisions (``/decisions``) of ``run`` to HDF5, atomically."""
    import h5py

    blocks = run.blocks
    cat = (lambda name, dtype: np.concatenate([np.asarray(getattr(b, name), dtype) for b in blocks])
           if blocks else np.zeros(0, dtype))
    ds = run.decisions
    n_classes = next((d.probabilities.size for d in ds if d.probabilities is not None), 0)
    probs = np.full((len(ds), n_classes), np.nan)
    for i, d in enumerate(ds):
        if d.probabilities is not None:
            probs[i] = d.probabilities
    with atomic_path(path, overwrite=overwrite) as tmp, h5py.File(tmp, "w") as f:
        f.attrs["format"] = LOG_FORMAT
        f.attrs["metadata"] = json.dumps({**(metadata or {}), "summary": run.summary()}, default=str)
        f.attrs["label_names"] = json.dumps(list(label_names))
        g = f.create_group("stream")
        g["time_s"] = cat("time_s", np.float64)
        g["wrench"] = (np.concatenate([b.samples for b in blocks]) if blocks else np.zeros((0, 6))).astype(np.float64)
        g["sequence"] = cat("sequence", np.int64)
        g["status"] = cat("status", np.uint32)
        g["receive_time_s"] = np.concatenate([np.full(b.n_samples, b.receive_time_s) for b in blocks]) if blocks else np.zeros(0)
        g = f.create_group("decisions")
        g["time_s"] = np.array([d.time_s for d in ds], np.float64)
        g["index"] = np.array([d.index for d in ds], np.int64)
        g["sequence"] = np.array([d.sequence for d in ds], np.int64)
        g["label"] = np.array([d.label for d in ds], np.int64)
        g["probabilities"] = probs
        g["fault"] = np.array([d.fault for d in ds], bool)
        g["stop"] = np.array([d.stop for d in ds], bool)
        g["reason"] = np.array([(d.reason.value if d.reason is not None else "") for d in ds], dtype="S16")
        g["latency_s"] = np.array([d.latency_s for d in ds], np.float64)
        g["true_label"] = np.array(run.true_labels, np.int64)
    return Path(path)


def read_stream_log(path: str | os.PathLike) -> dict:
    """A log of :func:`write_stream_log` as ``{"stream": {...}, "decisions": {...}, "metadata", "label_names"}``."""
    import h5py

    from phri.errors import PhriInputError

    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != LOG_FORMAT:
            raise PhriInputError("path", str(path), f"a stream log (format {LOG_FORMAT!r})")
        out = {name: {k: f[name][k][()] for k in f[name]} for name in ("stream", "decisions")}
        out["metadata"] = json.loads(f.attrs["metadata"])
        out["label_names"] = tuple(json.loads(f.attrs["label_names"]))
    return out
