"""The figure of one independent pass: the sensor's forces and torques, the true and the decided state.

``python -m phri.experiments.independent_grinding.figure -m MODEL --seed 7 --pass 0 -o pass.png`` streams the
pass through ``MODEL``'s online classifier (every 1 ms decision, the simulated host clock) and draws it. Not part
of the simulator (it imports phri's online path and matplotlib; the simulator imports neither).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from phri.experiments.independent_grinding import LABEL_NAMES, SOURCE, simulate_pass
from phri.experiments.independent_grinding.sensor import SENSOR_RATE_HZ
from phri.recording import WRENCH_CHANNELS, Recording

__all__ = ["plot_independent_pass"]


def plot_independent_pass(model, *, seed: int, index: int, path, overwrite: bool = False):
    """Simulate pass ``index`` of ``seed``, decide it online with ``model`` (a file or a fitted model), draw it."""
    from phri.online.classifier import OnlineClassifier
    from phri.online.evaluate import evaluate_online
    from phri.plots import plt, save_figure

    s = simulate_pass(seed, index)
    rec = Recording(s.samples, SENSOR_RATE_HZ, WRENCH_CHANNELS, labels=s.labels, label_names=LABEL_NAMES,
                    metadata={"source": SOURCE, "seed": seed, "pass": index})
    summary, trace = evaluate_online(OnlineClassifier(model), rec)
    t = np.arange(rec.n_samples) / SENSOR_RATE_HZ
    fig, axes = plt.subplots(3, 1, figsize=(12, 8), sharex=True, height_ratios=[2, 1.2, 1.3])
    for j, name in enumerate(WRENCH_CHANNELS[:3]):
        axes[0].plot(t, s.samples[:, j], lw=0.4, label=name)
    axes[0].set_ylabel("force (N)")
    axes[0].legend(loc="upper right", ncol=3)
    for j, name in enumerate(WRENCH_CHANNELS[3:], start=3):
        axes[1].plot(t, s.samples[:, j], lw=0.4, label=name)
    axes[1].set_ylabel("torque (N m)")
    axes[1].legend(loc="upper right", ncol=3)
    td = trace.time_s - trace.time_s[0] + trace.hop_s
    true = np.where(trace.true_label >= 0, trace.true_label, np.nan)
    decided = np.where(trace.fault, np.nan, trace.label)
    axes[2].plot(td, true + 0.08, ".", ms=1.5, color="k", label="true")
    axes[2].plot(td, decided - 0.08, ".", ms=1.5, color="tab:red", label="decided")
    axes[2].set_yticks(range(len(LABEL_NAMES)), LABEL_NAMES)
    axes[2].set_xlabel("time (s)")
    axes[2].legend(loc="upper right", ncol=2, markerscale=6)
    axes[0].set_title(f"independent pass {index} (seed {seed}): {100 * summary['per_decision_accuracy']:.1f} % "
                      f"per decision, {trace.n_decisions} decisions")
    fig.tight_layout()
    return save_figure(fig, path, overwrite=overwrite)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m phri.experiments.independent_grinding.figure",
                                     description=__doc__)
    parser.add_argument("-m", "--model", required=True)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--pass", dest="index", type=int, default=0)
    parser.add_argument("-o", "--out", required=True)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    print(f"wrote {plot_independent_pass(args.model, seed=args.seed, index=args.index, path=args.out, overwrite=args.overwrite)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
