"""The near-push false contact and the late onsets, decomposed by their cause (docs/models.md, "the near-push edges and
the onset, decomposed").

A stream is streamed online through a model (:func:`~phri.experiments.detector_figures.captured_stream`: the rows the
online classifier pushed into its detector and the gate it gave with each), then replayed through the detector with
its per-sample diagnosis (the CUSUM ``S`` and its threshold, the force estimate, the hold-off). Two things are counted:

* the false contact near a push (a contact on a sample labelled robot-only grinding within 100 ms of a labelled push,
  what ``evaluate-online`` counts), in ms per minute of robot-only grinding, split by where it lies in the detector's
  contact run: **before the onset** (the run overlaps the push and began before the labels' 1 N), **after the end**
  (the run holds past the labels' 0.5 N), and **other** (a run that overlaps no push, or between two pushes);
* each labelled push's onset latency (from the labels' 1 N to the detector's entry; 0 where it entered before), and
  for each late one (over ``late_ms``) its cause ``late_ms`` after the onset: the CUSUM had not fired yet (``cusum``),
  it had but the force gate was shut (``force_gate``), the state model's gate held the detector off (``hold_off``),
  or none of these (``other``); with the person's true force at the detector's entry and release.

Run as a module on a model file and fresh passes (validation seeds only)::

    python -m phri.experiments.contact_decomposition MODEL --seed 3000 --episodes 20 [--config SCENARIO] [--cache X.npz]
    python -m phri.experiments.contact_decomposition figure OUT.png NAME=RUN.json ...
"""

from __future__ import annotations

import json
import sys

import numpy as np

__all__ = ["decompose", "diagnose", "load_cache", "named_jsons", "plot_decomposition"]

_COLUMNS = ("S", "threshold", "force_n2", "release_force_n2", "hold_off", "comb_n", "route")


def diagnose(config, x: np.ndarray, fast: np.ndarray) -> dict:
    """The detector of ``config`` run over ``x`` (n, 6) with the gate ``fast`` (n,) from a fresh state: per sample
    ``contact``, ``d2`` and the kernel's diagnosis (the push's measured ``ratio``, its estimate per newton of its share
    of ``fz``, NaN where not measured; ``S``, ``threshold``, ``force_n2``, ``release_force_n2`` (NaN out
    of contact), ``hold_off``, the comb's reading ``comb_n`` (N; NaN where not read) and the entry's ``route`` (1-4,
    :data:`~phri.models.contact_detector_step.ROUTE_NAMES`, on the sample contact is entered; 0 elsewhere)). The
    comb's diagnosis reads on wherever the CUSUM is above zero; the decisions are those of the detector's own run."""
    from phri.models.contact_detector import ContactDetector

    out_c, out_d, sq = ContactDetector(config).diagnose(x, fast, comb=True)
    return {"contact": out_c, "d2": out_d, "ratio": sq[:, 5], **{name: sq[:, 6 + i] for i, name in enumerate(_COLUMNS)}}


def load_cache(path) -> dict:
    """A stream captured by :func:`main`'s ``--cache``: ``x`` (n, 6), ``gate``, ``labels``, ``force`` (the person's
    true force, N), ``names`` (the label names, list) and ``rate`` (Hz)."""
    with np.load(path, allow_pickle=False) as z:
        out = {k: z[k] for k in ("x", "gate", "labels", "force")}
        out["names"], out["rate"] = [str(s) for s in z["names"]], float(z["rate"])
    return out


def _by_route(diag: dict, false: np.ndarray, where: np.ndarray, force: np.ndarray, r_start, r_end, ms: float,
              minutes: float) -> dict:
    """The near false contact (ms per minute) of :func:`decompose` by the route its contact run was entered by, and
    where it lies, with the true ``|F_h|`` (N) at those runs' entries and over their false samples (p10/50/90)."""
    from phri.models.contact_detector_step import ROUTE_NAMES

    code = np.zeros(where.size, np.int8)
    route = np.asarray(diag["route"])
    for a, b in zip(r_start, r_end):
        code[a:b] = int(round(route[a]))
    out = {}
    for i, name in enumerate(("none", *ROUTE_NAMES)):
        sel = false & (code == i)
        if not sel.any():
            continue
        runs = [a for a, b in zip(r_start, r_end) if code[a] == i and sel[a:b].any()]
        row = {key: float((sel & (where == w)).sum() * ms / minutes)
               for w, key in ((1, "before_onset"), (2, "after_end"), (3, "other"))}
        row["runs"] = len(runs)
        row["entry_force_n_p10_p50_p90"] = np.percentile(force[runs], [10, 50, 90]).round(2).tolist()
        row["false_force_n_p10_p50_p90"] = np.percentile(force[sel], [10, 50, 90]).round(2).tolist()
        out[name] = row
    return out


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and (exclusive) ends of the True runs of ``mask``."""
    m = np.r_[False, np.asarray(mask, bool), False]
    edges = np.flatnonzero(m[1:] != m[:-1])
    return edges[0::2], edges[1::2]


def decompose(diag: dict, labels: np.ndarray, label_names, f_human_n: np.ndarray, sample_rate_hz: float, *,
              onset_force_n: float, near_ms: float = 100.0, late_ms: float = 10.0) -> dict:
    """The module docstring's two counts from :func:`diagnose`'s output on a labelled stream.

    ``onset_force_n``: the detector's force gate (0: none). Returns the near false contact (ms per minute of
    robot-only grinding) ``near_before_onset`` / ``near_after_end`` / ``near_other`` and their sum, with the true
    ``|F_h|`` (p10/50/90) over the first two; the onsets' p50/p95; per push ``pushes`` (onset ms, cause, force at
    entry and release, N); and the late onsets' count by cause (a push never joined counted with its cause).

    Examples
    --------
    One push labelled over samples 100-199, the contact entered at 95 and held to 210 (1 kHz):

    >>> n = 400
    >>> labels = np.full(n, 3); labels[100:200] = 4
    >>> names = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")
    >>> c = np.zeros(n, bool); c[95:210] = True
    >>> diag = {"contact": c, "S": np.zeros(n), "threshold": np.ones(n), "force_n2": np.zeros(n), "hold_off": np.zeros(n)}
    >>> f = np.zeros(n); f[90:205] = 2.0
    >>> r = decompose(diag, labels, names, f, 1000.0, onset_force_n=0.7)
    >>> minutes = 300 / 1000 / 60
    >>> round(r["near_before_onset"] * minutes), round(r["near_after_end"] * minutes), r["pushes"][0]["onset_ms"]
    (5, 10, 0.0)
    """
    names = list(label_names)
    labels = np.asarray(labels)
    human = names.index("collaborative")
    grinding = np.isin(labels, [names.index(s) for s in ("cutting_in", "deformation_release", "stable_cutting")])
    touch = labels == human
    force = np.abs(np.asarray(f_human_n, dtype=np.float64))
    c = np.asarray(diag["contact"], bool)
    from phri.models.metrics import distance_to

    near = distance_to(np.arange(labels.size), np.flatnonzero(touch)) <= near_ms * 1e-3 * sample_rate_hz
    false = c & grinding & near
    p_start, p_end = _runs(touch)
    r_start, r_end = _runs(c)
    where = np.zeros(labels.size, np.int8)     # 1 before the onset, 2 after the end, 3 other
    for a, b in zip(r_start, r_end):
        hit = (p_start < b) & (p_end > a)
        if not hit.any():
            where[a:b] = 3
            continue
        first, last = p_start[hit][0], p_end[hit][-1]
        where[a:min(first, b)] = 1
        where[max(last, a):b] = 2
        where[first:last] = np.where(touch[first:last], 0, 3)
    ms = 1e3 / sample_rate_hz
    minutes = max(grinding.sum() / sample_rate_hz / 60.0, 1e-12)
    out: dict = {}
    for code, name in ((1, "near_before_onset"), (2, "near_after_end"), (3, "near_other")):
        sel = false & (where == code)
        out[name] = float(sel.sum() * ms / minutes)
        if code < 3 and sel.any():
            out[f"{name}_force_n_p10_p50_p90"] = np.percentile(force[sel], [10, 50, 90]).round(2).tolist()
    out["near"] = out["near_before_onset"] + out["near_after_end"] + out["near_other"]
    if "route" in diag:
        out["near_by_route"] = _by_route(diag, false, where, force, r_start, r_end, ms, minutes)
    gate2 = onset_force_n ** 2
    late = int(round(late_ms * 1e-3 * sample_rate_hz))
    pushes = []
    for a, b in zip(p_start, p_end):
        hit = np.flatnonzero(c[a:b])
        row: dict = {"onset_ms": None, "cause": None, "entry_force_n": None, "release_force_n": None,
                     "peak_force_n": round(float(force[a:b].max()), 2)}
        if hit.size:
            k = a + int(hit[0])                 # the run live in the push: its entry may lie before the label
            i = int(np.searchsorted(r_start, k, side="right")) - 1
            e0 = int(r_start[i])
            row["onset_ms"] = round(max(k - a, 0) * ms, 2) if e0 >= a else 0.0
            row["entry_force_n"] = round(float(force[e0]), 3)
            if "route" in diag:
                row["route"] = int(round(float(diag["route"][e0])))
            last = np.flatnonzero(c[a:b])[-1] + a
            j = int(np.searchsorted(r_start, last, side="right")) - 1
            row["release_force_n"] = round(float(force[min(int(r_end[j]), labels.size - 1)]), 3)
        if row["onset_ms"] is None or row["onset_ms"] > late_ms:
            t = min(a + late, b - 1)
            if diag["hold_off"][t] > 0.5:
                row["cause"] = "hold_off"
            elif diag["S"][t] <= diag["threshold"][t]:
                row["cause"] = "cusum"
            elif diag["force_n2"][t] < gate2:
                row["cause"] = "force_gate"
            else:
                row["cause"] = "other"
            row["force_estimate_n_at_late"] = round(float(np.sqrt(diag["force_n2"][t])), 3)
            row["true_force_n_at_late"] = round(float(force[t]), 3)
        pushes.append(row)
    onsets = np.array([p["onset_ms"] for p in pushes if p["onset_ms"] is not None], float)
    out["onset_ms_p50_p95"] = np.percentile(onsets, [50, 95]).round(2).tolist() if onsets.size else None
    out["joins_missed"] = sum(p["onset_ms"] is None for p in pushes)
    out["late"] = {k: sum(p["cause"] == k for p in pushes) for k in ("cusum", "force_gate", "hold_off", "other")}
    out["pushes"] = pushes
    return out


def plot_decomposition(rows: dict, path) -> object:
    """A PNG: per stream (``rows``: name -> :func:`decompose`'s dict) the near false contact stacked by where it lies,
    and the late onsets by cause."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.experiments.contact_edges import _save

    names = list(rows)
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 3.8))
    bottom = np.zeros(len(names))
    for key, label, col in (("near_before_onset", "before the onset", "#1f78b4"),
                            ("near_after_end", "after the end", "#e31a1c"), ("near_other", "other", "#999999")):
        v = np.array([rows[n][key] for n in names])
        a0.bar(names, v, bottom=bottom, color=col, label=label)
        bottom += v
    a0.axhline(30, color="k", ls=":", lw=1, label="target 30/min")
    a0.set_ylabel("false contact near a push (ms per min)")
    a0.legend(fontsize=7, frameon=False)
    bottom = np.zeros(len(names))
    for key, col in (("cusum", "#6a3d9a"), ("force_gate", "#ff7f00"), ("hold_off", "#33a02c"), ("other", "#999999")):
        v = np.array([rows[n]["late"][key] for n in names])
        a1.bar(names, v, bottom=bottom, color=col, label=key)
        bottom += v
    a1.set_ylabel("pushes with a late (> 10 ms) or no onset")
    a1.legend(fontsize=7, frameon=False)
    for ax in (a0, a1):
        ax.tick_params(axis="x", labelsize=7, rotation=15)
        ax.grid(alpha=0.3, axis="y")
    return _save(fig, path, True)



def named_jsons(specs) -> dict:
    """``{NAME: the JSON in PATH}`` for the command lines' ``NAME=PATH`` arguments, in their order."""
    out = {}
    for spec in specs:
        name, _, path = spec.partition("=")
        with open(path, encoding="utf-8") as fh:
            out[name] = json.load(fh)
    return out


def main(argv: list[str] | None = None) -> dict:
    """``python -m phri.experiments.contact_decomposition MODEL [--seed S] [--episodes N] [--config C] [--cache NPZ]``,
    or ``... figure PNG NAME=JSON ...`` (:func:`plot_decomposition` of the JSON lines that runs printed)."""
    import argparse
    import os

    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["figure"] and len(argv) > 2:
        rows = named_jsons(argv[2:])
        plot_decomposition(rows, argv[1])
        return rows

    from phri.cli.grinding import load_grinding_config
    from phri.experiments.detector_figures import captured_stream
    from phri.grinding.simulate import simulate
    from phri.models import load_state_model
    from phri.models.contact_detector import ContactDetector

    ap = argparse.ArgumentParser(prog="python -m phri.experiments.contact_decomposition", description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("--seed", type=int, default=3000)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--config", default="varied", help="a scenario name (varied, paper-setup) or a TOML/JSON file")
    ap.add_argument("--cache", default=None, help="an .npz of the captured stream: read if it exists, else written")
    args = ap.parse_args(argv)
    model = load_state_model(args.model)
    if args.cache and os.path.exists(args.cache):
        z = load_cache(args.cache)
        x, gate, labels, force, names, rate = (z[k] for k in ("x", "gate", "labels", "force", "names", "rate"))
    else:
        rec = simulate(load_grinding_config(args.config), n_episodes=args.episodes, seed=args.seed, truth=True)
        x, gate, _ = captured_stream(model, rec)
        labels, names, rate = np.asarray(rec.labels), list(rec.label_names), float(rec.sample_rate_hz)
        force = rec.select(["f_human_n"]).samples[:, 0]
        if x.shape[0] != labels.size:
            raise SystemExit(f"captured {x.shape[0]} rows for {labels.size} samples")
        if args.cache:
            from phri._atomic import atomic_path

            with atomic_path(args.cache, overwrite=True) as tmp, open(tmp, "wb") as fh:
                np.savez(fh, x=x, gate=gate, labels=labels, force=force, names=np.array(names), rate=rate)
    cfg = ContactDetector.from_dict(model.contact_detector_["config"]).config
    result = decompose(diagnose(cfg, x, gate), labels, names, force, rate, onset_force_n=cfg.onset_force_n)
    print(json.dumps(result))
    return result


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
