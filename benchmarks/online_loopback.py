"""Section 2 of ``bench_online_latency.py``: the online classifier on a live loopback stream, a simulated
Net F/T (RDT over UDP, 7 kHz, in another process, pinned to its own core when there is one) into
``run_stream``; the run's summary (rate, latency, lag, lost packets)."""

from __future__ import annotations

import multiprocessing as mp
import os


def _serve(path: str, seconds: float, conn, cpu: int | None) -> None:
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
        except OSError:
            pass
    from phri.io import read_recording
    from phri.sensors import NetFTSimulator

    sim = NetFTSimulator(read_recording(path), loop=True)
    conn.send(sim.address)
    sim.serve_forever(duration_s=seconds)
    conn.send({"sent": sim.n_packets_sent, "samples": sim.n_samples})
    sim.close()


def loopback(model, rec_path: str, seconds: float, cpu_sim: int | None) -> dict:
    from phri.sensors import NetFTClient
    from phri.online import OnlineClassifier
    from phri.online.runner import run_stream

    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_serve, args=(rec_path, seconds + 5.0, child, cpu_sim), daemon=True)
    proc.start()
    address = parent.recv()
    clf = OnlineClassifier(model)
    with NetFTClient(*address, rate_hz=7000.0) as client:
        client.start()
        run = run_stream(clf, client, seconds=seconds, idle_stop_s=1.0)
    proc.terminate()
    proc.join(5)
    s = run.summary()
    return {k: s[k] for k in ("n_samples", "active_s", "input_rate_hz", "n_decisions", "decision_rate_hz",
                              "latency_us", "lag_ms", "lag_growth_ms", "lost_packets", "malformed_packets",
                              "fault_reasons") if k in s}
