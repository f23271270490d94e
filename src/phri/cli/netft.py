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
    log: Path | None = typer.Option(None, "--log", help="Write the stream to this recording (.h5 or .csv)."),
    rate_hz: float = typer.Option(7000.0, "--rate-hz", help="The RDT output rate set on the sensor."),
    buffered: int = typer.Option(1, help="Records per datagram: 1 = real-time mode, >1 = buffered mode."),
    bias: bool = typer.Option(False, help="Send a software bias before recording."),
    calibration: Path | None = typer.Option(None, help=CAL_HELP),
    counts_per_force: float | None = typer.Option(None, help=CPF_HELP),
    counts_per_torque: float | None = typer.Option(None, help=CPT_HELP),
    overwrite: bool = typer.Option(False, help="Replace LOG if it exists."),
) -> None:
    """Stream from a Net F/T for SECONDS and report rate, lost packets and faults (optionally log it)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from phri.io import write_recording
    from phri.sensors import open_netft, record_blocks

    if not seconds > 0:
        raise PhriInputError("--seconds", seconds, "a positive number of seconds")
    if log is not None and log.exists() and not overwrite:
        raise PhriInputError("--log", str(log), "a path that does not exist yet (pass --overwrite to replace it)")
    blocks = []
    with open_netft(source, calibration=calibration, counts_per_force=counts_per_force, counts_per_torque=counts_per_torque,
                    rate_hz=rate_hz, records_per_packet=buffered, bias=bias) as client:
        started = time.time()
        t0 = time.perf_counter()
        with Progress(TextColumn("[bold]recording"), BarColumn(), TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                      console=console) as bar:
            task = bar.add_task("rec", total=seconds, info="")
            n = 0
            for block in client.blocks(duration_s=seconds, idle_stop_s=None):
                blocks.append(block)
                n += block.n_samples
                bar.update(task, completed=min(time.perf_counter() - t0, seconds),
                           info=f"{n} samples, {client.stats().n_lost_packets} lost")
            bar.update(task, completed=seconds)
        elapsed = time.perf_counter() - t0
        stats = client.stats()
    n = sum(b.n_samples for b in blocks)
    table = Table(title=f"netft-read {source}")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for name, value in [("samples", n), ("received rate (Hz)", f"{n / elapsed:.1f}"), ("datagrams", stats.n_packets),
                        ("lost datagrams", stats.n_lost_packets), ("malformed datagrams", stats.n_malformed),
                        ("out-of-order datagrams", stats.n_out_of_order), ("samples with status faults", stats.n_status_faults)]:
        table.add_row(name, str(value))
    console.print(table)
    if n == 0:
        raise PhriInputError("source", source, f"a sensor that streams (nothing arrived in {seconds:g} s)")
    if log is not None:
        cal = client.calibration
        rec = record_blocks(blocks, rate_hz, metadata={
            "source": source, "sensor": "ATI Net F/T (RDT)", "started_unix_s": started,
            "calibration": {"counts_per_force": cal.counts_per_force, "counts_per_torque": cal.counts_per_torque,
                            "force_unit": cal.force_unit, "torque_unit": cal.torque_unit},
            "rdt_mode": "realtime" if buffered == 1 else f"buffered x{buffered}", "biased": bias,
            "n_lost_packets": stats.n_lost_packets, "n_malformed": stats.n_malformed,
            "n_status_faults": stats.n_status_faults})
        write_recording(rec, log, overwrite=overwrite)
        console.print(f"wrote {log}: {rec}")
