"""``phri stream``: online state recognition on any source.

Thin: the work is :func:`phri.online.session.open_stream_session`; this module parses the options and
shows the live view and the summary.
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from phri.cli._apps import app, console, grinding_app
from phri.cli._spellings import also_as
from phri.cli.netft import CONVENTION_HELP
from phri.errors import PhriInputError

STATE_STYLE = {"fault": "bold white on red", "collaborative": "bold blue", "idle": "dim"}
END_TEXT = {"exhausted": "the source ended", "seconds": "--seconds reached", "silent": "the source went silent",
            "interrupted": "interrupted (Ctrl-C)"}


class _View:
    """The live console view (stderr): newest decision, probabilities and the health of the stream, per ~0.2 s."""

    def __init__(self, clf, source_name: str, realtime: bool):
        self.clf = clf
        self.source_name = source_name
        self.realtime = realtime
        self.last_refresh = 0.0
        self.since = 0  # the first decision since the last refresh (the latency's window)
        self.rate_hz = 0.0
        self._mark = (time.perf_counter(), 0)

    def table(self, run):
        import numpy as np
        from rich.table import Table

        d = run.decisions[-1] if run.decisions else None
        now = time.perf_counter()
        t0, n0 = self._mark
        if now - t0 > 0.5:
            self.rate_hz = (run.n_samples - n0) / (now - t0)
            self._mark = (now, run.n_samples)
        decisions = run.decisions
        lat = (decisions.latency_s(self.since) if hasattr(decisions, "latency_s") else
               np.array([x.latency_s for x in decisions[self.since:]])) * 1e6
        lat = lat if lat.size else np.zeros(1)
        table = Table(title=f"phri online state recognition - {self.source_name}", show_header=False, min_width=60)
        table.add_column("what", style="bold")
        table.add_column("value")
        state = "waiting for data" if d is None else d.state
        table.add_row("state", f"[{STATE_STYLE.get(state, 'bold green')}]{state}[/]"
                      + (f"  ({d.reason.value}, STOP)" if d is not None and d.fault else ""))
        probs = d.probabilities if d is not None and d.probabilities is not None else np.full(len(self.clf.classes_), np.nan)
        for name, p in zip(self.clf.state_names_, probs):
            bar = "" if np.isnan(p) else "#" * int(round(30 * p))
            table.add_row(f"  p({name})", "-" if np.isnan(p) else f"{p:5.3f} {bar}")
        if self.realtime:
            table.add_row("input rate", f"{self.rate_hz:8.0f} samples/s")
        else:
            table.add_row("speed", f"{self.rate_hz / self.clf.sample_rate_hz:8.1f} x real time")
        table.add_row("decisions", f"{len(run.decisions)} (every {1e3 * self.clf.hop_s:g} ms of data)")
        if self.realtime:
            table.add_row("decision latency", f"p50 {np.percentile(lat, 50):7.1f} us   p99 {np.percentile(lat, 99):7.1f} us")
            table.add_row("lag", f"{1e3 * run.lag_s[-1]:7.2f} ms" if run.lag_s else "-")
        table.add_row("lost packets", f"{run.lost_packets} (malformed {run.malformed_packets})")
        counts = self.clf.monitor.counts_
        table.add_row("faulty samples", ", ".join(f"{r.value} {n}" for r, n in counts.items() if n) or "none")
        return table

    def on_progress(self, live):
        """The run's ``on_progress``: it reads the run when it redraws, so no Decision object is made per block
        for it (the decision thread's work stays the sinks' own: docs/deploy.md)."""
        def callback(run):
            now = time.perf_counter()
            if now - self.last_refresh > 0.2:
                live.update(self.table(run), refresh=True)  # in this thread: a render never stalls an update
                self.last_refresh = now
                self.since = len(run.decisions)  # latency over the decisions since the last refresh
        return callback


def _counts(counts: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "none"


def _summary_table(summary: dict, title: str):
    """The run's summary as a readable two-column table (what ``run.summary()`` holds, in words and units)."""
    from rich.table import Table

    table = Table(title=title)
    table.add_column("measure")
    table.add_column("value", justify="right")
    pct = lambda d, unit: "-" if d["p50"] is None else f"p50 {d['p50']:.1f}, p99 {d['p99']:.1f}, max {d['max']:.1f} {unit}"
    pace = (f"{summary['input_rate_hz']:.0f} samples/s" if summary["realtime"]
            else f"{summary['speed_x_realtime'] or 0:.1f} x real time")
    table.add_row("samples", f"{summary['n_samples']} ({summary['data_s']:.2f} s of data in {summary['elapsed_s']:.2f} s, {pace})")
    n, n_state = summary["n_decisions"], summary["n_state_decisions"]
    table.add_row("decisions", f"{n}: {n_state} states, {n - n_state} faults")
    if summary["realtime"]:  # only a live stream has a meaningful latency from arrival, and a lag
        table.add_row("decision latency", pct(summary["latency_us"], "us"))
        table.add_row("lag behind the sample clock", pct(summary["lag_ms"], "ms"))
        if "lag_growth_ms" in summary:
            table.add_row("lag growth (last tenth - first)", f"{summary['lag_growth_ms']:.2f} ms")
    table.add_row("lost / malformed packets", f"{summary['lost_packets']} / {summary['malformed_packets']}")
    table.add_row("states decided", _counts({k: v for k, v in summary["states"].items() if k != "fault"}))
    table.add_row("fault decisions by reason", _counts(summary["fault_reasons"]))
    if "accuracy" in summary:
        table.add_row("accuracy vs the replay's labels", f"{100 * summary['accuracy']:.1f} %")
    table.add_row("ended", END_TEXT.get(summary["end_reason"], summary["end_reason"]))
    if rt := summary.get("real_time"):  # what the OS had in effect during the run (--rt)
        table.add_row("real time", f"{rt['scheduler']} {rt['priority']}, cpus {rt['cpus']}, memory locked "
                                   f"{rt['memory_locked_kb']} kB, gc {rt['gc']}")
    return table


def _wrench_range(text: str | None) -> tuple[float, ...] | None:
    import numpy as np   # here, not at the top: `phri --help` and every command's --help load no numpy

    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 6 or not all(np.isfinite(v) and v > 0 for v in values):
        raise PhriInputError("--wrench-range", text, "six positive ranges FX,FY,FZ,TX,TY,TZ in N and N*m")
    return values


@app.command("stream")
@also_as(grinding_app, "grinding stream")
def stream_cmd(
    model: Path = typer.Option(..., "--model", "-m", help="State model file (StateModel.save / phri train)."),
    source: str = typer.Option(..., "--source", "-s", help="Source URL, SCHEME:... of a registered scheme (listed above)."),
    realtime: bool = typer.Option(True, "--realtime/--fast", help="Replay at the recording's pace, or as fast as possible "
                                  "(staleness is then judged on the sample clock only)."),
    seconds: float | None = typer.Option(None, help="Stop after this many seconds (default: until the source ends); with --fast, seconds of data."),
    log: Path | None = typer.Option(None, "--log", help="Write the decisions and the raw stream to this HDF5 file "
                                    "as they come (flushed every 0.5 s; Ctrl-C keeps it); .mcap: the live view's "
                                    "topics as they come (Foxglove, PlotJuggler; docs/deploy.md); .bag: the "
                                    "decisions as a ROS diagnostic_msgs topic, written at the end."),
    publish: list[str] = typer.Option([], "--publish", help="Send each decision as it is made to a decision sink "
                                      "(repeatable): udp://HOST:PORT (the controller's feed; sent by a process on "
                                      "another core when --rt pins the stream, ?send=inline from the decision "
                                      "thread), foxglove://HOST:PORT (live view), mcap:FILE (docs/deploy.md)."),
    overwrite: bool = typer.Option(False, help="Replace an existing --log file (and an mcap: sink's file)."),
    hop_ms: float | None = typer.Option(None, help="Time between decisions, ms, rounded to whole samples "
                                        "(default 1 ms, at least one sample)."),
    backend: str = typer.Option("auto", help="Inference path: auto, numba, numpy, torch, reference."),
    rate_hz: float | None = typer.Option(None, "--rate-hz", help="netft://: the RDT output rate (default: the model's rate)."),
    calibration: Path | None = typer.Option(None, help="netft://: saved netftapi2.xml of the sensor (see docs/netft.md)."),
    counts_per_force: float | None = typer.Option(None, help="netft://: counts per newton (cfgcpf)."),
    counts_per_torque: float | None = typer.Option(None, help="netft://: counts per newton-metre (cfgcpt)."),
    wrench_convention: str | None = typer.Option(None, "--wrench-convention", help=CONVENTION_HELP),
    idle_stop_s: float = typer.Option(2.0, help="Stop when nothing arrived for this long, s."),
    wrench_range: str | None = typer.Option(None, "--wrench-range", help="Fault range FX,FY,FZ,TX,TY,TZ (N, N*m); "
                                            "default the sensor's (recording metadata, calibration cfgmr)."),
    stale_after_ms: float | None = typer.Option(None, help="Stale fault after this long without a sample, ms (default 10)."),
    recovery_ms: float | None = typer.Option(None, help="Clean data needed after a fault, ms (default max(10 ms, window))."),
    latch_stop: bool = typer.Option(False, help="Keep the stop request after recovery (until acknowledged)."),
    rt: str = typer.Option("off", "--rt", help="Real-time scheduling: on (pin to a core, SCHED_FIFO, lock memory "
                           "as far as granted; a notice for the rest), required (refuse to run without SCHED_FIFO "
                           "and locked memory), off (docs/online.md, 'Running real-time')."),
    cpu: int | None = typer.Option(None, "--cpu", help="--rt: the core to pin to (default: the last one allowed)."),
) -> None:
    """Recognise the state live: a decision every hop, a fault and a stop request on bad data.

    Sources (the registered schemes): {sensor_schemes}.

    The source options go to the source's scheme (each takes those it knows, docs/architecture.md): a
    replay gets the pace and the model's label names, a Net F/T the rate and calibration. The summary
    goes to stdout, the live view and messages to stderr. Exit code 0 when states were decided, 2 on bad
    input (also: nothing arrived, a rate that is not the model's), 1 when every decision was a fault or
    the source went silent, 130 on Ctrl-C (the log is kept).
    """
    import numpy as np
    from rich.console import Console
    from rich.live import Live

    from phri.online.realtime import RealtimeSettings, realtime as real_time
    from phri.online.runner import sigint_stops
    from phri.online.session import StreamSettings, open_stream_session

    rt_settings = RealtimeSettings(mode=rt, cpu=cpu)

    settings = StreamSettings(hop_ms=hop_ms, realtime=realtime, seconds=seconds, idle_stop_s=idle_stop_s,
                              backend=backend, stale_after_ms=stale_after_ms, recovery_ms=recovery_ms,
                              wrench_range=_wrench_range(wrench_range), latch_stop=latch_stop)
    if rate_hz is not None and not (np.isfinite(rate_hz) and rate_hz > 0):
        raise PhriInputError("--rate-hz", rate_hz, "a positive RDT output rate in Hz")
    options = {"rate_hz": rate_hz, "calibration": calibration, "counts_per_force": counts_per_force,
               "counts_per_torque": counts_per_torque, "wrench_convention": wrench_convention}
    # pinned before the session opens: a sink's helper process (the live view) then keeps off the stream's core
    with real_time(rt_settings) as granted, open_stream_session(model, source, settings, log=log, overwrite=overwrite,
                                                                publish=publish, source_options=options) as session:
        if granted["refused"]:
            console.print(f"real-time: {granted['refused']} (going on without it)", highlight=False)
        console.print(session.describe(), highlight=False)
        view = _View(session.classifier, source, realtime)
        with sigint_stops() as interrupted, \
                Live(view.table(_EmptyRun()), console=console, auto_refresh=False, transient=False) as live:
            result = session.run(on_progress=view.on_progress(live), stop_when=interrupted)
            live.update(view.table(result.run), refresh=True)
    run = result.run
    if not console.is_terminal:
        console.print()  # the live view's last frame ends without a newline off a terminal
    table = _summary_table(result.summary, f"stream summary ({source})")
    for name, stats in result.sink_stats.items():  # what each decision sink delivered (udp: and where it sent from)
        table.add_row(f"sink {name}", ", ".join(f"{k} {v}" for k, v in stats.items()))
    for name, error in result.sink_errors.items():
        table.add_row(f"sink {name} errors", error)
    Console().print(table)  # the result: stdout
    if log is not None:
        console.print(f"log: {log} ({run.n_samples} samples, {len(run.decisions)} decisions)")
    if result.interrupted:
        console.print("interrupted: the log holds everything up to now" if log is not None else "interrupted")
        raise typer.Exit(130)
    if run.n_samples == 0:
        raise PhriInputError("--source", source, f"a source that streams (nothing arrived in {run.elapsed_s:.1f} s)")
    if result.problem:
        console.print(f"[bold red]error:[/] {result.problem}", highlight=False)
        raise typer.Exit(1)


class _EmptyRun:
    decisions: tuple = ()
    lag_s: tuple = ()
    n_samples = 0
    lost_packets = 0
    malformed_packets = 0
