"""The streaming chain: replay and loopback Net F/T into the online classifier, the HDF5 log, the CLI, the demo."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import phri.cli  # noqa: F401  (registers `phri stream` and `phri grinding evaluate-online`)
from phri.cli._apps import run
from phri.grinding import simulate, window_dataset
from phri.models import StateModel
from phri.io import write_recording
from phri.online import FaultReason, OnlineClassifier
from phri.online.demo import online_demo
from phri.online.runner import read_stream_log, run_stream
from phri.sensors import FaultInjection, NetFTClient, NetFTSimulator, RecordingReplay


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("online")
    rec = simulate(n_episodes=3, seed=0)
    m = StateModel(model="lstm", model_params={"n_iterations": 40, "hidden_size": 8, "dense_size": 8}).fit_windows(
        window_dataset(rec, 5, n_windows=500))
    short = simulate(n_episodes=1, seed=4)
    short = short.episode_recording(0)
    write_recording(short, d / "episode.h5")
    return {"model": m.save(d / "model.pt"), "recording": d / "episode.h5", "rec": short, "dir": d}


def test_replay_run_and_log_round_trip(files, tmp_path):
    clf = OnlineClassifier(files["model"])
    result = run_stream(clf, RecordingReplay(files["rec"], realtime=False), keep_stream=True)
    assert result.n_samples == files["rec"].n_samples
    on_grid = [d for d in result.decisions if d.index % 7 == 6]
    assert len(on_grid) == files["rec"].n_samples // 7
    # off the grid only fault onsets (a host stall over stale_after_s between blocks is a stale fault, as it must be)
    assert all(d.fault for d in result.decisions if d.index % 7 != 6)
    # the replay's labels travel to the decisions: each is the label of the decision's newest sample
    assert result.true_labels == [int(files["rec"].labels[d.index]) for d in result.decisions]
    from phri.online.runner import write_stream_log
    path = write_stream_log(result, tmp_path / "log.h5", label_names=clf.label_names_)
    log = read_stream_log(path)
    np.testing.assert_array_equal(log["stream"]["wrench"], files["rec"].samples)
    assert log["decisions"]["label"].tolist() == [d.label for d in result.decisions]
    assert log["metadata"]["summary"]["n_decisions"] == len(result.decisions)
    with pytest.raises(Exception):
        write_stream_log(result, path)  # never overwrites unasked


def test_loopback_netft_with_an_injected_status_fault(files):
    rec = files["rec"]
    n = 7000  # one second at the recording's rate
    fault_at = 4000
    clf = OnlineClassifier(files["model"])
    start = {}
    sim = NetFTSimulator(rec, faults=FaultInjection(status_words={fault_at: 1}),
                         on_stream_start=lambda t, s, q: start.update(seq=q))
    with sim, NetFTClient(*sim.address, rate_hz=rec.sample_rate_hz) as client:
        client.start(sample_count=n)
        result = run_stream(clf, client, seconds=5.0, idle_stop_s=0.3)
    # every sample arrived or was counted lost (a loss in the very last datagrams cannot be seen)
    assert n // 2 <= result.n_samples and result.n_samples + result.lost_packets <= n
    rows = [d.sequence - start["seq"] for d in result.decisions]
    faults = [r for d, r in zip(result.decisions, rows) if d.fault and d.reason is FaultReason.SENSOR_STATUS]
    # On a loaded machine a datagram may be lost, or a host stall may leave a backlog that is drained as old data;
    # the fault decisions of one block carry that block's newest reason, so the checks below need neither.
    other = [d for d in result.decisions if d.fault and d.reason not in (FaultReason.SENSOR_STATUS, FaultReason.STALE)]
    if result.lost_packets == 0 and not other:
        # at the faulty sample itself (or, if a host stall had already faulted the stream, at the next hop)
        assert faults and 0 <= faults[0] - fault_at < clf.hop_samples
        healthy_after = [r for d, r in zip(result.decisions, rows) if not d.fault and r > fault_at]
        assert healthy_after and healthy_after[0] - fault_at >= clf.fault_config.recovery_samples
    assert result.decisions[-1].reason is FaultReason.STALE  # the stream ended: silence is a stale fault


def test_cli_stream_replay_with_log(files, tmp_path):
    log = tmp_path / "run.h5"
    code = run(["stream", "--model", str(files["model"]), "--source", f"replay:{files['recording']}",
                "--fast", "--log", str(log)])
    assert code == 0
    data = read_stream_log(log)
    assert data["stream"]["time_s"].size == files["rec"].n_samples
    assert data["metadata"]["source"].startswith("replay:")
    assert 0.0 <= data["metadata"]["summary"]["accuracy"] <= 1.0
    assert run(["stream", "--model", str(files["model"]), "--source", "serial:/dev/x"]) == 2
    assert run(["stream", "--model", str(tmp_path / "none.pt"), "--source", "replay:x.h5"]) == 2


def test_cli_evaluate_online_writes_json_and_png(files, tmp_path):
    out = tmp_path / "eval"
    code = run(["grinding", "evaluate-online", "--model", str(files["model"]), "--episodes", "1", "--seed", "7",
                "--out-dir", str(out)])
    assert code == 0
    result = json.loads((out / "results.json").read_text())
    assert result["config"]["seed"] == 7 and result["n_episodes"] == 1
    assert set(result["time_to_fault_ms"]) == {"nan", "saturation", "status", "sequence_gap", "stale"}
    assert (out / "timeline.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_online_demo(files, tmp_path, monkeypatch):
    from phri.online import session

    used, session_run = [], session.StreamSession.run
    monkeypatch.setattr(session.StreamSession, "run", lambda self, **kw: used.append(self) or session_run(self, **kw))
    summary = online_demo(files["model"], simulate(n_episodes=1, seed=1000), tmp_path / "demo", seconds=1.5)
    assert len(used) == 1                      # the demo streams through the session, like `phri stream`
    assert 0 < summary["n_samples_received"] <= summary["n_samples_sent"]
    assert summary["n_samples_received"] + summary["lost_packets"] <= summary["n_samples_sent"]
    assert summary["time_to_fault_ms"] is not None and summary["time_to_fault_ms"] >= 0.0
    assert summary["fault_range"] == [290.0, 290.0, 580.0, 10.0, 10.0, 10.0]  # the simulated sensor's, not a default
    assert json.loads((tmp_path / "demo" / "online_demo.json").read_text())["seed"] == summary["seed"]
    assert (tmp_path / "demo" / "online_timeline.png").exists()


def test_cli_stream_from_a_simulated_netft(files, tmp_path):
    rec = files["rec"]
    log = tmp_path / "netft.h5"
    with NetFTSimulator(rec) as sim:
        host, port = sim.address
        code = run(["stream", "--model", str(files["model"]), "--source", f"netft://{host}:{port}",
                    "--seconds", "1", "--log", str(log)])
    assert code == 0
    data = read_stream_log(log)
    seq = data["stream"]["sequence"]
    assert seq.size > 1000 and np.all(np.diff(seq) >= 1)
    assert data["decisions"]["index"].size >= seq.size // 7
    # the wrench arrived as the recording's, to the calibration's resolution (1e-6 N per count)
    rows = seq[:500] - 1  # rdt_sequence 1 carries the recording's first row
    np.testing.assert_allclose(data["stream"]["wrench"][:500], rec.samples[rows], atol=1e-6)


# -- issue 13 (3, 4, 6) and 14 (4, 9): the stream command -----------------------------------------------------
def test_cli_stream_fast_reports_speed_on_stdout_and_judges_staleness_on_sample_time(files, tmp_path, capsys):
    log = tmp_path / "fast.h5"
    code = run(["stream", "-m", str(files["model"]), "-s", f"replay:{files['recording']}", "--fast",
                "--log", str(log)])
    out, err = capsys.readouterr()
    assert code == 0
    assert "stream summary" in out and "real time" in out and "stream summary" not in err  # results on stdout
    assert "lag" not in out and "{" not in out  # no wall-clock lag in a replay faster than real time, no raw dicts
    summary = read_stream_log(log)["metadata"]["summary"]
    assert "stale" not in summary["fault_reasons"] and summary["speed_x_realtime"] > 1.0
    assert "lag_ms" not in summary and summary["end_reason"] == "exhausted"


@pytest.mark.parametrize("option, value", [("--hop-ms", "0"), ("--hop-ms", "-1"), ("--idle-stop-s", "-1"),
                                           ("--rate-hz", "0"), ("--seconds", "-1"), ("--stale-after-ms", "0"),
                                           ("--wrench-range", "1,2,3"), ("--recovery-ms", "0.1")])
def test_cli_stream_bad_numbers_are_one_error_naming_the_option(files, option, value, capsys):
    code = run(["stream", "-m", str(files["model"]), "-s", f"replay:{files['recording']}", "--fast",
                option, value])
    err = capsys.readouterr().err
    assert code == 2 and option in err and "Traceback" not in err


def test_cli_stream_without_a_sensor_exits_non_zero(files, capsys):
    import socket

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nobody listens there
    code = run(["stream", "-m", str(files["model"]), "-s", f"netft://127.0.0.1:{port}", "--seconds", "3",
                "--idle-stop-s", "0.5"])
    assert code == 2 and "nothing arrived" in capsys.readouterr().err


def test_cli_stream_a_recording_at_another_rate_is_an_error_not_idle_decisions(files, tmp_path, capsys):
    import dataclasses

    rec = files["rec"]
    slow = dataclasses.replace(rec, sample_rate_hz=5000.0, time_s=np.arange(rec.n_samples) / 5000.0)
    write_recording(slow, tmp_path / "rate5k.h5")
    code = run(["stream", "-m", str(files["model"]), "-s", f"replay:{tmp_path / 'rate5k.h5'}", "--fast"])
    err = capsys.readouterr().err
    assert code == 2 and "sample_rate_hz" in err and "7000 Hz" in err


def test_cli_stream_exits_1_when_every_decision_is_a_fault(files, capsys):
    code = run(["stream", "-m", str(files["model"]), "-s", f"replay:{files['recording']}", "--fast",
                "--wrench-range", "1e-3,1e-3,1e-3,1e-3,1e-3,1e-3"])  # everything beyond the range: saturated
    captured = capsys.readouterr()
    assert code == 1 and "no state decided" in captured.err and "saturated" in captured.out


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
def test_stream_log_survives_ctrl_c_and_kill(files, tmp_path, sig):
    """Ctrl-C: exit 130, the log closed with everything; kill -9: the log opens, holding all up to the last flush."""
    import signal

    log = tmp_path / "run.h5"
    proc = _phri("stream", "-m", str(files["model"]), "-s", f"replay:{files['recording']}", "--log", str(log))
    try:
        _wait_for_rows(log, "stream/time_s", n=7000)  # a second of data, in real time
        proc.send_signal(getattr(signal, sig))
        proc.communicate(timeout=60)
    finally:
        proc.kill()
    data = read_stream_log(log)
    n = data["stream"]["time_s"].size
    assert n >= 7000 and data["decisions"]["index"].size >= n // 7 - 1
    np.testing.assert_array_equal(data["stream"]["wrench"], files["rec"].samples[:n])
    if sig == "SIGINT":
        assert proc.returncode == 130 and data["complete"]
        assert data["metadata"]["summary"]["end_reason"] == "interrupted"
        assert data["metadata"]["summary"]["n_samples"] == n  # everything seen is in the file
    else:
        assert proc.returncode == -9 and not data["complete"]


@pytest.mark.slow  # real time: the stream must keep pace on the machine, which a loaded one does not (docs/testing.md)
def test_netft_read_log_survives_ctrl_c(files, tmp_path):
    import signal

    from phri.io import read_recording

    log = tmp_path / "read.h5"
    with NetFTSimulator(files["rec"], loop=True) as sim:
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


def test_cli_stream_exits_1_when_the_sensor_goes_silent(files, tmp_path, capsys):
    short = files["rec"]  # the whole episode (8.6 s), served once: then the sensor is silent
    with NetFTSimulator(short) as sim:
        code = run(["stream", "-m", str(files["model"]), "-s", f"netft://{sim.address[0]}:{sim.address[1]}",
                    "--idle-stop-s", "0.5", "--seconds", "60"])
    captured = capsys.readouterr()
    assert code == 1 and "went silent" in captured.err and "stale" in captured.out


def test_a_sensor_delivering_another_rate_than_it_declares_is_an_error(files):
    """A 1 kHz sensor read as a 7 kHz one (no calibration file to say so): refused after a second of data."""
    from phri.errors import PhriInputError

    clf = OnlineClassifier(files["model"])
    with NetFTSimulator(files["rec"], rate_hz=1000.0, loop=True) as sim, NetFTClient(*sim.address, rate_hz=7000.0) as client:
        client.start()
        with pytest.raises(PhriInputError, match=r"measured \d+ samples/s") as err:
            run_stream(clf, client, seconds=10.0, idle_stop_s=2.0)
    assert err.value.field == "source.sample_rate_hz"
    # about 1 kHz (a loaded host may deliver a few samples/s less), far from the 7 kHz declared
    measured = float(re.search(r"measured (\d+) samples/s", str(err.value)).group(1))
    assert 500 <= measured <= 1500


def test_cli_stream_refuses_an_existing_log_before_loading_the_model(files, tmp_path, capsys):
    log = tmp_path / "exists.h5"
    log.write_bytes(b"keep me")
    code = run(["stream", "-m", str(tmp_path / "not-a-model.pt"), "-s", "replay:x.h5", "--log", str(log)])
    assert code == 2 and "--log" in capsys.readouterr().err and log.read_bytes() == b"keep me"


# -- issue 22 (3): the stream session and its decision sinks ------------------------------------------------------
class ToySink:
    """Records what the session hands it; ``fail_after``: raise on that publish (a broken receiver)."""

    def __init__(self, fail_after: int | None = None):
        self.calls: list[tuple] = []
        self.n_closed = 0
        self.fail_after = fail_after

    def publish(self, block, decisions):
        if self.fail_after is not None and len(self.calls) >= self.fail_after:
            raise ConnectionError("receiver gone")
        self.calls.append((block, list(decisions)))

    def close(self):
        self.n_closed += 1


def test_session_hands_every_decision_to_each_sink_once_then_closes_it(files):
    from phri.online.session import DecisionSink, StreamSession

    sinks = [ToySink(), ToySink()]
    assert all(isinstance(s, DecisionSink) for s in sinks)
    session = StreamSession(OnlineClassifier(files["model"]), RecordingReplay(files["rec"], realtime=False),
                            sinks=sinks)
    result = session.run()
    for sink in sinks:
        published = [d for _, ds in sink.calls for d in ds]
        assert published == result.run.decisions and published   # every decision, in order, exactly once
        assert all(block.n_samples and ds for block, ds in sink.calls)
        assert sink.n_closed == 1
    # each call carries the decisions of its own block: their newest samples lie inside it
    for block, ds in sinks[0].calls:
        assert all(block.sequence[0] <= d.sequence <= block.sequence[-1] for d in ds)
    assert result.problem is None and result.sink_errors == {}


def test_a_failing_sink_is_counted_and_named_not_the_end_of_the_stream(files):
    from phri.online.session import StreamSession

    broken, fine = ToySink(fail_after=3), ToySink()
    result = StreamSession(OnlineClassifier(files["model"]), RecordingReplay(files["rec"], realtime=False),
                           sinks=[broken, fine]).run()
    n_published = len(fine.calls)
    assert len(broken.calls) == 3 and broken.n_closed == 1
    assert result.sink_errors == {"0: ToySink": f"{n_published - 3} calls raised; first publish: ConnectionError: "
                                                "receiver gone"}        # still called each time: a stop may get through
    assert [d for _, ds in fine.calls for d in ds] == result.run.decisions
    assert result.run.end_reason == "exhausted" and fine.n_closed == 1


def test_sinks_are_closed_when_the_run_fails(files):
    from phri.online.session import StreamSession

    sink = ToySink()

    def crash(run, new):
        if run.n_blocks == 5:
            raise RuntimeError("display died")

    session = StreamSession(OnlineClassifier(files["model"]), RecordingReplay(files["rec"], realtime=False),
                            sinks=[sink])
    with pytest.raises(RuntimeError, match="display died"):
        session.run(on_block=crash)
    assert sink.n_closed == 1 and sink.calls


class _GoesSilent:
    """A live source of ``n`` samples of a recording, then nothing (a sensor unplugged)."""

    realtime = True

    def __init__(self, rec, n):
        self.replay = RecordingReplay(rec, realtime=False, block_size=7)
        self.n, self.sent = n, 0
        self.sample_rate_hz, self.channels = rec.sample_rate_hz, self.replay.channels

    def read_block(self, timeout_s=None):
        import dataclasses
        import time

        if self.sent >= self.n:
            time.sleep(timeout_s or 0.001)
            return None
        block = self.replay.read_block()
        self.sent += block.n_samples
        return dataclasses.replace(block, receive_time_s=time.perf_counter())

    exhausted = False

    def stats(self):
        return self.replay.stats()

    def close(self):
        self.replay.close()


def test_the_stale_stop_of_a_silent_source_reaches_the_sinks(files):
    from phri.online.session import StreamSession

    import dataclasses

    sink = ToySink()
    clf = OnlineClassifier(files["model"])
    # stale after 0.1 s of host time: a loaded machine's stall between two reads of the data is not silence
    clf = OnlineClassifier(files["model"], fault_config=dataclasses.replace(clf.fault_config, stale_after_s=0.1))
    result = StreamSession(clf, _GoesSilent(files["rec"], 700), idle_stop_s=0.5, sinks=[sink]).run()
    assert result.run.end_reason == "silent"
    block, ds = sink.calls[-1]
    assert block.n_samples == 0 and block.channels == files["rec"].channels[:6]   # no data came: a block of none
    assert len(ds) == 1 and ds[0].reason is FaultReason.STALE and ds[0].stop
    assert sum(b.n_samples == 0 for b, _ in sink.calls) == 1           # one stop, not one per poll


def test_open_stream_session_follows_the_model_and_the_data(files, tmp_path):
    from phri.errors import PhriInputError
    from phri.online.session import StreamSettings, open_stream_session

    settings = StreamSettings(hop_ms=2.5, realtime=False)
    with open_stream_session(files["model"], f"replay:{files['recording']}", settings) as session:
        assert session.classifier.hop_samples == 18                    # 2.5 ms at 7 kHz: 17.5 rounded
        assert "rounded to whole samples" in session.describe()
        assert session.classifier.fault_config.host_stale is False
        result = session.run()
    assert result.summary["n_samples"] == files["rec"].n_samples
    assert session.source.exhausted
    with pytest.raises(PhriInputError, match="--hop-ms"):
        open_stream_session(files["model"], f"replay:{files['recording']}", StreamSettings(hop_ms=0.01))
    with pytest.raises(PhriInputError, match="--model"):
        open_stream_session(tmp_path / "none.pt", f"replay:{files['recording']}")


def test_record_any_scheme_keeps_the_samples(files, tmp_path, capsys):
    from phri.io import read_recording

    out = tmp_path / "copy.h5"
    assert run(["record", f"replay:{files['recording']}", "--fast", "--seconds", "0.5", "-o", str(out)]) == 0
    copy = read_recording(out)
    assert copy.n_samples == 3500 and copy.channels[-1] == "status"       # 0.5 s of data at 7 kHz
    np.testing.assert_array_equal(copy.select(files["rec"].channels[:6]).samples, files["rec"].samples[:3500, :6])
    assert copy.metadata["source"] == f"replay:{files['recording']}" and copy.metadata["scheme"] == "replay"
    # the replay's true labels are kept, by name (a recorded replay can be trained and evaluated on)
    assert copy.label_names == files["rec"].label_names
    np.testing.assert_array_equal(copy.labels, files["rec"].labels[:3500])
    assert "samples" in capsys.readouterr().out
    csv = tmp_path / "copy.csv"
    assert run(["record", f"replay:{out}", "--fast", "-o", str(csv)]) == 0   # a recording of a recording, to CSV
    again = read_recording(csv)
    assert again.channels == copy.channels and again.n_samples == copy.n_samples
    assert [again.label_names[k] for k in again.labels] == [copy.label_names[k] for k in copy.labels]
    assert run(["record", f"replay:{out}", "--fast", "-o", str(csv)]) == 2   # never replaces unasked
    assert run(["record", "serial:/dev/x", "-o", str(tmp_path / "x.h5")]) == 2
