"""One table on several simulator scenarios, reported side by side (``varied`` beside ``paper-setup``).

:func:`run_scenarios` runs :func:`~phri.experiments.tables.run_table` once per scenario (the
same settings otherwise); :func:`write_scenario_outputs` writes each scenario's files into
its own folder (``OUT/varied/``, ``OUT/paper-setup/``: ``results.json``, ``table{N}.md``,
heat maps, Figure 8) and, at the top, ``table{N}.md`` with the scenarios side by side:
per protocol one table whose columns are each model (or feature prefix) under each
scenario, the paper's value in parentheses.

Examples
--------
The demo's reduced Table 5 on both scenarios (what ``phri demo`` can call)::

    from phri.experiments.scenarios import run_scenarios, write_scenario_outputs
    from phri.experiments.tables import ReproduceConfig

    cfg = ReproduceConfig(table=5, lengths_ms=(5, 40), models=("lstm", "lstm-fcn", "raw-lstm"))
    by_scenario = run_scenarios(cfg, ("varied", "paper-setup"), cache_dir="out/cache", n_workers=2)
    md = write_scenario_outputs(by_scenario, "out")["markdown"].read_text()
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from phri.experiments.outputs import online_markdown
from phri.experiments.report import markdown_table, write_text
from phri.experiments.tables import ReproduceConfig, paper_table, run_table

__all__ = ["run_scenarios", "scenario_folder", "side_by_side_markdown", "write_scenario_outputs"]


def scenario_folder(scenario: str) -> str:
    """The folder name of a scenario's outputs (a config file: its stem)."""
    return Path(scenario).stem


def run_scenarios(cfg: ReproduceConfig, scenarios: Sequence[str], *, cache_dir: str | os.PathLike,
                  **run_options: Any) -> dict[str, dict[str, Any]]:
    """``{scenario: run_table(cfg with that scenario)}``; ``run_options`` go to ``run_table`` (workers, store, ...)."""
    return {s: run_table(dataclasses.replace(cfg, scenario=s), cache_dir=cache_dir, **run_options) for s in scenarios}


def side_by_side_markdown(by_scenario: dict[str, dict[str, Any]]) -> str:
    """Per protocol, one markdown table: each column under each scenario, ours (the paper's)."""
    first = next(iter(by_scenario.values()))
    table = first["table"]
    paper = paper_table(table)
    name = (lambda k: f"1-{k}") if table in (3, 4) else str
    lines = [f"# Table {table}: scenarios side by side ({', '.join(by_scenario)})", "",
             "Accuracy in % on the test windows: ours (paper's).", ""]
    protocols = list(dict.fromkeys(p for r in by_scenario.values() for p in r["tables"]))
    for protocol in protocols:
        ours: dict[float, dict[Any, float]] = {}
        ref: dict[float, dict[Any, float]] = {}
        for scenario, results in by_scenario.items():
            for length, row in results["tables"].get(protocol, {}).items():
                for column, value in row.items():
                    ours.setdefault(float(length), {})[(column, scenario)] = value
                    if (p := paper.get(float(length), {}).get(column)) is not None:
                        ref.setdefault(float(length), {})[(column, scenario)] = p
        ordered = {L: dict(sorted(row.items(), key=lambda kv: (_order(first, kv[0][0]), list(by_scenario).index(kv[0][1]))))
                   for L, row in sorted(ours.items())}
        lines += [f"## protocol: {protocol}", "",
                  markdown_table(ordered, ref, row_title="ms", column_name=lambda c: f"{name(c[0])} ({c[1]})",
                                 row_name=lambda L: f"{L:g}"), ""]
    streamed = [c for r in by_scenario.values() for c in r["cells"] if "online" in c]
    if streamed:
        lines += ["## Every 1 ms decision of the held-out passes, streamed online (episode protocol)", "",
                  online_markdown(streamed), ""]
    return "\n".join(lines)


def _order(results: dict[str, Any], column: Any) -> int:
    columns = list(dict.fromkeys(c["column"] for c in results["cells"] if c["table"] == results["table"]))
    return columns.index(column) if column in columns else len(columns)


def write_scenario_outputs(by_scenario: dict[str, dict[str, Any]], out_dir: str | os.PathLike) -> dict[str, Path]:
    """Each scenario's files in ``out_dir/<scenario>/`` and the side-by-side ``table{N}.md`` in ``out_dir``."""
    from phri.experiments.outputs import write_outputs

    out = Path(out_dir)
    written: dict[str, Path] = {}
    for scenario, results in by_scenario.items():
        for key, path in write_outputs(results, out / scenario_folder(scenario)).items():
            written[f"{scenario_folder(scenario)}/{key}"] = path
    table = next(iter(by_scenario.values()))["table"]
    written["markdown"] = write_text(side_by_side_markdown(by_scenario), out / f"table{table}.md")
    return written
