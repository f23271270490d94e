"""The files of a table run: ``results.json``, ``table{N}.md`` (ours beside the paper's), heat maps, Figure 8.

Figure 8 of the paper is the confusion matrix of the Table 5 LSTM at 5 ms; we draw
it per protocol from the cell that holds it (Table 5's LSTM at the shortest length,
or the extra Figure 8 cell of a Table 3/4 run).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from phri.experiments.report import heatmap, markdown_table, write_json, write_text
from phri.experiments.tables import paper_table

__all__ = ["confusion_markdown", "figure8_cell", "online_markdown", "plot_confusion", "write_outputs"]

_TITLES = {3: "Table 3 (Group 1: time-domain features 1..k)",
           4: "Table 4 (Group 2: features 1..k + contact dynamics)",
           5: "Table 5 (Group 3: selected features; LSTM without feature extraction; MiniRocket peer)"}


def _label_names(results: dict[str, Any]) -> list[str]:
    from phri.grinding import GRINDING_STATES

    return list(results.get("label_names") or GRINDING_STATES)


def figure8_cell(results: dict[str, Any], protocol: str) -> dict[str, Any] | None:
    """The cell of Figure 8 (LSTM on the selected features at the shortest length) for ``protocol``."""
    cands = [c for c in results["cells"] if c["protocol"] == protocol and c["model"] == "lstm" and c["table"] in (5, 8)]
    return min(cands, key=lambda c: c["length_ms"]) if cands else None


def plot_confusion(confusion: Sequence[Sequence[int]], label_names: Sequence[str], path: str | os.PathLike, *,
                   title: str) -> Path:
    """Row-normalised confusion matrix (rows: true state, columns: predicted) as PNG, counts in each cell."""
    import matplotlib.pyplot as plt

    from phri.plots import save_figure

    counts = np.asarray(confusion, dtype=float)
    share = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1.0)
    n = len(label_names)
    fig, ax = plt.subplots(figsize=(1.3 * n + 2.0, 1.1 * n + 1.5))
    im = ax.imshow(100 * share, cmap="Blues", vmin=0, vmax=100)
    for i in range(n):
        for j in range(n):
            ax.text(j, i, f"{100 * share[i, j]:.1f}%\n({int(counts[i, j])})", ha="center", va="center", fontsize=7,
                    color="white" if share[i, j] > 0.5 else "black")
    ax.set_xticks(range(n), label_names, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(n), label_names, fontsize=8)
    ax.set_xlabel("predicted state")
    ax.set_ylabel("true state")
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, label="share of the true state [%]", shrink=0.8)
    fig.tight_layout()
    return save_figure(fig, path)


def confusion_markdown(confusion: Sequence[Sequence[int]], label_names: Sequence[str]) -> str:
    """The confusion matrix as a markdown table of counts, rows true, columns predicted, with recall."""
    from phri.models.metrics import scores_from_confusion

    counts = np.asarray(confusion, dtype=int)
    scores = scores_from_confusion(counts, label_names)
    lines = ["| true \\ predicted | " + " | ".join(label_names) + " | recall |", "|" + "---|" * (len(label_names) + 2)]
    for i, name in enumerate(label_names):
        recall = 100 * scores["per_class"][name]["recall"]
        lines.append(f"| {name} | " + " | ".join(str(v) for v in counts[i]) + f" | {recall:.1f} % |")
    return "\n".join(lines)


def _fit_and_predict(cell: dict[str, Any]) -> str:
    us = cell.get("predict_us_per_window")
    return f"{cell['fit_s']:.1f} / " + ("–" if us is None else f"{us:.1f}")


def _timing_markdown(results: dict[str, Any], protocol: str) -> str:
    cells = [c for c in results["cells"] if c["protocol"] == protocol and c["table"] == 5]
    models = list(dict.fromkeys(c["model"] for c in cells))
    lines = ["| ms | " + " | ".join(f"{m} fit s / µs per window" for m in models) + " |", "|" + "---|" * (len(models) + 1)]
    for L in dict.fromkeys(c["length_ms"] for c in cells):
        row = {c["model"]: c for c in cells if c["length_ms"] == L}
        lines.append(f"| {L:g} | " + " | ".join(
            _fit_and_predict(row[m]) if m in row else "–" for m in models) + " |")
    return "\n".join(lines)


def online_markdown(cells: list[dict[str, Any]]) -> str:
    """The continuous scores of the streamed cells (``cell["online"]``), one row per scenario, length and model."""
    def pct(v):
        return "–" if v is None else f"{100 * v:.1f}"

    def num(v):
        return "–" if v is None else f"{v:.1f}"

    lines = ["| scenario | ms | model | per decision % | ≥ 50 ms from a change % | human contact p50 / p95 ms | "
             "joins missed | false collaborative / min: near / elsewhere | latency p99 µs |", "|" + "---|" * 9]
    for c in cells:
        if (o := c.get("online")) is None:
            continue
        lines.append(f"| {c.get('scenario', '')} | {c['length_ms']:g} | {c['model']} | {pct(o['per_decision_accuracy'])} | "
                     f"{pct(o['accuracy_away_from_transitions'])} | {num(o['human_reaction_ms_p50'])} / "
                     f"{num(o['human_reaction_ms_p95'])} | {o['joins_missed']} of {o['joins']} | "
                     f"{num(o['false_collaborative_per_min_near'])} / {num(o['false_collaborative_per_min_elsewhere'])} | "
                     f"{num(o['decision_latency_us_p99'])} |")
    return "\n".join(lines)


def _selection_markdown(results: dict[str, Any]) -> str:
    from phri.features import PAPER_SELECTION

    lines = ["| ms | protocol | selected on the training windows (ours) |", "|---|---|---|"]
    for s in results["selections"]:
        lines.append(f"| {s['length_ms']:g} | {s['protocol']} | {', '.join(s['selected'])} |")
    lines.append(f"| paper | – | {', '.join(PAPER_SELECTION)} |")
    return "\n".join(lines)


def write_outputs(results: dict[str, Any], out_dir: str | os.PathLike) -> dict[str, Path]:
    """Write ``results.json``, ``table{N}.md``, ``table{N}_{protocol}.png`` and ``figure8_{protocol}.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = results["table"]
    paper = paper_table(table)
    labels = _label_names(results)
    written = {"results": write_json(results, out / "results.json")}
    scenario = f", scenario {results['scenario']}" if results.get("scenario") else ""
    column_name = (lambda k: f"1-{k}") if table in (3, 4) else str
    md = [f"# {_TITLES[table]}", "", "Accuracy in % on the test windows: ours (paper's).", ""]
    for protocol, ours in results["tables"].items():
        ours = {float(L): row for L, row in ours.items()}
        ref = {float(L): row for L, row in paper.items()}
        md += [f"## protocol: {protocol}", "", markdown_table(ours, ref, row_title="ms", column_name=column_name,
                                                               row_name=lambda L: f"{L:g}"), ""]
        written[f"heatmap_{protocol}"] = heatmap(ours, ref, out / f"table{table}_{protocol}.png",
                                                 title=f"{_TITLES[table]}, protocol {protocol}{scenario}",
                                                 row_label="window [ms]",
                                                 column_label="features" if table in (3, 4) else "model",
                                                 column_name=column_name)
        if table == 5:
            md += [f"Fit time and prediction time ({protocol}):", "", _timing_markdown(results, protocol), ""]
    if any("online" in c for c in results["cells"]):
        md += ["## Every 1 ms decision of the held-out passes, streamed online (episode protocol)", "",
               online_markdown(results["cells"]), ""]
    if table == 5 and results["selections"]:
        md += ["## feature selection", "", _selection_markdown(results), ""]
    for protocol in results["config"]["protocols"]:
        cell = figure8_cell(results, protocol)
        if cell is None:
            continue
        title = f"Figure 8: LSTM, selected features, {cell['length_ms']:g} ms, protocol {protocol}{scenario} " \
                f"(accuracy {100 * cell['accuracy']:.1f} %)"
        written[f"figure8_{protocol}"] = plot_confusion(cell["confusion"], labels, out / f"figure8_{protocol}.png",
                                                        title=title)
        md += [f"## {title}", "", confusion_markdown(cell["confusion"], labels), ""]
    if results.get("skipped"):
        md += ["Skipped: " + "; ".join(results["skipped"]), ""]
    t = results["timings_s"]
    md += [f"Timings: prepare {t['prepare']:.0f} s, selection {t['selection']:.0f} s, trainings {t['trainings']:.0f} s, "
           f"total {t['total']:.0f} s; {len(results['cells'])} trainings, "
           f"mean fit {t['mean_fit_per_cell'] or 0:.1f} s per cell ({results['sweep']}).", ""]
    written["markdown"] = write_text("\n".join(md), out / f"table{table}.md")
    return written
