"""Where a context model's release/stable errors are: in time, against the true removal excess, after a push.

Streams simulated passes through :class:`~phri.online.OnlineClassifier` (as ``evaluate-online``), re-simulates
each pass for its truth (the label rule's one-revolution removal excess ``F/F* - 1``, the pass's ``F*`` and decay
time ``tau``) and prints, for the decisions on samples labelled release or stable, the error rate by the time
since the true spell began, by the label before the spell (a push: collaborative), by the true excess, the
passes that hold most errors and how long the error spells last. ``--figure`` draws one error spell: the pass
with the median error count, around its release -> stable change. Use validation seeds (3000-3999), never the
test seed.

    python benchmarks/context_release_stable.py -m MODEL --seed 3000 -n 20 [--config NAME] [--figure PNG]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

RELEASE, STABLE, COLLABORATIVE = 2, 3, 4
SINCE_BINS_S = (0.0, 0.05, 0.2, 0.5, 1.0, 2.0, 4.0, np.inf)
EXCESS_BINS = (-1.0, 0.0, 0.05, 0.08, 0.10, 0.12, 0.15, 0.2, 0.3, 10.0)


def truth(config, seed: int, n: int) -> tuple[np.ndarray, list[dict]]:
    """Per sample the label rule's removal excess; per pass its parameters (F*, tau, ...)."""
    from phri.grinding.labels import _samples_per
    from phri.grinding.simulate import _taring_rng, recording_bias, simulate_episode

    bias = recording_bias(config, _taring_rng(seed))
    excess, params = [], []
    for child in np.random.SeedSequence(seed).spawn(n):
        ep = simulate_episode(config, np.random.default_rng(child), bias=bias)
        p = ep.plan.params
        w = max(_samples_per(config.label_window_revolutions, p.wheel_speed_rpm, config.sample_rate_hz), 1)
        cs = np.concatenate([[0.0], np.cumsum(ep.state[6])])
        k = np.arange(ep.n_samples)
        lo = np.maximum(0, k + 1 - w)
        excess.append((cs[k + 1] - cs[lo]) / ((k + 1 - lo) * p.feed_rate_m_per_s) - 1.0)
        params.append({"fstar_n": p.steady_force_n, "tau_s": p.release_time_constant_s,
                       "feed_mm_s": 1e3 * p.feed_rate_m_per_s, "wheel_rpm": p.wheel_speed_rpm})
    return np.concatenate(excess), params


def _rate(err: np.ndarray, sel: np.ndarray, n_err: int) -> dict:
    return {"n": int(sel.sum()), "error_pct": round(100 * float(err[sel].mean()), 1) if sel.any() else None,
            "share_of_errors_pct": round(100 * float(err[sel].sum()) / max(n_err, 1), 1)}


def where(trace, labels: np.ndarray, rate_hz: float, excess: np.ndarray | None, episode: np.ndarray | None,
          params: list[dict] | None) -> dict:
    """The tables of the module docstring from a :class:`~phri.online.evaluate.DecisionTrace`."""
    idx, true, lab = trace.index, trace.true_label, trace.label
    change = np.flatnonzero(np.diff(labels) != 0) + 1
    last = np.searchsorted(change, idx, side="right") - 1
    since = np.where(last >= 0, (idx - change[np.maximum(last, 0)]) / rate_hz, np.inf)
    before = np.where(last >= 0, labels[change[np.maximum(last, 0)] - 1], -9)
    rs = np.isin(true, [RELEASE, STABLE])
    err = rs & (lab != true) & (lab >= 0)
    n_err = int(err.sum())
    out: dict = {"release_stable_decisions": int(rs.sum()), "errors": n_err,
                 "stable_as_release": int(np.sum(err & (true == STABLE) & (lab == RELEASE))),
                 "release_as_stable": int(np.sum(err & (true == RELEASE) & (lab == STABLE)))}
    for t, name in ((RELEASE, "release"), (STABLE, "stable")):
        m = rs & (true == t)
        out[f"{name}_by_time_since_spell_began"] = {
            f"[{a:g}, {b:g}) s": _rate(err, m & (since >= a) & (since < b), n_err)
            for a, b in zip(SINCE_BINS_S[:-1], SINCE_BINS_S[1:])}
        out[f"{name}_by_label_before"] = {str(int(p)): _rate(err, m & (before == p), n_err) for p in np.unique(before[m])}
    if excess is not None:
        ex = excess[idx]
        out["by_true_excess"] = {f"[{a:g}, {b:g})": _rate(err, rs & (ex >= a) & (ex < b), n_err)
                                 for a, b in zip(EXCESS_BINS[:-1], EXCESS_BINS[1:])}
        ep = episode[idx]
        per = np.bincount(ep[err], minlength=len(params))
        worst = np.argsort(per)[::-1][:5]
        out["worst_passes"] = [{"pass": int(k), "errors": int(per[k]), **params[k]} for k in worst]
    e = np.r_[0, err.astype(np.int8), 0]
    lens_ms = (np.flatnonzero(np.diff(e) == -1) - np.flatnonzero(np.diff(e) == 1)) * 1e3 * trace.hop_s
    out["error_spell_ms"] = {"n": int(lens_ms.size), "p50": float(np.median(lens_ms)) if lens_ms.size else None,
                             "p90": float(np.percentile(lens_ms, 90)) if lens_ms.size else None,
                             "max": float(lens_ms.max()) if lens_ms.size else None}
    return out


def figure(path: str, rec, trace, excess: np.ndarray, params: list[dict]) -> None:
    """One error spell: the pass with the median error count, around its first release -> stable change."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rs = np.isin(trace.true_label, [RELEASE, STABLE])
    err = rs & (trace.label != trace.true_label) & (trace.label >= 0)
    ep_of = rec.episode[trace.index]
    per = np.bincount(ep_of[err], minlength=len(params))
    k = int(np.argsort(per)[len(per) // 2])
    sl = rec.episode_slices()[k][1]
    lab = rec.labels[sl]
    ch = np.flatnonzero((lab[:-1] == RELEASE) & (lab[1:] == STABLE))
    at = sl.start + (int(ch[0]) + 1 if ch.size else lab.size // 2)
    rate = rec.sample_rate_hz
    lo, hi = max(sl.start, at - int(1.5 * rate)), min(sl.stop, at + int(1.5 * rate))
    d = (trace.index >= lo) & (trace.index < hi)
    t = (trace.index[d] - at) / rate
    fz = rec.select(["fz_n"]).samples[:, 0]
    w = max(1, int(round(60.0 / params[k]["wheel_rpm"] * rate)))          # one revolution's mean
    fz_rev = np.convolve(fz, np.ones(w) / w)[:fz.size]
    fig, ax = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    ax[0].plot((np.arange(lo, hi) - at) / rate, fz[lo:hi], lw=0.3, color="0.7", label="fz (sensor)")
    ax[0].plot((np.arange(lo, hi) - at) / rate, fz_rev[lo:hi], lw=1.2, label="fz, one-revolution mean")
    ax[0].set_ylabel("fz, N")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].plot(t, excess[trace.index[d]], color="k", label="true removal excess F/F* - 1")
    for y, s, va in ((0.12, "enter 0.12", "bottom"), (0.10, "exit 0.10", "top")):
        ax[1].axhline(y, ls="--", lw=0.8, color="tab:red")
        ax[1].text(t[0], y, s, fontsize=7, va=va, color="tab:red")
    ax[1].set_ylim(-0.05, 0.4)
    ax[1].set_ylabel("excess")
    ax[1].legend(loc="upper right", fontsize=8)
    p = trace.probabilities[d]
    ax[2].plot(t, p[:, RELEASE], lw=0.8, label="P(release)")
    ax[2].plot(t, (trace.true_label[d] == RELEASE).astype(float) * 1.05, "k", lw=1.5, label="true: release")
    wrong = err[d]
    ax[2].plot(t[wrong], np.full(wrong.sum(), -0.08), "|", color="tab:red", ms=6, label="wrong decision")
    ax[2].set_ylabel("release")
    ax[2].set_xlabel("s from the true release -> stable change")
    ax[2].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"A typical release/stable error spell (validation pass {k}: F* {params[k]['fstar_n']:.1f} N, "
                 f"tau {params[k]['tau_s']:.2f} s)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    from phri.cli.grinding import load_grinding_config
    from phri.grinding.simulate import simulate
    from phri.online import OnlineClassifier
    from phri.online.evaluate import evaluate_online

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-m", "--model", required=True)
    ap.add_argument("--config", default=None, help="scenario name or TOML (default varied)")
    ap.add_argument("--seed", type=int, default=3000, help="validation seeds: 3000-3999")
    ap.add_argument("-n", "--episodes", type=int, default=20)
    ap.add_argument("--figure", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    config = load_grinding_config(args.config)
    rec = simulate(config, n_episodes=args.episodes, seed=args.seed)
    summary, trace = evaluate_online(OnlineClassifier(args.model), rec, resample=True, n_resamples=0, failures=())
    same_grid = rec.sample_rate_hz == config.sample_rate_hz
    excess, params = truth(config, args.seed, args.episodes) if same_grid else (None, None)
    out = {"per_decision_accuracy": summary["per_decision_accuracy"],
           "accuracy_away_from_transitions": summary["accuracy_away_from_transitions"],
           "release_stable_accuracy": summary["release_stable_accuracy"],
           **where(trace, rec.labels, rec.sample_rate_hz, excess, rec.episode if same_grid else None, params)}
    print(json.dumps(out, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    if args.figure and same_grid:
        figure(args.figure, rec, trace, excess, params)
    return out


if __name__ == "__main__":
    main()
