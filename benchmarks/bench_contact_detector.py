"""The contact detector's step per 1 ms block (7 samples), with the ratios from the slow band and from the ripple band.

Both detectors read the same simulated ``varied`` passes block by block, interleaved (their order alternating per
block), so every row sees the same machine; each row is the median and p99 of single ``push`` calls (ns timer),
and the slow band's cost is printed as a ratio of the ripple band's (the peer in the same run).

    python benchmarks/bench_contact_detector.py --episodes 3
    python benchmarks/bench_contact_detector.py --episodes 3 --model MODEL   # its detector, with and without the force gate
    python benchmarks/bench_contact_detector.py --episodes 3 --model MODEL --compare snapshot   # gate snapshot on / off, + GLR
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np


def main(argv: list[str] | None = None) -> dict:
    from phri.grinding import simulate
    from phri.models.contact_detector import DETECTOR_CHANNELS, ContactDetector, ContactDetectorConfig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--json", default=None, help="write the rows here too")
    ap.add_argument("--model", default=None,
                    help="time this model file's detector against itself without the force gate and the noise scaling")
    ap.add_argument("--compare", choices=("force_gate", "snapshot"), default="force_gate",
                    help="with --model: against itself without the force gate (default), or with gate_snapshot off and "
                         "with the growth GLR on (growth_threshold 400)")
    args = ap.parse_args(argv)
    rec = simulate(n_episodes=args.episodes, seed=args.seed)
    x = np.ascontiguousarray(rec.select(list(DETECTOR_CHANNELS)).samples)
    gate = np.isin(rec.labels, [0, 1])
    if args.model:
        from phri.models import load_state_model

        base = ContactDetector.from_dict(load_state_model(args.model).contact_detector_["config"]).config
        if args.compare == "snapshot":
            dets = {"the model's detector (gate snapshot on)": ContactDetector(dataclasses.replace(base, gate_snapshot=True)),
                    "gate_snapshot off (the rule before)": ContactDetector(dataclasses.replace(base, gate_snapshot=False)),
                    "+ growth GLR (growth_threshold 400)": ContactDetector(dataclasses.replace(
                        base, gate_snapshot=True, growth_threshold=400.0))}
        else:
            peer = dataclasses.replace(base, onset_force_n=0.0, release_force_n=0.0, noise_ref_n2=0.0)
            dets = {"the model's detector": ContactDetector(base), "without force gate, noise scaling": ContactDetector(peer)}
    else:
        base = ContactDetectorConfig()
        dets = {"slow-band ratios (default)": ContactDetector(base),
                "ripple-band ratios (ratio_lowpass_hz = 0)": ContactDetector(dataclasses.replace(base, ratio_lowpass_hz=0.0))}
    for d in dets.values():                                   # compile outside the timing
        d.push(x[:7], True)
        d.reset()
    names = list(dets)
    ns = {name: [] for name in names}
    clock = time.perf_counter_ns
    for i, a in enumerate(range(0, x.shape[0] - 7, 7)):
        block, fast = x[a:a + 7], bool(gate[a + 6])
        for name in (names if i % 2 == 0 else names[::-1]):     # the order alternating per block
            t0 = clock()
            dets[name].push(block, fast)
            ns[name].append(clock() - t0)
    rows = {}
    for name in names:
        v = np.array(ns[name], dtype=float) / 1e3
        rows[name] = {"p50_us": float(np.percentile(v, 50)), "p99_us": float(np.percentile(v, 99)), "blocks": int(v.size)}
    peer = rows[names[1]]
    for name in names:
        r = rows[name]
        print(f"{name:<44s} p50 {r['p50_us']:6.2f} us   p99 {r['p99_us']:6.2f} us   "
              f"x{r['p50_us'] / peer['p50_us']:.2f} / x{r['p99_us'] / peer['p99_us']:.2f} of the second row's p50 / p99")
    if args.json:
        from pathlib import Path

        from phri._atomic import atomic_path

        with atomic_path(Path(args.json), overwrite=True) as tmp:
            tmp.write_text(json.dumps(rows, indent=2))
    return rows


if __name__ == "__main__":
    main()
