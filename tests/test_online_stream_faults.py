"""A stream's faults and failures: an injected status fault, a sensor at another rate, no sensor, a silent one,
only faults, bad options, an existing log (the model and episode: the ``online_files`` fixture, tests/conftest.py).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import phri.cli  # noqa: F401  (registers `phri stream`)
from phri.cli._apps import run
from phri.io import write_recording
from phri.online import FaultReason, OnlineClassifier
from phri.online.runner import run_stream
from phri.sensors import FaultInjection, NetFTClient, NetFTSimulator


def test_loopback_netft_with_an_injected_status_fault(online_files):
    rec = online_files["rec"]
    n = 7000  # one second at the recording's rate
    fault_at = 4000
    clf = OnlineClassifier(online_files["model"])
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


@pytest.mark.parametrize("option, value", [("--hop-ms", "0"), ("--hop-ms", "-1"), ("--idle-stop-s", "-1"),
                                           ("--rate-hz", "0"), ("--seconds", "-1"), ("--stale-after-ms", "0"),
                                           ("--wrench-range", "1,2,3"), ("--recovery-ms", "0.1")])
def test_cli_stream_bad_numbers_are_one_error_naming_the_option(online_files, option, value, capsys):
    code = run(["stream", "-m", str(online_files["model"]), "-s", f"replay:{online_files['recording']}", "--fast",
                option, value])
    err = capsys.readouterr().err
    assert code == 2 and option in err and "Traceback" not in err


def test_cli_stream_without_a_sensor_exits_non_zero(online_files, capsys):
    import socket

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nobody listens there
    code = run(["stream", "-m", str(online_files["model"]), "-s", f"netft://127.0.0.1:{port}", "--seconds", "3",
                "--idle-stop-s", "0.5"])
    assert code == 2 and "nothing arrived" in capsys.readouterr().err


def test_cli_stream_a_recording_at_another_rate_is_an_error_not_idle_decisions(online_files, tmp_path, capsys):
    import dataclasses

    rec = online_files["rec"]
    slow = dataclasses.replace(rec, sample_rate_hz=5000.0, time_s=np.arange(rec.n_samples) / 5000.0)
    write_recording(slow, tmp_path / "rate5k.h5")
    code = run(["stream", "-m", str(online_files["model"]), "-s", f"replay:{tmp_path / 'rate5k.h5'}", "--fast"])
    err = capsys.readouterr().err
    assert code == 2 and "sample_rate_hz" in err and "7000 Hz" in err


def test_cli_stream_exits_1_when_every_decision_is_a_fault(online_files, capsys):
    code = run(["stream", "-m", str(online_files["model"]), "-s", f"replay:{online_files['recording']}", "--fast",
                "--wrench-range", "1e-3,1e-3,1e-3,1e-3,1e-3,1e-3"])  # everything beyond the range: saturated
    captured = capsys.readouterr()
    assert code == 1 and "no state decided" in captured.err and "saturated" in captured.out


@pytest.mark.slow   # 8.6 s of real-time UDP: on a slowed machine the delivered rate is refused first (exit 2)
def test_cli_stream_exits_1_when_the_sensor_goes_silent(online_files, tmp_path, capsys):
    short = online_files["rec"]  # the whole episode (8.6 s), served once: then the sensor is silent
    with NetFTSimulator(short) as sim:
        code = run(["stream", "-m", str(online_files["model"]), "-s", f"netft://{sim.address[0]}:{sim.address[1]}",
                    "--idle-stop-s", "0.5", "--seconds", "60"])
    captured = capsys.readouterr()
    assert code == 1 and "went silent" in captured.err and "stale" in captured.out


def test_a_sensor_delivering_another_rate_than_it_declares_is_an_error(online_files):
    """A 1 kHz sensor read as a 7 kHz one (no calibration file to say so): refused after a second of data."""
    from phri.errors import PhriInputError

    clf = OnlineClassifier(online_files["model"])
    with NetFTSimulator(online_files["rec"], rate_hz=1000.0, loop=True) as sim, NetFTClient(*sim.address, rate_hz=7000.0) as client:
        client.start()
        with pytest.raises(PhriInputError, match=r"measured \d+ samples/s") as err:
            run_stream(clf, client, seconds=10.0, idle_stop_s=2.0)
    assert err.value.field == "source.sample_rate_hz"
    # about 1 kHz (a loaded host may deliver a few samples/s less), far from the 7 kHz declared
    measured = float(re.search(r"measured (\d+) samples/s", str(err.value)).group(1))
    assert 500 <= measured <= 1500


def test_cli_stream_refuses_an_existing_log_before_loading_the_model(online_files, tmp_path, capsys):
    log = tmp_path / "exists.h5"
    log.write_bytes(b"keep me")
    code = run(["stream", "-m", str(tmp_path / "not-a-model.pt"), "-s", "replay:x.h5", "--log", str(log)])
    assert code == 2 and "--log" in capsys.readouterr().err and log.read_bytes() == b"keep me"
