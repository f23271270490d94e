"""The onset's force read from ``fz``'s per-revolution comb against the force map's, at the labels' 1 N onsets
(docs/models.md, "the onset's force from fz's per-revolution comb").

Each stream is simulated with its truth and replayed through a model's detector on the labels' gate (idle or cutting
in; the online classifier's gate differs from it by the state model's errors, which neither reading uses): at each
labelled onset (``|F_h|`` reaching 1 N) the comb's reading (:func:`~phri.models.contact_calibration.comb_readings`, N of
``fz``) and the map's estimate (N), each over the person's true force there. Run on validation seeds only::

    python -m phri.experiments.contact_comb MODEL OUT.json [SEED[:SCENARIO] ...]
    python -m phri.experiments.contact_comb figure OUT.png RUN.json
    python -m phri.experiments.contact_comb latencies OUT.png NAME=RESULTS.json ...
    python -m phri.experiments.contact_comb rule NAME=BASE.json,NEW.json ...
    python -m phri.experiments.contact_comb variant MODEL OUT KEY=VALUE ...

``latencies`` draws each run's contact latency per push (``evaluate-online``'s ``results.json``: every join into
``collaborative``), sorted (docs/models.md, "the push's scale carried across a release"). ``rule`` applies the
comb's adoption rule (:func:`adoption_verdict`) to ``evaluate-online --json`` summaries, one pair per set (a name
beginning ``varied`` is a ``varied`` set), and prints the doc's table rows and ADOPTED / NOT ADOPTED with the reasons.
``variant`` writes MODEL to OUT with settings of its detector replaced (:func:`detector_variant`: the network, the
start-up model and the calibration kept), the candidate a validation run scores against MODEL.
"""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np

__all__ = ["ELSEWHERE_MAX_PER_MIN", "NEAR_LOWER_MIN_SETS", "PER_DECISION_DROP_MAX_POINTS", "SHIFT_P95_MAX_MS",
           "VARIED_P95_WORSE_MAX_MS", "VARIED_SETS", "adoption_verdict", "contact_latencies_ms", "detector_variant",
           "onset_readings",
           "plot_contact_latencies", "plot_onset_readings", "summary_row"]

# The adoption rule (docs/models.md, "the onset's force from fz's per-revolution comb", copied in "the push's scale
# carried across a release"): "Adopted for new files iff: the false collaborative near a push is lower on at least
# two of the three `varied` sets and not higher in their sum; the contact p95 is not worse by more than 1 ms on any
# `varied` set and stays <= 20 ms on the weaker and the stronger pushes; no set misses more joins; elsewhere stays
# <= 1/min on every set; per decision is not lower by more than 0.05 points on any set."
VARIED_SETS = 3                       #: the `varied` seeds the rule is stated on (3000 / 3100 / 3200)
NEAR_LOWER_MIN_SETS = 2               #: near a push lower on at least this many of them (and not higher in their sum)
VARIED_P95_WORSE_MAX_MS = 1.0         #: the contact p95 on a `varied` set not worse than the base's by more (ms)
SHIFT_P95_MAX_MS = 20.0               #: the contact p95 on the weaker / stronger pushes at most this (ms)
ELSEWHERE_MAX_PER_MIN = 1.0           #: the false collaborative away from a push at most this on every set (/min)
PER_DECISION_DROP_MAX_POINTS = 0.05   #: per decision not lower than the base's by more (percentage points)


def onset_readings(config, recording) -> dict:
    """Per labelled onset of ``recording`` (simulated with ``truth``): the true force, the comb's reading and the map's
    estimate (N), and one push's trace for the figure (fz's shift, the comb's reading, the true force, 60 ms either
    side of the first onset the comb reads after 2 s)."""
    from phri.experiments.contact_decomposition import diagnose
    from phri.models.contact_detector import DETECTOR_CHANNELS
    from phri.models.contact_calibration import comb_readings

    x = recording.select(list(DETECTOR_CHANNELS)).samples
    labels, names = np.asarray(recording.labels), list(recording.label_names)
    gate = np.isin(labels, [names.index("idle"), names.index("cutting_in")])
    force = np.abs(recording.select(["f_human_n"]).samples[:, 0])
    comb = comb_readings(config, x, gate)
    est = np.sqrt(diagnose(config, x, gate)["force_n2"])
    touch = labels == names.index("collaborative")
    on = np.flatnonzero(np.diff(np.r_[0, touch.astype(np.int8)]) == 1)
    out = {"force_n": force[on].tolist(), "comb_n": np.abs(comb[on]).tolist(), "map_n": est[on].tolist()}
    w = int(0.06 * recording.sample_rate_hz)
    for a in on:
        if a > 2 * recording.sample_rate_hz and np.isfinite(comb[a]) and a + w < labels.size:
            seg = slice(a - w, a + w)
            out["trace"] = {"fz_shift_n": (x[seg, 0] - x[a - 3 * w:a - w, 0].mean()).tolist(),
                            "comb_n": comb[seg].tolist(), "force_n": force[seg].tolist(),
                            "rate_hz": float(recording.sample_rate_hz)}
            break
    return out


def plot_onset_readings(rows: dict, path, share: float) -> object:
    """A PNG: one push's ``fz`` and the comb's reading against its true share of ``fz`` (left), and per set the
    readings at the labels' onsets per newton of true force, the map's against the comb's (right; the comb's over
    ``share``, the calibrated median)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.experiments.contact_edges import _save

    fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 3.8))
    tr = next((r["trace"] for r in rows.values() if "trace" in r), None)
    if tr is not None:
        t = (np.arange(len(tr["comb_n"])) - len(tr["comb_n"]) // 2) / tr["rate_hz"] * 1e3
        a0.plot(t, tr["fz_shift_n"], color="#bbbbbb", lw=0.7, label="fz less its mean before (N)")
        a0.plot(t, tr["comb_n"], color="#1f78b4", lw=1.4, label="the comb's reading (N)")
        a0.plot(t, share * np.asarray(tr["force_n"]), "k--", lw=1, label=f"{share:.2f} x the true |F_h|")
        a0.axvline(0, color="k", ls=":", lw=0.8)
        a0.set_xlabel("ms from the labels' 1 N onset")
        a0.legend(fontsize=7, frameon=False)
    names = list(rows)
    pos = np.arange(len(names))
    for off, key, col, lab in ((-0.18, "map_n", "#e31a1c", "force map"), (0.18, "comb_n", "#1f78b4", "fz comb")):
        data = []
        for n in names:
            f, v = np.asarray(rows[n]["force_n"]), np.asarray(rows[n][key], dtype=float)
            v = v / (share if key == "comb_n" else 1.0) / f
            data.append(v[np.isfinite(v)])
        b = a1.boxplot(data, positions=pos + off, widths=0.3, whis=(10, 90), showfliers=False, patch_artist=True)
        for p in b["boxes"]:
            p.set_facecolor(col)
            p.set_alpha(0.5)
        a1.plot([], [], color=col, lw=6, alpha=0.5, label=lab)
    a1.axhline(1.0, color="k", ls=":", lw=0.8)
    a1.set_xticks(pos, names, fontsize=7, rotation=15)
    a1.set_ylabel("reading at the 1 N onset per true N (p10-p90)")
    a1.legend(fontsize=7, frameon=False)
    for ax in (a0, a1):
        ax.grid(alpha=0.3)
    return _save(fig, path, True)


def contact_latencies_ms(results: dict) -> np.ndarray:
    """Every join into ``collaborative``'s latency (ms) in an ``evaluate-online`` ``results.json``, sorted."""
    rt = results["reaction_time"]
    t = [v["times_ms"] for k, v in rt.items() if k.endswith("->collaborative")]
    return np.sort(np.concatenate(t)) if t else np.zeros(0)


def plot_contact_latencies(runs: dict, path) -> object:
    """A PNG: per run (name -> ``results.json`` dict) its pushes' contact latencies sorted, against the 10 and 20 ms
    targets (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.experiments.contact_edges import _save

    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    for name, res in runs.items():
        t = contact_latencies_ms(res)
        ax.plot(np.arange(1, t.size + 1), t, marker="o", ms=3, lw=1,
                label=f"{name} (p95 {np.percentile(t, 95):.1f} ms)" if t.size else name)
    for y in (10.0, 20.0):
        ax.axhline(y, color="k", ls=":", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("push, by its latency")
    ax.set_ylabel("contact latency (ms)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, frameon=False)
    return _save(fig, path, True)


def adoption_verdict(sets: dict) -> dict:
    """The adoption rule (the constants above) on ``sets``: name -> (base, new) ``evaluate-online --json`` summaries,
    a name beginning ``varied`` a ``varied`` set (there must be :data:`VARIED_SETS` of them), any other a shift set
    (the weaker / stronger pushes). Returns ``adopted`` (bool), ``reasons`` (each failed clause, naming the set and the
    two figures), ``near_lower`` (the `varied` sets near a push is lower on) and ``near_sum`` (base, new; /min)."""
    varied = [k for k in sets if k.startswith("varied")]
    if len(varied) != VARIED_SETS:
        raise ValueError(f"sets: {len(varied)} named varied* ({varied}); expected {VARIED_SETS}")
    why, lower, near = [], 0, [0.0, 0.0]
    for name, (a, b) in sets.items():
        if name in varied:
            near[0] += a["false_collaborative_per_min_near"]
            near[1] += b["false_collaborative_per_min_near"]
            lower += b["false_collaborative_per_min_near"] < a["false_collaborative_per_min_near"]
            if b["human_reaction_ms_p95"] > a["human_reaction_ms_p95"] + VARIED_P95_WORSE_MAX_MS:
                why.append(f"{name}: p95 {a['human_reaction_ms_p95']:.2f} -> {b['human_reaction_ms_p95']:.2f} ms")
        elif b["human_reaction_ms_p95"] > SHIFT_P95_MAX_MS:
            why.append(f"{name}: p95 {b['human_reaction_ms_p95']:.2f} > {SHIFT_P95_MAX_MS:g} ms")
        if b["joins_missed"] > a["joins_missed"]:
            why.append(f"{name}: joins missed {a['joins_missed']} -> {b['joins_missed']}")
        if b["false_collaborative_per_min_elsewhere"] > ELSEWHERE_MAX_PER_MIN:
            why.append(f"{name}: elsewhere {b['false_collaborative_per_min_elsewhere']:.1f} /min")
        dp = (b["per_decision_accuracy"] - a["per_decision_accuracy"]) * 100
        if dp < -PER_DECISION_DROP_MAX_POINTS:
            why.append(f"{name}: per decision {dp:+.2f} points")
    if lower < NEAR_LOWER_MIN_SETS or near[1] > near[0]:
        why.append(f"near lower on {lower} of {VARIED_SETS}, sum {near[0]:.1f} -> {near[1]:.1f} /min")
    return {"adopted": not why, "reasons": why, "near_lower": lower, "near_sum": near}


def summary_row(d: dict, name: str) -> str:
    """An ``evaluate-online --json`` summary as a row of the doc's validation tables: per decision, >= 50 ms from a
    transition, contact p50 / p95 (ms), joins missed, false collaborative per min near / elsewhere, with the 95 %
    intervals where the summary has them."""
    def ci(key, fmt="%.1f", scale=1.0):
        v = d.get(key + "_ci95")
        return " [" + ", ".join(fmt % (x * scale) for x in v) + "]" if v else ""

    return (f"| {name} | {d['per_decision_accuracy'] * 100:.2f}{ci('per_decision_accuracy', scale=100.0)} % | "
            f"{d['accuracy_away_from_transitions'] * 100:.1f} % | {d['human_reaction_ms_p50']:.1f} / "
            f"{d['human_reaction_ms_p95']:.2f}{ci('human_reaction_ms_p95')} | "
            f"{d['joins_missed']}{ci('joins_missed', '%.0f')} of {d['joins']} | "
            f"{d['false_collaborative_per_min_near']:.1f}{ci('false_collaborative_per_min_near')} / "
            f"{d['false_collaborative_per_min_elsewhere']:.1f}{ci('false_collaborative_per_min_elsewhere')} |")


def _rule(specs: list[str]) -> dict:
    """``rule NAME=BASE.json,NEW.json ...``: the rows and the verdict, printed."""
    sets = {}
    for spec in specs:
        name, _, paths = spec.partition("=")
        pair = paths.split(",")
        if len(pair) != 2:
            raise SystemExit(f"rule: {spec!r}; expected NAME=BASE.json,NEW.json")
        loaded = []
        for path in pair:
            with open(path, encoding="utf-8") as fh:
                loaded.append(json.load(fh))
        sets[name] = tuple(loaded)
        print(summary_row(loaded[0], f"base {name}"))
        print(summary_row(loaded[1], f"new {name}"))
    v = adoption_verdict(sets)
    print(f"near lower on {v['near_lower']} of {VARIED_SETS} varied sets, sum {v['near_sum'][0]:.1f} -> "
          f"{v['near_sum'][1]:.1f}")
    print("ADOPTED" if v["adopted"] else "NOT ADOPTED", v["reasons"])
    return v


def detector_variant(model_path, out_path, settings: dict) -> dict:
    """Write ``model_path`` to ``out_path`` (refused if it exists) with its contact detector's ``settings`` replaced
    (``ContactDetectorConfig`` field names; each value checked there, by name); returns the new settings."""
    from phri.models import load_state_model
    from phri.models.contact_detector import ContactDetectorConfig

    model = load_state_model(model_path)
    spec = getattr(model, "contact_detector_", None)
    if not spec:
        from phri.errors import PhriInputError

        raise PhriInputError("model", str(model_path), "a context model file with a contact detector")
    config = ContactDetectorConfig.from_dict({**spec["config"], **settings})
    config.check()
    model.contact_detector_ = {**spec, "config": dataclasses.asdict(config)}
    model.save(out_path)
    return model.contact_detector_["config"]


def _setting(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep:
        raise SystemExit(f"variant: {text!r}; expected KEY=VALUE")
    if value.lower() in ("true", "false"):
        return key, value.lower() == "true"
    try:
        return key, float(value)
    except ValueError:
        raise SystemExit(f"variant: {text!r}; expected a number, true or false") from None


def main(argv: list[str] | None = None) -> dict:
    """The module docstring's five commands."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["rule"] and len(argv) >= 2:
        return _rule(argv[1:])
    if argv[:1] == ["variant"] and len(argv) >= 4:
        settings = dict(_setting(a) for a in argv[3:])
        config = detector_variant(argv[1], argv[2], settings)
        print(json.dumps({k: config[k] for k in settings}))
        return config
    if argv[:1] == ["latencies"] and len(argv) >= 3:
        from phri.experiments.contact_decomposition import named_jsons

        runs = named_jsons(argv[2:])
        plot_contact_latencies(runs, argv[1])
        return runs
    if argv[:1] == ["figure"] and len(argv) == 3:
        with open(argv[2], encoding="utf-8") as fh:
            run = json.load(fh)
        plot_onset_readings(run["sets"], argv[1], run["comb_share"])
        return run
    from phri.cli.grinding import load_grinding_config
    from phri.grinding.simulate import simulate
    from phri.models import load_state_model
    from phri.models.contact_detector import ContactDetector

    model_path, out_path, specs = argv[0], argv[1], argv[2:] or ["3000"]
    cfg = ContactDetector.from_dict(load_state_model(model_path).contact_detector_["config"]).config
    sets = {}
    for spec in specs:
        seed, _, scenario = spec.partition(":")
        rec = simulate(load_grinding_config(scenario or "varied"), n_episodes=20, seed=int(seed), truth=True)
        sets[f"{(scenario or 'varied').rsplit('/', 1)[-1].removesuffix('.toml')} {seed}"] = onset_readings(cfg, rec)
    for name, r in sets.items():
        f = np.asarray(r["force_n"])
        for key in ("map_n", "comb_n"):
            v = np.asarray(r[key], dtype=float) / f
            p = np.nanpercentile(v, [10, 50, 90])
            r[f"{key}_per_n_p10_p50_p90"] = p.round(3).tolist()
            r[f"{key}_spread"] = round(float((p[2] - p[0]) / p[1]), 3)
        print(name, len(f), "map", r["map_n_per_n_p10_p50_p90"], r["map_n_spread"], "comb", r["comb_n_per_n_p10_p50_p90"],
              r["comb_n_spread"])
    run = {"model": model_path, "comb_share": cfg.comb_share, "sets": sets}
    with open(out_path, "w", encoding="utf-8") as fh:
        json.dump(run, fh)
    return run


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
