"""phri._progress: plain periodic lines with done/total and ETA when the stream is not a terminal."""

import io
import os
import re
import subprocess
import sys

import pytest

from phri._progress import format_duration, progress
from phri.errors import PhriInputError

LINE = re.compile(r"^(?P<desc>[^:]+): (?P<done>\d+)/(?P<total>\d+) \(\d+ %\), (?P<rest>.*)$")


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def parsed(text):
    lines = text.splitlines()
    assert all(LINE.match(line) for line in lines), lines
    return [LINE.match(line).groupdict() for line in lines]


def test_lines_come_every_interval_not_every_step():
    clock, out = FakeClock(), io.StringIO()
    with progress("training", 100, stream=out, interval_s=5.0, clock=clock) as advance:
        for _ in range(100):
            clock.now += 1.0            # one step a second: a line every 5 steps
            advance()
    rows = parsed(out.getvalue())
    assert rows[0]["rest"] == "started" and rows[-1]["rest"] == "done in 0:01:40"
    periodic = rows[1:-1]
    assert [int(r["done"]) for r in periodic] == list(range(5, 101, 5))
    # the ETA is the remaining steps at the rate so far: 1 s a step
    assert periodic[0]["rest"] == "0:00:05 elapsed, ETA 0:01:35"
    assert periodic[-1]["rest"] == "0:01:40 elapsed, ETA 0:00:00"


def test_total_correction_and_info_note():
    clock, out = FakeClock(), io.StringIO()
    with progress("cells", 4, stream=out, interval_s=0.0, clock=clock) as advance:
        clock.now = 10.0
        advance(2, total=8, info="loss 0.5")
    assert "cells: 2/8 (25 %), 0:00:10 elapsed, ETA 0:00:30, loss 0.5" in out.getvalue().splitlines()


def test_a_failed_block_writes_no_done_line():
    out = io.StringIO()
    with pytest.raises(RuntimeError), progress("x", 3, stream=out, interval_s=0.0) as advance:
        advance()
        raise RuntimeError("boom")
    assert "done in" not in out.getvalue()


def test_bad_interval_variable_names_it(monkeypatch):
    monkeypatch.setenv("PHRI_PROGRESS_INTERVAL_S", "often")
    with pytest.raises(PhriInputError, match="PHRI_PROGRESS_INTERVAL_S"), progress("x", 1, stream=io.StringIO()):
        pass


@pytest.mark.parametrize("seconds, text", [(0, "0:00:00"), (59.6, "0:01:00"), (3725, "1:02:05"), (-3, "0:00:00")])
def test_format_duration(seconds, text):
    assert format_duration(seconds) == text


def test_a_cli_run_into_a_pipe_prints_periodic_lines(tmp_path):
    env = {**os.environ, "PHRI_PROGRESS_INTERVAL_S": "0", "OMP_NUM_THREADS": "1"}
    code = "import sys; from phri.cli import run; sys.exit(run(sys.argv[1:]))"
    done = subprocess.run([sys.executable, "-c", code, "grinding", "simulate", "-n", "3", "-o", str(tmp_path / "g.h5")],
                          capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    rows = [r for r in parsed_lines(done.stderr) if r["desc"] == "simulating episodes"]
    assert [int(r["done"]) for r in rows] == [0, 1, 2, 3, 3]
    assert "\x1b[" not in done.stderr            # no terminal control codes in a log


def parsed_lines(text):
    return [m.groupdict() for m in map(LINE.match, text.splitlines()) if m]
