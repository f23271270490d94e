"""The whole ``OnlineClassifier.update_into`` of 1 ms blocks for two model files, interleaved block by block.

Both classifiers read the same simulated passes (seed 1000), each block going to both in turn with the order
alternating, inside ``gc_paused`` as ``run_stream`` runs, so both rows see the same machine; the second file's
p50 / p99 are printed as a ratio of the first's (the peer). For a change that touches only a model file's settings
(e.g. its contact detector's), this separates its cost from the run-to-run noise of two separate runs.

    taskset -c 0 python benchmarks/bench_update_pair.py PEER.pt MODEL.pt --blocks 14000
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def main(argv: list[str] | None = None) -> dict:
    from bench_online_latency import one_ms_blocks

    from phri.grinding import simulate
    from phri.models import load_state_model
    from phri.online import OnlineClassifier
    from phri.online.realtime import collect_when_idle, gc_paused

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("peer")
    ap.add_argument("model")
    ap.add_argument("--blocks", type=int, default=14000, help="1 ms blocks timed (two passes hold about 14,000)")
    ap.add_argument("--episodes", type=int, default=2)
    args = ap.parse_args(argv)
    rec = simulate(n_episodes=args.episodes, seed=1000)
    clfs = [OnlineClassifier(load_state_model(p)) for p in (args.peer, args.model)]
    bufs = [c.decision_buffer(16) for c in clfs]
    blocks = one_ms_blocks(rec, args.blocks)
    out = np.empty((2, len(blocks)))
    clock = time.perf_counter
    with gc_paused():
        for k, block in enumerate(blocks):
            for j in ((0, 1) if k % 2 == 0 else (1, 0)):
                t0 = clock()
                bufs[j].clear()
                clfs[j].update_into(block, bufs[j])
                out[j, k] = clock() - t0
            collect_when_idle()
    skip = clfs[0].fault_config.recovery_samples // 7 + 1
    rows = {}
    for j, name in enumerate((args.peer, args.model)):
        p50, p99 = np.percentile(out[j, skip:] * 1e6, [50, 99])
        rows[name] = {"p50_us": float(p50), "p99_us": float(p99)}
    peer = rows[args.peer]
    for name, r in rows.items():
        print(f"{name:<48s} p50 {r['p50_us']:7.1f} us   p99 {r['p99_us']:7.1f} us   "
              f"x{r['p50_us'] / peer['p50_us']:.2f} / x{r['p99_us'] / peer['p99_us']:.2f} of the peer's")
    print(f"load average {os.getloadavg()[0]:.1f}")
    return rows


if __name__ == "__main__":
    main()
