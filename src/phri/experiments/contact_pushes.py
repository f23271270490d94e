"""Each labelled push's start and end against the detector's contact run, on a captured stream (docs/models.md, "the
near-push false contact by route").

On a stream captured by :mod:`phri.experiments.contact_decomposition` (``--cache X.npz``: the rows the online
classifier pushed into its detector, the gate, the labels, the person's true force) replayed through a model's
detector with its diagnosis (:func:`~phri.experiments.contact_decomposition.diagnose`), per labelled push:

* **starts** (:func:`push_starts`): how long before the labels' onset (``|F_h|`` reaching 1 N) the contact was
  entered (0 where it was entered at or after it), and how long the push took to rise from the labels' offset force
  (0.5 N) to the onset;
* **ends** (:func:`push_ends`): for a contact held at the labels' end (``|F_h|`` just under 0.5 N), how long after it
  the detector released, and what its release read there (N), the raw map's estimate and the slow band's scale;
* **scales** (:func:`end_scales`): for those held pushes the comb entered, three readings at the labels' end: the
  release's (the slow band's scale), the map over the comb's scale at the entry, and the raw map (N).

The streams' pushes are pooled; the summary prints what the doc quotes::

    python -m phri.experiments.contact_pushes MODEL CACHE.npz [CACHE.npz ...] [--json OUT.json]
"""

from __future__ import annotations

import json
import sys

import numpy as np

__all__ = ["end_scales", "push_ends", "push_starts", "summarize"]


def push_starts(contact, touch, force_n, rate_hz: float, offset_n: float = 0.5) -> dict:
    """Per labelled push (the runs of ``touch``): ``early_ms``, how long before its first labelled sample the contact
    run live there was entered (0 if none was), and ``rise_ms``, the time from the last sample under ``offset_n``
    (N of ``|force_n|``) before it to that sample (NaN where there is none)."""
    from phri.experiments.contact_decomposition import _runs

    force = np.abs(np.asarray(force_n, dtype=np.float64))
    ps, _ = _runs(touch)
    rs, re = _runs(contact)
    early, rise = [], []
    for a in ps:
        j = np.flatnonzero((rs <= a) & (re > a))
        early.append(float(a - rs[j[0]]) / rate_hz * 1e3 if j.size else 0.0)
        k = np.flatnonzero(force[:a][::-1] < offset_n)
        rise.append(float(k[0]) / rate_hz * 1e3 if k.size else np.nan)
    return {"early_ms": early, "rise_ms": rise}


def _held(diag: dict, touch):
    """Per labelled push ``(a, b)`` the contact run holding at its end ``b`` (its start and exclusive end), or None."""
    from phri.experiments.contact_decomposition import _runs

    ps, pe = _runs(touch)
    rs, re = _runs(diag["contact"])
    for a, b in zip(ps, pe):
        j = np.flatnonzero((rs < b) & (re >= b))
        yield a, b, ((int(rs[j[0]]), int(re[j[0]])) if j.size else None)


def push_ends(diag: dict, touch, force_n, rate_hz: float, fz_share: float) -> list[dict]:
    """Per labelled push, ``held`` (a contact run holds at the labels' end) and, where held, ``after_ms`` (its release
    after the labels' end), at the labels' end (the first sample after them) the release's reading ``read_at_end_n``
    and the raw map's ``map_at_end_n`` (N), and ``scale`` (``fz_share`` over the push's measured ratio: the slow band's
    scale the release reads in; None where not measured), with the push's ``peak_n``."""
    force = np.abs(np.asarray(force_n, dtype=np.float64))
    n = force.size
    rows = []
    for a, b, run in _held(diag, touch):
        if run is None:
            rows.append({"held": False, "peak_n": float(force[a:b].max())})
            continue
        k = min(b, n - 1)
        ratio = float(diag["ratio"][k])
        rows.append({"held": True, "after_ms": float(run[1] - b) / rate_hz * 1e3,
                     "read_at_end_n": float(np.sqrt(diag["release_force_n2"][k])),
                     "map_at_end_n": float(np.sqrt(diag["force_n2"][k])),
                     "scale": fz_share / ratio if np.isfinite(ratio) else None, "peak_n": float(force[a:b].max())})
    return rows


def end_scales(diag: dict, touch, comb_share: float) -> dict:
    """For each push held at the labels' end whose run the comb's gate entered (route 1), three readings there (N):
    ``release`` (the release's, in the slow band's scale), ``map_over_comb_scale`` (the map over the push's scale from
    the entry, the map's newtons per comb newton there) and ``map_raw``."""
    n = len(diag["contact"])
    out = {"release": [], "map_over_comb_scale": [], "map_raw": []}
    for _, b, run in _held(diag, touch):
        if run is None or int(round(float(diag["route"][run[0]]))) != 1:
            continue
        e0, k = run[0], min(b, n - 1)
        s = np.sqrt(diag["force_n2"][e0]) / (abs(diag["comb_n"][e0]) / comb_share)
        out["release"].append(float(np.sqrt(diag["release_force_n2"][k])))
        out["map_over_comb_scale"].append(float(np.sqrt(diag["force_n2"][k]) / s))
        out["map_raw"].append(float(np.sqrt(diag["force_n2"][k])))
    return out


def summarize(starts: dict, ends: list[dict], scales: dict, release_ms: float, offset_n: float = 0.5) -> dict:
    """The doc's figures from the pooled per-push lists: the early entries (count, p50 / p90 / max, sum, ms) and the
    rise (p10 / 50 / 90, ms); the held ends (count, p50 / p90 / max, sum, ms), split into the first ``release_ms``
    (the release's own count) and beyond, with the pushes held beyond it, their release reading at the end (p50, N)
    and how many of them the slow band's scale puts above 1; and per scale the readings' p10 / 50 / 90 (N) and
    median ``|ln(v / offset_n)|``."""
    e, r = np.asarray(starts["early_ms"], float), np.asarray(starts["rise_ms"], float)
    pos = e[e > 0]
    out = {"pushes": int(e.size), "entered_early": int(pos.size),
           "early_ms_p50_p90": np.percentile(pos, [50, 90]).round(2).tolist() if pos.size else None,
           "early_ms_max": round(float(e.max()), 2) if e.size else None, "early_ms_sum": round(float(e.sum()), 1),
           "rise_ms_p10_p50_p90": np.nanpercentile(r, [10, 50, 90]).round(1).tolist() if np.isfinite(r).any() else None}
    held = [q for q in ends if q["held"]]
    after = np.array([q["after_ms"] for q in held], float)
    beyond = [q for q in held if q["after_ms"] > release_ms]
    out.update({"held": len(held),
                "after_ms_p50_p90": np.percentile(after, [50, 90]).round(1).tolist() if after.size else None,
                "after_ms_max": round(float(after.max()), 2) if after.size else None,
                "after_ms_sum": round(float(after.sum()), 1),
                "after_ms_within_release": round(float(np.minimum(after, release_ms).sum()), 1),
                "after_ms_beyond_release": round(float(np.maximum(after - release_ms, 0.0).sum()), 1),
                "held_beyond_release": len(beyond),
                "beyond_read_at_end_n_p50": round(float(np.median([q["read_at_end_n"] for q in beyond])), 3)
                if beyond else None,
                "beyond_scale_above_1": sum(q["scale"] is not None and q["scale"] > 1.0 for q in beyond)})
    for name, v in scales.items():
        v = np.asarray(v, float)
        out[f"{name}_n"] = int(v.size)
        if v.size:
            out[f"{name}_p10_p50_p90"] = np.percentile(v, [10, 50, 90]).round(2).tolist()
            out[f"{name}_median_abs_log"] = round(float(np.median(np.abs(np.log(v / offset_n)))), 3)
    return out


def main(argv: list[str] | None = None) -> dict:
    """``python -m phri.experiments.contact_pushes MODEL CACHE.npz ... [--json OUT.json]``: the summary printed."""
    import argparse

    from phri.experiments.contact_decomposition import diagnose, load_cache
    from phri.models import load_state_model
    from phri.models.contact_detector import ContactDetector

    ap = argparse.ArgumentParser(prog="python -m phri.experiments.contact_pushes", description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("caches", nargs="+", help="streams captured by contact_decomposition --cache")
    ap.add_argument("--offset-n", type=float, default=0.5, help="the labels' offset force (N; the scenario's "
                    "human_contact_offset_n)")
    ap.add_argument("--json", default=None, help="write the summary and the per-push rows here too")
    args = ap.parse_args(argv)
    cfg = ContactDetector.from_dict(load_state_model(args.model).contact_detector_["config"]).config
    starts, ends, scales = {"early_ms": [], "rise_ms": []}, [], {}
    for path in args.caches:
        z = load_cache(path)
        touch = z["labels"] == z["names"].index("collaborative")
        diag = diagnose(cfg, z["x"], z["gate"])
        for key, v in push_starts(diag["contact"], touch, z["force"], z["rate"], args.offset_n).items():
            starts[key] += v
        ends += push_ends(diag, touch, z["force"], z["rate"], cfg.fz_share)
        for key, v in end_scales(diag, touch, cfg.comb_share).items():
            scales.setdefault(key, []).extend(v)
    out = summarize(starts, ends, scales, cfg.release_ms, args.offset_n)
    print(json.dumps(out))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"summary": out, "starts": starts, "ends": ends, "scales": scales}, fh)
    return out


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
