"""Tables 3, 4 and 5 of Chen et al. (2022) on simulated grinding data: the cells, the sweep, the results.

* Table 3 (Group 1): the LSTM on time-domain features 1..k, k = 2..13, per window length;
* Table 4 (Group 2): the same plus the three contact-dynamics features;
* Table 5 (Group 3): the selected features with the LSTM and the LSTM-FCN, the LSTM on raw
  windows ("without feature extraction"), aeon's MiniRocket as a peer when aeon is importable,
  and phri's recommended model (:data:`phri.models.registry.DEFAULT_MODEL_KIND`) as an extra column.

Each run is on one simulator scenario (``scenario``: ``"varied"``, ``"paper-setup"`` or a
TOML/JSON file of :class:`~phri.grinding.GrindingConfig` overrides); the cache files are keyed
by a hash of the scenario's whole config, so a change of the simulator (its labels, say) is a
new cache, never a stale one.

:func:`run_table` simulates the episodes once, caches the windows' features per length
(:mod:`phri.experiments.data`), runs the feature selection (Table 5, ``selection="ours"``) and
then every training as one cell of :func:`phri.experiments.sweep.run_sweep`, under each
protocol (``paper``: shuffled 3:1; ``episode``: disjoint episodes). The result is a JSON-ready
dict; :func:`phri.experiments.outputs.write_outputs` turns it into files.

"2,000 iterations" is read as 2,000 optimiser steps on mini-batches of 256 (``batch_size=256``;
about 48 epochs of the 10,725 training windows); ``batch_size=None`` is the full-batch reading.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from phri.errors import PhriInputError
from phri.experiments.cells import select_cell, train_cell
from phri.experiments.data import PROTOCOLS, load_length, prepare_length
from phri.experiments.paper import LENGTHS_MS, PREFIXES, TABLE3, TABLE4, TABLE5
from phri.experiments.sweep import run_sweep
from phri.features import CONTACT_FEATURES, PAPER_SELECTION, TIME_DOMAIN_FEATURES
from phri.models._steps import samples_per_step
from phri.models.minirocket import aeon_version
from phri.models.registry import DEFAULT_MODEL_KIND, model_kind, model_kinds

__all__ = ["TABLE5_MODELS", "ReproduceConfig", "default_scenarios", "grinding_config", "paper_table", "run_table", "table_cells"]

#: Table 5's models: the paper's three, then the peer (any registered model kind may be added as a column).
TABLE5_MODELS: tuple[str, ...] = ("lstm", "lstm-fcn", "raw-lstm", "minirocket")
SELECTIONS = ("ours", "paper")
#: What a cell reads from the length's cache file; a kind that reads another feature set trains on the recording.
CACHED_INPUTS = ("features", "raw")


def _unique(names) -> tuple[str, ...]:
    return tuple(dict.fromkeys(names))


def _needs_recording(kind) -> bool:
    return kind.fit_recording is not None or kind.reads not in CACHED_INPUTS


def _default_models() -> tuple[str, ...]:
    """Table 5's models and phri's recommended one (the default of ``phri grinding train``) beside them."""
    return TABLE5_MODELS + (() if DEFAULT_MODEL_KIND in TABLE5_MODELS else (DEFAULT_MODEL_KIND,))


def default_scenarios() -> tuple[str, ...]:
    """The simulator's named scenarios (:data:`phri.grinding.SCENARIOS`): a table reports them side by side."""
    from phri.grinding import SCENARIOS

    return tuple(SCENARIOS)


def grinding_config(scenario: str):
    """The :class:`~phri.grinding.GrindingConfig` of a scenario name or of a TOML/JSON file of overrides."""
    from phri.config import load_config
    from phri.grinding import SCENARIOS, GrindingConfig, scenario_config

    if scenario in SCENARIOS:
        return scenario_config(scenario)
    if Path(scenario).suffix.lower() in (".toml", ".json"):
        return load_config(GrindingConfig, Path(scenario))
    raise PhriInputError("config", scenario, f"a scenario ({', '.join(SCENARIOS)}) or a TOML/JSON file of overrides")


@dataclasses.dataclass(frozen=True)
class ReproduceConfig:
    """One table run. Every results file embeds it.

    Examples
    --------
    >>> cfg = ReproduceConfig(table=3, lengths_ms=(5, 40), prefixes=(2, 3), figure8=False)
    >>> len(table_cells(cfg, {}, {5: "a.npz", 40: "b.npz"}))     # 2 lengths x 2 prefixes x 2 protocols
    8
    """

    table: int = 5
    scenario: str = "varied"                          # simulator scenario, or a TOML/JSON file of overrides
    lengths_ms: tuple[float, ...] = LENGTHS_MS
    protocols: tuple[str, ...] = PROTOCOLS
    n_episodes: int = 40
    seed: int = 0
    n_windows: int = 14_300
    n_iterations: int = 2000
    batch_size: int | None = 256
    n_frames: int = 1
    hidden_size: int = 64
    raw_step_ms: float = 1.0                          # raw LSTM: signal per step (0: one sample; see docs/experiments.md)
    minirocket_max_train: int | None = 4000           # MiniRocket: training windows drawn (None: all; docs/experiments.md)
    recommended_iterations: int | None = None         # a kind trained from the recording (the recommended model):
                                                      # its optimiser steps (None: the kind's own default)
    channels: tuple[str, ...] = ("fz_n",)
    prefixes: tuple[int, ...] = PREFIXES             # Tables 3-4: k of "features 1..k"
    selection: str = "ours"                           # Table 5: "ours" (select on the training windows) or "paper"
    models: tuple[str, ...] = dataclasses.field(default_factory=_default_models)  # Table 5
    figure8: bool = True                              # add the Table 5 LSTM cell at 5 ms to Tables 3-4 for Figure 8
    online_models: tuple[str, ...] = dataclasses.field(default_factory=lambda: _unique(("lstm", DEFAULT_MODEL_KIND)))
    # Table 5, episode protocol: these models are also streamed over the held-out passes, every 1 ms decision scored

    def validate(self) -> ReproduceConfig:
        if self.table not in (3, 4, 5):
            raise PhriInputError("table", self.table, "3, 4 or 5")
        if not self.lengths_ms or any(not 0 < float(L) for L in self.lengths_ms):
            raise PhriInputError("lengths_ms", list(self.lengths_ms), "positive window lengths in ms")
        bad = [p for p in self.protocols if p not in PROTOCOLS]
        if bad or not self.protocols:
            raise PhriInputError("protocol", list(self.protocols), f"some of {PROTOCOLS}")
        if self.n_episodes < 2:
            raise PhriInputError("episodes", self.n_episodes, "at least 2 (the episode protocol needs two)")
        if self.n_iterations < 1:
            raise PhriInputError("iterations", self.n_iterations, "a positive whole number")
        if self.n_frames < 1:
            raise PhriInputError("n_frames", self.n_frames, "a positive whole number")
        if self.selection not in SELECTIONS:
            raise PhriInputError("selection", self.selection, f"one of {SELECTIONS}")
        if bad := [m for m in self.models if m not in model_kinds()]:
            raise PhriInputError("models", bad, f"registered model kinds, some of {list(model_kinds())}")
        if bad := [m for m in self.online_models if m not in model_kinds()]:
            raise PhriInputError("online_models", bad, f"registered model kinds, some of {list(model_kinds())}")
        if bad := [k for k in self.prefixes if not 1 <= k <= len(TIME_DOMAIN_FEATURES)]:
            raise PhriInputError("prefixes", bad, f"k from 1 to {len(TIME_DOMAIN_FEATURES)}")
        samples_per_step(self.raw_step_ms, 1000.0)       # PhriInputError("raw_step_ms", ...) when negative or NaN
        if self.recommended_iterations is not None and self.recommended_iterations < 1:
            raise PhriInputError("recommended_iterations", self.recommended_iterations, "a positive whole number")
        if self.minirocket_max_train is not None and self.minirocket_max_train < 2:
            raise PhriInputError("minirocket_max_train", self.minirocket_max_train, "at least 2 windows, or None (all)")
        grinding_config(self.scenario)                   # PhriInputError("config", ...) for an unknown scenario
        return self

    def settings(self) -> dict[str, Any]:
        """The fields that decide this table's cells, JSON-ready (what ``--resume`` compares): Table 5's model
        settings are left out of Tables 3-4, the feature prefixes out of Table 5."""
        table5_only = ("models", "online_models", "selection", "minirocket_max_train", "raw_step_ms",
                       "recommended_iterations")
        skip = ("prefixes", "figure8") if self.table == 5 else table5_only
        return {k: v for k, v in dataclasses.asdict(self).items() if k not in skip}

    def model_params(self, model: str) -> dict[str, Any]:
        """The estimator parameters of ``model``'s cells: the run's settings that the kind takes
        (:meth:`phri.models.ModelKind.estimator_params`; the LSTM-FCN keeps its own 8 cells). A kind
        trained from the recording (``fit_recording``: the recommended model) keeps its own settings,
        but for ``recommended_iterations``."""
        kind = model_kind(model)
        if kind.fit_recording is not None:   # not one of the paper's networks: its own training settings
            return {} if self.recommended_iterations is None else {"n_iterations": self.recommended_iterations}
        params = kind.estimator_params({"n_iterations": self.n_iterations, "batch_size": self.batch_size,
                                        "hidden_size": self.hidden_size})
        if kind.reads == "raw" and "samples_per_step" in kind.parameter_names():
            from phri.grinding import (
                GrindingConfig,  # the simulator's rate: the windows come from GrindingConfig()
            )

            params["samples_per_step"] = samples_per_step(self.raw_step_ms, GrindingConfig().sample_rate_hz)
        return params


def _length_key(length: float) -> str:
    return f"{float(length):g}"


def paper_table(table: int) -> dict[float, dict[Any, float]]:
    """The paper's table in our layout: ``{length_ms: {column: accuracy}}`` (fractions; Table 5 columns: models)."""
    if table == 3:
        return TABLE3
    if table == 4:
        return TABLE4
    return {L: {m: TABLE5[m][L] for m in TABLE5} for L in LENGTHS_MS}


def _cell(cfg: ReproduceConfig, cache: dict, table: int, length: float, protocol: str, model: str,
          column: Any, features: list[str] | None) -> dict[str, Any]:
    cell = {"table": table, "scenario": cfg.scenario, "length_ms": float(length), "protocol": protocol,
            "model": model, "column": column, "features": features, "n_frames": cfg.n_frames,
            "model_params": cfg.model_params(model), "seed": cfg.seed, "cache": str(cache[length])}
    if model == "minirocket" and cfg.minirocket_max_train is not None:
        cell["max_train"] = cfg.minirocket_max_train
    if _streamed(cfg, table, protocol, model):   # also streamed over the held-out passes, every decision scored
        cell.update(online=True, recording=str(cache["recording"]))
    kind = model_kind(model)
    if kind.fit_recording is not None:        # trained at the windows' end instants, context from the recording
        cell.update(features=None, recording=str(cache["recording"]), fit="instants")
    elif kind.reads not in CACHED_INPUTS:      # its own feature set: trained as `phri grinding train` trains it
        cell.update(features=None, recording=str(cache["recording"]), fit="workflow", n_windows=cfg.n_windows)
    return cell


def table_cells(cfg: ReproduceConfig, selections: dict[tuple[float, str], list[str]],
                cache: dict[float, str | Path]) -> list[dict[str, Any]]:
    """Every training of the run, as sweep cells (see :mod:`phri.experiments.cells`)."""
    cells = []
    for length in cfg.lengths_ms:
        for protocol in cfg.protocols:
            if cfg.table in (3, 4):
                extra = list(CONTACT_FEATURES) if cfg.table == 4 else []
                for k in cfg.prefixes:
                    cells.append(_cell(cfg, cache, cfg.table, length, protocol, "lstm", k,
                                       list(TIME_DOMAIN_FEATURES[:k]) + extra))
            else:
                chosen = selections.get((float(length), protocol), list(PAPER_SELECTION))
                for model in cfg.models:
                    kind = model_kind(model)
                    if not kind.available:
                        continue
                    cells.append(_cell(cfg, cache, 5, length, protocol, model, model,
                                       chosen if kind.reads == "features" else None))
    if cfg.table in (3, 4) and cfg.figure8:
        length = min(cfg.lengths_ms, key=lambda L: abs(float(L) - 5.0))
        for protocol in cfg.protocols:
            cells.append(_cell(cfg, cache, 8, length, protocol, "lstm", "lstm", list(PAPER_SELECTION)))
    return cells


@contextmanager
def _no_progress(description: str, total: int) -> Iterator[Callable[..., None]]:
    yield lambda n=1, total=None: None


def _streamed(cfg: ReproduceConfig, table: int, protocol: str, model: str) -> bool:
    return table == 5 and protocol == "episode" and model in cfg.online_models


def _scenario_tag(cfg: ReproduceConfig) -> str:
    """The scenario's name (a file: its stem) and a hash of its whole simulator config."""
    config = dataclasses.asdict(grinding_config(cfg.scenario))
    digest = hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()[:10]
    return f"{Path(cfg.scenario).stem}-{digest}"


def _prepare(cfg: ReproduceConfig, cache_dir: Path, progress) -> dict[Any, Path]:
    """Per length its cache file (and ``"recording"``: the simulated recording, when a model trains on it)."""
    from phri.grinding import simulate, window_dataset
    from phri.io import read_recording, write_recording

    tag = f"{_scenario_tag(cfg)}_e{cfg.n_episodes}_s{cfg.seed}"
    length_tag = f"{tag}_n{cfg.n_windows}_f{cfg.n_frames}_{'-'.join(cfg.channels)}"
    paths: dict[Any, Path] = {L: cache_dir / f"length_{_length_key(L)}ms_{length_tag}.npz" for L in cfg.lengths_ms}
    missing = [L for L, p in paths.items() if not p.exists()]
    if cfg.table == 5 and any(_needs_recording(model_kind(m)) or _streamed(cfg, 5, p, m)
                              for m in cfg.models for p in cfg.protocols):
        paths["recording"] = cache_dir / f"recording_{tag}.h5"
    if not missing and ("recording" not in paths or paths["recording"].exists()):
        return paths
    cache_dir.mkdir(parents=True, exist_ok=True)
    if "recording" in paths and paths["recording"].exists():
        recording = read_recording(paths["recording"])
    else:
        with progress(f"simulating episodes ({cfg.scenario})", cfg.n_episodes) as advance:
            recording = simulate(grinding_config(cfg.scenario), n_episodes=cfg.n_episodes, seed=cfg.seed,
                                 progress=advance)
        if "recording" in paths:
            write_recording(recording, paths["recording"], overwrite=True)
    with progress("windows + features per length", len(missing)) as advance:
        for L in missing:
            ws = window_dataset(recording, L, n_windows=cfg.n_windows, seed=cfg.seed)
            prepare_length(ws, paths[L], n_frames=(cfg.n_frames,), channels=list(cfg.channels), seed=cfg.seed,
                           meta={"n_episodes": cfg.n_episodes, "seed": cfg.seed, "scenario": cfg.scenario})
            advance()
    return paths


def run_table(cfg: ReproduceConfig, *, cache_dir: str | Path, backend: str = "local", n_workers: int | None = 2,
              ray_address: str | None = None, progress=_no_progress, store=None) -> dict[str, Any]:
    """Run one table; returns the JSON-ready results (config, cells, tables, selections, timings, versions).

    ``progress(description, total)`` is a context manager yielding ``advance(n=1)``
    (e.g. :func:`phri.cli._apps.progress_bar`). ``store`` (a
    :class:`~phri.experiments.store.CellStore`): each finished training is written there at
    once, and the cells it already holds are taken from it, not trained again.
    """
    from phri.experiments.report import versions

    cfg = cfg.validate()
    t_start = time.perf_counter()
    cache = _prepare(cfg, Path(cache_dir), progress)
    t_prepared = time.perf_counter()
    sweep = {"backend": backend, "n_workers": n_workers, "ray_address": ray_address}
    selections: dict[tuple[float, str], list[str]] = {}
    selection_cells: list[dict] = []
    if cfg.table == 5 and cfg.selection == "ours" and any(model_kind(m).reads == "features" for m in cfg.models):
        selection_cells = _selections(cfg, cache, sweep, progress)
        selections = {(c["length_ms"], c["protocol"]): c["selected"] for c in selection_cells}
    t_selected = time.perf_counter()
    cells = table_cells(cfg, selections, cache)
    results = _train(cells, store, sweep, progress, f"Table {cfg.table} ({cfg.scenario}): trainings")
    t_done = time.perf_counter()
    skipped = [] if cfg.table != 5 else [f"{m} ({model_kind(m).extra} is not importable)" for m in cfg.models
                                         if not model_kind(m).available]
    label_names = load_length(cache[cfg.lengths_ms[0]], [])[1]["label_names"]
    return {
        "table": cfg.table, "scenario": cfg.scenario, "config": dataclasses.asdict(cfg),
        "grinding_config": dataclasses.asdict(grinding_config(cfg.scenario)), "label_names": label_names,
        "sweep": sweep, "resumed_cells": sum(1 for c in results if c.get("resumed")),
        "versions": {**versions(), "aeon": aeon_version()},
        "cells": results, "selections": selection_cells, "skipped": skipped,
        "tables": collect_tables(cfg.table, results),
        "timings_s": {"prepare": t_prepared - t_start, "selection": t_selected - t_prepared,
                      "trainings": t_done - t_selected, "total": t_done - t_start,
                      "mean_fit_per_cell": _mean([c["fit_s"] for c in results if c["table"] == cfg.table])},
    }


def _train(cells: list[dict[str, Any]], store, sweep: dict[str, Any], progress, title: str) -> list[dict[str, Any]]:
    """Every cell's result in order: from ``store`` where it finished before, else trained (and stored at once)."""
    done = [store.get(c) if store is not None else None for c in cells]
    todo = [i for i, r in enumerate(done) if r is None]

    def keep(j: int, result: dict[str, Any]) -> None:
        if store is not None:
            store.put(cells[todo[j]], result)

    with progress(title, len(todo)) as advance:
        fresh = run_sweep(train_cell, [cells[i] for i in todo], progress=advance, on_result=keep, **_sweep_args(sweep))
    trained = set(todo)
    for i, result in zip(todo, fresh):
        done[i] = result
    return [r if i in trained else {**r, "resumed": True} for i, r in enumerate(done)]


def _selections(cfg: ReproduceConfig, cache: dict[float, Path], sweep: dict[str, Any], progress) -> list[dict]:
    """Feature selection per length and protocol on the training windows, cached beside the length files."""
    from phri.experiments.report import write_json

    todo = [{"length_ms": float(L), "protocol": p, "seed": cfg.seed, "cache": str(cache[L])}
            for L in cfg.lengths_ms for p in cfg.protocols]
    files = [Path(c["cache"]).with_suffix(f".selection_{c['protocol']}.json") for c in todo]
    missing = [i for i, f in enumerate(files) if not f.exists()]
    with progress("feature selection (Spearman + RF-RFE)", len(missing)) as advance:     # each written when done
        run_sweep(select_cell, [todo[i] for i in missing], progress=advance,
                  on_result=lambda j, result: write_json(result, files[missing[j]]), **_sweep_args(sweep))
    return [json.loads(f.read_text()) for f in files]


def _sweep_args(sweep: dict[str, Any]) -> dict[str, Any]:
    if sweep["backend"] == "ray":
        return {"backend": "ray", "ray_address": sweep["ray_address"]}
    return {"backend": "local", "n_workers": sweep["n_workers"]}


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def collect_tables(table: int, cells: list[dict[str, Any]]) -> dict[str, dict[float, dict[Any, float]]]:
    """``{protocol: {length_ms: {column: accuracy}}}`` (fractions) from the cells of ``table``."""
    out: dict[str, dict[float, dict[Any, float]]] = {}
    for c in cells:
        if c["table"] == table:
            out.setdefault(c["protocol"], {}).setdefault(c["length_ms"], {})[c["column"]] = c["accuracy"]
    return out
