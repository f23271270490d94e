"""The live view's process beside the stream: what its place costs the decision thread, and its memory.

The UDP sink's ``publish`` (a reader in another process; 150 us of busy work between decisions, an
update's worth) is timed in one run: with no view process; then with a view process (a Foxglove client
subscribed, the ring fed every decision) moved between the decision thread's core and the other cores
every 250 decisions; then again without. Prints each segment's p50 / p90 / p99 and the ratio of each p50 to the
first segment's, and the view process's own memory (private, from ``/proc``) beside the stream's. Linux.

    python benchmarks/bench_view_process.py --model lstm.pt
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time

import numpy as np


def _memory_mb(pid: int) -> dict[str, float]:
    rows = dict(line.split(":", 1) for line in open(f"/proc/{pid}/smaps_rollup") if ":" in line)
    return {k: round(int(rows[k].split()[0]) / 1024, 1) for k in ("Rss", "Private_Dirty")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="a StateModel file (default: the paper's LSTM trained here)")
    ap.add_argument("--per-segment", type=int, default=2500, help="decisions per segment")
    args = ap.parse_args()
    from bench_sink_parts import _stop, decisions
    from bench_sinks import bench_model
    from sink_receivers import foxglove_client, start_udp_reader

    from phri.online.sinks import FoxgloveSink, open_sink

    model, cpu = bench_model(args.model)
    others = sorted(set(range(os.cpu_count() or 1)) - {cpu})
    if cpu is None or not others:
        raise SystemExit("needs two CPUs and sched_setaffinity")
    n = args.per_segment
    labels, channels, pairs = decisions(model, 4 * n + 200)
    ctx = mp.get_context("spawn")
    port, parent, proc = start_udp_reader(ctx, cpu)
    udp = open_sink(f"udp://127.0.0.1:{port}", labels=labels, channels=channels, sample_rate_hz=7000.0)
    clock, view = time.perf_counter_ns, None

    def timed(chunk) -> list[float]:
        out = []
        for block, d in chunk:
            until = clock() + 150_000
            while clock() < until:
                pass
            t0 = clock()
            udp.publish(block, (d,))
            out.append((clock() - t0) / 1e3)
            if view is not None:
                view.publish(block, (d,))
        return out

    rows = {"no view process": timed(pairs[:n])}
    view = FoxgloveSink(port=0, labels=labels, channels=channels)
    fox_parent, fox_child = ctx.Pipe()
    client = ctx.Process(target=foxglove_client, args=(view.url, fox_child, cpu), daemon=True)
    client.start()
    fox_parent.recv()
    while not view.subscribed_topics():
        time.sleep(0.01)
    same, apart = f"view process on the decision core (cpu {cpu})", f"view process on the other cores (cpu {others})"
    rows[same], rows[apart] = [], []
    for k in range(n, 3 * n, 250):  # the two places alternating every 250 decisions: the same machine for both
        on_same = (k // 250) % 2 == 0
        os.sched_setaffinity(view.view_pid, {cpu} if on_same else set(others))
        rows[same if on_same else apart] += timed(pairs[k:k + 250])
    memory = _memory_mb(view.view_pid), _memory_mb(os.getpid())
    _stop(fox_parent, client)
    view.close()
    stats, view = view.stats(), None
    rows["no view process again"] = timed(pairs[3 * n:4 * n])
    _stop(parent, proc)
    udp.close()
    rows = {name: np.array(us) for name, us in rows.items()}
    first = float(np.percentile(rows["no view process"], 50))
    print(f"\nUdpSink.publish, {n} decisions per segment (us), load average {os.getloadavg()[0]:.1f}")
    for name, us in rows.items():
        p50, p90, p99 = np.percentile(us, [50, 90, 99])
        print(f"   {name:<44s} p50 {p50:6.2f}  p90 {p90:6.2f}  p99 {p99:7.2f}   p50 x{p50 / first:.2f}")
    print(f"view process memory (MB) {memory[0]} beside the stream's {memory[1]}; the view: {stats}")


if __name__ == "__main__":
    main()
