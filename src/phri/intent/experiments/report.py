"""Results of the intention experiment: ``results.json``, a markdown table beside the paper, PNG figures.

Paper values (Liu & Hao, Table 2 and section 5): mean |force| 24.1959 N under
adaptive impedance control, 3.9175 N with the RBF network (-83.8 %), about
70 ms of velocity lag removed.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np

from phri import __version__
from phri._atomic import atomic_path
from phri.config import config_to_dict
from phri.intent.config import IntentConfig

__all__ = ["PAPER", "headline", "summarise", "network_summary", "collect_summary", "train_summary", "markdown_table",
           "write_results", "plot_comparison", "collection_figure", "wmv_figure"]

PAPER = {"mean_force_admittance_n": 24.1959, "mean_force_rbf_n": 3.9175, "reduction_percent": 83.81,
         "lag_removed_s": 0.070}
TARGETS = {"reduction_percent": 85.0, "residual_lag_s": 0.010}


def headline(metrics: list, index: int = 1) -> dict:
    """Mean forces, reduction, lags and RMSE: adaptive impedance against ``metrics[index]``.

    The default is round 1, the paper's method; round 2 is reported beside it (not chosen by its score).
    """
    base, net = metrics[0], metrics[min(index, len(metrics) - 1)]
    red = 100.0 * (1.0 - net.mean_abs_force_n / base.mean_abs_force_n)
    return {"network": net.method, "mean_force_admittance_n": base.mean_abs_force_n,
            "mean_force_rbf_n": net.mean_abs_force_n, "reduction_percent": red, "lag_admittance_s": base.lag_s,
            "lag_rbf_s": net.lag_s, "lag_removed_s": base.lag_s - net.lag_s,
            "estimate_rmse_m_per_s": net.estimate_rmse_m_per_s,
            "meets_reduction_target": red >= TARGETS["reduction_percent"],
            "meets_lag_target": abs(net.lag_s) <= TARGETS["residual_lag_s"]}


def summarise(results: dict, config: IntentConfig, seed: int, timings_s: dict, extra: dict | None = None) -> dict:
    """The JSON-ready summary of :func:`phri.intent.experiments.experiment.run_experiment` (plus e.g. the 2-D results)."""
    nets = {k: v for k, v in results["networks"].items() if v is not None and not k.endswith("fallback")}
    return {
        "experiment": "phri.intent: Liu & Hao RBF intention estimation", "phri_version": __version__,
        "python": platform.python_version(), "seed": seed, "config": config_to_dict(config), "timings_s": timings_s,
        "paper": PAPER, "targets": TARGETS, "headline": headline(results["metrics"]),
        "headline_round2": headline(results["metrics"], 2) if len(results["metrics"]) > 2 else None,
        "headline_fallback": headline(results["metrics"], 3) if len(results["metrics"]) > 3 else None,
        "methods": [m.__dict__ for m in results["metrics"]], "test_motions": results["test_motions"],
        "matching": results["matching"], "fragile": results["fragile"],
        "distribution_shift": results.get("distribution_shift", {}),
        "networks": {k: network_summary(v) for k, v in nets.items()},
        "collection": [{"round": i + 1, "n_samples": r.n_samples, "mean_abs_force_n": float(np.mean(np.abs(r.channel("f_n"))))}
                       for i, r in enumerate(results["recordings"])],
        **(extra or {}),
    }


def network_summary(net) -> dict:
    """``n_centers``, ``sigma`` (standardised units), ``n_iter`` and the Wmv curve of a fitted RBF network."""
    return {"n_centers": int(net.n_centers_), "sigma": float(net.sigma_), "n_iter": int(net.n_iter_),
            "wmv": None if net.wmv_ is None else [float(w) for w in net.wmv_]}


def collect_summary(config: IntentConfig, seed: int, recording, matching: dict, *,
                    under_network: bool) -> tuple[dict, str]:
    """``results.json`` payload and ``results.md`` of one collection round (``phri intent collect``).

    ``matching`` is :func:`phri.intent.experiments.experiment.matching_report` of ``recording``; the paper's
    24.1959 N is quoted only for a round under adaptive impedance (``under_network`` false).
    """
    payload = {"command": "collect", "seed": seed, "config": config_to_dict(config), "n_samples": recording.n_samples,
               "sample_rate_hz": recording.sample_rate_hz, "method": recording.metadata["method"],
               "mean_abs_force_n": float(np.mean(np.abs(recording.channel("f_n")))), "matching": matching}
    md = ("# phri intent collect\n\n| quantity | value |\n|---|---|\n"
          f"| samples (50 Hz) | {recording.n_samples} |\n| method | {recording.metadata['method']} |\n"
          f"| mean \\|f\\| (N) | {payload['mean_abs_force_n']:.2f}"
          f"{'' if under_network else ' (paper, adaptive impedance: 24.1959)'} |\n"
          f"| delay estimated (ms) | {matching['delay_estimated_s'] * 1e3:.0f} |\n"
          f"| delay implied by 1/(M_d s + C_d) (ms) | {matching['delay_model_s'] * 1e3:.0f} |\n"
          f"| true lag behind intention (ms) | {matching['lag_robot_behind_intention_s'] * 1e3:.0f} |\n")
    return payload, md


def train_summary(config: IntentConfig, seed: int, network, matching: list[dict], fit_s: float) -> tuple[dict, str]:
    """``results.json`` payload and ``results.md`` of ``phri intent train``: K, sigma, iterations, fit time (s)."""
    payload = {"command": "train", "seed": seed, "config": config_to_dict(config), "fit_s": fit_s,
               **network_summary(network), "matching": matching}
    md = ("# phri intent train\n\n| quantity | value |\n|---|---|\n"
          f"| hidden nodes K (Wmv elbow) | {network.n_centers_} |\n| sigma (standardised) | {network.sigma_:.3f} |\n"
          f"| gradient-descent iterations | {network.n_iter_} |\n| fit time (s) | {fit_s:.2f} |\n")
    for i, r in enumerate(matching):
        md += (f"| round {i + 1} delay estimated / model (ms) | "
               f"{r['delay_estimated_s'] * 1e3:.0f} / {r['delay_model_s'] * 1e3:.0f} |\n")
    return payload, md


def _ood(m: dict) -> str:
    return "-" if m["method"] == "adaptive impedance" else f"{100 * m['out_of_distribution_fraction']:.1f}"


def _f(x: float, nd: int = 2) -> str:
    return f"{x:.{nd}f}"


def markdown_table(summary: dict, command: str = "") -> str:
    """Table 2 and the lags beside the paper, the matching delays, the fragile test, 2-D if present."""
    h, p = summary["headline"], summary["paper"]
    lines = ["# Intention estimation: simulation beside Liu & Hao", ""]
    if command:
        lines += [f"Reproduce: `{command}`", ""]
    lines += ["| quantity | paper | this simulation |", "|---|---|---|",
              f"| mean \\|f\\|, adaptive impedance (N) | {p['mean_force_admittance_n']} | {_f(h['mean_force_admittance_n'])} |",
              f"| mean \\|f\\|, RBF network (N) | {p['mean_force_rbf_n']} | {_f(h['mean_force_rbf_n'])} ({h['network']}) |",
              f"| force change (%) | -{p['reduction_percent']} | {-h['reduction_percent']:+.1f} (target <= -85) |",
              f"| velocity lag removed (ms) | ~{p['lag_removed_s'] * 1e3:.0f} | {h['lag_removed_s'] * 1e3:.0f} |",
              f"| residual lag, RBF (ms) | - | {h['lag_rbf_s'] * 1e3:.0f} (target <= 10) |",
              f"| estimate RMSE vs true intention (m/s) | unknown | {h['estimate_rmse_m_per_s']:.3f} |"]
    for key, label in (("headline_round2", "round 2 (collected under the network)"),
                       ("headline_fallback", "round 2 + fallback to adaptive impedance")):
        h2 = summary.get(key)
        if h2:
            lines += [f"| {label}: mean \\|f\\| (N), change, residual lag (ms) | - | "
                      f"{_f(h2['mean_force_rbf_n'])}, {-h2['reduction_percent']:+.1f} %, {h2['lag_rbf_s'] * 1e3:.0f} |"]
    lines += ["",
              "| method | mean \\|f\\| (N) | peak \\|f\\| (N) | lag (ms) | velocity RMSE (m/s) | estimate RMSE (m/s) | "
              "time outside training data (%) |", "|---|---|---|---|---|---|---|"]
    for m in summary["methods"]:
        lines.append(f"| {m['method']} | {_f(m['mean_abs_force_n'])} | {_f(m['peak_abs_force_n'], 1)} | "
                     f"{m['lag_s'] * 1e3:.0f} | {m['velocity_rmse_m_per_s']:.3f} | {m['estimate_rmse_m_per_s']:.3f} | "
                     f"{_ood(m)} |")
    lines += ["", "Data matching (per collection round): delay estimated from force->velocity cross-correlation, "
              "the phase delay of 1/(M_d s + C_d) at the dominant frequency, and the true lag of the robot behind "
              "the intention (simulation only).", "",
              "| round | estimated (ms) | model (ms) | dominant (Hz) | true lag (ms) |", "|---|---|---|---|---|"]
    for i, r in enumerate(summary["matching"]):
        lines.append(f"| {i + 1} | {r['delay_estimated_s'] * 1e3:.0f} | {r['delay_model_s'] * 1e3:.0f} | "
                     f"{r['dominant_frequency_hz']:.2f} | {r['lag_robot_behind_intention_s'] * 1e3:.0f} |")
    ds = summary.get("distribution_shift") or {}
    if ds:
        lines += ["", f"Distribution shift: mean \\|f\\| during collection is {ds['round1_mean_abs_force_n']:.1f} N under "
                  f"adaptive impedance and {ds['round2_mean_abs_force_n']:.1f} N under the round-1 network; "
                  f"{100 * ds['round2_inputs_outside_round1_data_fraction']:.1f} % of the round-2 inputs lie outside the "
                  f"round-1 data (largest Gaussian activation < 0.1)."]
    fr = summary["fragile"]
    lines += ["", f"Fragile item (break at {fr['break_force_n']} N, fast random operation):", "",
              "| method | peak \\|f\\| (N) | time over threshold (%) | broken |", "|---|---|---|---|"]
    for name, r in fr["methods"].items():
        lines.append(f"| {name} | {_f(r['peak_abs_force_n'], 1)} | {100 * r['fraction_of_time_over_threshold']:.1f} | "
                     f"{'yes' if r['broken'] else 'no'} |")
    if "arm2dof" in summary:
        lines += ["", "Planar two-link arm (beyond the paper):", "",
                  "| method | mean \\|f\\| (N) | lag (ms) | estimate RMSE (m/s) | min manipulability (m^2) | "
                  "time outside training data (%) |", "|---|---|---|---|---|---|"]
        for m in summary["arm2dof"]["methods"]:
            lines.append(f"| {m['method']} | {_f(m['mean_abs_force_n'])} | {m['lag_s'] * 1e3:.0f} | "
                         f"{m['estimate_rmse_m_per_s']:.3f} | {m['min_manipulability_m2']:.4f} | {_ood(m)} |")
        changes = "; ".join(f"{k}: {-v:+.1f} %" for k, v in summary["arm2dof"]["reduction_percent_by_method"].items())
        lines.append(f"\n2-D force change against adaptive impedance: {changes}")
    return "\n".join(lines) + "\n"


def write_results(out_dir: Path, summary: dict, markdown: str, *, overwrite: bool = True) -> list[Path]:
    """``results.json`` and ``results.md`` in ``out_dir`` (atomic writes)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in (("results.json", json.dumps(summary, indent=2, default=float)), ("results.md", markdown)):
        with atomic_path(out_dir / name, overwrite=overwrite) as tmp:
            tmp.write_text(text)
        paths.append(out_dir / name)
    return paths


def _save(fig, path: Path, overwrite: bool) -> Path:
    import matplotlib.pyplot as plt
    with atomic_path(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def _finish(fig, axes, path: Path, legend_loc: str) -> Path:
    """Legend and grid on every axis, tight layout, saved as PNG (overwriting)."""
    for a in axes:
        a.legend(fontsize=7, loc=legend_loc)
        a.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path, overwrite=True)


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_comparison(out_dir: Path, results: dict, break_force_n: float, *, overwrite: bool = True) -> list[Path]:
    """Figures 4-7 of the paper (velocity of each method vs intention; forces; fragile item) and the Wmv curve."""
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    eps = results["episodes"]
    names = list(eps)
    paths = []
    for fig_no, name in ((4, names[0]), (5, names[min(1, len(names) - 1)])):   # 5: the paper's method
        ep = eps[name][0]
        fig, ax = plt.subplots(figsize=(8, 3.2))
        ax.plot(ep.time_s, ep.v_intended_m_per_s, "k--", lw=1.2, label="intended velocity")
        ax.plot(ep.time_s, ep.v_m_per_s, lw=1.0, label=f"robot, {name}")
        ax.set(xlabel="time (s)", ylabel="velocity (m/s)", title=f"Figure {fig_no}: {name}")
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        paths.append(_save(fig, out_dir / f"figure{fig_no}_velocity_{'admittance' if fig_no == 4 else 'rbf'}.png", overwrite))
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for name in names:
        ep = eps[name][0]
        ax.plot(ep.time_s, ep.f_n, lw=0.8, label=name)
    ax.set(xlabel="time (s)", ylabel="interaction force (N)", title="Figure 6: interaction force")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    paths.append(_save(fig, out_dir / "figure6_force.png", overwrite))
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for name, feps in results["fragile_episodes"].items():
        ax.plot(feps[0].time_s, np.abs(feps[0].f_n), lw=0.8, label=name)
    ax.axhline(break_force_n, color="r", ls=":", label=f"break threshold {break_force_n:g} N")
    ax.set(xlabel="time (s)", ylabel="|force| (N)", title="Figure 7: fragile item, fast random operation")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    paths.append(_save(fig, out_dir / "figure7_fragile.png", overwrite))
    nets = [(k, v) for k, v in results["networks"].items()
            if v is not None and v.wmv_ is not None and not k.endswith("fallback")]
    if nets:
        fig, ax = plt.subplots(figsize=(5, 3.2))
        for name, net in nets:
            ks = np.arange(1, len(net.wmv_) + 1)
            ax.plot(ks, net.wmv_, "o-", ms=3, label=f"{name}: K = {net.n_centers_}")
            ax.axvline(net.n_centers_, ls=":", color=ax.lines[-1].get_color())
        ax.set(xlabel="K (hidden nodes)", ylabel="Wmv (standardised units)", title="Eq. 9: K by the Wmv elbow")
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths.append(_save(fig, out_dir / "wmv_elbow.png", overwrite))
    return paths


def collection_figure(path: Path, episodes, *, overwrite: bool = True) -> Path:
    """``collection.png``: robot vs intended velocity (m/s) and force (N) of the collection runs, end to end."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 4.5), sharex=True)
    t0 = 0.0
    for ep in episodes:
        axes[0].plot(t0 + ep.time_s, ep.v_intended_m_per_s, "k--", lw=0.8)
        axes[0].plot(t0 + ep.time_s, ep.v_m_per_s, lw=0.8)
        axes[1].plot(t0 + ep.time_s, ep.f_n, lw=0.6)
        t0 += ep.time_s[-1]
    axes[0].set(ylabel="velocity (m/s)", title="collection: robot (solid) vs intended (dashed)")
    axes[1].set(xlabel="time (s)", ylabel="force (N)")
    fig.tight_layout()
    return _save(fig, Path(path), overwrite)


def wmv_figure(path: Path, network, *, overwrite: bool = True) -> Path | None:
    """``wmv_elbow.png`` of one network: Wmv (Eq. 9) per K and the chosen K; None when K was fixed (no curve)."""
    if network.wmv_ is None:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(np.arange(1, len(network.wmv_) + 1), network.wmv_, "o-", ms=3)
    ax.axvline(network.n_centers_, ls=":", color="r", label=f"elbow K = {network.n_centers_}")
    ax.set(xlabel="K", ylabel="Wmv", title="Eq. 9: weighted mean cluster radius")
    ax.legend()
    fig.tight_layout()
    return _save(fig, Path(path), overwrite)
