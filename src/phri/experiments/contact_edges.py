"""Where the false ``collaborative`` decisions near a push come from: before its onset or after its end, at what force.

The online scores count a ``collaborative`` decision on a sample labelled robot-only grinding within
100 ms of a push as a false contact *near* a push (:func:`phri.online.scoring.false_collaborative`).
The simulator knows the person's force ``F_h``, so each of those decisions can be placed: before the
push's labelled onset (``|F_h|`` rising to the labels' 1 N) or after its labelled end (falling below
0.5 N); attached to the push's own decided contact (the edge is early or late) or a separate run
(a re-trigger or flicker). :func:`contact_edge_errors` counts them, :func:`plot_contact_edges` draws
one push's two edges.

Run as a module on a model file and fresh passes (``truth`` is simulated alongside)::

    python -m phri.experiments.contact_edges MODEL --seed 3000 --episodes 10 --plot edges.png
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["contact_edge_errors", "plot_contact_edges"]


def _false_near(trace, labels: np.ndarray, sample_rate_hz: float, near_ms: float):
    from phri.online.scoring import GRINDING_ONLY, HUMAN_STATE, distance_to

    names = list(trace.label_names)
    human = names.index(HUMAN_STATE)
    grinding = np.isin(trace.true_label, [names.index(n) for n in GRINDING_ONLY if n in names])
    touch = np.flatnonzero(np.asarray(labels) == human)
    near = distance_to(trace.index, touch) <= near_ms * 1e-3 * sample_rate_hz
    return grinding & near & (trace.label == human), touch, human


def contact_edge_errors(trace, labels: np.ndarray, f_human_n: np.ndarray, sample_rate_hz: float, *,
                        near_ms: float = 100.0) -> dict:
    """The false ``collaborative`` decisions within ``near_ms`` of a push, split by edge and attachment.

    ``trace``: a :class:`~phri.online.evaluate.DecisionTrace`; ``labels`` and ``f_human_n`` (the person's
    force, N, any sign) per sample of the streamed recording. Returns counts ``before_onset`` /
    ``after_end``, ``attached`` (in a decided contact run that also holds a truly collaborative decision)
    / ``separate``, and per edge the 10/50/90 % percentiles of ``|F_h|`` (N) and of the distance to the
    push's labelled edge (ms).

    Examples
    --------
    One push labelled over samples 10-19; the decisions (one per sample) say contact over 8-22:

    >>> import numpy as np
    >>> from phri.online import Decision
    >>> from phri.online.evaluate import DecisionTrace
    >>> names = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")
    >>> labels = np.array([3] * 10 + [4] * 10 + [3] * 10)
    >>> decided = [3] * 8 + [4] * 15 + [3] * 7
    >>> ds = [Decision(i / 1e3, i, i, names[k], k, None, False, False, None, 0.0) for i, k in enumerate(decided)]
    >>> tr = DecisionTrace.from_decisions(ds, labels, names, 1e-3, 5)
    >>> force = np.r_[np.linspace(0, 0.9, 10), np.full(10, 5.0), np.linspace(0.4, 0, 10)]
    >>> e = contact_edge_errors(tr, labels, force, 1000.0)
    >>> e["before_onset"], e["after_end"], e["attached"], e["separate"]
    (2, 3, 5, 0)
    """
    labels = np.asarray(labels)
    false, touch, human = _false_near(trace, labels, sample_rate_hz, near_ms)
    out: dict = {"false_near_decisions": int(false.sum()), "before_onset": 0, "after_end": 0, "attached": 0, "separate": 0}
    if not false.any():
        return out
    idx = trace.index[false]
    pos = np.searchsorted(touch, idx)
    ahead = np.where(pos < touch.size, touch[np.minimum(pos, touch.size - 1)] - idx, np.iinfo(np.int64).max)
    behind = np.where(pos > 0, idx - touch[np.maximum(pos - 1, 0)], np.iinfo(np.int64).max)
    before = ahead < behind
    decided = trace.label == human
    run = np.cumsum(np.r_[True, decided[1:] != decided[:-1]])
    real_runs = np.unique(run[decided & (trace.true_label == human)])
    attached = np.isin(run[false], real_runs)
    force = np.abs(np.asarray(f_human_n))[idx]
    ms = 1e3 / sample_rate_hz
    out.update(before_onset=int(before.sum()), after_end=int((~before).sum()), attached=int(attached.sum()),
               separate=int((~attached).sum()))
    for name, m, dist in (("before_onset", before, ahead), ("after_end", ~before, behind)):
        if m.any():
            out[f"{name}_force_n_p10_p50_p90"] = np.percentile(force[m], [10, 50, 90]).round(3).tolist()
            out[f"{name}_ms_from_edge_p10_p50_p90"] = np.percentile(dist[m] * ms, [10, 50, 90]).round(2).tolist()
    return out


def plot_contact_edges(trace, labels: np.ndarray, f_human_n: np.ndarray, sample_rate_hz: float, path, *,
                       onset_n: float = 1.0, offset_n: float = 0.5, span_ms: float = 60.0, overwrite: bool = False) -> Path:
    """A PNG of the push with the most false decisions near it: ``|F_h|`` against the labels' onset and offset
    forces, with the labelled and the decided contact, around its onset and its end."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri._atomic import atomic_path

    labels = np.asarray(labels)
    false, touch, human = _false_near(trace, labels, sample_rate_hz, 100.0)
    starts = touch[np.r_[True, np.diff(touch) > 1]]
    ends = touch[np.r_[np.diff(touch) > 1, True]]
    count = [np.count_nonzero(false & (trace.index > a - 0.1 * sample_rate_hz) & (trace.index < b + 0.1 * sample_rate_hz))
             for a, b in zip(starts, ends)]
    k = int(np.argmax(count)) if count else 0
    force = np.abs(np.asarray(f_human_n))
    half = int(span_ms * 1e-3 * sample_rate_hz)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    for ax, edge, title in ((axes[0], int(starts[k]), "onset"), (axes[1], int(ends[k]) + 1, "end")):
        lo, hi = max(edge - half, 0), min(edge + half, labels.size)
        t = (np.arange(lo, hi) - edge) * 1e3 / sample_rate_hz
        ax.plot(t, force[lo:hi], color="black", lw=1.2, label="|F_h| (simulator)")
        ax.axhline(onset_n, color="#1f78b4", ls=":", lw=1, label=f"label onset {onset_n:g} N")
        ax.axhline(offset_n, color="#e31a1c", ls=":", lw=1, label=f"label end {offset_n:g} N")
        sel = (trace.index >= lo) & (trace.index < hi)
        td = (trace.index[sel] - edge) * 1e3 / sample_rate_hz
        top = min(4 * onset_n, max(2.5 * onset_n, 1.2 * float(force[lo:hi].max()) if hi > lo else 1.0))
        ax.fill_between(td, 0, top, where=trace.true_label[sel] == human, step="post", color="#33a02c", alpha=0.18,
                        label="labelled collaborative (full height)")
        ax.fill_between(td, 0, 0.5 * top, where=trace.label[sel] == human, step="post", color="#ff7f00", alpha=0.35,
                        label="decided collaborative (lower half)")
        ax.scatter(td[false[sel]], np.full(int(false[sel].sum()), 0.05 * top), marker="|", color="#e31a1c", s=40,
                   label="false (near a push)")
        ax.set_ylim(0, top)
        ax.set_xlabel(f"ms from the labelled {title}")
        ax.set_title(f"push {k + 1}: {title}", fontsize=10, loc="left")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("N")
    axes[1].legend(fontsize=7, frameon=False, loc="upper right")
    fig.tight_layout()
    out = Path(path)
    with atomic_path(out, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> dict:
    """``python -m phri.experiments.contact_edges MODEL [--seed S] [--episodes N] [--config SCENARIO] [--plot PNG]``."""
    import argparse

    from phri.grinding.config import scenario_config
    from phri.grinding.simulate import simulate
    from phri.models import load_state_model
    from phri.online import OnlineClassifier
    from phri.online.evaluate import stream_recording

    ap = argparse.ArgumentParser(prog="python -m phri.experiments.contact_edges", description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("--seed", type=int, default=3000)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--config", default="varied", help="a scenario name (varied, paper-setup)")
    ap.add_argument("--plot", default=None)
    args = ap.parse_args(argv)
    rec = simulate(scenario_config(args.config), n_episodes=args.episodes, seed=args.seed, truth=True)
    trace = stream_recording(OnlineClassifier(load_state_model(args.model)), rec)
    force = rec.select(["f_human_n"]).samples[:, 0]
    result = contact_edge_errors(trace, rec.labels, force, rec.sample_rate_hz)
    if args.plot:
        plot_contact_edges(trace, rec.labels, force, rec.sample_rate_hz, args.plot, overwrite=True)
    print(json.dumps(result))
    return result


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
