"""``phri train | evaluate``: a state classifier for any labelled recording, and its scores.

Thin: the work is :func:`phri.models.workflow.train_state_model` and
:func:`~phri.models.workflow.evaluate_state_model`; the model file
(:meth:`phri.models.StateModel.save`) keeps windowing, features, network and label
names, so ``evaluate`` (and the online classifier) rebuild the whole pipeline from it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

from phri.cli._apps import app, console, grinding_app
from phri.cli._spellings import also_as, notice
from phri.errors import PhriInputError


def print_scores(result: dict[str, Any], title: str) -> None:
    """A rich table of :func:`phri.models.classification_scores` (fractions printed in %)."""
    from rich.table import Table

    table = Table(title=f"{title}: accuracy {100 * result['accuracy']:.1f} % on {result['n_windows']} windows")
    table.add_column("true \\ predicted")
    for name in result["label_names"]:
        table.add_column(name, justify="right")
    table.add_column("precision %", justify="right")
    table.add_column("recall %", justify="right")
    for name, row in zip(result["label_names"], result["confusion"]):
        pc = result["per_class"][name]
        table.add_row(name, *map(str, row), f"{100 * pc['precision']:.1f}", f"{100 * pc['recall']:.1f}")
    console.print(table)


@app.command("train")
@also_as(grinding_app, "grinding train")
def train_cmd(
    recording: list[Path] = typer.Argument(..., help="Labelled recording file(s) (.h5 or .csv), any label names."),
    window_ms: float = typer.Option(..., "--window-ms", "-l", help="Window length in ms (rounded to whole samples, "
                                    "said when it is not one)."),
    out: Path = typer.Option(..., "--out", "-o", help="Model file to write."),
    kind: str | None = typer.Option(None, "--kind", help="A registered model kind: {model_kinds}. Default: "
                                    "context (phri's recommended) on streams whose episodes are >= its 2 s context, "
                                    "lstm (the paper's) on shorter instances."),
    old_kind: str | None = typer.Option(None, "--model", "-m", hidden=True, help="Old spelling of --kind."),
    features: str | None = typer.Option(None, help="'all', feature names (on every channel read) or channel:feature "
                                        "pairs as 'phri select' writes (default the paper's selection)."),
    channels: str = typer.Option("all", help="Comma-separated channel(s) the features (or raw-lstm) read, or 'all' "
                                 "(every channel of the recording)."),
    n_frames: int = typer.Option(1, "--n-frames", help="Frames per window, each an LSTM step."),
    raw_step_ms: float = typer.Option(1.0, "--raw-step-ms", help="raw-lstm: ms of signal a step (0: one sample)."),
    iterations: int | None = typer.Option(None, "--iterations", help="Optimiser steps (default: the kind's own, "
                                          "2,000 for the LSTMs, 12,000 for context)."),
    batch_size: int | None = typer.Option(None, "--batch-size", help="Mini-batch size; 0 = full batch; default: "
                                          "auto, 256 or fewer on small sets and long windows (docs/models.md)."),
    n_windows: int | None = typer.Option(None, "--n-windows", help="Windows drawn from the recordings (default "
                                         "14,300, or the most the data allow if fewer)."),
    balance: bool = typer.Option(True, "--balance/--no-balance", help="Draw the same number of windows per class "
                                 "(the paper's), or as they come."),
    seed: int = typer.Option(0, help="Seed of the window draw, the split and the network."),
    protocol: str = typer.Option("episode", help="Held-out test part: episode (whole episodes held out), paper (the paper's windows shuffled, 25 % held out: only when asked), or none (train on all windows, no test scores)."),
    onnx: Path | None = typer.Option(None, "--onnx", help="Also export the network to ONNX (checked against PyTorch)."),
    overwrite: bool = typer.Option(False, help="Replace OUT (and the ONNX file) if they exist."),
) -> None:
    """Train a state classifier on labelled recordings and save it as one model file."""
    from phri.cli.imports import warnings_as_notes
    from phri.models import model_kinds
    from phri.models.workflow import TRAIN_PROTOCOLS, read_labelled, train_state_model

    if old_kind is not None:  # `-m/--model` is the model file everywhere; here it was the kind
        if kind is not None or old_kind not in model_kinds(savable=True):
            raise PhriInputError("--model", old_kind, f"--kind KIND, one of {model_kinds(savable=True)} (the model "
                                 "file train writes is -o/--out)")
        notice("phri train --model KIND", "phri train --kind KIND")
        kind = old_kind
    if kind is not None and kind not in model_kinds(savable=True):
        raise PhriInputError("--kind", kind, f"one of {model_kinds(savable=True)}")
    if protocol not in TRAIN_PROTOCOLS:
        raise PhriInputError("--protocol", protocol, " or ".join(TRAIN_PROTOCOLS))
    if window_ms <= 0:
        raise PhriInputError("--window-ms", window_ms, "a positive length in ms")
    if (iterations is not None and iterations < 1) or (batch_size or 0) < 0:
        raise PhriInputError("--iterations/--batch-size", (iterations, batch_size), "iterations >= 1, batch size >= 0")
    if n_windows is not None and n_windows < 1:
        raise PhriInputError("--n-windows", n_windows, "a positive whole number (or leave it out: as many as fit)")
    from phri.cli._validate import check_output

    check_output(out, overwrite=overwrite, field="--out")                   # both refused before the training
    check_output(onnx, overwrite=overwrite, field="--onnx", suffixes=(".onnx",))
    with warnings_as_notes():
        rec = read_labelled(recording)
        run = train_state_model(rec, window_ms, model=kind, features=features,
                                channels=None if channels.strip() == "all" else channels, n_frames=n_frames,
                                raw_step_ms=raw_step_ms, n_windows=n_windows, balance=balance, protocol=protocol,
                                seed=seed, log=lambda line: console.print(line, highlight=False, soft_wrap=True),
                                model_params={"verbose": True,
                                              **({} if iterations is None else {"n_iterations": iterations}),
                                              **({} if batch_size is None else {"batch_size": batch_size or None})})
        if run.test_scores is not None:
            print_scores(run.test_scores, f"held-out test ({run.info['protocol']})")
        sm = run.model
        sm.save(out, overwrite=overwrite, extra={"training_run": {"recordings": [str(p) for p in recording], **run.info}})
    console.print(f"wrote {out}: {sm.model}, {run.windows!r}, labels {list(sm.label_names_)}", highlight=False,
                  soft_wrap=True)
    if onnx is not None:
        _export(sm, onnx, _model_windows(sm, rec, run), overwrite)


def _model_windows(sm, rec, run):
    """Up to 64 windows of the model's own length (a context model reads 2 s, not the --window-ms windows)."""
    if sm.n_timesteps_in_ == run.windows.n_timesteps:
        return run.windows.X[:64]
    from phri.windows import make_windows

    bound = sm.bind_recording(rec)
    return make_windows(bound, sm.window_ms, hop_ms=sm.window_ms / 4, labelling="last").X[:64]


def _export(sm, path: Path, X, overwrite: bool) -> None:
    from phri.models.export import export_state_model_onnx

    diff = export_state_model_onnx(sm, path, X, overwrite=overwrite)
    if diff is None:
        console.print(f"wrote {path} (onnxruntime not installed: not checked against PyTorch)")
    else:
        console.print(f"wrote {path}: max |ONNX - PyTorch| probability difference {diff:.2e} on {len(X)} windows",
                      soft_wrap=True)


@app.command("evaluate")
@also_as(grinding_app, "grinding evaluate")
def evaluate_cmd(
    model_file: Path = typer.Argument(..., help="Model file written by 'phri train'."),
    recording: list[Path] = typer.Argument(..., help="Labelled recording file(s) to score on."),
    hop_ms: float | None = typer.Option(None, "--hop-ms", help="Window hop in ms (default: the window, no overlap; "
                                          "1 ms for a long-context kind such as context, which scores every hop's newest sample)."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Write the scores as JSON."),
    overwrite: bool = typer.Option(False, help="Replace OUT if it exists."),
    resample: bool = typer.Option(False, "--resample", help="Resample a recording at another rate to the model's "
                                  "(linear interpolation; default: another rate is an error)."),
) -> None:
    """Score a saved classifier on labelled recordings: accuracy, per-class precision/recall, confusion matrix."""
    from phri.cli.imports import warnings_as_notes
    from phri.models import load_state_model
    from phri.models.workflow import evaluate_state_model, read_labelled

    from phri.cli._validate import check_output

    if not model_file.is_file():
        raise PhriInputError("MODEL_FILE", str(model_file), "an existing model file")
    check_output(out, overwrite=overwrite, field="--out", suffixes=(".json",))   # before the scoring
    with warnings_as_notes():
        result = evaluate_state_model(load_state_model(model_file), read_labelled(recording), hop_ms=hop_ms,
                                      resample=resample)
    result.update(model_file=str(model_file), recordings=[str(p) for p in recording])
    print_scores(result, str(model_file))
    if out is not None:
        from phri.experiments.report import write_json

        write_json(result, out)
        console.print(f"wrote {out}")
    typer.echo(json.dumps({"accuracy": result["accuracy"], "n_windows": result["n_windows"]}))
