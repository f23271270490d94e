"""Sustained 7 kHz RDT over loopback: received rate, lag, backlog growth, lost packets, CPU per sample.

A simulated Net F/T (``NetFTSimulator``, in its own process) streams a looping
7 kHz recording over 127.0.0.1. Three readers take the stream in turn, each for
``--seconds``:

* ``naive``      — the usual hand-written loop: blocking ``recv`` of one datagram, ``struct.unpack``, per-sample
                   Python conversion (the baseline);
* ``phri-eager`` — ``NetFTClient.read_block`` with a blocking wait (wakes per datagram, drains what is queued);
* ``phri-1khz``  — ``NetFTClient.read_block(0)`` once per 1 ms tick, as a 1 kHz decision loop would.

Lag of a sample = host time the reader had it minus the time the simulated device
was due to send it (stream start + n / rate, same host clock). "Growing" compares
the median lag of the last tenth of the run with the first tenth and fits a slope.
CPU is the reader process's CPU time per sample (the simulator runs elsewhere).
A second, socket-free figure times decoding alone: ``struct`` per record vs
``RDTParser.parse_many`` on batches of 1, 7 (a 1 ms tick at 7 kHz) and 70 datagrams.

Run: ``python benchmarks/bench_netft_loopback.py`` (60 s per reader) or ``--seconds 10``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import socket
import struct
import time

import numpy as np

from phri.sensors import Calibration, NetFTClient, NetFTSimulator
from phri.sensors.netft_protocol import RDTCommand, RDTParser, encode_records, encode_request
from phri.recording import WRENCH_CHANNELS, Recording


def _serve(rate_hz: float, max_s: float, queue) -> None:
    t = np.arange(7000) / 7000.0
    wrench = np.column_stack([20 * np.sin(2 * np.pi * 40 * t)] * 3 + [0.5 * np.cos(2 * np.pi * 25 * t)] * 3)
    rec = Recording(wrench, 7000.0, WRENCH_CHANNELS)
    sim = NetFTSimulator(rec, rate_hz=rate_hz, loop=True, on_stream_start=lambda t0, n0, s0: queue.put((t0, n0, s0)))
    queue.put(sim.address)
    sim.serve_forever(duration_s=max_s)


def _naive(address, seconds: float, rate_hz: float, queue):
    scale = Calibration().scale_si.tolist()
    unpack = struct.Struct(">III6i").unpack
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 2**20)
    sock.connect(address)
    sock.settimeout(0.5)
    sock.send(encode_request(RDTCommand.START_REALTIME))
    t0, _, s0 = queue.get(timeout=5)
    lag, at, last, lost, n = [], [], None, 0, 0
    cpu0, t_end = time.process_time(), time.perf_counter() + seconds
    while True:
        try:
            data = sock.recv(2048)
        except socket.timeout:
            break
        now = time.perf_counter()
        if now >= t_end:
            break
        if len(data) != 36:
            continue
        rdt, _ft, _status, *counts = unpack(data)
        _wrench = [c * s for c, s in zip(counts, scale)]
        if last is not None and rdt != last + 1:
            lost += rdt - last - 1
        last = rdt
        n += 1
        lag.append(now - (t0 + (rdt - s0) / rate_hz))
        at.append(now)
    cpu = time.process_time() - cpu0
    sock.send(encode_request(RDTCommand.STOP))
    sock.close()
    return np.array(at), np.array(lag), lost, cpu


def _phri(address, seconds: float, rate_hz: float, queue, tick_s: float | None):
    client = NetFTClient(*address, rate_hz=rate_hz, timeout_s=0.5, max_packets=4096).open()
    client.start()
    t0, _, s0 = queue.get(timeout=5)
    lags, ats = [], []
    cpu0 = time.process_time()
    start = time.perf_counter()
    t_end, next_tick = start + seconds, start
    while True:
        if tick_s is not None:
            next_tick += tick_s
            pause = next_tick - time.perf_counter()
            if pause > 0:
                time.sleep(pause)
            block = client.read_block(0.0)
        else:
            block = client.read_block()
        now = time.perf_counter()
        if now >= t_end:
            break
        if block is None:
            if tick_s is None:
                break
            continue
        # a sample's device time; the client's sequence is the unwrapped rdt_sequence in real-time mode
        lags.append(block.receive_time_s - (t0 + (block.sequence - s0) / rate_hz))
        ats.append(np.full(block.n_samples, block.receive_time_s))
    cpu = time.process_time() - cpu0
    lost = client.stats().n_lost_packets
    client.close()
    return np.concatenate(ats), np.concatenate(lags), lost, cpu


def run_reader(name: str, seconds: float, rate_hz: float) -> dict:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_serve, args=(rate_hz, seconds + 30, queue), daemon=True)
    proc.start()
    try:
        address = queue.get(timeout=30)
        if name == "naive":
            at, lag, lost, cpu = _naive(address, seconds, rate_hz, queue)
        else:
            at, lag, lost, cpu = _phri(address, seconds, rate_hz, queue, 1e-3 if name == "phri-1khz" else None)
    finally:
        proc.terminate()
        proc.join(5)
    n = lag.size
    span = at[-1] - at[0]
    # backlog growth: a line through the medians of ten equal slices of the run (robust to scheduling spikes)
    slices = np.array_split(np.arange(n), 10)
    mid_t = np.array([np.median(at[i] - at[0]) for i in slices])
    med = np.array([np.median(lag[i]) for i in slices])
    slope = np.polyfit(mid_t, med, 1)[0]
    return {"reader": name, "samples": n, "rate_hz": n / span if span > 0 else float("nan"), "lost": lost,
            "lag_p50_ms": 1e3 * np.percentile(lag, 50), "lag_p99_ms": 1e3 * np.percentile(lag, 99),
            "lag_first_p50_ms": 1e3 * med[0], "lag_last_p50_ms": 1e3 * med[-1], "slope_ms_per_min": 6e4 * slope,
            "growing": bool(slope * span > 1e-3), "cpu_us_per_sample": 1e6 * cpu / max(n, 1)}


def parse_microbench(batch: int, n_records: int = 70_000) -> tuple[float, float]:
    """ns per record to decode and convert to N: struct per record vs ``RDTParser.parse_many`` per batch."""
    rng = np.random.default_rng(0)
    packets = [encode_records(i, i, 0, rng.integers(-10**6, 10**6, (1, 6))) for i in range(n_records)]
    unpack = struct.Struct(">III6i").unpack
    scale = Calibration().scale_si.tolist()
    t = time.perf_counter()
    for p in packets:
        rdt, ft, status, *counts = unpack(p)
        _ = [c * s for c, s in zip(counts, scale)]
    t_struct = time.perf_counter() - t
    parser, scale_np = RDTParser(), Calibration().scale_si
    t = time.perf_counter()
    for i in range(0, n_records, batch):
        records = parser.parse_many(packets[i:i + batch])
        _ = records.counts * scale_np
    t_numpy = time.perf_counter() - t
    return 1e9 * t_struct / n_records, 1e9 * t_numpy / n_records


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="duration of each reader's run (default 60)")
    ap.add_argument("--rate-hz", type=float, default=7000.0)
    ap.add_argument("--readers", default="naive,phri-eager,phri-1khz")
    args = ap.parse_args()
    rows = [run_reader(name, args.seconds, args.rate_hz) for name in args.readers.split(",")]
    print(f"loopback RDT at {args.rate_hz:g} Hz, {args.seconds:g} s per reader")
    head = ("reader", "samples", "rate_hz", "lost", "lag_p50_ms", "lag_p99_ms", "lag_first_p50_ms", "lag_last_p50_ms",
            "slope_ms_per_min", "growing", "cpu_us_per_sample")
    print(" ".join(f"{h:>17}" for h in head))
    for r in rows:
        print(" ".join(f"{r[h]:>17.3f}" if isinstance(r[h], float) else f"{r[h]!s:>17}" for h in head))
    base = next((r for r in rows if r["reader"] == "naive"), None)
    if base:
        for r in rows:
            if r is not base:
                print(f"CPU per sample, naive / {r['reader']}: {base['cpu_us_per_sample'] / r['cpu_us_per_sample']:.2f}x; "
                      f"lag p99 {r['reader']} / naive: {r['lag_p99_ms'] / base['lag_p99_ms']:.2f}x")
    for batch in (1, 7, 70):
        ns_struct, ns_numpy = parse_microbench(batch)
        print(f"decode+convert per record, batches of {batch:>2}: struct {ns_struct:6.0f} ns, numpy {ns_numpy:6.0f} ns "
              f"(struct / numpy = {ns_struct / ns_numpy:.2f}x)")
    print(f"load average during the run: {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")

if __name__ == "__main__":
    main()
