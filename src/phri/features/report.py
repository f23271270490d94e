"""The paper's two-stage feature selection on a feature matrix, and its report.

:func:`select_features` runs :class:`~phri.features.selection.SpearmanFilter`
then :class:`~phri.features.selection.RandomForestRFE` on the features it keeps,
and returns a :class:`SelectionReport`; :meth:`SelectionReport.write` writes

* ``selection.json`` - every number: names, Spearman matrix, groups, RFE ranking,
  OOB accuracy per subset size, our selection and the paper's, config, seed,
  versions, timings;
* ``selection.md`` - one row per feature, our result beside the paper's;
* ``correlation.png`` - the Spearman heat map; ``rfe.png`` - OOB accuracy against
  the number of features kept.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from phri._atomic import atomic_path
from phri._versions import versions
from phri.errors import PhriInputError
from phri.features.matrix import FEATURE_NAMES, PAPER_SELECTION, FeatureMatrix
from phri.features.selection import RandomForestRFE, SpearmanFilter

__all__ = ["SelectionReport", "select_features", "PAPER_GROUPS"]

#: The paper's Spearman result: average amplitude represents these four (|ρ| > 0.9).
PAPER_GROUPS: Mapping[str, tuple[str, ...]] = {
    "average_amplitude": ("root_square_amplitude", "rms", "energy", "peak_coefficient")}


def _bare(name: str) -> str:
    return name.split(":", 1)[-1]


@dataclasses.dataclass(frozen=True, eq=False)
class SelectionReport:
    """The outcome of :func:`select_features`.

    Attributes
    ----------
    names : the input feature names
    correlation : Spearman matrix (n_features, n_features)
    groups : list of ``(representative, members)`` name tuples (members exclude the representative)
    spearman_kept : the representatives, in column order
    ranking : RFE rank of each kept feature (1 = most important)
    oob_scores : OOB accuracy with the top-``k`` kept features, ``k = 1..len(spearman_kept)``
    selected : the final selection, in column order
    config, timings_s : settings and seconds per stage

    Examples
    --------
    >>> import numpy as np
    >>> from phri.features import extract_features
    >>> rng = np.random.default_rng(0)
    >>> y = np.repeat([0, 1], 30)
    >>> X = rng.normal(5.0, 1.0, (60, 1, 35)) + 3.0 * y[:, None, None]
    >>> fm = dataclasses.replace(extract_features(X, channels="fz_n", sample_rate_hz=7000.0), y=y)
    >>> report = select_features(fm, n_estimators=10)
    >>> report.groups[0]
    ('mean', ('average_amplitude', 'energy', 'rms', 'root_square_amplitude'))
    >>> set(report.selected) <= set(report.spearman_kept), report.paper_comparison()["paper_selection"][:2]
    (True, ['mean', 'variance'])
    """

    names: tuple[str, ...]
    correlation: np.ndarray
    groups: tuple[tuple[str, tuple[str, ...]], ...]
    spearman_kept: tuple[str, ...]
    ranking: Mapping[str, int]
    oob_scores: tuple[float, ...]
    selected: tuple[str, ...]
    config: Mapping[str, Any]
    timings_s: Mapping[str, float]

    def paper_comparison(self) -> dict[str, Any]:
        """Our selection beside the paper's (by bare feature name)."""
        ours = {_bare(n) for n in self.selected}
        paper = set(PAPER_SELECTION)
        our_groups = {_bare(rep): sorted(_bare(m) for m in members) for rep, members in self.groups if members}
        return {"paper_selection": list(PAPER_SELECTION), "our_selection": [_bare(n) for n in self.selected],
                "in_both": [n for n in FEATURE_NAMES if n in ours & paper],
                "only_paper": [n for n in FEATURE_NAMES if n in paper - ours],
                "only_ours": [n for n in FEATURE_NAMES if n in ours - paper],
                "paper_groups": {k: list(v) for k, v in PAPER_GROUPS.items()}, "our_groups": our_groups}

    def axes(self) -> dict[str, dict[str, int]]:
        """Which axes matter: per channel of ``channel:feature`` names, the selected pairs and its best RFE rank,
        most selected first (one channel: ``{}``)."""
        out: dict[str, dict[str, int]] = {}
        for name in self.names:
            channel, _, _ = name.rpartition(":")
            if channel:
                row = out.setdefault(channel, {"selected": 0, "best_rank": 10**9})
                row["selected"] += name in self.selected
                row["best_rank"] = min(row["best_rank"], int(self.ranking.get(name, 10**9)))
        return dict(sorted(out.items(), key=lambda kv: (-kv[1]["selected"], kv[1]["best_rank"])))

    def to_dict(self) -> dict[str, Any]:

        return {"names": list(self.names), "correlation": np.round(self.correlation, 6).tolist(),
                "groups": [{"representative": r, "members": list(m)} for r, m in self.groups],
                "spearman_kept": list(self.spearman_kept), "rfe_ranking": dict(self.ranking),
                "oob_scores": {str(k + 1): s for k, s in enumerate(self.oob_scores)}, "selected": list(self.selected),
                "paper": self.paper_comparison(), "axes": self.axes(), "config": dict(self.config),
                "timings_s": dict(self.timings_s),
                "versions": versions()}

    def markdown(self) -> str:
        comp = self.paper_comparison()
        rep_of = {m: r for r, members in self.groups for m in members}
        paper_rep = {m: r for r, members in PAPER_GROUPS.items() for m in members}
        lines = ["| # | feature | ours: represented by (Spearman) | ours: RFE rank | ours: selected | paper: represented by | paper: selected |",
                 "|---|---|---|---|---|---|---|"]
        for i, name in enumerate(self.names):
            bare = _bare(name)
            number = FEATURE_NAMES.index(bare) + 1 if bare in FEATURE_NAMES else ""
            lines.append(f"| {number} | {name} | {rep_of.get(name, '')} | {self.ranking.get(name, '')} | "
                         f"{'yes' if name in self.selected else ''} | {paper_rep.get(bare, '')} | "
                         f"{'yes' if bare in PAPER_SELECTION else ''} |")
        oob = ", ".join(f"{k + 1}: {s:.3f}" for k, s in enumerate(self.oob_scores))
        return "\n".join([
            "# Feature selection", "",
            f"Spearman threshold {self.config['threshold']}, RF-RFE with {self.config['n_estimators']} trees, "
            f"seed {self.config['random_state']}, {self.config['n_windows']} windows.", "",
            *lines, "",
            f"Selected ({len(self.selected)}): {', '.join(self.selected)}",
            f"Paper ({len(PAPER_SELECTION)}): {', '.join(PAPER_SELECTION)}",
            f"In both: {', '.join(comp['in_both']) or '-'}; only paper: {', '.join(comp['only_paper']) or '-'}; "
            f"only ours: {', '.join(comp['only_ours']) or '-'}", "",
            f"OOB accuracy by number of RFE-kept features: {oob}", "",
            *(["Axes (selected pairs, best RFE rank): "
               + "; ".join(f"{c} {a['selected']} ({a['best_rank']})" for c, a in self.axes().items()), ""]
              if len(self.axes()) > 1 else [])])

    def write(self, out_dir: str | os.PathLike, *, overwrite: bool = False) -> dict[str, Path]:
        """Write the JSON, markdown and two PNGs into ``out_dir`` (created if missing); returns their paths."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {k: out / v for k, v in {"json": "selection.json", "markdown": "selection.md",
                                         "correlation": "correlation.png", "rfe": "rfe.png"}.items()}
        for p in paths.values():  # refuse before writing anything
            if p.exists() and not overwrite:
                raise PhriInputError("path", str(p), "a path that does not exist yet (pass overwrite=True / --overwrite to replace it)")
        with atomic_path(paths["json"], overwrite=overwrite) as tmp:
            tmp.write_text(json.dumps(self.to_dict(), indent=2))
        with atomic_path(paths["markdown"], overwrite=overwrite) as tmp:
            tmp.write_text(self.markdown())
        self._plot_correlation(paths["correlation"], overwrite)
        self._plot_rfe(paths["rfe"], overwrite)
        return paths

    def _plot_correlation(self, path: Path, overwrite: bool) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        n = len(self.names)
        fig, ax = plt.subplots(figsize=(1.0 + 0.55 * n, 0.6 + 0.5 * n))
        im = ax.imshow(self.correlation, vmin=-1, vmax=1, cmap="RdBu_r")
        ax.set_xticks(range(n), self.names, rotation=60, ha="right", fontsize=8)
        ax.set_yticks(range(n), self.names, fontsize=8)
        for i in range(n):
            for j in range(n):
                c = self.correlation[i, j]
                ax.text(j, i, f"{c:.2f}", ha="center", va="center", fontsize=6,
                        color="white" if abs(c) > 0.6 else "black",
                        fontweight="bold" if i != j and abs(c) > self.config["threshold"] else "normal")
        fig.colorbar(im, ax=ax, fraction=0.04, label="Spearman ρ")
        ax.set_title(f"Spearman correlation (bold: |ρ| > {self.config['threshold']})")
        fig.tight_layout()
        with atomic_path(path, overwrite=overwrite) as tmp:
            fig.savefig(tmp, format="png", dpi=120)
        plt.close(fig)

    def _plot_rfe(self, path: Path, overwrite: bool) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3.5))
        k = np.arange(1, len(self.oob_scores) + 1)
        ax.plot(k, self.oob_scores, "o-")
        ax.axvline(len(self.selected), color="grey", ls="--", label=f"selected: {len(self.selected)}")
        order = sorted(self.ranking, key=self.ranking.get)
        ax.set_xticks(k, [f"{i}\n+{_bare(n)}" for i, n in zip(k, order)], fontsize=6)
        ax.set_xlabel("features kept (adding the next in RFE rank)")
        ax.set_ylabel("out-of-bag accuracy")
        ax.legend()
        fig.tight_layout()
        with atomic_path(path, overwrite=overwrite) as tmp:
            fig.savefig(tmp, format="png", dpi=120)
        plt.close(fig)


def select_features(features: FeatureMatrix, *, threshold: float = 0.9, n_features_to_select: int | str = "auto",
                    tol: float = 0.005, n_estimators: int = 100, random_state: int = 0,
                    callback: Callable[[int, int], None] | None = None) -> SelectionReport:
    """Spearman grouping, then RF-RFE on the representatives (the paper's order), on labelled features."""
    if features.y is None or np.all(features.y < 0):
        raise PhriInputError("y", None, "labelled windows (a feature file made from a labelled window set)")
    keep = features.y >= 0
    X, y = features.X[keep], features.y[keep]
    t0 = time.perf_counter()
    spearman = SpearmanFilter(threshold=threshold).fit(X)
    t1 = time.perf_counter()
    kept = np.flatnonzero(spearman.support_)
    if isinstance(n_features_to_select, (int, np.integer)) and not isinstance(n_features_to_select, bool):
        n_features_to_select = min(int(n_features_to_select), kept.size)
    rfe = RandomForestRFE(n_features_to_select=n_features_to_select, tol=tol, n_estimators=n_estimators,
                          random_state=random_state).fit(X[:, kept], y, callback=callback)
    t2 = time.perf_counter()
    names = features.names
    return SelectionReport(
        names=names, correlation=spearman.correlation_,
        groups=tuple((names[g[0]], tuple(names[i] for i in g[1:])) for g in spearman.groups_),
        spearman_kept=tuple(names[i] for i in kept),
        ranking={names[i]: int(r) for i, r in zip(kept, rfe.ranking_)},
        oob_scores=tuple(float(s) for s in rfe.oob_scores_),
        selected=tuple(names[i] for i in kept[rfe.support_]),
        config={"threshold": threshold, "n_features_to_select": n_features_to_select, "tol": tol,
                "n_estimators": n_estimators, "random_state": random_state, "n_windows": int(keep.sum()),
                "window_ms": features.window_ms, "channels": list(features.channels)},
        timings_s={"spearman": t1 - t0, "rfe": t2 - t1})
