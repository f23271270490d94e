"""Progress that shows anywhere: a rich bar in a terminal, plain periodic lines in a log or a CI job.

A bar redraws one terminal line; written to a file or a pipe it shows nothing
useful until the work ends. So when the stream is not a terminal, progress is a
plain line every ``interval_s`` seconds (default 5; ``$PHRI_PROGRESS_INTERVAL_S``)
while the count moves, and at least once a minute while a long step runs
without moving it, each with done/total, elapsed time and an ETA::

    training lstm: 3/12 (25 %), 0:00:41 elapsed, ETA 0:02:03
    training lstm: 12/12 (100 %), done in 0:02:44

Examples
--------
>>> import io
>>> out = io.StringIO()
>>> with progress("counting", 3, stream=out, interval_s=0) as advance:
...     for _ in range(3):
...         advance()
>>> print(out.getvalue())   # doctest: +ELLIPSIS
counting: 0/3 (0 %), started
counting: 1/3 (33 %), 0:00:00 elapsed, ETA 0:00:00
...
counting: 3/3 (100 %), done in 0:00:00
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import IO

__all__ = ["INTERVAL_ENV", "format_duration", "progress"]

INTERVAL_ENV = "PHRI_PROGRESS_INTERVAL_S"
_HEARTBEAT_S = 60.0   # a line at least this often while a single step runs long

Advance = Callable[..., None]


def format_duration(seconds: float) -> str:
    """``H:MM:SS`` of a non-negative number of seconds.

    >>> format_duration(3725.4)
    '1:02:05'
    """
    s = round(max(seconds, 0.0))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def _interval_from_env(default: float = 5.0) -> float:
    raw = os.environ.get(INTERVAL_ENV, "").strip()
    if not raw:
        return default
    try:
        value = float(raw)
    except ValueError:
        value = -1.0
    if not value >= 0.0:
        from phri.errors import PhriInputError

        raise PhriInputError(INTERVAL_ENV, raw, "a non-negative number of seconds")
    return value


def _is_terminal(stream: IO[str]) -> bool:
    try:
        return bool(stream.isatty()) and os.environ.get("TERM") != "dumb"
    except (AttributeError, ValueError):
        return False


class _Lines:
    """The plain-line reporter: state plus one lock, shared by ``advance`` and the heartbeat thread."""

    def __init__(self, description: str, total: int, stream: IO[str], interval_s: float,
                 clock: Callable[[], float]):
        self.description, self.total, self.stream = description, max(int(total), 0), stream
        self.interval_s, self.clock = interval_s, clock
        self.done, self.info = 0, ""
        self.started = self.last_line = clock()
        self.printed_done = 0
        self.lock = threading.Lock()

    def _write(self, text: str) -> None:
        suffix = f", {self.info}" if self.info else ""
        try:
            self.stream.write(f"{self.description}: {text}{suffix}\n")
            self.stream.flush()
        except ValueError:          # the stream was closed under us (e.g. a test runner's capture ended)
            pass

    def _fraction(self) -> str:
        share = f" ({100 * self.done // self.total} %)" if self.total else ""
        return f"{self.done}/{self.total}{share}"

    def _line(self, now: float) -> None:
        elapsed = now - self.started
        if self.done and self.total:
            eta = format_duration(elapsed / self.done * max(self.total - self.done, 0))
        else:
            eta = "unknown"
        self._write(f"{self._fraction()}, {format_duration(elapsed)} elapsed, ETA {eta}")
        self.last_line, self.printed_done = now, self.done

    def start(self) -> None:
        with self.lock:
            self._write(f"{self._fraction()}, started")

    def advance(self, n: int = 1, total: int | None = None, info: str | None = None) -> None:
        with self.lock:
            if total is not None:
                self.total = max(int(total), 0)
            if info is not None:
                self.info = info
            self.done += n
            now = self.clock()
            if now - self.last_line >= self.interval_s:
                self._line(now)

    def tick(self) -> None:
        """Called by the heartbeat: a line when the count moved unprinted, or a long step is still running."""
        with self.lock:
            now = self.clock()
            quiet = now - self.last_line
            if (self.done != self.printed_done and quiet >= self.interval_s) or quiet >= max(_HEARTBEAT_S,
                                                                                            self.interval_s):
                self._line(now)

    def finish(self) -> None:
        with self.lock:
            self._write(f"{self._fraction()}, done in {format_duration(self.clock() - self.started)}")


@contextmanager
def progress(description: str, total: int, *, stream: IO[str] | None = None, interval_s: float | None = None,
             clock: Callable[[], float] = time.monotonic) -> Iterator[Advance]:
    """Report the progress of ``total`` steps; yields ``advance(n=1, total=None, info=None)``.

    ``total`` given to ``advance`` corrects the length; ``info`` is a short note
    shown beside the count (e.g. the latest loss). ``stream`` defaults to
    ``sys.stderr``; a terminal gets a rich bar, anything else plain lines every
    ``interval_s`` seconds (:data:`INTERVAL_ENV`, default 5) while the count
    moves, once a minute while it does not, and a last line when the block ends.
    """
    stream = sys.stderr if stream is None else stream
    if _is_terminal(stream):
        with _rich_bar(description, total, stream) as advance:
            yield advance
        return
    lines = _Lines(description, total, stream, _interval_from_env() if interval_s is None else interval_s, clock)
    lines.start()
    stop = threading.Event()

    def heartbeat() -> None:
        while not stop.wait(min(max(lines.interval_s, 0.5), _HEARTBEAT_S)):
            lines.tick()

    thread = threading.Thread(target=heartbeat, name="phri-progress", daemon=True)
    thread.start()
    try:
        yield lines.advance
    finally:
        stop.set()
        thread.join()
    lines.finish()   # only when the work finished: an exception leaves the last periodic line standing


@contextmanager
def _rich_bar(description: str, total: int, stream: IO[str]) -> Iterator[Advance]:
    from rich import progress as rp
    from rich.console import Console

    columns = (rp.TextColumn("[bold]{task.description}"), rp.BarColumn(), rp.MofNCompleteColumn(),
               rp.TimeElapsedColumn(), rp.TimeRemainingColumn(), rp.TextColumn("{task.fields[info]}"))
    with rp.Progress(*columns, console=Console(file=stream), transient=False) as bar:
        task = bar.add_task(description, total=total, info="")

        def advance(n: int = 1, total: int | None = None, info: str | None = None) -> None:
            fields = {} if info is None else {"info": info}
            bar.update(task, advance=n, **({} if total is None else {"total": total}), **fields)

        yield advance
