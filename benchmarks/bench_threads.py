"""Benchmark phri._threads: training steps with torch's default thread count against configure_threads().

Run:  python benchmarks/bench_threads.py            (about 2 minutes on an idle 2-core machine)
      python benchmarks/bench_threads.py --quick    (fewer steps, a smoke test)

Each measurement is a fresh Python process (a thread count is fixed when torch
loads), timing ``--steps`` optimiser steps (after 3 warm-up steps) of the LSTM
on 7 features (batch 256, what ``phri grinding train`` runs) and of LSTM-FCN on
raw 40 ms windows (6 x 280, batch 32). Three settings, same run:

* one process: torch's default (no thread variables set) vs ``configure_threads()``
  (the physical core count), and vs ``configure_threads(1)`` (``phri --threads 1``);
* a pool of ``--workers`` processes training at once (what ``reproduce`` and the demo's
  Table 5 do): each with torch's default vs each with ``configure_threads(worker=True)``
  (one thread each);

and prints seconds per step and the ratio default / configured. The data are
synthetic Gaussian classes: timing does not depend on what is learnt.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS", "PHRI_THREADS")
MODELS = ("lstm", "lstm-fcn")


def child(model: str, mode: str, n_steps: int) -> None:
    """In a fresh process: set threads per ``mode``, time ``n_steps`` training steps, print JSON."""
    if mode != "default":
        from phri._threads import configure_threads

        configure_threads(1 if mode == "one" else None, worker=(mode == "worker"))
    import numpy as np
    import torch
    from torch import nn

    from phri.models.lstm import LSTMNetwork
    from phri.models.lstm_fcn import LSTMFCNNetwork
    from phri.models.training import flush_denormals

    rng = np.random.default_rng(0)
    if model == "lstm":
        net: nn.Module = LSTMNetwork(n_inputs=7, n_classes=5, hidden_size=64, dense_size=32)
        X, batch = rng.normal(size=(4096, 7, 1)), 256
    else:
        net = LSTMFCNNetwork(n_channels=6, n_timesteps=280, n_classes=5)
        X, batch = rng.normal(size=(1024, 6, 280)), 32
    X = torch.as_tensor(X, dtype=torch.float32)
    y = torch.as_tensor(rng.integers(0, 5, X.shape[0]))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)

    def step(i: int) -> None:
        idx = torch.arange(i * batch, (i + 1) * batch) % X.shape[0]
        opt.zero_grad(set_to_none=True)
        nn.functional.cross_entropy(net(X[idx]), y[idx]).backward()
        opt.step()

    with flush_denormals():
        for i in range(3):
            step(i)
        started = time.perf_counter()
        for i in range(n_steps):
            step(i)
        per_step = (time.perf_counter() - started) / n_steps
    print(json.dumps({"threads": torch.get_num_threads(), "s_per_step": per_step}))


def launch(model: str, mode: str, n_steps: int, n_procs: int) -> tuple[int, float]:
    """``n_procs`` children at once; returns (torch threads each, mean seconds per step)."""
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}   # torch's default: nothing set
    cmd = [sys.executable, __file__, "--child", model, mode, str(n_steps)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env) for _ in range(n_procs)]
    rows = []
    for proc in procs:
        out, _ = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"child {cmd} failed with {proc.returncode}")
        rows.append(json.loads(out.strip().splitlines()[-1]))
    return rows[0]["threads"], sum(r["s_per_step"] for r in rows) / len(rows)


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        child(sys.argv[2], sys.argv[3], int(sys.argv[4]))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps (smoke test)")
    parser.add_argument("--steps", type=int, default=None, help="timed steps per measurement")
    parser.add_argument("--workers", type=int, default=None, help="pool size (default: the CPU count)")
    args = parser.parse_args()
    from phri._threads import physical_cores

    n_steps = args.steps or (5 if args.quick else 40)
    workers = args.workers or os.cpu_count() or 1
    print(f"{os.cpu_count()} logical CPUs, {physical_cores()} physical cores; {n_steps} steps a measurement")
    print(f"{'model':<9} {'setting':<34} {'default':>18} {'configured':>18} {'ratio':>7}")
    for model in MODELS:
        settings = (("one process", "main", 1), ("one process, --threads 1", "one", 1),
                    (f"pool of {workers}, one thread each", "worker", workers))
        for label, mode, n_procs in settings:
            t_def, s_def = launch(model, "default", n_steps, n_procs)
            t_cfg, s_cfg = launch(model, mode, n_steps, n_procs)
            print(f"{model:<9} {label:<34} {s_def * 1e3:>9.1f} ms ({t_def:>2} th) {s_cfg * 1e3:>9.1f} ms ({t_cfg:>2} th)"
                  f" {s_def / s_cfg:>6.2f}x", flush=True)
    print("ratio = default / configured seconds per step (> 1: configured is faster)")


if __name__ == "__main__":
    main()
