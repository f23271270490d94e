"""Experiment outputs: ``results.json``, a markdown table with the paper's value beside ours, PNG heat maps.

Tables are nested dicts ``{row: {column: value}}`` (accuracy as a fraction), the shape of
:mod:`phri.experiments.paper`'s tables; the markdown and the heat maps print percentages.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from phri._atomic import atomic_path
from phri._versions import versions

__all__ = ["versions", "write_json", "markdown_table", "write_text", "heatmap"]

Table = Mapping[Any, Mapping[Any, float]]


def write_json(data: Mapping[str, Any], path: str | os.PathLike) -> Path:
    """Write JSON atomically (replacing an older results file)."""
    with atomic_path(path, overwrite=True) as tmp:
        tmp.write_text(json.dumps(data, indent=2, default=_jsonable))
    return Path(path)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def write_text(text: str, path: str | os.PathLike) -> Path:
    with atomic_path(path, overwrite=True) as tmp:
        tmp.write_text(text)
    return Path(path)


def markdown_table(ours: Table, paper: Table | None, *, row_title: str, column_name=str, row_name=str) -> str:
    """A markdown table of accuracies (fractions, printed in %); each cell ``ours (paper)`` when the paper has it.

    >>> print(markdown_table({5: {"lstm": 0.9612}}, {5: {"lstm": 0.970}}, row_title="ms"))
    | ms | lstm |
    |---|---|
    | 5 | 96.1 (97.0) |
    """
    rows = list(ours)
    cols = list(dict.fromkeys(c for r in rows for c in ours[r]))
    lines = ["| " + " | ".join([row_title] + [column_name(c) for c in cols]) + " |", "|" + "---|" * (len(cols) + 1)]
    for r in rows:
        cells = []
        for c in cols:
            value = ours[r].get(c)
            ref = None if paper is None else paper.get(r, {}).get(c)
            text = "–" if value is None else f"{100 * value:.1f}"
            if ref is not None:
                text += f" ({100 * ref:.1f})"
            cells.append(text)
        lines.append("| " + " | ".join([row_name(r)] + cells) + " |")
    return "\n".join(lines)


def heatmap(ours: Table, paper: Table | None, path: str | os.PathLike, *, title: str, row_label: str,
            column_label: str, column_name=str) -> Path:
    """Accuracy heat map (fractions, shown in %) of our table, with the paper's beside it when given (PNG)."""
    import matplotlib.pyplot as plt

    from phri.plots import save_figure

    rows = list(ours)
    cols = list(dict.fromkeys(c for r in rows for c in ours[r]))
    panels = [("phri (simulated data)", ours)] + ([("Chen et al. 2022", paper)] if paper is not None else [])
    fig, axes = plt.subplots(1, len(panels), figsize=(2.0 + (1.4 + 0.75 * len(cols)) * len(panels), 0.45 * len(rows) + 1.8),
                             squeeze=False, constrained_layout=True)
    values = [[[100 * tab.get(r, {}).get(c, np.nan) for c in cols] for r in rows] for _, tab in panels]
    finite = np.array(values, dtype=float)
    lo = np.nanmin(finite) if np.isfinite(finite).any() else 0.0
    for ax, (name, _), grid in zip(axes[0], panels, values):
        arr = np.array(grid, dtype=float)
        im = ax.imshow(arr, cmap="viridis", vmin=lo, vmax=100.0, aspect="auto")
        for i in range(len(rows)):
            for j in range(len(cols)):
                if np.isfinite(arr[i, j]):
                    ax.text(j, i, f"{arr[i, j]:.1f}", ha="center", va="center", fontsize=7,
                            color="white" if arr[i, j] < (lo + 100) / 2 else "black")
        ax.set_xticks(range(len(cols)), [column_name(c) for c in cols], fontsize=8)
        ax.set_yticks(range(len(rows)), [f"{r:g}" if isinstance(r, (int, float)) else str(r) for r in rows], fontsize=8)
        ax.set_xlabel(column_label)
        if ax is axes[0][0]:
            ax.set_ylabel(row_label)
        ax.set_title(name, fontsize=9)
    fig.colorbar(im, ax=axes[0].tolist(), label="accuracy [%]", shrink=0.8)
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)
