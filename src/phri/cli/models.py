"""``phri grinding reproduce | train | evaluate``: the paper's tables, and a classifier for any recording."""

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
    iterations: int = typer.Option(2000, "--iterations", help="Optimiser steps per training."),
    batch_size: int = typer.Option(256, "--batch-size", help="Mini-batch size; 0 = full batch (step = epoch)."),
    n_frames: int = typer.Option(1, "--n-frames", help="Frames per window fed to the LSTM as steps (1: one vector)."),
    raw_step_ms: float = typer.Option(1.0, "--raw-step-ms", help="Raw LSTM: ms of signal a step (0: one sample)."),
    selection: str = typer.Option("ours", help="Table 5 features: ours (selected on the training windows) or paper."),
    models: str | None = typer.Option(None, "--models", help="Table 5 models (default lstm,lstm-fcn,raw-lstm,minirocket)."),
    minirocket_train: int = typer.Option(4000, "--minirocket-train",
                                         help="MiniRocket: training windows drawn (0: all; its ridge CV is O(n p^2))."),
    prefixes: str | None = typer.Option(None, "--prefixes", help="Tables 3-4: k of features 1..k (default 2..13)."),
    n_workers: int = typer.Option(2, "--n-workers", help="Local worker processes (the machine is shared: 2)."),
    ray: str | None = typer.Option(None, "--ray", help="Run on Ray: auto (a running cluster), ADDRESS, or local."),
    out_dir: Path = typer.Option(Path("results/reproduce"), "--out-dir", help="Folder of the outputs."),
    cache_dir: Path | None = typer.Option(None, "--cache-dir", help="Feature cache (default OUT_DIR/../cache)."),
    figure8: bool = typer.Option(True, "--figure8/--no-figure8", help="Also draw Figure 8 (Table 5 LSTM at 5 ms)."),
) -> None:
    """Reproduce Table 3, 4 or 5 (and Figure 8) on simulated data, the paper's value beside ours."""
    from phri.experiments.outputs import write_outputs
    from phri.experiments.tables import ReproduceConfig, run_table

    kwargs = {}
    if (ls := _csv(lengths, float, "--lengths")) is not None:
        kwargs["lengths_ms"] = tuple(int(v) if v == int(v) else v for v in ls)
    if (ms := _csv(models, str, "--models")) is not None:
        kwargs["models"] = ms
    if (ks := _csv(prefixes, int, "--prefixes")) is not None:
        kwargs["prefixes"] = ks
    if batch_size < 0:
        raise PhriInputError("--batch-size", batch_size, "a positive whole number, or 0 for full batch")
    if n_workers < 1:
        raise PhriInputError("--n-workers", n_workers, "a positive whole number")
    cfg = ReproduceConfig(table=table, protocols=_protocols(protocol), n_episodes=episodes, seed=seed,
                          n_windows=n_windows, n_iterations=iterations, batch_size=batch_size or None,
                          n_frames=n_frames, raw_step_ms=raw_step_ms, minirocket_max_train=minirocket_train or None,
                          selection=selection, figure8=figure8,
                          **kwargs).validate()
    results = run_table(cfg, cache_dir=cache_dir or out_dir.parent / "cache", backend="ray" if ray else "local",
                        n_workers=n_workers, ray_address=ray, progress=progress_bar)
    written = write_outputs(results, out_dir)
    typer.echo((out_dir / f"table{table}.md").read_text())
    console.print("wrote " + ", ".join(str(p) for p in written.values()))


from phri.cli import models_train  # noqa: E402,F401  (registers train and evaluate)
