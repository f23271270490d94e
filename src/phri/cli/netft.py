"""``phri netft-sim`` (serve a recording as a simulated ATI Net F/T) and ``phri netft-read`` (record one)."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from phri.cli._apps import app, console
from phri.errors import PhriInputError

CAL_HELP = "A saved copy of the sensor's http://SENSOR/netftapi2.xml (cfgcpf, cfgcpt, units)."
CPF_HELP = "Counts per newton (the sensor's cfgcpf; default 1000000)."
CPT_HELP = "Counts per newton-metre (cfgcpt; default 1000000)."


@app.command("netft-sim")
def netft_sim_cmd(
    recording: Path = typer.Argument(..., help="Recording (.h5/.csv) with fx_n fy_n fz_n tx_nm ty_nm tz_nm."),
    host: str = typer.Option("127.0.0.1", help="Address to listen on (0.0.0.0: every interface)."),
    port: int = typer.Option(49152, help="UDP port (the Net F/T's RDT port is 49152)."),
    rate_hz: float | None = typer.Option(None, "--rate-hz", help="Output rate; default the recording's rate "
                                         "(7000 Hz for the grinding simulator); 0 = as fast as possible."),
    loop: bool = typer.Option(False, help="Start over at the end of the recording."),
    seconds: float | None = typer.Option(None, help="Stop serving after this many seconds."),
    buffer: int = typer.Option(10, "--buffer", help="Records per datagram in buffered mode (RDT buffer size)."),
    drop_probability: float = typer.Option(0.0, help="Drop each datagram with this probability (fault injection)."),
    calibration: Path | None = typer.Option(None, help=CAL_HELP),
    counts_per_force: float | None = typer.Option(None, help=CPF_HELP),
    counts_per_torque: float | None = typer.Option(None, help=CPT_HELP),
) -> None:
    """Serve RECORDING over the RDT protocol as a simulated Net F/T, at real time."""
    from rich.live import Live

    from phri.io import read_recording
    from phri.sensors import FaultInjection, NetFTSimulator, calibration_from

    if not 0 < port < 65536:
        raise PhriInputError("--port", port, "a UDP port in 1..65535")
    if rate_hz is not None and not (rate_hz >= 0 and rate_hz < float("inf")):
        raise PhriInputError("--rate-hz", rate_hz, "a rate in Hz >= 0 (0 = as fast as possible)")
    if seconds is not None and not seconds > 0:
        raise PhriInputError("--seconds", seconds, "a positive number of seconds")
    if not 1 <= buffer <= 40:
        raise PhriInputError("--buffer", buffer, "a whole number of records per datagram in 1..40")
    if not 0.0 <= drop_probability <= 1.0:
        raise PhriInputError("--drop-probability", drop_probability, "a probability in [0, 1]")
    rec = read_recording(recording)
    sim = NetFTSimulator(rec, host=host, port=port, rate_hz=rate_hz, loop=loop, buffered_records_per_packet=buffer,
                         calibration=calibration_from(calibration, counts_per_force=counts_per_force,
                                                      counts_per_torque=counts_per_torque),
                         faults=FaultInjection(drop_probability=drop_probability))
    address = "%s:%d" % sim.address
    rate = "as fast as possible" if sim.rate_hz == 0 else f"{sim.rate_hz:g} Hz"
    console.print(f"simulated Net F/T on udp://{address} (connect with netft://{address}), {rec.n_samples} samples "
                  f"at {rate}{', looping' if loop else ''}; Ctrl-C to stop")
    t_end = None if seconds is None else time.perf_counter() + seconds
    sim.start()

    def line() -> str:
        state = "streaming" if sim.streaming else ("finished" if sim.finished else "waiting for a start request")
        return (f"{state}: {sim.n_samples} samples, {sim.n_packets_sent} datagrams sent, {sim.n_packets_dropped} dropped, "
                f"{sim.n_requests} requests")

    try:
        with Live(line(), console=console, refresh_per_second=4, transient=False) as live:
            while (t_end is None or time.perf_counter() < t_end) and not (sim.finished and not loop):
                time.sleep(0.25)
                live.update(line())
            live.update(line())
    except KeyboardInterrupt:
        pass
    finally:
        sim.close()
    console.print(f"served {sim.n_samples} samples in {sim.n_packets_sent} datagrams ({sim.n_packets_dropped} dropped)")


@app.command("netft-read")
def netft_read_cmd(
    source: str = typer.Argument(..., help="netft://HOST[:PORT] of the sensor (or of `phri netft-sim`)."),
    seconds: float = typer.Option(..., help="How long to record."),
    log: Path | None = typer.Option(None, "--log", help="Write the stream to this recording (.h5: as it comes, "
                                    "flushed every 0.5 s, kept on Ctrl-C or a crash; .csv: at the end)."),
    rate_hz: float = typer.Option(7000.0, "--rate-hz", help="The RDT output rate set on the sensor."),
    buffered: int = typer.Option(1, help="Records per datagram: 1 = real-time mode, >1 = buffered mode."),
    bias: bool = typer.Option(False, help="Send a software bias before recording."),
    calibration: Path | None = typer.Option(None, help=CAL_HELP),
    counts_per_force: float | None = typer.Option(None, help=CPF_HELP),
    counts_per_torque: float | None = typer.Option(None, help=CPT_HELP),
    overwrite: bool = typer.Option(False, help="Replace LOG if it exists."),
) -> None:
    """Stream from a Net F/T for SECONDS and report rate, lost packets and faults (optionally log it).

    The table goes to stdout, progress and messages to stderr; Ctrl-C stops early (exit 130, the log kept).
    """
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from phri._atomic import check_target
    from phri.io import write_recording
    from phri.online.runner import sigint_stops
    from phri.online.stream_log import RecordingLog
    from phri.recording import WRENCH_UNITS
    from phri.sensors import open_netft, record_blocks

    if not seconds > 0:
        raise PhriInputError("--seconds", seconds, "a positive number of seconds")
    if not (rate_hz > 0 and rate_hz < float("inf")):
        raise PhriInputError("--rate-hz", rate_hz, "a positive RDT output rate in Hz")
    if not 1 <= buffered <= 40:
        raise PhriInputError("--buffered", buffered, "a whole number of records per datagram in 1..40")
    incremental = log is not None and log.suffix.lower() in (".h5", ".hdf5")
    if log is not None:
        check_target(log, overwrite=overwrite, field="--log")  # before connecting
        if not incremental and log.suffix.lower() != ".csv":
            raise PhriInputError("--log", str(log), "a .h5/.hdf5 or .csv file name")
    blocks = []
    n = 0
    with open_netft(source, calibration=calibration, counts_per_force=counts_per_force, counts_per_torque=counts_per_torque,
                    rate_hz=rate_hz, records_per_packet=buffered, bias=bias) as client:
        cal = client.calibration
        meta = {"source": source, "sensor": "ATI Net F/T (RDT)", "started_unix_s": time.time(),
                "calibration": {"counts_per_force": cal.counts_per_force, "counts_per_torque": cal.counts_per_torque,
                                "force_unit": cal.force_unit, "torque_unit": cal.torque_unit},
                "rdt_mode": "realtime" if buffered == 1 else f"buffered x{buffered}", "biased": bias}
        if client.sensor_range is not None:
            meta["sensor_range"] = client.sensor_range  # the fault monitor's range when this recording is replayed
        writer = (RecordingLog(log, sample_rate_hz=rate_hz, channels=client.channels, units=WRENCH_UNITS,
                               metadata=meta, overwrite=overwrite) if incremental else None)
        t0 = time.perf_counter()
        with sigint_stops() as interrupted, Progress(TextColumn("[bold]recording"), BarColumn(),
                                                     TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                                                     console=console) as bar:
            task = bar.add_task("rec", total=seconds, info="")
            try:
                for block in client.blocks(duration_s=seconds, idle_stop_s=None):
                    if writer is not None:
                        writer.append(block)
                    else:
                        blocks.append(block)
                    n += block.n_samples
                    bar.update(task, completed=min(time.perf_counter() - t0, seconds),
                               info=f"{n} samples, {client.stats().n_lost_packets} lost")
                    if interrupted():
                        break
            finally:
                stats = client.stats()
                counters = {"n_lost_packets": stats.n_lost_packets, "n_malformed": stats.n_malformed,
                            "n_status_faults": stats.n_status_faults}
                if writer is not None:
                    writer.close(counters, complete=True)
            stopped = interrupted()
            if not stopped:
                bar.update(task, completed=seconds)
        elapsed = time.perf_counter() - t0
    table = Table(title=f"netft-read {source}")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for name, value in [("samples", n), ("received rate (Hz)", f"{n / elapsed:.1f}"), ("datagrams", stats.n_packets),
                        ("lost datagrams", stats.n_lost_packets), ("malformed datagrams", stats.n_malformed),
                        ("out-of-order datagrams", stats.n_out_of_order), ("samples with status faults", stats.n_status_faults)]:
        table.add_row(name, str(value))
    Console().print(table)  # the result: stdout
    if n and log is not None and not incremental:
        rec = record_blocks(blocks, rate_hz, metadata={**meta, **counters})
        write_recording(rec, log, overwrite=overwrite)
    if log is not None and (n or incremental):
        console.print(f"wrote {log}: {n} samples")
    if stopped:
        console.print("interrupted")
        raise typer.Exit(130)
    if n == 0:
        raise PhriInputError("source", source, f"a sensor that streams (nothing arrived in {seconds:g} s)")
