"""Simulate collaborative grinding, build the 5 ms window data set, split it by episode, draw Figure 2.

    python examples/grinding_quickstart.py [--out-dir DIR] [--no-plot]
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

from phri import episode_split
from phri.grinding import GRINDING_STATES, GrindingConfig, simulate, window_dataset


def main(out_dir: Path, plot: bool) -> None:
    rec = simulate(GrindingConfig(), n_episodes=8, seed=0)
    print(rec)
    ws = window_dataset(rec, window_ms=5, n_windows=2000, seed=0)
    train, test = episode_split(ws, test_size=0.25, seed=0)
    print(f"{ws}: {train.n_windows} train / {test.n_windows} test windows, episodes disjoint:",
          set(train.episode).isdisjoint(test.episode))
    fz = ws.X[:, ws.channels.index("fz_n"), :]
    for k, name in enumerate(GRINDING_STATES):
        print(f"  {name:20s} mean fz over its 5 ms windows: {fz[ws.y == k].mean():6.2f} N "
              f"(sd within a window {np.std(fz[ws.y == k], axis=1).mean():.2f} N)")
    if plot:
        from phri.plots import plot_states

        print("figure:", plot_states(rec, out_dir / "figure2_states.png"))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out-dir", type=Path, default=Path(tempfile.gettempdir()))
    parser.add_argument("--no-plot", action="store_true")
    args = parser.parse_args()
    main(args.out_dir, not args.no_plot)
