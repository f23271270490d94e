"""Recognition on unseen passes: phri's causal-context model beside the paper's LSTM (issue 11, part 5).

Both are trained on the training episodes of the project's episode split (40 passes, seed 0; the
10 held-out passes are never used for training or choices) and streamed through
``OnlineClassifier`` over the held-out passes back to back, one decision per 1 ms, scored by
``phri.online.scoring.continuous_scores``. Also: the 5 ms balanced-window accuracy on the
held-out windows of the episode split (the context model at each window's newest sample, its
history from the same held-out stream; windows without a full context behind them are left out
for both models), and the same on 20 fresh passes (seed 1). ``--hmm`` adds a causal HMM forward
filter on the context model's posteriors (offline, on the same decisions).

    python benchmarks/bench_context.py --config varied --json out/context_varied.json
    python benchmarks/bench_context.py --config paper-setup --fresh 0

Prints one table; ``--json`` writes every number.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from phri.features.context import causal_context
from phri.grinding import simulate, window_dataset
from phri.models import StateModel
from phri.models.context import fit_context_model
from phri.online import OnlineClassifier
from phri.online.evaluate import DecisionTrace, stream_recording
from phri.online.scoring import continuous_scores
from phri.recording import Recording
from phri.windows import split_indices

KEYS = ("per_decision_accuracy", "accuracy_away_from_transitions", "human_reaction_ms_p50", "human_reaction_ms_p95",
        "joins_missed", "joins", "false_collaborative_per_min_near", "false_collaborative_per_min_elsewhere")


def _config(name: str):
    from phri.grinding.config import scenario_config

    return scenario_config(name)


def episodes_of(rec: Recording, ids) -> Recording:
    """The episodes ``ids`` back to back, each one's clock from 0, so that the stream has no time gap (the
    held-out passes are not consecutive in ``rec``; a gap would be a stale-data fault)."""
    parts = [rec.episode_recording(int(i)) for i in ids]
    return Recording.concatenate([dataclasses.replace(r, time_s=r.time_s - r.time_s[0]) for r in parts])


def hmm_filter(proba: np.ndarray, stay: float) -> np.ndarray:
    """Causal forward filter: ``alpha_t ~ p_t * (A^T alpha_{t-1})``, A = stay on the diagonal (rows of NaN skipped)."""
    k = proba.shape[1]
    A = np.full((k, k), (1.0 - stay) / (k - 1))
    np.fill_diagonal(A, stay)
    out = np.empty_like(proba)
    alpha = np.full(k, 1.0 / k)
    for t, p in enumerate(proba):
        if not np.isfinite(p).all():
            out[t] = p
            alpha = np.full(k, 1.0 / k)
            continue
        a = p * (alpha @ A)
        alpha = a / a.sum()
        out[t] = alpha
    return out


def _subset(trace: DecisionTrace, keep: np.ndarray) -> DecisionTrace:
    arrays = {f.name: getattr(trace, f.name)[keep] for f in dataclasses.fields(trace)
              if isinstance(getattr(trace, f.name), np.ndarray)}
    return dataclasses.replace(trace, **arrays)


def online_scores(model, rec: Recording, *, warm_up_samples: int, hmm_stay: float | None = None) -> tuple[dict, dict | None, float]:
    clf = OnlineClassifier(model)
    t0 = time.perf_counter()
    trace = stream_recording(clf, rec)
    wall = time.perf_counter() - t0
    scores = continuous_scores(trace, rec.labels, rec.sample_rate_hz, episode=rec.episode)
    scores["path"] = clf.path_.name
    scores["n_fault_decisions"] = int(trace.fault.sum())
    warm = trace.index >= warm_up_samples            # both models scored again without the stream's first 2 s
    scores["per_decision_accuracy_after_warm_up"] = continuous_scores(
        _subset(trace, warm), rec.labels, rec.sample_rate_hz, episode=rec.episode)["per_decision_accuracy"]
    filtered = None
    if hmm_stay is not None:
        p = hmm_filter(trace.probabilities, hmm_stay)
        label = np.where(trace.fault, -1, np.asarray(clf.classes_)[np.nan_to_num(p, nan=0).argmax(axis=1)])
        tr2 = dataclasses.replace(trace, label=label, probabilities=p)
        filtered = continuous_scores(tr2, rec.labels, rec.sample_rate_hz, episode=rec.episode)
    return scores, filtered, wall, trace


def plot_traces(traces: dict, rec: Recording, path: str, *, start_s: float = 2.0, seconds: float = 16.0) -> None:
    """Normal force, then true and decided state per model, over ``seconds`` of the held-out stream."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.plots import STATE_COLOURS

    names = list(rec.label_names)
    fig, axes = plt.subplots(1 + len(traces), 1, figsize=(11, 2.2 + 1.9 * len(traces)), sharex=True)
    t_all = np.arange(rec.n_samples) / rec.sample_rate_hz
    a, b = int(start_s * rec.sample_rate_hz), int((start_s + seconds) * rec.sample_rate_hz)
    axes[0].plot(t_all[a:b], rec.samples[a:b, rec.channel_index("fz_n")], lw=0.4, color="0.3")
    axes[0].set_ylabel("fz_n [N]")
    axes[0].set_title("held-out passes: normal force; below, true state (black) and each model's 1 ms decisions",
                      fontsize=10, loc="left")
    for ax, (label, tr) in zip(axes[1:], traces.items()):
        keep = (tr.index >= a) & (tr.index < b)
        t = tr.index[keep] / rec.sample_rate_hz
        true = tr.true_label[keep].astype(float)
        true[true < 0] = np.nan
        decided = np.where(tr.fault[keep], len(names), tr.label[keep])
        colours = [STATE_COLOURS[int(k) % len(STATE_COLOURS)] if k < len(names) else "#e31a1c" for k in decided]
        ax.scatter(t, decided + 0.2, s=2.0, c=colours, marker="|", rasterized=True)
        ax.step(t, true, where="post", color="black", lw=1.2)
        ax.set_yticks(range(len(names) + 1), [*names, "FAULT"], fontsize=8)
        ax.set_ylim(-0.6, len(names) + 0.6)
        ax.set_title(label, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time in the held-out stream [s]")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="varied")
    ap.add_argument("--n-episodes", type=int, default=40)
    ap.add_argument("--fresh", type=int, default=20, help="fresh passes (seed 1) to stream; 0: none")
    ap.add_argument("--n-per-class", type=int, default=40_000, help="training instants per class (context model)")
    ap.add_argument("--context-iterations", type=int, default=4000)
    ap.add_argument("--lstm-iterations", type=int, default=2000)
    ap.add_argument("--hmm", type=float, default=0.995, help="HMM self-transition per decision; 0: no HMM")
    ap.add_argument("--json", default=None)
    ap.add_argument("--figure", default=None, help="PNG of 16 s of the held-out stream: force, truth, decisions")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    cfg = _config(args.config)
    t0 = time.perf_counter()
    rec = simulate(cfg, n_episodes=args.n_episodes, seed=0)
    ws = window_dataset(rec, 5, n_windows=14_300, seed=0)
    train_idx, test_idx = split_indices(ws, "episode", seed=0)
    test_ids = np.unique(ws.episode[test_idx])
    train_ids = np.setdiff1d(rec.episodes, test_ids)
    rec_train, rec_test = episodes_of(rec, train_ids), episodes_of(rec, test_ids)
    print(f"[{time.perf_counter() - t0:.0f} s] {args.config}: {train_ids.size} training, {test_ids.size} held-out passes "
          f"({rec_test.duration_s:.1f} s)", flush=True)

    ctx = fit_context_model(rec_train, n_per_class=args.n_per_class, seed=0,
                            model_params={"n_iterations": args.context_iterations, "n_threads": 1})
    print(f"[{time.perf_counter() - t0:.0f} s] context model: {ctx.n_features_} features, "
          f"{ctx.classifier_.fit_time_s_:.0f} s training", flush=True)
    lstm = StateModel(model="lstm", model_params={"n_iterations": args.lstm_iterations, "n_threads": 1},
                      random_state=0).fit_windows(ws.subset(train_idx))
    print(f"[{time.perf_counter() - t0:.0f} s] paper LSTM (fz_n, 5 ms): {lstm.classifier_.fit_time_s_:.0f} s training",
          flush=True)

    results: dict = {"config": args.config, "n_episodes": args.n_episodes, "test_episodes": test_ids.tolist(),
                     "settings": vars(args)}
    for name, held in [("held_out", (rec, rec_test, ws.subset(test_idx)))] + (
            [("fresh", None)] if args.fresh else []):
        if held is None:
            fresh = simulate(cfg, n_episodes=args.fresh, seed=1)
            held = (fresh, fresh, window_dataset(fresh, 5, n_windows=_most_windows(fresh), seed=0))
        source, stream, wins = held
        row = {"balanced_5ms": _balanced(lstm, ctx, source, stream, wins)}
        traces = {}
        for label, model in (("context", ctx), ("lstm", lstm)):
            scores, filtered, wall, traces[label] = online_scores(
                model, stream, warm_up_samples=ctx.n_timesteps_in_,
                hmm_stay=args.hmm if label == "context" and args.hmm else None)
            row[label] = scores
            row[label]["stream_wall_s"] = wall
            if filtered is not None:
                row["context+hmm"] = filtered
        results[name] = row
        if args.figure and name == "held_out":
            plot_traces({"context (phri's recommended model)": traces["context"],
                         "lstm (the paper's, fz_n, 5 ms)": traces["lstm"]}, stream, args.figure)
        print(f"[{time.perf_counter() - t0:.0f} s] {name} scored", flush=True)
    _print(results)
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1, default=float)


def _most_windows(rec: Recording) -> int:
    from phri.windows import max_windows

    return min(14_300, int(max_windows(rec, 5)))


def _balanced(lstm, ctx, source: Recording, stream: Recording, wins) -> dict:
    """5 ms balanced-window accuracy of both models on the same windows (those with a full context behind them).

    ``wins`` were drawn from ``source``; ``stream`` holds the same episodes whole (maybe fewer, reordered): a
    window's newest sample in the stream is found by its episode and its offset in it.
    """
    in_source = {int(e): sl.start for e, sl in source.episode_slices()}
    in_stream = {int(e): sl.start for e, sl in stream.episode_slices()}
    ends = np.array([in_stream[int(e)] - in_source[int(e)] for e in wins.episode]) + wins.start + wins.X.shape[2] - 1
    keep = ends >= ctx.n_timesteps_in_ - 1
    F = causal_context(stream.samples, ends[keep], ctx.features_)[:, :, None]
    y = wins.y[keep]
    return {"n_windows": int(keep.sum()), "n_left_out": int((~keep).sum()),
            "context": float(np.mean(ctx.classifier_.predict(F) == y)),
            "lstm": float(np.mean(lstm.predict(wins.X[keep]) == y))}


def _print(results: dict) -> None:
    for name in ("held_out", "fresh"):
        if name not in results:
            continue
        row = results[name]
        b = row["balanced_5ms"]
        print(f"\n{results['config']} / {name}: 5 ms balanced windows ({b['n_windows']}): context {100 * b['context']:.1f} %,"
              f" LSTM {100 * b['lstm']:.1f} %")
        print("| model | " + " | ".join(KEYS) + " |")
        print("|---" * (len(KEYS) + 1) + "|")
        for label in ("context", "context+hmm", "lstm"):
            if label in row:
                vals = [row[label].get(k) for k in KEYS]
                print(f"| {label} | " + " | ".join("–" if v is None else f"{v:.4g}" for v in vals) + " |")


if __name__ == "__main__":
    main()
