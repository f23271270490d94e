"""ROS bag import speed: phri's array decode of WrenchStamped against rosbags' per-message deserialiser.

    python benchmarks/bench_rosbag.py [--seconds 10] [--rate-hz 7000]

Writes a simulated-looking wrench (noise, ``--seconds`` at ``--rate-hz``) as a ROS 1 bag and a ROS 2 MCAP file,
then times, in the same run: reading the messages alone (rosbags), decoding them one by one with rosbags
(``_decode_each``, the fallback) and as one array (``_decode_wrench``), and the whole ``read_wrench_bag``.
Prints the ratio. Needs the optional extra ``ros``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from phri.io.rosbag import (
    _decode_each,
    _decode_wrench,
    _open,
    read_wrench_bag,
    write_wrench_bag,
)
from phri.recording import WRENCH_CHANNELS, Recording


def best_of(fn, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(seconds: float, rate_hz: float) -> None:
    n = int(seconds * rate_hz)
    rec = Recording(np.random.default_rng(0).normal(size=(n, 6)), rate_hz, WRENCH_CHANNELS)
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("wrench.bag", "wrench.mcap"):
            measure(Path(tmp) / name, rec)


def measure(path: Path, rec: Recording) -> None:
    """Write ``rec`` to the bag ``path``, then time reading and decoding it (best of a few where cheap)."""
    n = rec.n_samples
    t0 = time.perf_counter()
    write_wrench_bag(rec, path)
    write_s = time.perf_counter() - t0
    with _open(path) as reader:
        raws = [raw for _, _, raw in reader.messages()]
        iterate_s = best_of(lambda: [raw for _, _, raw in reader.messages()], 1)
        each_s = best_of(lambda: _decode_each(raws, reader), 1)
        array_s = best_of(lambda: _decode_wrench(raws, ros1=path.suffix == ".bag"))
    read_s = best_of(lambda: read_wrench_bag(path), 1)
    print(f"{path.name}: {n} messages ({rec.duration_s:g} s at {rec.sample_rate_hz:g} Hz); write {write_s:.2f} s; "
          f"read messages {iterate_s:.2f} s; decode per message (rosbags) {each_s:.2f} s = "
          f"{1e6 * each_s / n:.1f} us/msg, as one array {array_s:.3f} s = {1e6 * array_s / n:.2f} us/msg "
          f"({each_s / array_s:.0f}x); read_wrench_bag {read_s:.2f} s "
          f"({(iterate_s + each_s) / read_s:.1f}x faster than read + per-message decode)")

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate-hz", type=float, default=7000.0)
    args = parser.parse_args()
    main(args.seconds, args.rate_hz)
