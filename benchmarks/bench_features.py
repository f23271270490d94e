"""Feature extraction speed: phri vs tsfresh on the same windows, one core, plus the streaming update cost.

Measures, in one run:

1. all 16 phri features for the paper-size data set - 14,300 windows at each of
   the 11 window lengths (5..100 ms at 7 kHz = 35..700 samples), synthetic
   grinding-like normal-force windows (float32, one channel) - total seconds;
2. tsfresh on the 8 features both compute (mean, variance, standard_deviation,
   abs_energy, root_mean_square, skewness, kurtosis, linear_trend slope) on a
   subsample of the same windows (``--tsfresh-windows`` per length), both through
   ``tsfresh.extract_features`` (its normal API, n_jobs=0) and by calling its
   feature calculators directly per window (its fastest use), scaled to 14,300
   windows per length; phri on the same subsample for the per-window ratio; and
   the largest disagreement between the two on those windows;
3. the streaming update cost per sample (block and single-sample calls) and the
   cost of reading the 16 values.

Usage::

    python benchmarks/bench_features.py                 # full run
    python benchmarks/bench_features.py --quick         # small smoke run
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core, before numpy is imported

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

from phri.features import FEATURE_NAMES, StreamingFeatures, extract_features  # noqa: E402

FS = 7000.0
LENGTHS_MS = (5, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100)
N_PAPER = 14_300
OVERLAP = ("mean", "variance", "std", "energy", "rms", "skewness", "kurtosis", "slope")


def synthetic_windows(n: int, T: int, rng: np.random.Generator) -> np.ndarray:
    """Grinding-like normal force: level, linear trend, blade ripple, noise -> float32 (n, 1, T)."""
    t = np.arange(T) / FS
    level = rng.uniform(0.0, 60.0, (n, 1))
    trend = rng.normal(0.0, 200.0, (n, 1))
    freq = rng.uniform(130.0, 400.0, (n, 1))
    ripple = rng.uniform(0.0, 5.0, (n, 1)) * np.sin(2 * np.pi * freq * t + rng.uniform(0, 2 * np.pi, (n, 1)))
    x = level + trend * t + ripple + rng.normal(0.0, 0.3, (n, T))
    return x.astype(np.float32)[:, None, :]


def time_phri(X: np.ndarray, repeats: int) -> tuple[float, float]:
    """Best wall-clock and best CPU seconds over ``repeats`` runs (the machine may be shared)."""
    best, best_cpu = np.inf, np.inf
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        extract_features(X, channels="fz_n", sample_rate_hz=FS)
        best, best_cpu = min(best, time.perf_counter() - t0), min(best_cpu, time.process_time() - c0)
    return best, best_cpu


def tsfresh_settings():
    return {"mean": None, "variance": None, "standard_deviation": None, "abs_energy": None, "root_mean_square": None,
            "skewness": None, "kurtosis": None, "linear_trend": [{"attr": "slope"}]}


def tsfresh_api(X2: np.ndarray) -> tuple[float, np.ndarray]:
    """tsfresh.extract_features on a long DataFrame; returns seconds and (n, 8) values in OVERLAP order."""
    import pandas as pd
    from tsfresh import extract_features as ts_extract

    n, T = X2.shape
    df = pd.DataFrame({"id": np.repeat(np.arange(n), T), "time": np.tile(np.arange(T), n), "x": X2.ravel().astype(np.float64)})
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = ts_extract(df, column_id="id", column_sort="time", default_fc_parameters=tsfresh_settings(),
                         n_jobs=0, disable_progressbar=True)
    seconds = time.perf_counter() - t0
    cols = ["x__mean", "x__variance", "x__standard_deviation", "x__abs_energy", "x__root_mean_square", "x__skewness",
            "x__kurtosis", 'x__linear_trend__attr_"slope"']
    return seconds, out.loc[np.arange(n), cols].to_numpy()


def tsfresh_direct(X2: np.ndarray) -> float:
    """tsfresh's feature calculators called per window (no DataFrame machinery)."""
    from tsfresh.feature_extraction import feature_calculators as fc

    slope = [{"attr": "slope"}]
    t0 = time.perf_counter()
    for x in X2.astype(np.float64):
        fc.mean(x), fc.variance(x), fc.standard_deviation(x), fc.abs_energy(x), fc.root_mean_square(x)
        fc.skewness(x), fc.kurtosis(x), list(fc.linear_trend(x, slope))
    return time.perf_counter() - t0


def ours_as_tsfresh(F: np.ndarray, T: int) -> np.ndarray:
    """Our overlapping features in tsfresh's conventions (bias-corrected G1, excess G2, slope per sample)."""
    col = {name: F[:, FEATURE_NAMES.index(name)] for name in OVERLAP}
    g1, b2 = col["skewness"], col["kurtosis"]
    G1 = g1 * np.sqrt(T * (T - 1)) / (T - 2)
    G2 = ((T + 1) * (b2 - 3) + 6) * (T - 1) / ((T - 2) * (T - 3))
    return np.stack([col["mean"], col["variance"], col["std"], col["energy"], col["rms"], G1, G2, col["slope"] / FS], axis=1)


def streaming_cost(T: int, n: int, rng: np.random.Generator) -> dict[str, float]:
    x = 20.0 + rng.normal(0.0, 1.0, n) + 5.0 * np.sin(2 * np.pi * 233.0 * np.arange(n) / FS)
    sf = StreamingFeatures(T, sample_rate_hz=FS)
    sf.update_many(x[:T])
    t0 = time.perf_counter()
    sf.update_many(x)
    block = (time.perf_counter() - t0) / n
    m = min(n, 50_000)
    update = sf.update
    t0 = time.perf_counter()
    for v in x[:m].tolist():
        update(v)
    single = (time.perf_counter() - t0) / m
    t0 = time.perf_counter()
    for _ in range(m // 5):
        sf.values()
    read = (time.perf_counter() - t0) / (m // 5)
    return {"block_us": 1e6 * block, "update_us": 1e6 * single, "values_us": 1e6 * read}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="1,430 windows per length, 30 for tsfresh")
    parser.add_argument("--tsfresh-windows", type=int, default=200, help="windows per length given to tsfresh")
    parser.add_argument("--repeats", type=int, default=3, help="phri timing: best of this many")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    n = N_PAPER // 10 if args.quick else N_PAPER
    n_ts = 30 if args.quick else args.tsfresh_windows
    rng = np.random.default_rng(args.seed)

    t0 = time.perf_counter()
    extract_features(synthetic_windows(4, 35, rng), channels="fz_n", sample_rate_hz=FS)
    compile_s = time.perf_counter() - t0
    print(f"phri first call (numba compile or cache load, excluded below): {compile_s:.2f} s")

    total_phri = total_cpu = 0.0
    ours_sub = ts_api_s = ts_direct_s = 0.0
    worst_rel = 0.0
    print(f"{'ms':>4} {'T':>4} {'phri s (' + str(n) + ')':>16} {'tsfresh API s/win':>18} {'tsfresh direct s/win':>21}")
    for ms in LENGTHS_MS:
        T = int(round(ms * FS / 1000))
        X = synthetic_windows(n, T, rng)
        seconds, cpu = time_phri(X, args.repeats)
        total_phri += seconds
        total_cpu += cpu
        sub = X[:n_ts]
        ours_sub += time_phri(sub, args.repeats)[0]
        api_s, ts_values = tsfresh_api(sub[:, 0, :])
        direct_s = tsfresh_direct(sub[:, 0, :])
        ts_api_s += api_s
        ts_direct_s += direct_s
        ours = ours_as_tsfresh(extract_features(sub, channels="fz_n", sample_rate_hz=FS).X, T)
        scale = np.maximum(np.abs(ts_values), 1e-6 * np.abs(ts_values).max(axis=0))
        worst_rel = max(worst_rel, float(np.max(np.abs(ours - ts_values) / scale)))
        print(f"{ms:>4} {T:>4} {seconds:>16.3f} {api_s / n_ts:>18.2e} {direct_s / n_ts:>21.2e}")

    n_windows = n * len(LENGTHS_MS)
    print(f"\nphri, all 16 features, {n} windows x {len(LENGTHS_MS)} lengths = {n_windows} windows, one core: "
          f"{total_phri:.3f} s wall, {total_cpu:.3f} s CPU (target <= 2 s at 14,300 windows; load average "
          f"{os.getloadavg()[0]:.1f})")
    per_window_ours = ours_sub / (n_ts * len(LENGTHS_MS))
    for label, secs in (("tsfresh.extract_features", ts_api_s), ("tsfresh calculators, direct", ts_direct_s)):
        per_window = secs / (n_ts * len(LENGTHS_MS))
        print(f"{label}: {n_ts} windows per length measured, scaled to {n_windows}: {per_window * n_windows:.1f} s; "
              f"phri on the same windows (16 features vs tsfresh's 8): {per_window / per_window_ours:.0f}x faster")
    print(f"values agree: largest relative difference over the 8 shared features {worst_rel:.1e}")

    print("\nstreaming (one channel, all 16 features):")
    for T in (35, 140, 700):
        c = streaming_cost(T, 20_000 if args.quick else 200_000, rng)
        print(f"  window {T:>3} samples: {c['block_us']:.3f} us/sample in blocks (update_many), "
              f"{c['update_us']:.2f} us per update() call, {c['values_us']:.2f} us per values()")


if __name__ == "__main__":
    main()
