"""Run an online classifier on a live source: the loop, its statistics and its log.

:func:`run_stream` reads a :class:`~phri.sensors.base.SampleSource` (a Net F/T client
or a replay) block by block into an :class:`~phri.online.OnlineClassifier` until
the source ends, ``seconds`` pass, nothing arrives for ``idle_stop_s``, or Ctrl-C;
while the source is silent it polls ``predict(now_s)``, so a dead sensor turns into a
stale fault. It refuses a source whose rate is not the model's, at the start (the
rate it declares) and after a second of a live stream (the rate it delivers). It
returns a :class:`StreamRun` with the decisions, why the run ended, and the numbers
the CLI shows: input rate, decision latency, lag behind the sample clock (live
sources), speed (a replay faster than real time), lost packets, fault counts.
With ``log`` (a :class:`~phri.online.stream_log.StreamLog`) every block and its
decisions are appended as they come (flushed at least every second).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np

from phri.errors import PhriInputError
from phri.models.metrics import accuracy
from phri.online.classifier import Decision, OnlineClassifier
from phri.online.decision_buffer import REASON, REASONS, TRUE_LABEL, DecisionBuffer
from phri.online.decision_log import DecisionLog, FloatLog
from phri.online.faults import FaultReason
from phri.online.realtime import WARM_UP_BLOCKS, collect_when_idle, freeze_after_warm_up, gc_paused, in_effect
from phri.online.stream_log import LOG_FORMAT, StreamLog, read_stream_log
from phri.recording import WRENCH_CHANNELS
from phri.sensors.base import SampleBlock, SampleSource

__all__ = [
    "END_REASONS",
    "FAST_BLOCK_S",
    "LOG_FORMAT",
    "RATE_TOLERANCE",
    "StreamRun",
    "read_stream_log",
    "run_stream",
    "sigint_stops",
    "write_stream_log",
]

#: Why a run ended: the source ran out, ``seconds`` passed, the source was silent for ``idle_stop_s``, Ctrl-C.
END_REASONS = ("exhausted", "seconds", "silent", "interrupted")
#: A live source whose delivered rate is off the declared one by more than this fraction is refused.
RATE_TOLERANCE = 0.2
#: Samples per block, as a time, for a replay faster than real time: decisions do not depend on how the
#: stream is cut into blocks, and a longer block spreads the per-block work (fault checks) over more samples.
FAST_BLOCK_S = 0.01
_STALE = REASONS.index(FaultReason.STALE)


@dataclasses.dataclass
class StreamRun:
    """What one run of :func:`run_stream` saw. Times in s; ``lag_s`` per block (see :func:`run_stream`).

    Examples
    --------
    >>> run = StreamRun()
    >>> run.summary()["n_decisions"], run.input_rate_hz
    (0, 0.0)
    """

    # a list, or (run_stream with an OnlineClassifier) a DecisionLog: preallocated chunks read as Decisions
    decisions: Sequence[Decision] = dataclasses.field(default_factory=list)
    true_labels: list[int] = dataclasses.field(default_factory=list)  # per decision; -1 where unknown (at the end)
    blocks: list = dataclasses.field(default_factory=list)
    lag_s: Sequence[float] = dataclasses.field(default_factory=list)  # a list, or a FloatLog (as decisions)
    n_samples: int = 0
    n_blocks: int = 0
    n_stale_polls: int = 0
    elapsed_s: float = 0.0
    first_block_s: float | None = None  # host time of the first and the newest block
    last_block_s: float | None = None
    lost_packets: int = 0
    malformed_packets: int = 0
    blocks_first_n: int = 0
    realtime: bool = True  # False: a replay faster than real time (no lag, a speed instead)
    sample_rate_hz: float = 0.0
    end_reason: str = ""  # one of END_REASONS
    real_time: dict = dataclasses.field(default_factory=dict)  # what was in effect, from the OS (realtime.in_effect)

    @property
    def n_state_decisions(self) -> int:
        """Decisions that gave a state (not a fault)."""
        return int((~_columns(self.decisions)["fault"]).sum())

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
        """JSON-ready totals: rates, latency percentiles, lag (live) or speed (faster than real time), states and faults."""
        cols = _columns(self.decisions)
        lat = cols["latency_s"] * 1e6
        states = Counter(cols["state"].tolist())
        reasons = Counter(r for r, f in zip(cols["reason"].tolist(), cols["fault"].tolist()) if f and r)
        data_s = self.n_samples / self.sample_rate_hz if self.sample_rate_hz > 0 else 0.0
        out = {"n_samples": self.n_samples, "n_blocks": self.n_blocks, "n_decisions": len(self.decisions),
               "n_state_decisions": self.n_state_decisions, "end_reason": self.end_reason, "realtime": self.realtime,
               "data_s": data_s, "elapsed_s": self.elapsed_s, "active_s": self.active_s,
               "latency_us": _pcts(lat), "lost_packets": self.lost_packets,
               "malformed_packets": self.malformed_packets, "states": dict(states), "fault_reasons": dict(reasons),
               "stale_polls": self.n_stale_polls, "real_time": dict(self.real_time)}
        if self.realtime:  # host time and sample time run together: rate and lag mean something
            lag = np.array(self.lag_s) * 1e3
            out.update(input_rate_hz=self.input_rate_hz, lag_ms=_pcts(lag),
                       decision_rate_hz=self.input_rate_hz * len(self.decisions) / max(self.n_samples, 1))
            if len(lag) > 20:  # backlog growth: lag over the last tenth of the run minus over the first tenth
                k = max(1, len(lag) // 10)
                out["lag_growth_ms"] = float(np.median(lag[-k:]) - np.median(lag[:k]))
        else:  # faster than real time: how much faster, measured over the whole loop
            out["speed_x_realtime"] = data_s / self.elapsed_s if self.elapsed_s > 0 else None
        y = np.array(self.true_labels)
        scored = ~cols["fault"] & (y >= 0) if y.size else y
        if y.size and scored.any():
            out["accuracy"] = accuracy(y[scored], cols["label"][scored])
        return out


def _columns(decisions) -> dict[str, np.ndarray]:
    """:meth:`DecisionLog.columns` of ``decisions``, also of a list of Decision objects."""
    if hasattr(decisions, "columns"):
        return decisions.columns()
    return {"latency_s": np.array([d.latency_s for d in decisions], dtype=float),
            "fault": np.array([d.fault for d in decisions], dtype=bool),
            "label": np.array([d.label for d in decisions], dtype=np.int64),
            "state": np.array([d.state for d in decisions], dtype=object),
            "reason": np.array(["" if d.reason is None else d.reason.value for d in decisions], dtype=object)}


def _pcts(x: np.ndarray) -> dict:
    if x.size == 0:
        return {"p50": None, "p99": None, "max": None}
    return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(x.max())}


def _source_counters(source: SampleSource) -> tuple[int, int]:
    stats = source.stats()
    return int(stats.n_lost_packets), int(stats.n_malformed)


@gc_paused()  # no garbage collection inside the loop; it collects while it waits (phri.online.realtime)
def run_stream(classifier: OnlineClassifier, source: SampleSource, *, seconds: float | None = None, idle_stop_s: float | None = 1.0,
               keep_stream: bool = False, poll_s: float = 0.002, log: StreamLog | None = None,
               on_block: Callable[[StreamRun, list[Decision]], None] | None = None,
               stop_when: Callable[[], bool] | None = None,
               on_decisions: Callable[[SampleBlock, list[Decision]], None] | None = None,
               on_rows: Callable[[SampleBlock, DecisionBuffer, int, int, Sequence[Decision]], None] | None = None,
               on_progress: Callable[[StreamRun], None] | None = None) -> StreamRun:
    """Read ``source`` into ``classifier`` (not reset: call ``classifier.reset()`` to start fresh).

    ``seconds`` is host time for a live source or a real-time replay, and seconds of data for a replay read as
    fast as it goes (the run ends after the block that reaches them), as ``phri record`` counts them.

    ``lag_s`` of a block is how far the host clock has run ahead of the source's
    sample clock since the first block: ``(now - now_0) - (t_newest - t_0)``;
    it stays flat when the loop keeps up and grows with a backlog. ``on_block`` is
    called after each block (and each silent poll) with the run so far and the new decisions; ``on_progress(run)``
    at the same points with the run alone, so that no Decision object is made for it (a live view that reads
    ``run.decisions`` when it redraws: ``phri stream``'s terminal view).
    ``log`` gets every block and its decisions as they come. Ctrl-C (``KeyboardInterrupt``), or
    ``stop_when()`` turning true (checked before each read: the CLI's SIGINT handler sets it), ends the
    run (``end_reason == "interrupted"``) and returns what was seen. ``on_decisions(block, decisions)`` is
    called after each block that produced decisions, and with a block of no samples for the stale fault
    of a silent source (the decision sinks of :class:`phri.online.session.StreamSession`). With ``on_rows``, a
    classifier with ``update_into`` (the chunked path) hands each block's decisions to ``on_rows(block, rows,
    first, n, decisions)`` instead: rows ``first:first + n`` of the run's :class:`DecisionBuffer` ``rows``, and
    their Decision objects where the loop made them anyway (a log, ``on_block``), else ``()``; so a sink that
    reads rows costs no object (``on_decisions`` still gets the stale fault, and every block on the other path).

    Raises :class:`~phri.errors.PhriInputError` when the source's rate or channels are not the
    model's (before reading), or when a live source delivers a rate more than ``RATE_TOLERANCE``
    off the one it declares (after one second of data: a 1 kHz sensor read as a 7 kHz one).
    """
    classifier.check_source(source)
    realtime = bool(getattr(source, "realtime", True))
    run = StreamRun(realtime=realtime, sample_rate_hz=float(source.sample_rate_hz))
    start = time.perf_counter()
    # ``seconds``: host time for a live source (or a real-time replay), seconds of data for a replay read as fast as
    # it goes (as ``phri record`` counts them): a loaded host then decides the same samples, not fewer
    end = None if seconds is None or not realtime else start + seconds
    data_end = None if seconds is None or realtime else round(seconds * float(source.sample_rate_hz))
    idle_since = start
    anchor: tuple[float, float] | None = None
    rate_checked = not realtime
    # a classifier with update_into (OnlineClassifier) keeps its decisions in the run's preallocated chunks
    chunked = hasattr(classifier, "update_into") and hasattr(classifier, "max_decisions")
    if chunked:
        run.decisions, run.lag_s = DecisionLog.for_classifier(classifier), FloatLog()
    by_rows = chunked and on_rows is not None  # the block's decisions go to on_rows as rows (not on_decisions)
    wants_objects = log is not None or on_block is not None or (on_decisions is not None and not by_rows)
    stale_recorded = False  # the newest decision is a silent stream's stale fault
    run.real_time = in_effect()
    try:
        while True:
            if source.exhausted:
                run.end_reason = "exhausted"
                break
            if stop_when is not None and stop_when():
                run.end_reason = "interrupted"
                break
            now = time.perf_counter()
            if (end is not None and now >= end) or (data_end is not None and run.n_samples >= data_end):
                run.end_reason = "seconds"
                break
            block = source.read_block(poll_s if end is None else max(min(poll_s, end - now), 1e-4))
            now = time.perf_counter()
            if block is None:
                collect_when_idle()
                d = classifier.predict(now_s=now)
                if d is not None and d.reason is FaultReason.STALE:
                    run.n_stale_polls += 1
                    if not stale_recorded:
                        stale_recorded = True
                        run.decisions.append(d)  # the stream went silent: one stale fault decision (stop)
                        if not chunked:
                            run.true_labels.append(-1)
                        if log is not None:
                            log.append(None, [d], [-1])
                        if on_decisions is not None:
                            on_decisions(_no_samples(source, now), [d])
                        if on_block is not None:
                            on_block(run, [d])
                        if on_progress is not None:
                            on_progress(run)
                if idle_stop_s is not None and now - idle_since > idle_stop_s and not source.exhausted:
                    run.end_reason = "silent"
                    break
                continue
            idle_since = now
            if chunked:  # the allocation-free path: decisions straight into the run's preallocated rows
                rows = run.decisions.room(classifier.max_decisions(block.n_samples))
                first_row = rows.n
                n_new = classifier.update_into(block, rows, block.labels)
                done = time.perf_counter()
                # Decision objects only for whoever reads them as they come (a log, sinks, a live view)
                out = rows.decisions(first_row, first_row + n_new) if n_new and wants_objects else ()
                labels = rows.codes[first_row:first_row + n_new, TRUE_LABEL].tolist() if out else ()
                if n_new:  # the newest decision: a stale fault?
                    stale_recorded = bool(rows.codes[rows.n - 1, REASON] == _STALE)
            else:
                out = classifier.update(block)
                done = time.perf_counter()
                run.decisions.extend(out)
                if block.labels is not None:
                    first = classifier.n_samples_ - block.n_samples
                    labels = [int(block.labels[d.index - first]) for d in out]
                else:
                    labels = [-1] * len(out)
                run.true_labels.extend(labels)
                stale_recorded = out[-1].reason is FaultReason.STALE if out else stale_recorded
            if anchor is None:
                anchor = (done, float(block.time_s[-1]))
                run.first_block_s, run.blocks_first_n = now, block.n_samples
            run.last_block_s = now
            run.lag_s.append((done - anchor[0]) - (float(block.time_s[-1]) - anchor[1]))
            run.n_samples += block.n_samples
            run.n_blocks += 1
            if run.n_blocks == WARM_UP_BLOCKS:  # what the warm-up allocated, out of the collector's sight too
                freeze_after_warm_up()
                run.real_time = in_effect()
            if keep_stream:
                run.blocks.append(block)
            if log is not None:
                log.append(block, out, labels)
            if by_rows:
                if n_new:
                    on_rows(block, rows, first_row, n_new, out)
            elif on_decisions is not None and out:
                on_decisions(block, out)
            run.lost_packets, run.malformed_packets = _source_counters(source)
            if on_block is not None:
                on_block(run, out)
            if on_progress is not None:
                on_progress(run)
            if not rate_checked and run.active_s >= 1.0:
                rate_checked = True
                _check_delivered_rate(run, source)
    except KeyboardInterrupt:
        run.end_reason = "interrupted"
    run.elapsed_s = time.perf_counter() - start
    run.lost_packets, run.malformed_packets = _source_counters(source)
    if chunked:
        run.true_labels = run.decisions.true_labels().tolist()
    return run


def _no_samples(source: SampleSource, now_s: float) -> SampleBlock:
    """A block of no samples with the source's channels, received at ``now_s``: what a silent poll carries."""
    n_channels = len(source.channels)
    return SampleBlock(time_s=np.empty(0), samples=np.empty((0, n_channels)), sequence=np.empty(0, np.int64),
                       status=np.empty(0, np.uint32), receive_time_s=now_s, channels=tuple(source.channels))


@contextlib.contextmanager
def sigint_stops() -> Iterator[Callable[[], bool]]:
    """A ``stop_when`` for :func:`run_stream`: inside, the first Ctrl-C (SIGINT) only asks the loop to stop at
    the next block, so a log is closed between two blocks; a second Ctrl-C interrupts at once.

    Outside the main thread (where Python gets no signals) it never asks to stop.
    """
    asked: list[int] = []

    def handler(signum, frame):
        if asked:
            raise KeyboardInterrupt
        asked.append(signum)

    try:
        previous = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread
        yield lambda: False
        return
    try:
        yield lambda: bool(asked)
    finally:
        signal.signal(signal.SIGINT, previous)


def _check_delivered_rate(run: StreamRun, source: SampleSource) -> None:
    declared = float(source.sample_rate_hz)
    measured = run.input_rate_hz
    if abs(measured / declared - 1.0) > RATE_TOLERANCE:
        raise PhriInputError("source.sample_rate_hz", declared,
                             f"the rate the source delivers (measured {measured:.0f} samples/s over "
                             f"{run.active_s:.1f} s): set the sensor's rate (--rate-hz) to what it streams, "
                             "with a model trained at that rate")


def write_stream_log(run: StreamRun, path: str | os.PathLike, *, metadata: dict | None = None,
                     label_names: tuple[str, ...] = (), overwrite: bool = False) -> Path:
    """The raw stream (``/stream``) and the decisions (``/decisions``) of a finished ``run`` (``keep_stream``) to HDF5.

    The layout is :class:`~phri.online.stream_log.StreamLog`'s; ``run_stream(..., log=StreamLog(...))`` writes
    the same file while the run goes on.
    """
    blocks = run.blocks
    channels = blocks[0].channels if blocks else ()
    n_classes = next((d.probabilities.size for d in run.decisions if d.probabilities is not None), len(label_names))
    with StreamLog(path, channels=channels or WRENCH_CHANNELS,
                   label_names=label_names, n_classes=n_classes, metadata=metadata, overwrite=overwrite) as log:
        for block in blocks:
            log.append(block)
        log.append(None, run.decisions, run.true_labels)
        log.close(run.summary())
    return log.path
