"""``phri import BAG --topic /wrench -o rec.h5``: a ROS bag's wrench topic into a phri recording.

Thin: the work is :func:`phri.io.rosbag.read_wrench_bag` (header stamps, rate
estimated from the median step, uneven stamps described). Also holds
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
    """Read a ROS bag's WrenchStamped topic (ROS 1 or 2, incl. MCAP) into a recording with its header time stamps."""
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
    console.print(f"time from the {ts['source']} stamps; rate {rec.sample_rate_hz:.6g} Hz estimated from the median step "
                  f"{1e3 * ts['median_step_s']:.4g} ms (steps {1e3 * ts['min_step_s']:.4g} to {1e3 * ts['max_step_s']:.4g} ms, "
                  f"{ts['n_gaps']} longer than 1.5 medians)", highlight=False, soft_wrap=True)
