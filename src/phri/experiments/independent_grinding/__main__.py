"""``python -m phri.experiments.independent_grinding --passes 40 --seed 7 -o indep.h5``: a labelled recording."""

from __future__ import annotations

import argparse
import sys

from phri._progress import progress
from phri.errors import PhriInputError
from phri.experiments.independent_grinding import simulate_passes
from phri.io import write_recording


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m phri.experiments.independent_grinding", description=__doc__)
    parser.add_argument("--passes", type=int, default=40, help="passes to simulate (one episode each)")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("-o", "--out", required=True, help="recording to write (.h5 or .csv)")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    if args.passes < 1:
        raise PhriInputError("--passes", args.passes, "a positive whole number")
    with progress("independent grinding passes", args.passes) as advance:
        rec = simulate_passes(n_passes=args.passes, seed=args.seed, advance=advance)
    path = write_recording(rec, args.out, overwrite=args.overwrite)
    print(f"wrote {path}: {rec.n_samples} samples, {args.passes} passes, {rec.duration_s:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
