"""A push learnt as robot-only grinding before the detector's CUSUM fires (masking), traced from the signal.

While the CUSUM has not fired, the detector learns its robot-only statistics (the residual's mean ``m``, its
covariance ``C``) from every sample it does not call contact, so a slowly rising push is partly learnt as grinding:
``m`` follows the push's residual, the statistic ``d2`` it is measured against shrinks, and the CUSUM ``S`` sums
less than the push (:mod:`phri.models.contact_hold`). :func:`trace_push` replays one labelled push of a captured
stream (the rows the online classifier pushed into its detector and its gate) through the detector, recording ``m``,
``trace(C)``, ``d2`` and ``S`` once per decision (1 ms), with and without a detector setting;
:func:`plot_masking` draws the two.

Run as a module on a cached captured stream (``python -m phri.experiments.contact_decomposition ... --cache X.npz``)::

    python -m phri.experiments.contact_masking MODEL X.npz OUT.png [--push K] [--learn-hold 0.02] [--learn-hold-s 0.4]
"""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np

__all__ = ["plot_masking", "trace_push"]


def trace_push(config, x: np.ndarray, fast: np.ndarray, start: int, stop: int, *, block: int = 7) -> dict:
    """The detector of ``config`` over ``x[:stop]`` (n, 6) with the gate ``fast`` from a fresh state, recorded every
    ``block`` samples from ``start``: the index, ``m`` (5), ``trace(C)``, and the block's last ``d2``, ``S``, contact.

    Examples
    --------
    >>> from phri.models.contact_detector import ContactDetectorConfig
    >>> x = np.random.default_rng(0).normal(0, 1e-3, (700, 6)); x[:, 0] += 20
    >>> r = trace_push(ContactDetectorConfig(), x, np.zeros(700, bool), 350, 700)
    >>> r["m"].shape, bool(r["contact"].any())
    ((50, 5), False)
    """
    from phri.models.contact_detector import ContactDetector

    det = ContactDetector(config)
    det.reset()
    x = np.ascontiguousarray(x[:stop], dtype=np.float64)
    f = np.ascontiguousarray(fast[:stop], dtype=np.bool_)
    out_c, out_d, sq = np.zeros(stop, np.bool_), np.zeros(stop), np.zeros((stop, 11))
    det._step(x[:start], f[:start], out_c[:start], out_d[:start], sq[:start])
    rows = {"index": [], "m": [], "trace_c": [], "d2": [], "S": [], "contact": []}
    s = det._s
    for a in range(start, stop, block):
        b = min(a + block, stop)
        det._step(x[a:b], f[a:b], out_c[a:b], out_d[a:b], sq[a:b])
        rows["index"].append(b - 1)
        rows["m"].append(s["m"].copy())
        rows["trace_c"].append(float(np.trace(s["C"])))
        rows["d2"].append(float(out_d[b - 1]))
        rows["S"].append(float(sq[b - 1, 6]))
        rows["contact"].append(bool(out_c[b - 1]))
    return {k: np.asarray(v) for k, v in rows.items()}


def plot_masking(traces: dict, force_n: np.ndarray, sample_rate_hz: float, onset: int, path, *, threshold: float):
    """A PNG: the person's force, ``|m|``, ``d2`` and ``S`` against time from the labels' onset, one line per trace
    (``traces``: name -> :func:`trace_push`'s dict)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.experiments.contact_edges import _save

    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    first = next(iter(traces.values()))
    t_ms = (first["index"] - onset) * 1e3 / sample_rate_hz
    axes[0].plot(t_ms, np.abs(force_n[first["index"]]), "k", lw=1)
    axes[0].axhline(1.0, color="k", ls=":", lw=0.8)
    axes[0].set_ylabel("person |F_h| (N)")
    for (name, r), col in zip(traces.items(), ("#e31a1c", "#1f78b4", "#33a02c")):
        t = (r["index"] - onset) * 1e3 / sample_rate_hz
        axes[1].plot(t, np.linalg.norm(r["m"] * [1, 1, 10, 10, 10], axis=1), color=col, label=name)
        axes[2].semilogy(t, np.maximum(r["d2"], 1e-1), color=col, lw=0.8, label=name)
        axes[3].plot(t, r["S"], color=col, label=name)
        on = np.flatnonzero(r["contact"])
        if on.size:
            for ax in axes[1:]:
                ax.axvline(t[on[0]], color=col, ls="--", lw=0.8)
    axes[1].set_ylabel("|m| (N; torques x10 per m)")
    axes[2].set_ylabel("d2")
    axes[3].axhline(threshold, color="k", ls=":", lw=0.8, label="threshold")
    axes[3].set_ylabel("CUSUM S")
    axes[3].set_xlabel("ms from the labels' onset (1 N)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, frameon=False)
    axes[3].legend(fontsize=7, frameon=False)
    return _save(fig, path, True)


def main(argv: list[str] | None = None) -> dict:
    """The module docstring's command: one push (``--push``, default the first never joined, else the latest onset)
    traced with the model's detector and with ``learn_hold`` set; prints a JSON line of the two onsets."""
    import argparse

    from phri.experiments.contact_decomposition import decompose, diagnose
    from phri.models import load_state_model
    from phri.models.contact_detector import ContactDetector

    ap = argparse.ArgumentParser(prog="python -m phri.experiments.contact_masking", description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("cache")
    ap.add_argument("out")
    ap.add_argument("--push", type=int, default=None)
    ap.add_argument("--learn-hold", type=float, default=0.02)
    ap.add_argument("--learn-hold-s", type=float, default=0.4)
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    model = load_state_model(args.model)
    base = ContactDetector.from_dict(model.contact_detector_["config"]).config
    held = dataclasses.replace(base, learn_hold=args.learn_hold, learn_hold_s=args.learn_hold_s)
    with np.load(args.cache, allow_pickle=False) as z:
        x, gate, labels, force = z["x"], z["gate"], z["labels"], z["force"]
        names, rate = [str(s) for s in z["names"]], float(z["rate"])
    r = decompose(diagnose(base, x, gate), labels, names, force, rate, onset_force_n=base.onset_force_n)
    touch = np.r_[False, labels == names.index("collaborative"), False]
    edges = np.flatnonzero(touch[1:] != touch[:-1])
    starts, ends = edges[0::2], edges[1::2]
    k = args.push
    if k is None:
        missed = [i for i, p in enumerate(r["pushes"]) if p["onset_ms"] is None]
        k = missed[0] if missed else int(np.argmax([p["onset_ms"] for p in r["pushes"]]))
    a, b = int(starts[k]), int(ends[k])
    lo, hi = max(a - int(0.5 * rate), 1), min(b + int(0.1 * rate), labels.size)
    traces = {"v11 (learning on)": trace_push(base, x, gate, lo, hi),
              f"learn_hold {args.learn_hold:g}, {args.learn_hold_s:g} s": trace_push(held, x, gate, lo, hi)}
    plot_masking(traces, force, rate, a, args.out, threshold=base.threshold)
    res = {"push": k, "duration_ms": round((b - a) * 1e3 / rate, 1), "peak_force_n": r["pushes"][k]["peak_force_n"]}
    for name, t in traces.items():
        on = np.flatnonzero(t["contact"] & (t["index"] >= a))
        res[name] = {"onset_ms": None if not on.size else round((t["index"][on[0]] - a) * 1e3 / rate, 2),
                     "S_max_before_onset": round(float(t["S"][t["index"] < (t["index"][on[0]] if on.size else hi)].max()), 1)}
    print(json.dumps(res))
    return res


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
