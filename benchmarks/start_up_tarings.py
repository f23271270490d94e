"""The start-up model across tarings: how much of an idle tool it calls idle when the sensor's residual bias moves.

A recording is tared once, so a model trained on it has seen one residual bias; a stream tared otherwise shifts every
channel by a constant. This shifts the idle samples of fresh passes (``--config``, ``--seed``) by ``d`` on one channel
(``--channel``, default ``fy_n``; every other channel as recorded) and scores each model file's start-up model (its
100 ms context) on 100 ms windows ending on those samples: the share decided idle, against the shift. Give a file
whose start-up model was trained on one taring (before ``START_UP_RETARE``) and one trained on the passes tared anew
(docs/models.md, "the stream's first pass: the start-up model across tarings"):

    python benchmarks/start_up_tarings.py --config paper-setup --seed 3000 --models OLD.pt NEW.pt \\
        --names "one taring" "tared anew" --figure docs/img/start_up_tarings.png

Prints one JSON line per model (the shift, the share idle) and writes the figure; about a minute.
"""

from __future__ import annotations

import argparse
import json
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np


def idle_share(model, samples: np.ndarray, ends: np.ndarray, column: int, shift: float) -> float:
    """The share of the windows ending at ``ends`` that ``model`` (a StateModel) decides idle, ``samples`` shifted by
    ``shift`` on ``column``."""
    T = int(model.n_timesteps_in_)
    x = np.stack([samples[e - T + 1:e + 1].T for e in ends]).astype(np.float32)
    x[:, column, :] += np.float32(shift)
    idle = list(model.label_names_).index("idle")
    return float(np.mean(np.asarray(model.predict(x)) == idle))


def main(argv=None) -> None:
    from phri.cli.grinding import load_grinding_config
    from phri.grinding.simulate import simulate
    from phri.models import load_state_model

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", default="paper-setup")
    ap.add_argument("--seed", type=int, default=3000)
    ap.add_argument("--passes", type=int, default=6)
    ap.add_argument("--windows", type=int, default=600)
    ap.add_argument("--channel", default="fy_n")
    ap.add_argument("--shifts", type=float, nargs="+", default=[-0.6, -0.45, -0.3, -0.15, 0.0, 0.15, 0.3, 0.45, 0.6])
    ap.add_argument("--models", nargs="+", required=True)
    ap.add_argument("--names", nargs="+")
    ap.add_argument("--figure")
    args = ap.parse_args(argv)
    names = args.names or args.models
    rec = simulate(load_grinding_config(args.config), n_episodes=args.passes, seed=args.seed)
    column = list(rec.channels).index(args.channel)
    rows = []
    for path, name in zip(args.models, names):
        model = load_state_model(path).start_up_model_
        T = int(model.n_timesteps_in_)
        pool = np.flatnonzero(rec.labels == 0)
        pool = pool[pool >= T - 1]
        ends = np.sort(np.random.default_rng(0).choice(pool, min(args.windows, pool.size), replace=False))
        row = {"model": name, "channel": args.channel, "config": args.config, "seed": args.seed,
               "bias_n": float(rec.metadata.get("sensor_bias", [np.nan] * 6)[column]),
               "shift_n": list(args.shifts), "idle_share": [idle_share(model, rec.samples, ends, column, d)
                                                           for d in args.shifts]}
        rows.append(row)
        print(json.dumps(row))
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from phri.plots import save_figure

        fig, ax = plt.subplots(figsize=(6.4, 3.6))
        for row in rows:
            ax.plot(row["shift_n"], 100 * np.asarray(row["idle_share"]), marker="o", label=row["model"])
        ax.axvspan(-0.3, 0.3, color="0.9", zorder=0, label="one taring's residual (+-0.3 N)")
        ax.set_xlabel(f"{args.channel} shifted by (N): another taring")
        ax.set_ylabel("idle tool decided idle (%)")
        ax.set_ylim(-2, 102)
        ax.set_title(f"start-up model (100 ms) on {args.config} seed {args.seed}, {len(ends)} idle windows")
        ax.legend(loc="center right", fontsize=8)
        fig.tight_layout()
        save_figure(fig, args.figure, dpi=120)


if __name__ == "__main__":
    main()
