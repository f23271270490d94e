"""``phri record SOURCE_URL --seconds S -o out.h5``: any registered source into a recording.

Thin: the work is :func:`phri.online.record.record_source`. ``phri netft-read`` is its old spelling
(its ``--log`` is ``--out``, its ``--buffered`` is ``--records-per-packet``).
"""

from __future__ import annotations

from pathlib import Path

import typer

from phri.cli._apps import app, console
from phri.cli._spellings import also_as, old_option
from phri.cli.netft import CAL_HELP, CONVENTION_HELP, CPF_HELP, CPT_HELP, RPP_HELP


@app.command("record")
@also_as(app, "netft-read")
def record_cmd(
    source: str = typer.Argument(..., help="Source URL, SCHEME:... of a registered scheme (listed above)."),
    seconds: float | None = typer.Option(None, help="How long to record (default: until the source ends or is "
                                         "silent for 2 s); with --fast, seconds of data."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Recording to write (.h5: as it comes, flushed every "
                                    "0.5 s, kept on Ctrl-C or a crash; .csv: at the end). Default: only count."),
    log: Path | None = typer.Option(None, "--log", hidden=True, help="Old spelling of --out."),
    realtime: bool = typer.Option(True, "--realtime/--fast", help="A replay at its pace, or as fast as it reads."),
    rate_hz: float | None = typer.Option(None, "--rate-hz", help="netft://: the RDT output rate set on the sensor "
                                         "(default 7000)."),
    records_per_packet: int | None = typer.Option(None, "--records-per-packet", help=RPP_HELP + " (default 1)."),
    buffered: int | None = typer.Option(None, "--buffered", hidden=True, help="Old spelling of --records-per-packet."),
    bias: bool = typer.Option(False, help="netft://: send a software bias before recording."),
    calibration: Path | None = typer.Option(None, help="netft://: " + CAL_HELP),
    counts_per_force: float | None = typer.Option(None, help="netft://: " + CPF_HELP),
    counts_per_torque: float | None = typer.Option(None, help="netft://: " + CPT_HELP),
    wrench_convention: str | None = typer.Option(None, "--wrench-convention", help=CONVENTION_HELP),
    overwrite: bool = typer.Option(False, help="Replace OUT if it exists."),
) -> None:
    """Record any source (a sensor, a replay, a bag, a plug-in scheme) and report rate, lost packets and faults.

    Sources (the registered schemes): {sensor_schemes}.

    The options go to the source's scheme (each takes those it knows). The table goes to stdout,
    progress and messages to stderr; Ctrl-C stops early (exit 130, the recording kept).
    """
    from rich.console import Console
    from rich.table import Table

    from phri.errors import PhriInputError
    from phri.online.record import record_source
    from phri.online.runner import sigint_stops

    out = old_option(out, log, old="--log", new="--out")
    records_per_packet = old_option(records_per_packet, buffered, old="--buffered", new="--records-per-packet")
    if records_per_packet is not None and not 1 <= records_per_packet <= 40:
        raise PhriInputError("--records-per-packet", records_per_packet, "a whole number of records per datagram in 1..40")
    options = {"rate_hz": rate_hz, "records_per_packet": records_per_packet, "bias": bias or None,
               "calibration": calibration, "counts_per_force": counts_per_force, "counts_per_torque": counts_per_torque,
               "wrench_convention": wrench_convention}
    with sigint_stops() as interrupted:
        result = record_source(source, seconds=seconds, out=out, overwrite=overwrite, realtime=realtime,
                               source_options=options, progress=True, stop_when=interrupted)
    table = Table(title=f"record {source}")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for name, value in result.rows():
        table.add_row(name, value)
    Console().print(table)  # the result: stdout
    if out is not None:
        console.print(f"wrote {out}: {result.n_samples} samples at {result.sample_rate_hz:g} Hz")
    if result.interrupted:
        console.print("interrupted")
        raise typer.Exit(130)
