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

__all__ = ["contact_edge_errors", "detector_alone", "held_past_end", "plot_contact_edges", "plot_release", "plot_tradeoff"]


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
    return _save(fig, path, overwrite)


def _save(fig, path, overwrite: bool) -> Path:
    """``fig`` as a PNG at ``path`` (written whole or not at all), closed."""
    import matplotlib.pyplot as plt

    from phri._atomic import atomic_path

    fig.tight_layout()
    out = Path(path)
    with atomic_path(out, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return out


def held_past_end(contact: np.ndarray, labels: np.ndarray, human: int) -> np.ndarray:
    """Per labelled push, the samples its decided contact (``contact`` per sample) runs past the push's labelled end
    (0 where it ends with the label or before).

    >>> held_past_end(np.array([0, 1, 1, 1, 1, 0, 0, 1, 0], bool), np.array([0, 4, 4, 0, 0, 0, 4, 4, 0]), 4).tolist()
    [2, 0]
    """
    touch = np.asarray(labels) == human
    if not touch.any():
        return np.zeros(0, np.int64)
    idx = np.flatnonzero(touch)
    ends = idx[np.r_[np.diff(idx) > 1, True]] + 1
    out = np.zeros(ends.size, np.int64)
    for i, e in enumerate(ends):
        k = e
        while k < contact.size and contact[k]:
            k += 1
        out[i] = k - e
    return out


def plot_release(x: np.ndarray, fast: np.ndarray, labels: np.ndarray, f_human_n: np.ndarray, sample_rate_hz: float,
                 configs: dict, path, *, human: int, before_ms: float = 150.0, after_ms: float = 250.0,
                 overwrite: bool = False) -> Path:
    """A PNG of the push that the first of ``configs`` (name -> :class:`~phri.models.contact_detector.ContactDetectorConfig`)
    holds longest past its labelled end: ``|F_h|`` and ``fz`` above, each detector's statistic ``d2`` with its
    release level below, the labelled and each decided contact shaded. ``x`` (n, 6) in the detector's channel
    order, ``fast`` its gate per sample."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.models.contact_detector import ContactDetector

    labels = np.asarray(labels)
    runs = {name: ContactDetector(cfg).run(x, fast, return_d2=True) for name, cfg in configs.items()}
    first = next(iter(configs))
    held = held_past_end(runs[first][0], labels, human)
    idx = np.flatnonzero(labels == human)
    starts, ends = idx[np.r_[True, np.diff(idx) > 1]], idx[np.r_[np.diff(idx) > 1, True]] + 1
    k = int(np.argmax(held))
    edge = int(ends[k])
    lo, hi = max(edge - int(before_ms * 1e-3 * sample_rate_hz), 0), min(edge + int(after_ms * 1e-3 * sample_rate_hz), labels.size)
    t = (np.arange(lo, hi) - edge) * 1e3 / sample_rate_hz
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(9, 5.6), sharex=True)
    ax0.plot(t, np.abs(f_human_n[lo:hi]), color="black", lw=1.2, label="|F_h| (simulator)")
    ax0.plot(t, x[lo:hi, 0], color="#6a3d9a", lw=0.6, alpha=0.7, label="fz (sensor)")
    ax0.fill_between(t, 0, 1, where=labels[lo:hi] == human, transform=ax0.get_xaxis_transform(), color="#33a02c",
                     alpha=0.15, step="post", label="labelled collaborative")
    ax0.set_ylabel("N")
    ax0.legend(fontsize=7, frameon=False, loc="upper right")
    ax0.set_title(f"push {k + 1} (peak |F_h| {np.abs(f_human_n[starts[k]:ends[k]]).max():.0f} N): its end", fontsize=10, loc="left")
    colours = ("#e31a1c", "#1f78b4", "#ff7f00")
    for i, (name, (got, d2)) in enumerate(runs.items()):
        col = colours[i % len(colours)]
        ax1.semilogy(t, np.maximum(d2[lo:hi], 0.1), color=col, lw=0.8, label=f"d2, {name}")
        cfg = configs[name]
        on = np.flatnonzero(got[starts[k]:ends[k]])      # the decided contact of this push, from its first sample
        a = int(starts[k] + on[0]) if on.size else int(starts[k])
        while a > 0 and got[a - 1]:
            a -= 1
        level = max(cfg.release_level, cfg.release_ratio * d2[a])
        ax1.axhline(level, color=col, ls=":", lw=1, label=f"release level, {name}")
        ax1.fill_between(t, 0, 1, where=got[lo:hi], transform=ax1.get_xaxis_transform(), color=col, alpha=0.12,
                         step="post", label=f"decided contact, {name} (held {held_past_end(got, labels, human)[k] * 1e3 / sample_rate_hz:.0f} ms past)")
    ax1.set_ylabel("d2 (whitened residual)")
    ax1.set_xlabel("ms from the labelled end of the push")
    ax1.legend(fontsize=7, frameon=False, loc="upper right")
    for ax in (ax0, ax1):
        ax.grid(alpha=0.3)
    return _save(fig, path, overwrite)


def detector_alone(x: np.ndarray, labels: np.ndarray, label_names, sample_rate_hz: float, config, *,
                   near_ms: float = 100.0) -> dict:
    """The detector alone on a labelled stream (the labels' gate, as the calibration runs it): ms of contact per
    minute of robot-only grinding within ``near_ms`` of a push (and the share before its onset) and elsewhere, the
    onset's p50 / p95 from the labels' 1 N (0 where it came before), joins missed, and contact recall."""
    from phri.models.contact_detector import ContactDetector
    from phri.models.metrics import distance_to

    names = list(label_names)
    labels = np.asarray(labels)
    fast = np.isin(labels, [names.index(s) for s in ("idle", "cutting_in")])
    grinding = np.isin(labels, [names.index(s) for s in ("cutting_in", "deformation_release", "stable_cutting")])
    touch = labels == names.index("collaborative")
    index = np.arange(labels.size)
    starts = np.flatnonzero(touch[1:] & ~touch[:-1]) + 1
    ends = np.flatnonzero(touch[:-1] & ~touch[1:]) + 1
    near = distance_to(index, np.flatnonzero(touch)) <= near_ms * 1e-3 * sample_rate_hz
    before = distance_to(index, starts) < distance_to(index, ends)
    got = ContactDetector(config).run(x, fast)
    per_min = 1e3 / sample_rate_hz / max(grinding.sum() / sample_rate_hz / 60.0, 1e-9)
    onset = []
    for a in starts:
        b = ends[ends > a][0] if (ends > a).any() else labels.size
        hit = np.flatnonzero(got[a:b])
        onset.append(hit[0] * 1e3 / sample_rate_hz if hit.size else np.inf)
    onset = np.asarray(onset)
    found = onset[np.isfinite(onset)]
    false_near = got & grinding & near
    return {"near_ms_per_min": float(false_near.sum() * per_min),
            "near_before_onset_ms_per_min": float((false_near & before).sum() * per_min),
            "elsewhere_ms_per_min": float((got & grinding & ~near).sum() * per_min),
            "onset_ms_p50_p95": np.percentile(found, [50, 95]).round(2).tolist() if found.size else None,
            "joins_missed": int((~np.isfinite(onset)).sum()), "pushes": int(starts.size),
            "recall": float(got[touch].mean()) if touch.any() else None}


def plot_tradeoff(rows: dict, path, *, chosen: str | None = None, latency_target_ms: float = 10.0,
                  overwrite: bool = False) -> Path:
    """A PNG of the near-push false contact against the onset p95, one point per detector variant (``rows``: name ->
    :func:`detector_alone`'s dict; names ``family: label`` are joined by a line per family)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    families: dict[str, list] = {}
    for name, r in rows.items():
        fam, _, label = name.partition(": ")
        families.setdefault(fam, []).append((r["onset_ms_p50_p95"][1], r["near_ms_per_min"], label))
    for fam, pts in families.items():
        xs, ys, labels = zip(*pts)
        ax.plot(xs, ys, marker="o", lw=1, label=fam)
        for x_, y_, lab in pts:
            ax.annotate(lab, (x_, y_), fontsize=7, xytext=(3, 3), textcoords="offset points")
    if chosen in rows:
        r = rows[chosen]
        ax.scatter([r["onset_ms_p50_p95"][1]], [r["near_ms_per_min"]], s=140, facecolors="none", edgecolors="black",
                   label=f"chosen ({chosen})")
    ax.axvline(latency_target_ms, color="grey", ls=":", lw=1)
    ax.set_xlabel("contact onset p95 from the labels' 1 N (ms)")
    ax.set_ylabel("false contact near a push (ms per min of grinding)")
    ax.set_title("detector alone, the labels' gate: near-push false contact against latency", fontsize=10, loc="left")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, frameon=False)
    return _save(fig, path, overwrite)


def _tradeoff(model, rec, path) -> dict:
    """:func:`detector_alone` of the model's detector over a CUSUM threshold sweep without the force gate and an
    onset-force sweep with it (release at the model's own), and its :func:`plot_tradeoff`."""
    import dataclasses

    from phri.models.contact_detector import DETECTOR_CHANNELS, ContactDetector

    cfg = ContactDetector.from_dict(model.contact_detector_["config"]).config
    if len(cfg.force_weights) != 5:
        raise SystemExit("--tradeoff needs a model whose detector has a force map (recalibrated by this version)")
    x = np.ascontiguousarray(rec.select(list(DETECTOR_CHANNELS)).samples)
    plain = dataclasses.replace(cfg, onset_force_n=0.0, release_force_n=0.0, noise_ref_n2=0.0)
    variants = {f"CUSUM threshold only: {h:g}": dataclasses.replace(plain, threshold=h)
                for h in (1500.0, 4000.0, 10000.0, 25000.0)}
    for on in (0.5, 0.6, 0.7, 0.8, 0.9, 1.0):
        variants[f"+ force gate, release {cfg.release_force_n:g} N: {on:g} N"] = dataclasses.replace(
            cfg, onset_force_n=on, noise_ref_n2=0.0)
    variants["+ noise scaling: chosen"] = cfg
    rows = {name: detector_alone(x, rec.labels, rec.label_names, rec.sample_rate_hz, c) for name, c in variants.items()}
    plot_tradeoff(rows, path, chosen="+ noise scaling: chosen", overwrite=True)
    return rows


def main(argv: list[str] | None = None) -> dict:
    """``python -m phri.experiments.contact_edges MODEL [--seed S] [--episodes N] [--config SCENARIO] [--plot PNG]``."""
    import argparse

    from phri.cli.grinding import load_grinding_config
    from phri.grinding.simulate import simulate
    from phri.models import load_state_model
    from phri.online import OnlineClassifier
    from phri.online.evaluate import stream_recording

    ap = argparse.ArgumentParser(prog="python -m phri.experiments.contact_edges", description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("--seed", type=int, default=3000)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--config", default="varied", help="a scenario name (varied, paper-setup) or a TOML/JSON file")
    ap.add_argument("--plot", default=None)
    ap.add_argument("--release-plot", default=None,
                    help="PNG of the push the detector without the slow-band ratios holds longest past its end, both ways")
    ap.add_argument("--tradeoff", default=None,
                    help="PNG (and JSON rows) of near-push false contact against onset p95: CUSUM thresholds, force gates")
    args = ap.parse_args(argv)
    rec = simulate(load_grinding_config(args.config), n_episodes=args.episodes, seed=args.seed, truth=True)
    trace = stream_recording(OnlineClassifier(load_state_model(args.model)), rec)
    force = rec.select(["f_human_n"]).samples[:, 0]
    result = contact_edge_errors(trace, rec.labels, force, rec.sample_rate_hz)
    if args.plot:
        plot_contact_edges(trace, rec.labels, force, rec.sample_rate_hz, args.plot, overwrite=True)
    if args.release_plot:
        result["release"] = _release_figure(load_state_model(args.model), rec, force, args.release_plot)
    if args.tradeoff:
        result["tradeoff"] = _tradeoff(load_state_model(args.model), rec, args.tradeoff)
    print(json.dumps(result))
    return result


def _release_figure(model, rec, force: np.ndarray, path) -> dict:
    """:func:`plot_release` of the model's detector with and without the slow-band ratios, the labels' gate (as the
    calibration runs it); returns each one's samples held past the pushes' labelled ends (p50 / p95 / max, ms)."""
    import dataclasses

    from phri.models.contact_detector import DETECTOR_CHANNELS, ContactDetector

    names = list(rec.label_names)
    cfg = ContactDetector.from_dict(model.contact_detector_["config"]).config
    configs = {"ripple-band ratios": dataclasses.replace(cfg, ratio_lowpass_hz=0.0), "slow-band ratios": cfg}
    x = np.ascontiguousarray(rec.select(list(DETECTOR_CHANNELS)).samples)
    fast = np.isin(rec.labels, [names.index(s) for s in ("idle", "cutting_in")])
    human = names.index("collaborative")
    plot_release(x, fast, rec.labels, force, rec.sample_rate_hz, configs, path, human=human, overwrite=True)
    ms = 1e3 / rec.sample_rate_hz
    out = {}
    for name, c in configs.items():
        held = held_past_end(ContactDetector(c).run(x, fast), rec.labels, human) * ms
        out[name] = {"held_past_end_ms_p50_p95_max": np.percentile(held, [50, 95, 100]).round(1).tolist() if held.size else []}
    return out


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
