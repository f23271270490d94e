"""Issue 20, part 7: `phri stream --rt` - a core, SCHED_FIFO and locked memory as far as granted, put back after."""

from __future__ import annotations

import os

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.online import realtime as rt
from phri.online.realtime import RealtimeSettings, in_effect, realtime

linux = pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="Linux scheduling calls")


@linux
def test_pins_to_the_named_core_and_puts_everything_back():
    before = in_effect()
    cpu = max(os.sched_getaffinity(0))
    with realtime(RealtimeSettings(mode="on", cpu=cpu, priority=1, lock_memory=False)) as granted:
        inside = in_effect()
        assert granted["cpu"] == cpu and inside["cpus"] == [cpu]
        assert granted["sched_fifo"] == (inside["scheduler"] == "SCHED_FIFO")  # granted only where it is in effect
        assert granted["sched_fifo"] or "SCHED_FIFO" in granted["refused"]
    after = in_effect()
    assert (after["cpus"], after["scheduler"], after["priority"]) == (before["cpus"], before["scheduler"],
                                                                      before["priority"])


def refuse(monkeypatch):
    def no(*args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", no)
    monkeypatch.setattr(rt, "_mlockall", lambda: "mlockall: Operation not permitted")


@linux
def test_refused_priority_is_a_notice_with_on_and_an_error_with_required(monkeypatch):
    refuse(monkeypatch)
    before = sorted(os.sched_getaffinity(0))
    with realtime(RealtimeSettings(mode="on", cpu=before[0])) as granted:
        assert not granted["sched_fifo"] and not granted["memory_locked"]
        assert "SCHED_FIFO" in granted["refused"] and "mlockall" in granted["refused"]
        assert in_effect()["cpus"] == [before[0]]  # what was granted still holds
    with pytest.raises(PhriInputError, match="--rt.*SCHED_FIFO"):
        with realtime(RealtimeSettings(mode="required")):
            pytest.fail("ran without real-time priority")
    assert sorted(os.sched_getaffinity(0)) == before


def test_off_changes_nothing_and_bad_settings_are_named():
    before = in_effect()
    with realtime(RealtimeSettings()) as granted:
        assert granted["refused"] == "" and in_effect() == before
    for bad in ({"mode": "yes"}, {"cpu": -1}, {"priority": 0}):
        with pytest.raises(PhriInputError, match=next(iter(bad))):
            RealtimeSettings(**bad)


def test_the_stream_summary_says_what_was_in_effect():
    from phri.online.runner import run_stream
    from phri.recording import WRENCH_CHANNELS, Recording
    from phri.sensors import RecordingReplay

    class Probe:  # the smallest classifier run_stream accepts
        sample_rate_hz, n_samples_ = 1000.0, 0

        def check_source(self, source):
            pass

        def update(self, block):
            return []

        def predict(self, now_s=None):
            return None

    rec = Recording(np.random.default_rng(0).normal(size=(2000, 6)), 1000.0, WRENCH_CHANNELS)
    run = run_stream(Probe(), RecordingReplay(rec, realtime=False, block_size=7))
    got = run.summary()["real_time"]
    assert got["gc"] == "paused" and got["gc_frozen_objects"] > 0  # frozen again after the warm-up blocks
    assert run.n_blocks > rt.WARM_UP_BLOCKS


@linux
def test_stream_rt_required_refuses_to_start_when_refused(monkeypatch, tmp_path, capsys):
    import phri.cli.stream  # noqa: F401  (registers the command)
    from phri.cli._apps import run
    from phri.grinding import simulate, window_dataset
    from phri.io import write_recording
    from phri.models import StateModel

    rec = simulate(n_episodes=1, seed=4).episode_recording(0)
    model = StateModel(model="lstm", model_params={"n_iterations": 5, "hidden_size": 4, "dense_size": 4}).fit_windows(
        window_dataset(simulate(n_episodes=2, seed=0), 5, n_windows=200))
    write_recording(rec, tmp_path / "e.h5")
    argv = ["stream", "--model", str(model.save(tmp_path / "m.pt")), "--source", f"replay:{tmp_path / 'e.h5'}",
            "--fast", "--seconds", "1"]
    refuse(monkeypatch)
    before = sorted(os.sched_getaffinity(0))
    assert run([*argv, "--rt", "required"]) == 2
    assert "--rt" in capsys.readouterr().err and sorted(os.sched_getaffinity(0)) == before
    assert run([*argv, "--rt", "on", "--cpu", str(before[0])]) == 0  # refused: a notice, and the stream runs
    assert "real-time: SCHED_FIFO" in capsys.readouterr().err
