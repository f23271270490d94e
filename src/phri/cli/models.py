"""``phri grinding reproduce``: the paper's tables (``phri train | evaluate`` in :mod:`phri.cli.models_train`)."""

from __future__ import annotations

from pathlib import Path

import typer

from phri.cli._apps import console, grinding_app, progress_bar
from phri.errors import PhriInputError


def _csv(text: str | None, cast, field: str) -> tuple | None:
    if text is None:
        return None
    try:
        values = tuple(cast(v.strip()) for v in text.split(",") if v.strip())
    except ValueError as exc:
        raise PhriInputError(field, text, "a comma-separated list") from exc
    if not values:
        raise PhriInputError(field, text, "a non-empty comma-separated list")
    return values


def _protocols(protocol: str) -> tuple[str, ...]:
    if protocol == "both":
        return ("paper", "episode")
    if protocol not in ("paper", "episode"):
        raise PhriInputError("--protocol", protocol, "paper, episode or both")
    return (protocol,)


@grinding_app.command("reproduce")
def reproduce_cmd(
    table: int = typer.Option(5, "--table", "-t", help="Table of the paper: 3, 4 or 5."),
    lengths: str | None = typer.Option(None, "--lengths", help="Window lengths in ms, e.g. 5,10,40 (default: all 11)."),
    protocol: str = typer.Option("both", help="paper (shuffled 3:1), episode (disjoint episodes) or both."),
    episodes: int = typer.Option(40, "--episodes", help="Simulated grinding episodes."),
    seed: int = typer.Option(0, help="Seed of simulation, windows, splits and networks."),
    n_windows: int = typer.Option(14_300, "--n-windows", help="Balanced windows per length."),
    iterations: int = typer.Option(2000, "--iterations", help="Optimiser steps per training of the paper's networks."),
    recommended_iterations: int | None = typer.Option(
        None, "--recommended-iterations", help="Optimiser steps of the recommended context model (default: its own, 12,000)."),
    batch_size: int = typer.Option(256, "--batch-size", help="Mini-batch size; 0 = full batch (step = epoch)."),
    n_frames: int = typer.Option(1, "--n-frames", help="Frames per window fed to the LSTM as steps (1: one vector)."),
    raw_step_ms: float = typer.Option(1.0, "--raw-step-ms", help="Raw LSTM: ms of signal a step (0: one sample)."),
    selection: str = typer.Option("ours", help="Table 5 features: ours (selected on the training windows) or paper."),
    models: str | None = typer.Option(None, "--models", help="Table 5 models (default lstm,lstm-fcn,raw-lstm,minirocket,context)."),
    minirocket_train: int = typer.Option(4000, "--minirocket-train",
                                         help="MiniRocket: training windows drawn (0: all; its ridge CV is O(n p^2))."),
    prefixes: str | None = typer.Option(None, "--prefixes", help="Tables 3-4: k of features 1..k (default 2..13)."),
    online_models: str | None = typer.Option(None, "--online-models", help="Table 5, episode protocol: models also "
                                             "streamed over the held-out passes, every 1 ms decision scored "
                                             "(default: lstm and the recommended model; 'none')."),
    n_workers: int = typer.Option(2, "--n-workers", help="Local worker processes (the machine is shared: 2)."),
    ray: str | None = typer.Option(None, "--ray", help="Run on Ray: auto (a running cluster), ADDRESS, or local."),
    config: str | None = typer.Option(None, "--config", help="Simulator scenarios, comma-separated (varied, "
                                      "paper-setup) or a TOML/JSON file of GrindingConfig overrides (default: all "
                                      "scenarios, side by side)."),
    out_dir: Path = typer.Option(Path("results/reproduce"), "--out-dir", help="Folder of the outputs (new or empty)."),
    overwrite: bool = typer.Option(False, help="Replace the run in OUT_DIR (its old results and figures are removed)."),
    resume: bool = typer.Option(False, help="Continue the run in OUT_DIR: finished cells are kept, not trained again."),
    cache_dir: Path | None = typer.Option(None, "--cache-dir", help="Feature cache (default OUT_DIR/cache)."),
    figure8: bool = typer.Option(True, "--figure8/--no-figure8", help="Also draw Figure 8 (Table 5 LSTM at 5 ms)."),
) -> None:
    """Reproduce Table 3, 4 or 5 (and Figure 8) on simulated data, the paper's value beside ours, per scenario.

    Each finished training is written to OUT_DIR/cells at once; --resume after a kill trains only the rest.
    """
    import dataclasses

    from phri.experiments.scenarios import run_scenarios, write_scenario_outputs
    from phri.experiments.store import open_out_dir
    from phri.experiments.tables import ReproduceConfig, default_scenarios

    kwargs = {}
    if (ls := _csv(lengths, float, "--lengths")) is not None:
        kwargs["lengths_ms"] = tuple(int(v) if v == int(v) else v for v in ls)
    if (ms := _csv(models, str, "--models")) is not None:
        kwargs["models"] = ms
    if (ks := _csv(prefixes, int, "--prefixes")) is not None:
        kwargs["prefixes"] = ks
    if online_models is not None:
        kwargs["online_models"] = () if online_models == "none" else _csv(online_models, str, "--online-models")
    if batch_size < 0:
        raise PhriInputError("--batch-size", batch_size, "a positive whole number, or 0 for full batch")
    if n_workers < 1:
        raise PhriInputError("--n-workers", n_workers, "a positive whole number")
    scenarios = _csv(config, str, "--config") or default_scenarios()
    cfg = ReproduceConfig(table=table, protocols=_protocols(protocol), n_episodes=episodes, seed=seed,
                          n_windows=n_windows, n_iterations=iterations, batch_size=batch_size or None,
                          n_frames=n_frames, raw_step_ms=raw_step_ms, minirocket_max_train=minirocket_train or None,
                          selection=selection, figure8=figure8, recommended_iterations=recommended_iterations, **kwargs)
    configs = [dataclasses.replace(cfg, scenario=s).validate() for s in scenarios]
    # before any work: an out-dir holding another run is refused (or replaced / resumed)
    store = open_out_dir(out_dir, {"configs": [c.settings() for c in configs]}, overwrite=overwrite, resume=resume)
    by_scenario = run_scenarios(cfg, scenarios, cache_dir=cache_dir or out_dir / "cache",
                                backend="ray" if ray else "local", n_workers=n_workers, ray_address=ray,
                                progress=progress_bar, store=store)
    written = write_scenario_outputs(by_scenario, out_dir)
    typer.echo(written["markdown"].read_text())
    resumed = sum(r["resumed_cells"] for r in by_scenario.values())
    console.print((f"{resumed} finished cells taken from {store.folder}; " if resumed else "")
                  + "wrote " + ", ".join(str(p) for p in written.values()))


from phri.cli import models_train  # noqa: E402,F401  (registers train and evaluate)
