"""``phri grinding train | evaluate``: a state classifier for any labelled recording, and its scores.

The recordings may be simulated or a user's own CSV/HDF5 with their own label
names; the model file (:meth:`phri.grinding.state_model.StateModel.save`) keeps
windowing, features, network and label names, so ``evaluate`` (and the online
classifier) rebuild the whole pipeline from it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import typer

from phri.cli._apps import console, grinding_app
from phri.errors import PhriInputError

MODELS = ("lstm", "lstm-fcn", "raw-lstm")


def _read(recordings: list[Path]):
    from phri.io import read_recording
    from phri.recording import Recording

    for p in recordings:
        if not Path(p).exists():
            raise PhriInputError("RECORDING", str(p), "an existing .h5 or .csv recording")
    rec = Recording.concatenate([read_recording(p) for p in recordings])
    if rec.labels is None:
        raise PhriInputError("RECORDING", [str(p) for p in recordings], "a labelled recording (labels + label names)")
    return rec


def scores(y_true: np.ndarray, y_pred: np.ndarray, label_names: list[str]) -> dict[str, Any]:
    """Accuracy, per-class precision/recall/support and the confusion matrix (rows true, columns predicted)."""
    from sklearn.metrics import confusion_matrix, precision_recall_fscore_support

    labels = list(range(len(label_names)))
    precision, recall, _, support = precision_recall_fscore_support(y_true, y_pred, labels=labels, zero_division=0)
    return {"accuracy": float(100.0 * np.mean(y_true == y_pred)), "n_windows": int(y_true.size),
            "per_class": {name: {"precision": float(100 * p), "recall": float(100 * r), "support": int(s)}
                          for name, p, r, s in zip(label_names, precision, recall, support)},
            "confusion": confusion_matrix(y_true, y_pred, labels=labels).tolist(), "label_names": list(label_names)}


def print_scores(result: dict[str, Any], title: str) -> None:
    from rich.table import Table

    table = Table(title=f"{title}: accuracy {result['accuracy']:.1f} % on {result['n_windows']} windows")
    table.add_column("true \\ predicted")
    for name in result["label_names"]:
        table.add_column(name, justify="right")
    table.add_column("precision %", justify="right")
    table.add_column("recall %", justify="right")
    for name, row in zip(result["label_names"], result["confusion"]):
        pc = result["per_class"][name]
        table.add_row(name, *map(str, row), f"{pc['precision']:.1f}", f"{pc['recall']:.1f}")
    console.print(table)


@grinding_app.command("train")
def train_cmd(
    recording: list[Path] = typer.Argument(..., help="Labelled recording file(s) (.h5 or .csv), any label names."),
    window_ms: float = typer.Option(..., "--window-ms", "-l", help="Window length in ms."),
    out: Path = typer.Option(..., "--out", "-o", help="Model file to write."),
    model: str = typer.Option("lstm", "--model", "-m", help="lstm, lstm-fcn or raw-lstm."),
    features: str | None = typer.Option(None, help="Comma-separated features (default the paper's selection)."),
    channels: str = typer.Option("fz_n", help="Comma-separated channel(s) the features (or raw-lstm) read."),
    n_frames: int = typer.Option(1, "--n-frames", help="Frames per window, each an LSTM step."),
    raw_step_ms: float = typer.Option(1.0, "--raw-step-ms", help="raw-lstm: ms of signal a step (0: one sample)."),
    iterations: int = typer.Option(2000, "--iterations", help="Optimiser steps."),
    batch_size: int = typer.Option(256, "--batch-size", help="Mini-batch size; 0 = full batch."),
    n_windows: int = typer.Option(14_300, "--n-windows", help="Balanced windows drawn from the recordings."),
    seed: int = typer.Option(0, help="Seed of the window draw, the split and the network."),
    protocol: str = typer.Option("paper", help="Held-out test part: paper (shuffled 3:1), episode, or none."),
    onnx: Path | None = typer.Option(None, "--onnx", help="Also export the network to ONNX (checked against PyTorch)."),
    overwrite: bool = typer.Option(False, help="Replace OUT (and the ONNX file) if they exist."),
) -> None:
    """Train a state classifier on labelled recordings and save it as one model file."""
    from phri.experiments.data import split_indices
    from phri.features import FEATURE_NAMES, PAPER_SELECTION
    from phri.grinding import window_dataset
    from phri.grinding.state_model import StateModel

    if model not in MODELS:
        raise PhriInputError("--model", model, f"one of {MODELS}")
    if protocol not in ("paper", "episode", "none"):
        raise PhriInputError("--protocol", protocol, "paper, episode or none")
    if window_ms <= 0:
        raise PhriInputError("--window-ms", window_ms, "a positive length in ms")
    if iterations < 1 or batch_size < 0:
        raise PhriInputError("--iterations/--batch-size", (iterations, batch_size), "iterations >= 1, batch size >= 0")
    names = list(PAPER_SELECTION) if features is None else [f.strip() for f in features.split(",") if f.strip()]
    if bad := [f for f in names if f not in FEATURE_NAMES]:
        raise PhriInputError("--features", bad, f"names among {list(FEATURE_NAMES)}")
    if not out.parent.exists():
        raise PhriInputError("--out", str(out), "a path in an existing folder")
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} exists (use --overwrite)")
    chans = tuple(c.strip() for c in channels.split(",") if c.strip())
    rec = _read(recording)
    ws = window_dataset(rec, window_ms, n_windows=n_windows, seed=seed)
    train, test = (np.arange(ws.n_windows), np.array([], dtype=int)) if protocol == "none" else \
        split_indices(ws, protocol, seed=seed)
    sm = StateModel(model=model, features=names, channels=chans[0] if len(chans) == 1 else chans, n_frames=n_frames,
                    raw_step_ms=raw_step_ms,
                    model_params={"n_iterations": iterations, "batch_size": batch_size or None, "verbose": True},
                    random_state=seed)
    sm.fit_windows(ws.subset(train))
    info: dict[str, Any] = {"recordings": [str(p) for p in recording], "protocol": protocol, "seed": seed,
                            "n_windows": int(ws.n_windows), "n_train": int(train.size)}
    if test.size:
        info["test"] = scores(ws.y[test], sm.predict(ws.X[test]), list(sm.label_names_))
        print_scores(info["test"], f"held-out test ({protocol})")
    sm.save(out, overwrite=overwrite, extra={"training_run": info})
    console.print(f"wrote {out}: {model}, {window_ms:g} ms, labels {list(sm.label_names_)}")
    if onnx is not None:
        _export(sm, onnx, ws.X[: min(64, ws.n_windows)], overwrite)


def _export(sm, path: Path, X: np.ndarray, overwrite: bool) -> None:
    import importlib.util

    from phri.models import export_onnx, onnx_max_abs_diff

    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists (use --overwrite)")
    if importlib.util.find_spec("onnx") is None:
        raise PhriInputError("--onnx", str(path), "the onnx package installed (pip install 'phri[onnx]')")
    if path.exists():
        path.unlink()
    export_onnx(sm.classifier_, path)
    if importlib.util.find_spec("onnxruntime") is None:
        console.print(f"wrote {path} (onnxruntime not installed: not checked against PyTorch)")
        return
    diff = onnx_max_abs_diff(sm.classifier_, path, sm._inputs(X))
    console.print(f"wrote {path}: max |ONNX - PyTorch| probability difference {diff:.2e} on {len(X)} windows", soft_wrap=True)
    if not diff < 1e-4:
        raise PhriInputError("--onnx", f"difference {diff:.2e}", "ONNX probabilities within 1e-4 of PyTorch's")


@grinding_app.command("evaluate")
def evaluate_cmd(
    model_file: Path = typer.Argument(..., help="Model file written by 'phri grinding train'."),
    recording: list[Path] = typer.Argument(..., help="Labelled recording file(s) to score on."),
    hop_ms: float | None = typer.Option(None, "--hop-ms", help="Window hop in ms (default: the window, no overlap)."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Write the scores as JSON."),
) -> None:
    """Score a saved classifier on labelled recordings: accuracy, per-class precision/recall, confusion matrix."""
    from phri.grinding.state_model import load_state_model
    from phri.windows import make_windows

    if not model_file.exists():
        raise PhriInputError("MODEL_FILE", str(model_file), "an existing model file")
    sm = load_state_model(model_file)
    if sm.window_ms is None:
        raise PhriInputError("MODEL_FILE", str(model_file), "a model that records its window length (fit_windows)")
    rec = _read(recording)
    known = list(sm.label_names_)
    if unknown := [n for n in rec.label_names if n not in known]:
        raise PhriInputError("label_names", unknown, f"states the model knows: {known}")
    missing = [c for c in (sm.channel_names or ()) if c not in rec.channels]
    if missing:
        raise PhriInputError("channels", missing, f"the model's channels {list(sm.channel_names)} in the recording")
    ws = make_windows(rec, sm.window_ms, hop_ms=hop_ms, channels=list(sm.channel_names) if sm.channel_names else None)
    if ws.n_windows == 0:
        raise PhriInputError("RECORDING", [str(p) for p in recording], f"at least one labelled {sm.window_ms:g} ms window")
    y = np.array([known.index(rec.label_names[k]) for k in ws.y])      # the recording's labels -> the model's
    result = scores(y, np.asarray(sm.predict(ws.X)), known)
    result.update(model_file=str(model_file), recordings=[str(p) for p in recording], window_ms=sm.window_ms)
    print_scores(result, str(model_file))
    if out is not None:
        from phri.experiments.report import write_json

        write_json(result, out)
        console.print(f"wrote {out}")
    typer.echo(json.dumps({"accuracy": result["accuracy"], "n_windows": result["n_windows"]}))
