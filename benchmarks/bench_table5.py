"""Time Table 5 (11 lengths x 3 models, one protocol), a Table 3/4 cell, and per-window prediction.

    python benchmarks/bench_table5.py                    # sampled: N optimiser steps per cell, extrapolated
    python benchmarks/bench_table5.py --iterations 2000  # the real thing (hours for the raw LSTM on 2 cores)

1. Table 5 end to end (simulate, windows + features per length, feature selection on the
   training windows, 33 trainings) with ``--iterations`` steps per training; each cell's fit
   time is extrapolated linearly to 2,000 steps (set-up + optimiser loop x 2000 / N; the loop's
   first steps carry warm-up, so a small N errs high) and the table's wall time on ``--n-workers`` processes
   is estimated as the fixed stages + sum(extrapolated fits) / n_workers. The raw LSTM reads one
   step per millisecond (``raw_step_ms=1``, the default); the same cells with one sample a step
   (``raw_step_ms=0``) are timed after it as the baseline, and the ratio printed.
2. Tables 3+4: a few LSTM cells (k = 2, 7, 13 at the shortest and longest length) at 2,000
   steps, their mean fit time, and the extrapolated time of the 2 x 132 cells of one protocol.
3. Per-window prediction time at batch 1 and 1,000 for the LSTM, LSTM-FCN (networks on the
   selected features, feature extraction timed separately), raw LSTM and, when aeon is
   importable, MiniRocket (the peer; ratios against it).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def table5(args, cache: Path) -> None:
    from phri.experiments.tables import ReproduceConfig, run_table

    cfg = ReproduceConfig(table=5, lengths_ms=tuple(args.lengths), protocols=(args.protocol,), n_iterations=args.iterations,
                          n_episodes=args.episodes, models=("lstm", "lstm-fcn", "raw-lstm"))
    t0 = time.perf_counter()
    res = run_table(cfg, cache_dir=cache, n_workers=args.n_workers)
    wall = time.perf_counter() - t0
    scale = 2000 / args.iterations
    t = res["timings_s"]
    print(f"\nTable 5, protocol {args.protocol}, {len(res['cells'])} cells at {args.iterations} steps: wall {wall:.0f} s "
          f"(prepare {t['prepare']:.0f} s, selection {t['selection']:.0f} s, trainings {t['trainings']:.0f} s)")
    print("| ms | " + " | ".join(f"{m} fit s ({args.iterations} steps) -> 2000 steps" for m in cfg.models) + " |")
    total = {m: 0.0 for m in cfg.models}
    for L in cfg.lengths_ms:
        row = {c["model"]: c for c in res["cells"] if c["length_ms"] == L}
        est = {m: _extrapolate(row[m], scale) for m in cfg.models}
        for m in cfg.models:
            total[m] += est[m]
        print(f"| {L:g} | " + " | ".join(f"{row[m]['fit_s']:.1f} -> {est[m]:.0f}" for m in cfg.models) + " |")
    fits = sum(total.values())
    est = t["prepare"] + t["selection"] + fits / args.n_workers
    print("extrapolated fit time per model at 2000 steps: " + ", ".join(f"{m} {v / 60:.1f} min" for m, v in total.items()))
    print(f"extrapolated Table 5 wall time on {args.n_workers} workers: {est / 60:.1f} min "
          f"(target 30 min: ratio {est / 1800:.2f})")
    if args.raw_baseline:
        base = run_table(dataclasses.replace(cfg, models=("raw-lstm",), raw_step_ms=0.0), cache_dir=cache,
                         n_workers=args.n_workers)
        per_sample = sum(_extrapolate(c, scale) for c in base["cells"])
        print(f"raw LSTM, one sample a step (baseline): {per_sample / 60:.1f} min of fits at 2000 steps vs "
              f"{total['raw-lstm'] / 60:.1f} min at 1 ms a step: {per_sample / total['raw-lstm']:.1f}x; Table 5 with "
              f"it: {(est + (per_sample - total['raw-lstm']) / args.n_workers) / 60:.1f} min")


def _extrapolate(cell: dict, scale: float) -> float:
    loop = cell.get("train_loop_s", cell["fit_s"])
    return cell["fit_s"] - loop + loop * scale


def tables34(args, cache: Path) -> None:
    from phri.experiments.tables import ReproduceConfig, run_table

    lengths = (min(args.lengths), max(args.lengths))
    fits = {}
    for table in (3, 4):
        cfg = ReproduceConfig(table=table, lengths_ms=lengths, protocols=(args.protocol,), prefixes=(2, 7, 13),
                              n_episodes=args.episodes, figure8=False, n_iterations=args.cell_iterations)
        res = run_table(cfg, cache_dir=cache, n_workers=args.n_workers)
        fits[table] = [_extrapolate(c, 2000 / args.cell_iterations) for c in res["cells"]]
    per_cell = statistics.mean(fits[3] + fits[4])
    n_cells = 2 * 11 * 12
    print(f"\nTables 3+4: {len(fits[3]) + len(fits[4])} LSTM cells timed at {args.cell_iterations} steps, mean fit "
          f"{per_cell:.1f} s per cell at 2000 steps (min {min(fits[3] + fits[4]):.1f}, max {max(fits[3] + fits[4]):.1f}); "
          f"{n_cells} cells of one protocol on {args.n_workers} workers: ~{n_cells * per_cell / args.n_workers / 60:.0f} min")


def _per_window_us(fn, X, batch: int, repeats: int) -> float:
    xb = X[:batch]
    fn(xb)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(xb)
        times.append(time.perf_counter() - t0)
    return 1e6 * statistics.median(times) / batch


def prediction(args) -> None:
    from phri.models.minirocket import aeon_available, minirocket
    from phri.features import PAPER_SELECTION, FrameFeatures
    from phri.grinding import simulate, window_dataset
    from phri.models import model_kind

    rec = simulate(n_episodes=6, seed=0)
    print("\nper-window prediction time, µs (median; batch 1: 200 repeats, batch 1000: 5 repeats)")
    print("| ms | model | batch 1 | batch 1000 | vs MiniRocket b1 | vs MiniRocket b1000 |")
    for L in (min(args.lengths), max(args.lengths)):
        ws = window_dataset(rec, L, n_windows=2000, seed=0)
        raw = np.ascontiguousarray(ws.X[:, [2], :], dtype=np.float32)           # fz_n
        ff = FrameFeatures(features=list(PAPER_SELECTION), channels="fz_n", channel_names=list(ws.channels),
                           sample_rate_hz=ws.sample_rate_hz).fit(ws.X)
        feats = ff.transform(ws.X)
        rows = {}
        rows["features (7, fz_n)"] = (_per_window_us(ff.transform, ws.X, 1, 200), _per_window_us(ff.transform, ws.X, 1000, 5))
        for name in ("lstm", "lstm-fcn", "raw-lstm"):
            X = raw if name == "raw-lstm" else feats
            clf = model_kind(name).build(n_iterations=5, device="cpu").fit(X, ws.y)
            rows[name] = (_per_window_us(clf.predict_proba, X, 1, 200), _per_window_us(clf.predict_proba, X, 1000, 5))
        peer = None
        if aeon_available():
            mr = minirocket().fit(raw[:1000], ws.y[:1000])
            peer = (_per_window_us(mr.predict, raw, 1, 50), _per_window_us(mr.predict, raw, 1000, 5))
            rows["minirocket"] = peer
        for name, (b1, b1000) in rows.items():
            ratio = (f"{b1 / peer[0]:.2f} | {b1000 / peer[1]:.2f}") if peer else "– | –"
            print(f"| {L:g} | {name} | {b1:.1f} | {b1000:.2f} | {ratio} |")
    if not aeon_available():
        print("MiniRocket: aeon not importable, peer skipped")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--iterations", type=int, default=20, help="steps per Table 5 training (extrapolated to 2000)")
    p.add_argument("--cell-iterations", type=int, default=2000, help="steps per timed Table 3/4 cell")
    p.add_argument("--lengths", type=lambda s: [float(v) for v in s.split(",")],
                   default=[5, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100])
    p.add_argument("--protocol", default="episode")
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--n-workers", type=int, default=2)
    p.add_argument("--cache-dir", type=Path, default=None, help="feature cache (default: a fresh temporary folder)")
    p.add_argument("--no-raw-baseline", dest="raw_baseline", action="store_false",
                   help="skip timing the raw LSTM with one sample a step")
    p.add_argument("--skip", default="", help="comma list of parts to skip: table5,tables34,prediction")
    args = p.parse_args()
    skip = set(args.skip.split(","))
    with tempfile.TemporaryDirectory() as tmp:
        cache = args.cache_dir or Path(tmp)
        if "table5" not in skip:
            table5(args, cache)
        if "tables34" not in skip:
            tables34(args, cache)
        if "prediction" not in skip:
            prediction(args)


if __name__ == "__main__":
    main()
