"""`phri stream --publish URL` and `--log x.mcap`: the stream session opens the decision sinks by URL.

The done-when of the decision-sink issue, end to end through the command: a UDP reader gets every decision of a
replayed recording in order (the same states and stop flags as the session's own log), and a ``.mcap`` log holds
the live view's topics, written as the run goes.
"""

from __future__ import annotations

import dataclasses
import os
import re
import socket
import time

import numpy as np
import pytest

from phri.cli import run
from phri.grinding import simulate, window_dataset
from phri.io import write_recording
from phri.models import StateModel
from phri.online.sinks import read_datagram, read_mcap_log
from phri.online.sinks.udp_sender import process_sender_supported
from phri.online.stream_log import read_stream_log

pytest.importorskip("foxglove")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("sinks_cli")
    rec = simulate(n_episodes=2, seed=0)
    model = StateModel(model="lstm", model_params={"n_iterations": 30, "hidden_size": 8, "dense_size": 8})
    model.fit_windows(window_dataset(rec, 5, n_windows=300)).save(d / "m.pt")
    one = simulate(n_episodes=1, seed=3).episode_recording(0)
    keep = np.arange(one.n_samples) < 7 * 800                       # 0.8 s: about 800 decisions
    short = dataclasses.replace(one, samples=one.samples[keep], time_s=one.time_s[keep], episode=one.episode[keep],
                                labels=one.labels[keep])
    write_recording(short, d / "replay.h5")
    return d


def _drain(rx: socket.socket) -> list:
    got = []
    while True:
        try:
            got.append(read_datagram(rx.recv(65536)))
        except BlockingIOError:
            return got


@pytest.mark.parametrize("rt", [[], pytest.param(["--rt", "on"], marks=pytest.mark.skipif(
    not process_sender_supported() or len(getattr(os, "sched_getaffinity", lambda _: ())(0)) < 2,
    reason="no sender process here"))], ids=["inline", "rt on: the sender process"])
def test_stream_publish_udp_delivers_every_decision_in_order(files, tmp_path, rt, capsys):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)   # every datagram of the run fits the buffer
    rx.setblocking(False)
    log = tmp_path / "run.h5"
    # --rt on pins the stream to a core (and asks for SCHED_FIFO): the feed is then sent by its sender process
    code = run(["stream", "-m", str(files / "m.pt"), "-s", f"replay:{files / 'replay.h5'}", "--fast", *rt,
                "--log", str(log), "--publish", f"udp://127.0.0.1:{rx.getsockname()[1]}"])
    time.sleep(0.2)  # what the sender process sent last is in the reader's buffer (close() waits for it anyway)
    got = _drain(rx)
    rx.close()
    assert code == 0
    logged = read_stream_log(log)
    decided = logged["decisions"]
    n = len(decided["label"])
    assert n >= 600 and len(got) == n                               # 100 % of the decisions
    summary = " ".join(re.sub("[│┃]", " ", capsys.readouterr().out).split())  # what the sink delivered, said
    assert f"sent {n}, dropped 0, refused 0, errors 0, lost 0, sender_died 0, send {'process' if rt else 'inline'}" \
        in summary
    assert [g.sequence for g in got] == list(range(n))              # in order, none lost
    assert [g.sample_index for g in got] == decided["index"].tolist()
    assert [g.state for g in got] == decided["label"].tolist()
    assert [g.stop for g in got] == decided["stop"].astype(bool).tolist()


@pytest.mark.slow  # real time: on a loaded machine the replay falls behind and the stream (rightly) refuses old data
def test_stream_publish_udp_and_foxglove_the_done_when_command(files, tmp_path):
    """``phri stream -m model.pt -s replay:rec.h5 --publish udp://... --publish foxglove://...`` in real time: the
    reader gets every decision in order, a Foxglove client sees the topics (the view process serves them)."""
    from foxglove_client import FoxgloveClient

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    rx.setblocking(False)
    with socket.socket() as probe:  # a free TCP port for the server
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    client = FoxgloveClient(f"ws://127.0.0.1:{port}", connect_within_s=60)
    client.start()  # connects as soon as the stream's server is up, subscribes to every topic
    log = tmp_path / "run.h5"
    code = run(["stream", "-m", str(files / "m.pt"), "-s", f"replay:{files / 'replay.h5'}", "--log", str(log),
                "--publish", f"udp://127.0.0.1:{rx.getsockname()[1]}", "--publish", f"foxglove://127.0.0.1:{port}"])
    client.stop.set()
    client.join(10)
    got = _drain(rx)
    rx.close()
    assert code == 0 and client.error is None
    decided = read_stream_log(log)["decisions"]
    assert [g.sequence for g in got] == list(range(len(decided["label"])))  # 100 %, in order
    assert [g.state for g in got] == decided["label"].tolist()
    seen = {topic for topic, _, _ in client.messages}
    assert {"/phri/wrench", "/phri/state", "/phri/truth"} <= seen      # a replay of a labelled recording
    indices = [m["index"] for topic, _, m in client.messages if topic == "/phri/state"]
    assert indices == sorted(indices) and set(indices) <= set(decided["index"].tolist())


def test_stream_log_mcap_holds_the_live_topics(files, tmp_path):
    path = tmp_path / "run.mcap"
    assert run(["stream", "-m", str(files / "m.pt"), "-s", f"replay:{files / 'replay.h5'}", "--fast",
                "--log", str(path)]) == 0
    log = read_mcap_log(path)
    states = log.topic("/phri/state")
    assert log.complete and len(states) >= 600
    assert [m["index"] for m in states] == sorted(m["index"] for m in states)
    assert len(log.topic("/phri/wrench")) == len(states) and log.topic("/phri/truth")
    assert run(["stream", "-m", str(files / "m.pt"), "-s", f"replay:{files / 'replay.h5'}", "--fast",
                "--log", str(path)]) == 2                           # an existing log is never overwritten unasked


def test_an_unknown_sink_scheme_is_refused_before_streaming(files, capsys):
    code = run(["stream", "-m", str(files / "m.pt"), "-s", f"replay:{files / 'replay.h5'}", "--fast",
                "--publish", "serial:/dev/ttyUSB0"])
    assert code == 2 and "serial:/dev/ttyUSB0" in capsys.readouterr().err
