"""``phri netft-sim``: serve a recording as a simulated ATI Net F/T (``phri record netft://...`` records one)."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from phri.cli._apps import app, console
from phri.errors import PhriInputError

CAL_HELP = "A saved copy of the sensor's http://SENSOR/netftapi2.xml (cfgcpf, cfgcpt, units)."
CPF_HELP = "Counts per newton (the sensor's cfgcpf; default 1000000)."
CPT_HELP = "Counts per newton-metre (cfgcpt; default 1000000)."
CONVENTION_HELP = ("The wrench's sign convention as the source reports it, z=<toward_part|toward_robot>,"
                   "wrench=<robot_on_tool|tool_on_robot> (docs/models.md, 'The wrench's sign convention'): for a "
                   "source that declares none (a Net F/T: its tool transform sets it; a bag; an undeclared "
                   "recording); a model trained on another refuses it. Default: as the source declares, or undeclared.")
RPP_HELP = "netft://: records per datagram: 1 = the RDT real-time mode, >1 = buffered mode"


@app.command("netft-sim")
def netft_sim_cmd(
    recording: Path = typer.Argument(..., help="Recording (.h5/.csv) with fx_n fy_n fz_n tx_nm ty_nm tz_nm."),
    host: str = typer.Option("127.0.0.1", help="Address to listen on (0.0.0.0: every interface)."),
    port: int = typer.Option(49152, help="UDP port (the Net F/T's RDT port is 49152)."),
    rate_hz: float | None = typer.Option(None, "--rate-hz", help="Output rate; default the recording's rate "
                                         "(7000 Hz for the grinding simulator); 0 = as fast as possible."),
    loop: bool = typer.Option(False, help="Start over at the end of the recording."),
    seconds: float | None = typer.Option(None, help="Stop serving after this many seconds."),
    records_per_packet: int = typer.Option(10, "--records-per-packet", help="Records per datagram when a client "
                                           "asks for buffered mode (the RDT buffer size)."),
    buffer: int | None = typer.Option(None, "--buffer", hidden=True, help="Old spelling of --records-per-packet."),
    drop_probability: float = typer.Option(0.0, help="Drop each datagram with this probability (fault injection)."),
    calibration: Path | None = typer.Option(None, help=CAL_HELP),
    counts_per_force: float | None = typer.Option(None, help=CPF_HELP),
    counts_per_torque: float | None = typer.Option(None, help=CPT_HELP),
) -> None:
    """Serve RECORDING over the RDT protocol as a simulated Net F/T, at real time."""
    from rich.live import Live

    from phri.cli._spellings import old_option
    from phri.io import read_recording
    from phri.sensors import FaultInjection, NetFTSimulator, calibration_from

    buffer = old_option(records_per_packet, buffer, old="--buffer", new="--records-per-packet", default=10)

    if not 0 < port < 65536:
        raise PhriInputError("--port", port, "a UDP port in 1..65535")
    if rate_hz is not None and not (rate_hz >= 0 and rate_hz < float("inf")):
        raise PhriInputError("--rate-hz", rate_hz, "a rate in Hz >= 0 (0 = as fast as possible)")
    if seconds is not None and not seconds > 0:
        raise PhriInputError("--seconds", seconds, "a positive number of seconds")
    if not 1 <= buffer <= 40:
        raise PhriInputError("--records-per-packet", buffer, "a whole number of records per datagram in 1..40")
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
