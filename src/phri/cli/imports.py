"""``phri import BAG --topic /wrench -o rec.h5`` and ``phri export REC -o X.bag``: ROS bags in and out.

Thin: the work is :func:`phri.io.rosbag.read_wrench_bag` (header stamps, rate
estimated from the mean step between gaps, uneven stamps described) and
:func:`~phri.io.rosbag.write_wrench_bag`. Also holds
:func:`warnings_as_notes`, which the data commands use to show phri's warnings
(a rounded window length, uneven stamps, a CSV without episodes) as one yellow
line each instead of Python's warning format.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import typer

from phri.cli._apps import app, console, progress_bar
from phri.errors import PhriInputError


@contextmanager
def warnings_as_notes() -> Iterator[None]:
    """Show each warning raised inside as one yellow ``note:`` line on the console (each text once)."""
    shown: set[str] = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = str(message)
        if text not in shown:
            shown.add(text)
            console.print(f"[yellow]note:[/] {text}", highlight=False, soft_wrap=True)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        yield


@app.command("import")
def import_cmd(
    bag: Path = typer.Argument(..., help="ROS 1 .bag file, ROS 2 bag folder or .mcap file."),
    topic: str = typer.Option("/wrench", "--topic", "-t", help="Topic of geometry_msgs/msg/WrenchStamped messages."),
    out: Path = typer.Option(..., "--out", "-o", help="Recording to write (.h5 or .csv)."),
    time: str = typer.Option("header", "--time", help="Time stamps: header (when measured) or bag (when recorded)."),
    episode_gap_s: float | None = typer.Option(None, "--episode-gap-s",
                                               help="Start a new episode at each gap between stamps longer than this, s."),
    overwrite: bool = typer.Option(False, help="Replace OUT if it exists."),
) -> None:
    """Read a ROS bag's WrenchStamped topic (ROS 1 or 2, incl. MCAP) into a recording with its header time stamps.

    The rate is estimated from the stamps and printed; uneven, reordered or repeated stamps are said.
    """
    from phri.io import write_recording
    from phri.io.rosbag import read_wrench_bag

    if out.exists() and not overwrite:
        raise PhriInputError("--out", str(out), "a path that does not exist yet (or --overwrite)")
    if not bag.exists():  # before the progress line: one line of error
        raise PhriInputError("BAG", str(bag), "an existing ROS 1 .bag file, ROS 2 bag folder or .mcap file")
    with warnings_as_notes(), progress_bar(f"reading {topic} of {bag.name}", 0) as advance:
        rec = read_wrench_bag(bag, topic, time=time, episode_gap_s=episode_gap_s, progress=advance)
    write_recording(rec, out, overwrite=overwrite)
    ts = rec.metadata["time_stamps"]
    console.print(f"wrote {out}: {rec}")
    console.print(f"time from the {ts['source']} stamps; rate {rec.sample_rate_hz:.9g} Hz estimated from the mean step "
                  f"between gaps (steps {1e3 * ts['min_step_s']:.4g} to {1e3 * ts['max_step_s']:.4g} ms, median "
                  f"{1e3 * ts['median_step_s']:.4g} ms; {ts['n_gaps']} gaps longer than 1.5 medians)",
                  highlight=False, soft_wrap=True)


@app.command("export")
def export_cmd(
    recording: Path = typer.Argument(..., help="Recording with the wrench channels fx_n .. tz_nm (.h5 or .csv)."),
    out: Path = typer.Option(..., "--out", "-o", help="Bag to write: X.bag (ROS 1), X.mcap (ROS 2 MCAP file) or a "
                             "folder (ROS 2 bag)."),
    topic: str = typer.Option("/wrench", "--topic", "-t", help="Topic of the geometry_msgs/msg/WrenchStamped messages."),
    frame_id: str = typer.Option("sensor", "--frame-id", help="Header frame id."),
    overwrite: bool = typer.Option(False, help="Replace OUT if it exists."),
) -> None:
    """Write a recording's wrench as a ROS bag topic of WrenchStamped, stamped with its sample times."""
    from phri.io import read_recording
    from phri.io.rosbag import write_wrench_bag

    if not recording.exists():
        raise PhriInputError("RECORDING", str(recording), "an existing .h5 or .csv recording")
    with warnings_as_notes():
        rec = read_recording(recording)
        write_wrench_bag(rec, out, topic=topic, frame_id=frame_id, overwrite=overwrite)
    console.print(f"wrote {out}: {rec.n_samples} WrenchStamped messages on {topic} "
                  f"({rec.duration_s:.3g} s at {rec.sample_rate_hz:.6g} Hz)", highlight=False, soft_wrap=True)
