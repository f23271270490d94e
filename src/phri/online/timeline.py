"""The timeline figure of an online run: true state against decided state (and faults) over time."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from phri.online.evaluate import DecisionTrace

__all__ = ["plot_timeline"]


def _first_join(trace: DecisionTrace) -> float | None:
    """Time (s, from the first decision) of the first decision whose newest sample starts a contact run."""
    if "collaborative" not in trace.label_names or trace.n_decisions < 2:
        return None
    k = trace.label_names.index("collaborative")
    onsets = np.flatnonzero((trace.true_label[1:] == k) & (trace.true_label[:-1] != k)) + 1
    return float(trace.time_s[onsets[0]] - trace.time_s[0]) if onsets.size else None


def _panel(ax, trace: DecisionTrace, t: np.ndarray, keep: np.ndarray, title: str) -> None:
    from phri.plots import STATE_COLOURS

    names = list(trace.label_names)
    fault_row = len(names)
    decided = np.where(trace.fault[keep], fault_row, trace.label[keep])
    true = trace.true_label[keep].astype(float)
    true[true < 0] = np.nan  # unlabelled samples: a gap in the true line
    ax.step(t[keep], true, where="post", color="black", lw=1.6, label="true (newest sample)")
    colours = [STATE_COLOURS[int(k) % len(STATE_COLOURS)] if k != fault_row else "#e31a1c" for k in decided]
    ax.scatter(t[keep], decided + 0.18, s=2.0, c=colours, marker="|", label="decided", rasterized=True)
    ax.set_yticks(range(fault_row + 1), names + ["FAULT"])
    ax.set_ylim(-0.6, fault_row + 0.6)
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
    ax.set_title(title, fontsize=10, loc="left")
    ax.legend(loc="upper right", fontsize=8, frameon=False, markerscale=4)


def plot_timeline(trace: DecisionTrace, path: str | os.PathLike, *, seconds: float | None = 20.0,
                  title: str = "online state recognition", zoom_s: float | None = 0.4,
                  overwrite: bool = True) -> Path:
    """True state (label of each decision's newest sample) and decided state against time, to PNG.

    Faults are drawn on their own row above the states; ``seconds`` limits the plot
    to the start of the run (``None``: all of it). A second panel shows ``zoom_s``
    seconds around the first human contact (from 50 ms before it), every 1 ms
    decision visible; ``None`` or no contact in the run: no second panel.
    """
    from phri.plots import plt, save_figure

    t = trace.time_s - (trace.time_s[0] if trace.n_decisions else 0.0)
    join = _first_join(trace) if zoom_s else None
    fig, axes = plt.subplots(2 if join is not None else 1, 1, figsize=(12, 7.0 if join is not None else 3.6),
                             squeeze=False)
    _panel(axes[0][0], trace, t, np.ones(t.size, bool) if seconds is None else t <= seconds, title)
    if join is not None:
        a = max(0.0, join - 0.05)
        _panel(axes[1][0], trace, t, (t >= a) & (t <= a + zoom_s),
               f"zoom: {1e3 * zoom_s:g} ms around the first human contact (true onset at {join:.3f} s)")
    fig.tight_layout()
    return save_figure(fig, path, overwrite=overwrite)
