"""Figures (matplotlib, Agg backend: files only, no screen needed)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from phri._atomic import atomic_path  # noqa: E402
from phri.errors import PhriInputError  # noqa: E402
from phri.recording import UNLABELLED, Recording  # noqa: E402

__all__ = ["STATE_COLOURS", "plot_states", "save_figure"]

STATE_COLOURS = ("#7f7f7f", "#d62728", "#ff7f0e", "#2ca02c", "#1f77b4", "#9467bd", "#8c564b", "#e377c2")


def save_figure(fig, path: str | os.PathLike, *, overwrite: bool = True, dpi: int = 110) -> Path:
    """Save a figure as PNG atomically and close it."""
    with atomic_path(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def plot_states(recording: Recording, path: str | os.PathLike, *, channel: str = "fz_n",
                episodes: Sequence[int] | None = None, overwrite: bool = True) -> Path:
    """Force over time coloured by state, one panel per episode (as the paper's Figure 2), to PNG."""
    if recording.labels is None:
        raise PhriInputError("recording.labels", None, "a labelled recording to colour by state")
    index = recording.channel_index(channel)
    ids = list(recording.episodes[:3] if episodes is None else episodes)
    fig, axes = plt.subplots(len(ids), 1, figsize=(11, 2.6 * len(ids)), squeeze=False, sharex=False)
    for ax, ep in zip(axes[:, 0], ids):
        rec = recording.episode_recording(int(ep))
        t = rec.time_s - rec.time_s[0]
        y = rec.samples[:, index]
        ax.plot(t, y, color="0.85", lw=0.4, zorder=1)
        for k, name in enumerate(rec.label_names):
            m = rec.labels == k
            if m.any():
                ax.scatter(t[m], y[m], s=0.3, color=STATE_COLOURS[k % len(STATE_COLOURS)], label=name, zorder=2, rasterized=True)
        m = rec.labels == UNLABELLED
        if m.any():
            ax.scatter(t[m], y[m], s=0.3, color="black", label="unlabelled", zorder=2, rasterized=True)
        ax.set_ylabel(f"{channel} [{rec.units[index]}]")
        ax.set_title(f"episode {ep}", fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time in episode [s]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), markerscale=15, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return save_figure(fig, path, overwrite=overwrite)
