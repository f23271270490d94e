"""A stream session: a source into the online classifier, its log and decision sinks, and the summary.

This is the workflow behind ``phri stream`` (and any program that streams): :func:`open_stream_session`
reads a model file, opens a source by its URL (any registered scheme, :func:`phri.sensors.open_source`),
rounds the hop to whole samples, sets the fault monitor from the source and the options
(:mod:`phri.online.stream_settings`: :class:`StreamSettings`, :func:`stream_fault_config`), and returns a :class:`StreamSession`; :meth:`StreamSession.run` runs
:func:`phri.online.runner.run_stream`, writes the log (HDF5 as it comes; ``.bag`` / ``.mcap`` at the end),
hands each block's decisions to the :class:`DecisionSink` s, and returns a :class:`StreamResult` with the
summary and, where the run failed, why (:attr:`StreamResult.problem`). A program that opened its own
classifier and source (the demo's loopback Net F/T) builds a :class:`StreamSession` from them directly.

Decision sinks
--------------
A sink gets ``publish(block, decisions)`` once after each block that produced at least one decision (a
block that produced none is not published), and once with a block of **no samples** (``n_samples == 0``,
``receive_time_s`` the host time of the poll) for the stale fault decision that a silent source produces:
no data came, and the stop request must still reach the robot. ``close()`` is called once when the run
ends, also on Ctrl-C or an error. A sink must never block and never raise on a slow or absent receiver;
if one raises anyway, the session keeps streaming and keeps publishing to it (the next stop request may
get through), and counts the errors in :attr:`StreamResult.sink_errors`.

A sink may also have ``publish_rows(block, rows, first, n)``: the decisions as rows ``first:first + n`` of the
run's :class:`~phri.online.decision_buffer.DecisionBuffer`. The chunked loop then hands it the rows and makes no
Decision object for it (the feed's and the live view's, which write the shared decision ring); Decision objects
are made only for the sinks without it (a user's own, the MCAP log), once per block. The stale fault of a silent
source still comes as ``publish`` with its Decision. Sinks that share one decision ring (their ``decision_ring``
when the session starts) are called in order until one's ``publish_rows`` returns True (it wrote that ring): the
others would only find the block written, so they are not called for it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from phri.contract import CONVENTION_KEY, wrench_convention_of
from phri.errors import PhriInputError
from phri.online.classifier import Decision, OnlineClassifier
from phri.online.runner import FAST_BLOCK_S, StreamRun, run_stream
from phri.online.sinks.base import DecisionSink
from phri.online.stream_settings import (RECOVERY_S, STALE_PERIODS, StreamSettings, hop_samples_for,  # noqa: F401
                                         stream_fault_config)  # (re-exported: the session's settings)
from phri.recording import WRENCH_CHANNELS
from phri.sensors.base import SampleBlock, SampleSource

__all__ = [
    "DecisionSink",
    "RECOVERY_S",
    "ROS_LOG_SUFFIXES",
    "STALE_PERIODS",
    "StreamResult",
    "StreamSession",
    "StreamSettings",
    "hop_samples_for",
    "open_stream_session",
    "stream_fault_config",
]

#: A ``log`` with one of these suffixes gets the decisions as a ROS ``diagnostic_msgs`` topic, written at the end.
ROS_LOG_SUFFIXES = (".bag",)
#: A ``log`` with one of these suffixes is an MCAP log of the live view's topics, written as it goes (``mcap:`` sink).
MCAP_LOG_SUFFIXES = (".mcap",)


@dataclasses.dataclass
class StreamResult:
    """What a :meth:`StreamSession.run` gave: the run, its JSON-ready summary, and the log's metadata.

    ``problem`` is ``None`` for a run that decided states, else why not (every decision a fault, the
    source went silent); ``interrupted`` is a Ctrl-C; ``n_samples == 0`` means nothing arrived.

    Examples
    --------
    >>> r = StreamResult(run=StreamRun(end_reason="exhausted"), summary={}, metadata={})
    >>> r.problem
    'no state decided: all 0 decisions were faults (none)'
    """

    run: StreamRun
    summary: dict
    metadata: dict
    log: Path | None = None
    idle_stop_s: float | None = None
    sink_errors: dict[str, str] = dataclasses.field(default_factory=dict)
    #: ``"k: SinkClass"`` -> that sink's ``stats()`` after it closed (what it delivered), for each sink that has one.
    sink_stats: dict[str, dict] = dataclasses.field(default_factory=dict)

    @property
    def interrupted(self) -> bool:
        return self.run.end_reason == "interrupted"

    @property
    def problem(self) -> str | None:
        run = self.run
        if run.n_state_decisions == 0:
            reasons = ", ".join(f"{k} {v}" for k, v in sorted(self.summary.get("fault_reasons", {}).items())) or "none"
            return f"no state decided: all {len(run.decisions)} decisions were faults ({reasons})"
        if run.end_reason == "silent":
            return f"the source went silent for {self.idle_stop_s:g} s (sensor stopped or disconnected?)"
        return None


class _Sinks:
    """The session's sinks, each publish guarded: a sink that raises is counted, never the end of the run."""

    def __init__(self, sinks: Sequence[DecisionSink]):
        self.sinks = list(sinks)
        self.n_errors = [0] * len(self.sinks)
        self.first_error = [""] * len(self.sinks)
        # a sink with publish_rows (the feed's, the view's: they write the shared ring) reads the stream's rows;
        # the others (a user's own sink, the MCAP log) get Decision objects, made only when one of them is there
        self._by_rows = [(k, s) for k, s in enumerate(self.sinks) if callable(getattr(s, "publish_rows", None))]
        by_rows = {k for k, _ in self._by_rows}
        # bound method and shared ring (None: none) of each, made once; one ring's sinks next to each other
        calls = [(k, s.publish_rows, getattr(s, "decision_ring", None)) for k, s in self._by_rows]
        rings = list(dict.fromkeys(id(r) for _, _, r in calls))
        self._row_calls = sorted(calls, key=lambda c: rings.index(id(c[2])))
        self._by_objects = [(k, s) for k, s in enumerate(self.sinks) if k not in by_rows]

    def _failed(self, k: int, what: str, exc: Exception) -> None:
        self.n_errors[k] += 1
        if not self.first_error[k]:
            self.first_error[k] = f"{what}: {type(exc).__name__}: {exc}"

    def publish(self, block: SampleBlock, decisions: Sequence[Decision]) -> None:
        for k, sink in enumerate(self.sinks):
            try:
                sink.publish(block, decisions)
            except Exception as exc:  # a sink's failure must not stop the stream, nor its later stop requests
                self._failed(k, "publish", exc)

    def publish_rows(self, block: SampleBlock, rows, first: int, n: int, decisions: Sequence[Decision] = ()) -> None:
        """Rows ``first:first + n`` of ``rows`` (a :class:`~phri.online.decision_buffer.DecisionBuffer`) to each sink:
        as rows where it takes them, else as Decision objects (``decisions``, or made from the rows once)."""
        written = None  # the shared ring a sink said it wrote this block: its other sinks are not called
        for k, publish_rows, ring in self._row_calls:
            if ring is not None and ring is written:
                continue
            try:
                if publish_rows(block, rows, first, n) and ring is not None:
                    written = ring
            except Exception as exc:
                self._failed(k, "publish", exc)
        if self._by_objects:
            decisions = decisions or rows.decisions(first, first + n)
            for k, sink in self._by_objects:
                try:
                    sink.publish(block, decisions)
                except Exception as exc:
                    self._failed(k, "publish", exc)

    def close(self) -> None:
        for k, sink in enumerate(self.sinks):
            try:
                sink.close()
            except Exception as exc:
                self._failed(k, "close", exc)

    @property
    def stats(self) -> dict[str, dict]:
        """``"k: SinkClass"`` -> the sink's ``stats()`` (after :meth:`close`: complete), for each sink that has one."""
        out = {}
        for k, sink in enumerate(self.sinks):
            if callable(getattr(sink, "stats", None)):
                try:
                    out[f"{k}: {type(sink).__name__}"] = dict(sink.stats())
                except Exception as exc:  # a sink's report must not end the run either
                    self._failed(k, "stats", exc)
        return out

    @property
    def errors(self) -> dict[str, str]:
        """``"k: SinkClass"`` -> how many calls raised and the first error, for each sink that raised."""
        return {f"{k}: {type(sink).__name__}": f"{n} calls raised; first {first}"
                for k, (sink, n, first) in enumerate(zip(self.sinks, self.n_errors, self.first_error)) if n}


class StreamSession:
    """An online classifier on a source, with a log and decision sinks: :meth:`run` streams until the end.

    Parameters
    ----------
    classifier : the :class:`~phri.online.OnlineClassifier` (not reset: it continues where it is)
    source : an open :class:`~phri.sensors.base.SampleSource`; closed by :meth:`close` only when ``owns_source``
    seconds, idle_stop_s : end after this long, or after this long without data (see :func:`run_stream`)
    log : write the stream and its decisions here: ``.h5`` as they come (:class:`StreamLog`), ``.bag`` the
        decisions as a ROS topic at the end; an existing file is refused unless ``overwrite`` (a ``.mcap``
        log is the ``mcap:`` decision sink: :func:`open_stream_session` opens it)
    sinks : :class:`DecisionSink` s, each given every block's decisions (see the module docstring)
    metadata : stored in the log (the model, the source, the hop, the fault settings)

    Examples
    --------
    >>> import numpy as np
    >>> from phri.models import StateModel
    >>> from phri.recording import Recording
    >>> from phri.sensors import RecordingReplay
    >>> rng = np.random.default_rng(0)
    >>> rec = Recording(rng.normal(size=(400, 1)), 100.0, ("x",), labels=np.repeat([0, 1], 200),
    ...                 label_names=("a", "b"), episode=np.repeat([0, 1], 200))
    >>> from phri.windows import make_windows
    >>> model = StateModel(model="lstm", features=("mean", "variance"), model_params={"n_iterations": 2}).fit_windows(
    ...     make_windows(rec, 50.0, hop_ms=10.0))
    >>> class Count:
    ...     n = 0
    ...     def publish(self, block, decisions): self.n += len(decisions)
    ...     def close(self): pass
    >>> sink = Count()
    >>> replay = RecordingReplay(rec, realtime=False, channels=("x",))
    >>> result = StreamSession(OnlineClassifier(model, hop_samples=10), replay, sinks=[sink]).run()
    >>> result.run.end_reason, sink.n == result.summary["n_decisions"]
    ('exhausted', True)
    """

    def __init__(self, classifier: OnlineClassifier, source: SampleSource, *, seconds: float | None = None,
                 idle_stop_s: float | None = 1.0, log: str | os.PathLike | None = None, overwrite: bool = False,
                 sinks: Sequence[DecisionSink] = (), metadata: Mapping[str, Any] | None = None,
                 owns_source: bool = False):
        self.classifier = classifier
        self.source = source
        self.seconds = seconds
        self.idle_stop_s = idle_stop_s
        self.log = None if log is None else Path(log)
        self.overwrite = overwrite
        self.sinks = tuple(sinks)
        self.metadata = dict(metadata or {})
        self.owns_source = owns_source
        if self.log is not None:
            from phri._atomic import check_target

            check_target(self.log, overwrite=overwrite, field="--log")  # before any data

    @property
    def ros_log(self) -> bool:
        return self.log is not None and self.log.suffix.lower() in ROS_LOG_SUFFIXES

    def run(self, *, on_block: Callable[[StreamRun, list[Decision]], None] | None = None,
            stop_when: Callable[[], bool] | None = None,
            on_progress: Callable[[StreamRun], None] | None = None) -> StreamResult:
        """Stream until the source ends, ``seconds`` pass, it is silent, or ``stop_when()`` (Ctrl-C).

        ``on_block(run, new_decisions)`` is called after each block; ``on_progress(run)`` too, with no Decision
        object made for it (a live view that reads ``run.decisions``: :func:`~phri.online.runner.run_stream`). The sinks are closed
        at the end, also when the run raises; the HDF5 log keeps everything up to the end.
        """
        from phri.online.stream_log import StreamLog

        clf = self.classifier
        sinks = _Sinks(self.sinks)
        writer = (StreamLog(self.log, channels=clf.channels_, label_names=clf.label_names_,
                            n_classes=len(clf.classes_), metadata=self.metadata, overwrite=self.overwrite)
                  if self.log is not None and not self.ros_log else contextlib.nullcontext())
        try:
            with writer as stream_log:
                run = run_stream(clf, self.source, seconds=self.seconds, idle_stop_s=self.idle_stop_s, log=stream_log,
                                 on_block=on_block, on_progress=on_progress, stop_when=stop_when,
                                 on_decisions=sinks.publish if self.sinks else None,
                                 on_rows=sinks.publish_rows if self.sinks else None)
                summary = run.summary()
                if stream_log is not None:
                    stream_log.close(summary)
        finally:
            sinks.close()
        if self.ros_log:  # stamped on the source's clock (a bag's own stamps: phri.io.rosbag)
            from phri.io.rosbag import write_decisions_bag

            start_ns = getattr(getattr(self.source, "recording", None), "metadata", {}).get("start_time_ns", 0)
            write_decisions_bag(run.decisions, self.log, label_names=clf.label_names_, overwrite=self.overwrite,
                                start_ns=start_ns)
        sink_stats = sinks.stats
        return StreamResult(run=run, summary=summary, metadata=self.metadata, log=self.log,
                            idle_stop_s=self.idle_stop_s, sink_errors=sinks.errors, sink_stats=sink_stats)

    def describe(self) -> str:
        """One line: the model's window, the hop, the inference path, the fault settings."""
        clf, fc = self.classifier, self.classifier.fault_config
        hop = clf.hop_samples
        rounded = self.metadata.get("hop_note", "")
        return (f"model {self.metadata.get('model', '')}: {clf.n_timesteps}-sample window, decision every {hop} "
                f"samples ({1e3 * hop / clf.sample_rate_hz:.3g} ms{'; ' + rounded if rounded else ''}), path "
                f"{clf.path_.name} (max |p - batch| on the probe {clf.probe_max_abs_diff_:.1e}); faults: range "
                f"{_ranges_text(fc.wrench_range)}, stale after {1e3 * fc.stale_after_s:g} ms"
                f"{'' if fc.host_stale else ' of sample time'}, recovery {fc.recovery_samples} samples")

    def close(self) -> None:
        """Close the source if the session opened it."""
        if self.owns_source:
            self.source.close()

    def __enter__(self) -> StreamSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _ranges_text(ranges: tuple[float, ...]) -> str:
    if len(ranges) != 6:
        return " / ".join(f"{r:g}" for r in ranges)
    return f"{ranges[0]:g} / {ranges[1]:g} / {ranges[2]:g} N, {ranges[3]:g} / {ranges[4]:g} / {ranges[5]:g} N*m"


def _replay_channels(model_channels: Sequence[str]) -> tuple[str, ...]:
    """What a replay streams for a model: the whole wrench when the model reads wrench axes (the fault monitor
    then sees every axis, as on a sensor), else the model's own channels (data that is not a wrench)."""
    return WRENCH_CHANNELS if set(model_channels) <= set(WRENCH_CHANNELS) else tuple(model_channels)


def open_stream_session(model: str | os.PathLike, source: str, settings: StreamSettings = StreamSettings(), *,
                        log: str | os.PathLike | None = None, overwrite: bool = False,
                        sinks: Sequence[DecisionSink] = (), publish: Sequence[str] = (),
                        source_options: Mapping[str, Any] | None = None) -> StreamSession:
    """A :class:`StreamSession` of the model file ``model`` on the source URL ``source`` (any registered scheme).

    ``source_options`` go to :func:`phri.sensors.open_source` (each scheme takes those it knows: ``rate_hz``,
    ``calibration``, ``counts_per_force``, ... for ``netft://``); ``None`` values are left out. The session
    also passes ``realtime``, ``block_size`` (1 ms live, 10 ms faster than real time), the model's
    ``label_names`` (a replay's labels mapped by name) and the channels a replay streams, and the model's
    rate as ``rate_hz`` unless given. ``publish``: decision-sink URLs (``udp://HOST:PORT``,
    ``foxglove://HOST:PORT``, ``mcap:FILE``, a plug-in's: :func:`phri.online.sinks.open_sink`), opened beside
    ``sinks``; a ``log`` ending in ``.mcap`` is the sink ``mcap:LOG`` (the live view's topics, as it goes). Raises :class:`~phri.errors.PhriInputError` on a missing model file,
    a log that exists, a source whose rate or channels are not the model's, or a model whose output is
    not finite; the source is closed again on any of these.
    """
    from phri.models import load_state_model
    from phri.sensors import open_source

    settings = settings.validate()
    model_path = Path(model)
    if log is not None:
        from phri._atomic import check_target

        check_target(log, overwrite=overwrite, field="--log")  # before any work
    if not model_path.is_file():
        raise PhriInputError("--model", str(model_path), "an existing model file")
    fitted = load_state_model(model_path)
    fs = float(fitted.sample_rate_hz)
    hop, note = hop_samples_for(fs, settings.hop_ms)
    block = max(1, round((1e-3 if settings.realtime else FAST_BLOCK_S) * fs))
    options = {k: v for k, v in (source_options or {}).items() if v is not None}
    options.setdefault("rate_hz", fs)
    src = open_source(source, realtime=settings.realtime, block_size=block, label_names=fitted.label_names_,
                      channels=_replay_channels(fitted.input_channels), **options)
    try:
        fault_config = stream_fault_config(src, settings, window_samples=int(fitted.n_timesteps_in_), sample_rate_hz=fs)
        clf = OnlineClassifier(fitted, hop_samples=hop, backend=settings.backend, fault_config=fault_config)
        clf.check_source(src)
        if not np.isfinite(clf.probe_max_abs_diff_):
            raise PhriInputError("--model", str(model_path), "a model whose output is finite (its class probabilities "
                                 "on the start-up probe are not: NaN or inf weights?)")
        urls = list(publish)
        if log is not None and Path(log).suffix.lower() in MCAP_LOG_SUFFIXES:
            urls.append(f"mcap:{log}")
            log = None
        opened = _open_sinks(urls, clf, src, overwrite=overwrite)
        sinks = (*sinks, *opened)
        fc = clf.fault_config
        metadata = {"model": str(model_path), "source": source, "hop_samples": hop, "hop_note": note,
                    "path": clf.path_.name, "window_samples": clf.n_timesteps, "sample_rate_hz": clf.sample_rate_hz,
                    "realtime": settings.realtime,
                    "fault_config": {k: getattr(fc, k) for k in ("stale_after_s", "wrench_range", "recovery_samples",
                                                                 "latch_stop", "host_stale")}}
        convention = wrench_convention_of(src)
        if convention is not None:  # the log says which signs its raw stream was read in (phri.contract)
            metadata[CONVENTION_KEY] = convention
        return StreamSession(clf, src, seconds=settings.seconds, idle_stop_s=settings.idle_stop_s, log=log,
                             overwrite=overwrite, sinks=sinks, metadata=metadata, owns_source=True)
    except BaseException:
        src.close()
        raise


def _open_sinks(urls: Sequence[str], clf: OnlineClassifier, source: SampleSource, *, overwrite: bool) -> list:
    """Each URL's decision sink, told the model's states and the source's channels; all closed again if one fails."""
    if not urls:
        return []
    from phri.online.sinks import open_sink
    from phri.online.sinks.decision_ring import DecisionRing

    labels, channels = tuple(clf.state_names_), tuple(source.channels)
    ring = DecisionRing(labels=labels, channels=channels)  # each decision written once for the feed and the view
    opened: list = []
    try:
        for url in urls:
            opened.append(open_sink(url, labels=labels, channels=channels, sample_rate_hz=float(clf.sample_rate_hz),
                                    overwrite=overwrite, decision_ring=ring))
    except BaseException:
        for sink in opened:
            sink.close()
        raise
    finally:
        if not ring.attached:  # no feed or view took it (an mcap: log, a user's sink): its memory goes now
            ring.close()
    return opened
