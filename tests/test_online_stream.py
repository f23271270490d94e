"""The streaming chain: replay and loopback Net F/T into the online classifier, the HDF5 log (also after Ctrl-C
and kill), `phri stream`, `phri record`, `phri grinding evaluate-online`, the demo.

Fault handling: tests/test_online_stream_faults.py; the stream session and its sinks: tests/test_online_session.py.
The model and the replayed episode: the ``online_files`` fixture (tests/conftest.py).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import phri.cli  # noqa: F401  (registers `phri stream` and `phri grinding evaluate-online`)
from phri.cli._apps import run
from phri.grinding import simulate
from phri.online import OnlineClassifier
from phri.online.demo import online_demo
from phri.online.runner import read_stream_log, run_stream
from phri.sensors import NetFTSimulator, RecordingReplay


def test_replay_run_and_log_round_trip(online_files, tmp_path):
    clf = OnlineClassifier(online_files["model"])
    result = run_stream(clf, RecordingReplay(online_files["rec"], realtime=False), keep_stream=True)
    assert result.n_samples == online_files["rec"].n_samples
    on_grid = [d for d in result.decisions if d.index % 7 == 6]
    assert len(on_grid) == online_files["rec"].n_samples // 7
    # off the grid only fault onsets (a host stall over stale_after_s between blocks is a stale fault, as it must be)
    assert all(d.fault for d in result.decisions if d.index % 7 != 6)
    # the replay's labels travel to the decisions: each is the label of the decision's newest sample
    assert result.true_labels == [int(online_files["rec"].labels[d.index]) for d in result.decisions]
    from phri.online.runner import write_stream_log
    path = write_stream_log(result, tmp_path / "log.h5", label_names=clf.label_names_)
    log = read_stream_log(path)
    np.testing.assert_array_equal(log["stream"]["wrench"], online_files["rec"].samples)
    assert log["decisions"]["label"].tolist() == [d.label for d in result.decisions]
    assert log["metadata"]["summary"]["n_decisions"] == len(result.decisions)
    with pytest.raises(Exception):
        write_stream_log(result, path)  # never overwrites unasked


def test_seconds_of_a_fast_replay_are_seconds_of_data_and_of_host_time_when_live(online_files):
    rec, clf = online_files["rec"], OnlineClassifier(online_files["model"])
    fast = run_stream(clf, RecordingReplay(rec, realtime=False, block_size=7), seconds=0.5)
    # a fast replay stops after the block that reaches 0.5 s of data, however slow or fast the host is
    assert fast.end_reason == "seconds" and fast.n_samples == round(0.5 * rec.sample_rate_hz)
    clf.reset()
    live = run_stream(clf, RecordingReplay(rec, realtime=True), seconds=0.5)
    # a real-time replay stops on the host's clock: at most about 0.5 s of data (less on a loaded host, which a run
    # of 0.2 s once left with none), never the whole episode
    assert live.end_reason == "seconds" and 0 < live.n_samples < 0.8 * rec.sample_rate_hz < rec.n_samples


def test_cli_stream_replay_with_log(online_files, tmp_path):
    log = tmp_path / "run.h5"
    code = run(["stream", "--model", str(online_files["model"]), "--source", f"replay:{online_files['recording']}",
                "--fast", "--log", str(log)])
    assert code == 0
    data = read_stream_log(log)
    assert data["stream"]["time_s"].size == online_files["rec"].n_samples
    assert data["metadata"]["source"].startswith("replay:")
    assert 0.0 <= data["metadata"]["summary"]["accuracy"] <= 1.0
    assert run(["stream", "--model", str(online_files["model"]), "--source", "serial:/dev/x"]) == 2
    assert run(["stream", "--model", str(tmp_path / "none.pt"), "--source", "replay:x.h5"]) == 2


def test_cli_evaluate_online_writes_json_and_png(online_files, tmp_path):
    out = tmp_path / "eval"
    code = run(["grinding", "evaluate-online", "--model", str(online_files["model"]), "--episodes", "1", "--seed", "7",
                "--out-dir", str(out)])
    assert code == 0
    result = json.loads((out / "results.json").read_text())
    assert result["config"]["seed"] == 7 and result["n_episodes"] == 1
    assert set(result["time_to_fault_ms"]) == {"nan", "saturation", "status", "sequence_gap", "stale"}
    assert (out / "timeline.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow   # real time at 7 kHz over loopback: on a loaded machine the replay falls behind and is refused
def test_online_demo(online_files, tmp_path, monkeypatch):
    from phri.online import session

    used, session_run = [], session.StreamSession.run
    monkeypatch.setattr(session.StreamSession, "run", lambda self, **kw: used.append(self) or session_run(self, **kw))
    summary = online_demo(online_files["model"], simulate(n_episodes=1, seed=1000), tmp_path / "demo", seconds=1.5)
    assert len(used) == 1                      # the demo streams through the session, like `phri stream`
    assert 0 < summary["n_samples_received"] <= summary["n_samples_sent"]
    assert summary["n_samples_received"] + summary["lost_packets"] <= summary["n_samples_sent"]
    assert summary["time_to_fault_ms"] is not None and summary["time_to_fault_ms"] >= 0.0
    assert summary["fault_range"] == [290.0, 290.0, 580.0, 10.0, 10.0, 10.0]  # the simulated sensor's, not a default
    assert json.loads((tmp_path / "demo" / "online_demo.json").read_text())["seed"] == summary["seed"]
    assert (tmp_path / "demo" / "online_timeline.png").exists()


def test_cli_stream_from_a_simulated_netft(online_files, tmp_path):
    rec = online_files["rec"]
    log = tmp_path / "netft.h5"
    with NetFTSimulator(rec) as sim:
        host, port = sim.address
        code = run(["stream", "--model", str(online_files["model"]), "--source", f"netft://{host}:{port}",
                    "--seconds", "1", "--log", str(log)])
    assert code == 0
    data = read_stream_log(log)
    seq = data["stream"]["sequence"]
    assert seq.size > 1000 and np.all(np.diff(seq) >= 1)
    assert data["decisions"]["index"].size >= seq.size // 7
    # the wrench arrived as the recording's, to the calibration's resolution (1e-6 N per count)
    rows = seq[:500] - 1  # rdt_sequence 1 carries the recording's first row
    np.testing.assert_allclose(data["stream"]["wrench"][:500], rec.samples[rows], atol=1e-6)


def test_cli_stream_fast_reports_speed_on_stdout_and_judges_staleness_on_sample_time(online_files, tmp_path, capsys):
    log = tmp_path / "fast.h5"
    code = run(["stream", "-m", str(online_files["model"]), "-s", f"replay:{online_files['recording']}", "--fast",
                "--log", str(log)])
    out, err = capsys.readouterr()
    assert code == 0
    assert "stream summary" in out and "real time" in out and "stream summary" not in err  # results on stdout
    assert "lag" not in out and "{" not in out  # no wall-clock lag in a replay faster than real time, no raw dicts
    summary = read_stream_log(log)["metadata"]["summary"]
    assert "stale" not in summary["fault_reasons"] and summary["speed_x_realtime"] > 1.0
    assert "lag_ms" not in summary and summary["end_reason"] == "exhausted"


def _phri(*args):
    import subprocess
    import sys

    env = {**__import__("os").environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-c", "import sys; from phri.cli import main; sys.argv[0] = 'phri'; main()",
                             *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_rows(path, dataset, n=1, timeout_s=120.0):
    """Poll a log being written (it is valid at every flush) until ``dataset`` has ``n`` rows."""
    import time

    import h5py

    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if path.exists():
            try:
                with h5py.File(path, "r", swmr=True) as f:
                    if f[dataset].shape[0] >= n:
                        return
            except (OSError, KeyError):
                pass
        time.sleep(0.2)
    raise AssertionError(f"{path} got no rows in {timeout_s} s")


@pytest.mark.slow  # real time: the stream must keep pace on the machine, which a loaded one does not (docs/testing.md)
@pytest.mark.parametrize("sig", ["SIGINT", "SIGKILL"])
def test_stream_log_survives_ctrl_c_and_kill(online_files, tmp_path, sig):
    """Ctrl-C: exit 130, the log closed with everything; kill -9: the log opens, holding all up to the last flush."""
    import signal

    log = tmp_path / "run.h5"
    proc = _phri("stream", "-m", str(online_files["model"]), "-s", f"replay:{online_files['recording']}", "--log", str(log))
    try:
        _wait_for_rows(log, "stream/time_s", n=7000)  # a second of data, in real time
        proc.send_signal(getattr(signal, sig))
        proc.communicate(timeout=60)
    finally:
        proc.kill()
    data = read_stream_log(log)
    n = data["stream"]["time_s"].size
    assert n >= 7000 and data["decisions"]["index"].size >= n // 7 - 1
    np.testing.assert_array_equal(data["stream"]["wrench"], online_files["rec"].samples[:n])
    if sig == "SIGINT":
        assert proc.returncode == 130 and data["complete"]
        assert data["metadata"]["summary"]["end_reason"] == "interrupted"
        assert data["metadata"]["summary"]["n_samples"] == n  # everything seen is in the file
    else:
        assert proc.returncode == -9 and not data["complete"]


@pytest.mark.slow  # real time: the stream must keep pace on the machine, which a loaded one does not (docs/testing.md)
def test_netft_read_log_survives_ctrl_c(online_files, tmp_path):
    import signal

    from phri.io import read_recording

    log = tmp_path / "read.h5"
    with NetFTSimulator(online_files["rec"], loop=True) as sim:
        proc = _phri("netft-read", f"netft://{sim.address[0]}:{sim.address[1]}", "--seconds", "120", "--log", str(log))
        try:
            _wait_for_rows(log, "samples", n=3000)
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=60)
        finally:
            proc.kill()
    assert proc.returncode == 130
    rec = read_recording(log)
    assert rec.n_samples >= 3000 and rec.channels[-1] == "status"
    assert "n_lost_packets" in rec.metadata and rec.metadata["sensor"].startswith("ATI")


def test_record_any_scheme_keeps_the_samples(online_files, tmp_path, capsys):
    from phri.io import read_recording

    out = tmp_path / "copy.h5"
    assert run(["record", f"replay:{online_files['recording']}", "--fast", "--seconds", "0.5", "-o", str(out)]) == 0
    copy = read_recording(out)
    assert copy.n_samples == 3500 and copy.channels[-1] == "status"       # 0.5 s of data at 7 kHz
    np.testing.assert_array_equal(copy.select(online_files["rec"].channels[:6]).samples, online_files["rec"].samples[:3500, :6])
    assert copy.metadata["source"] == f"replay:{online_files['recording']}" and copy.metadata["scheme"] == "replay"
    # the replay's true labels are kept, by name (a recorded replay can be trained and evaluated on)
    assert copy.label_names == online_files["rec"].label_names
    np.testing.assert_array_equal(copy.labels, online_files["rec"].labels[:3500])
    assert "samples" in capsys.readouterr().out
    csv = tmp_path / "copy.csv"
    assert run(["record", f"replay:{out}", "--fast", "-o", str(csv)]) == 0   # a recording of a recording, to CSV
    again = read_recording(csv)
    assert again.channels == copy.channels and again.n_samples == copy.n_samples
    assert [again.label_names[k] for k in again.labels] == [copy.label_names[k] for k in copy.labels]
    assert run(["record", f"replay:{out}", "--fast", "-o", str(csv)]) == 2   # never replaces unasked
    assert run(["record", "serial:/dev/x", "-o", str(tmp_path / "x.h5")]) == 2
