"""The contact detector's time per 1 ms block (7 samples) over a captured stream, with the comb against without it.

A model's detector and its peer without the comb (``comb_share`` 0, no carried scale: the map's gate alone) read the
same stream captured by ``python -m phri.experiments.contact_decomposition MODEL ... --cache X.npz`` (the rows the
online classifier pushed into its detector and its gate), block by block, interleaved (their order alternating per
block), so both see the same machine. Per detector: the p50 / p99 / p99.9 / max of single ``push`` calls (µs), the
blocks over 1 ms, the contact entries and the entry blocks' p50 / max (µs); then the comb's p50 and p99 over its
peer's (the ratio). Time the code before and after a change by running it with each on ``PYTHONPATH``::

    python benchmarks/bench_detector_blocks.py --model MODEL --cache X.npz [--blocks N] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np


def _stats(us: np.ndarray, entry: np.ndarray) -> dict:
    """The row of one detector: its block times ``us`` (µs) and which blocks entered a contact."""
    return {"blocks": int(us.size), "p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
            "p999_us": float(np.percentile(us, 99.9)), "max_us": float(us.max()),
            "blocks_over_1ms": int((us > 1000).sum()), "entries": int(entry.sum()),
            "entry_block_p50_us": float(np.median(us[entry])) if entry.any() else None,
            "entry_block_max_us": float(us[entry].max()) if entry.any() else None}


def main(argv: list[str] | None = None) -> dict:
    from phri.experiments.contact_decomposition import load_cache
    from phri.models import load_state_model
    from phri.models.contact_detector import ContactDetector

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True, help="a model file with a contact detector")
    ap.add_argument("--cache", required=True, help="a stream captured by contact_decomposition --cache")
    ap.add_argument("--blocks", type=int, default=0, help="time only the first N blocks (0: all)")
    ap.add_argument("--json", default=None, help="write the rows here too")
    args = ap.parse_args(argv)
    base = ContactDetector.from_dict(load_state_model(args.model).contact_detector_["config"]).config
    if not base.comb_share > 0:
        raise SystemExit(f"--model {args.model}: comb_share {base.comb_share}; expected a detector with the comb's gate")
    peer = dataclasses.replace(base, comb_share=0.0, comb_carry_scale=False)
    z = load_cache(args.cache)
    x, gate = np.ascontiguousarray(z["x"], dtype=np.float64), np.asarray(z["gate"], dtype=bool)
    nb = x.shape[0] // 7 if args.blocks <= 0 else min(args.blocks, x.shape[0] // 7)
    dets = {"with the comb (the model's)": ContactDetector(base), "without the comb (comb_share 0)": ContactDetector(peer)}
    for d in dets.values():                                   # compile outside the timing
        d.push(x[:7000], gate[:7000])
        d.reset()
    names = list(dets)
    us = {name: np.zeros(nb) for name in names}
    entry = {name: np.zeros(nb, bool) for name in names}
    was = dict.fromkeys(names, False)
    clock = time.perf_counter_ns
    for b in range(nb):
        s = slice(7 * b, 7 * b + 7)
        for name in (names if b % 2 == 0 else names[::-1]):
            d = dets[name]
            t0 = clock()
            d.push(x[s], gate[s])
            us[name][b] = (clock() - t0) * 1e-3
            c = d.contact
            entry[name][b] = c and not was[name]
            was[name] = c
    rows = {name: _stats(us[name], entry[name]) for name in names}
    for name, r in rows.items():
        print(f"{name}: {json.dumps(r)}")
    a, p = rows[names[0]], rows[names[1]]
    ratio = {"p50": a["p50_us"] / p["p50_us"], "p99": a["p99_us"] / p["p99_us"]}
    print(f"with / without the comb: p50 x{ratio['p50']:.2f}, p99 x{ratio['p99']:.2f}")
    out = {"rows": rows, "ratio": ratio, "model": args.model, "cache": args.cache}
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh)
    return out


if __name__ == "__main__":
    main()
