"""Grinding simulator and window data set speed, each against a baseline measured in the same run.

    python benchmarks/bench_grinding.py [--episodes 20]

1. Simulation real-time factor at 7 kHz on one core (the issue's target: >= 2,000x),
   against the same dynamics loop run by the Python interpreter (``integrate.py_func``,
   the baseline), and the cost of the pieces (dynamics, sensor noise, ...) so the
   ceiling is visible.
2. The paper-size data set (14,300 balanced windows) at each of the 11 lengths
   (target: <= 30 s in all), against a per-window Python loop doing the same cut.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

from phri.grinding import PAPER_WINDOW_MS, GrindingConfig, simulate, window_dataset  # noqa: E402
from phri.grinding import dynamics  # noqa: E402
from phri.windows import _window_starts, window_length  # noqa: E402


def bench_simulation(n_episodes: int) -> None:
    simulate(n_episodes=1, seed=99)  # JIT warm-up (cached on disk after the first run)
    t0 = time.perf_counter()
    rec = simulate(n_episodes=n_episodes, seed=0)
    wall = time.perf_counter() - t0
    factor = rec.duration_s / wall
    print(f"simulate: {rec.duration_s:.1f} s of 7 kHz data in {wall:.3f} s -> {factor:,.0f}x real time (target >= 2,000x)")

    # The pieces, per simulated second.
    n = 70_000
    rng = np.random.default_rng(0)
    z = np.zeros(n)
    args = (1 / 7000, 8.0, 3e5, 930.0, 5e4, 1.2, 2.5e-6, 10.5, 0.05, 0.6, 6e-4, np.linspace(-1e-3, 5e-3, n),
            np.full(n, 6e-4), rng.standard_normal(n), z, z, z, z, z, z, z, -1e-3)
    dynamics.integrate(*args)
    t0 = time.perf_counter()
    dynamics.integrate(*args)
    t_numba = (time.perf_counter() - t0) / 10
    m = 7000
    t0 = time.perf_counter()
    dynamics.integrate.py_func(*(a[:m] if isinstance(a, np.ndarray) else a for a in args))
    t_python = time.perf_counter() - t0
    print(f"  dynamics loop: numba {t_numba * 1e3:.2f} ms per simulated second, Python interpreter {t_python * 1e3:.0f} ms "
          f"-> {t_python / t_numba:,.0f}x faster")
    t0 = time.perf_counter()
    for _ in range(10):
        rng.standard_normal((6, 7000), dtype=np.float32)
    t_noise = (time.perf_counter() - t0) / 10
    print(f"  sensor noise alone (6 x 7,000 Gaussian draws): {t_noise * 1e3:.2f} ms per simulated second "
          f"-> caps the simulator at {1 / t_noise:,.0f}x on this CPU")


def naive_windows(rec, window_ms: float, n_windows: int, seed: int):
    """Baseline: the same balanced draw, then one Python-level slice per window."""
    n_t = window_length(window_ms, rec.sample_rate_hz)
    starts, y = _window_starts(rec, n_t, "pure")
    rng = np.random.default_rng(seed)
    per = n_windows // 5
    pick = np.sort(np.concatenate([rng.choice(np.flatnonzero(y == k), per, replace=False) for k in range(5)]))
    out = np.empty((pick.size, rec.n_channels, n_t), dtype=np.float32)
    for i, s in enumerate(starts[pick]):
        out[i] = rec.samples[s:s + n_t].T
    return out


def bench_windows() -> None:
    rec = simulate(GrindingConfig(), n_episodes=40, seed=0)
    total = 0.0
    for length in PAPER_WINDOW_MS:
        t0 = time.perf_counter()
        ws = window_dataset(rec, length, n_windows=14_300, seed=0)
        total += time.perf_counter() - t0
    t0 = time.perf_counter()
    fast = window_dataset(rec, 100, n_windows=14_300, seed=0)
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    slow = naive_windows(rec, 100, 14_300, 0)
    t_slow = time.perf_counter() - t0
    assert np.array_equal(slow, fast.X)
    print(f"window data set: 14,300 windows at all 11 lengths in {total:.2f} s (target <= 30 s); "
          f"at 100 ms {t_fast:.2f} s vs per-window loop {t_slow:.2f} s -> {t_slow / t_fast:.1f}x ({ws.n_windows} windows)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    bench_simulation(args.episodes)
    bench_windows()
