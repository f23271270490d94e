"""``phri model recalibrate-detector``: a model file's contact detector calibrated afresh by this version's code.

The network, its features and the start-up model are kept as they are; only the detector's settings (plain JSON,
:func:`phri.models.contact_calibration.detector_for_recording`) are replaced, from the training recording, by the code
``phri train`` calibrates them with: on the first passes of the recording given, where ``train`` uses the first passes
of its training part (the episode protocol holds a quarter out), so the two differ on the same file (docs/models.md,
"Rebuilding a shipped model's detector"). This is how a shipped model takes up a detector change without training its network
again (docs/models.md, "The shipped models").
"""

from __future__ import annotations

from pathlib import Path

import typer

from phri.cli._apps import console
from phri.cli.model import model_app
from phri.errors import PhriInputError


def recalibrate_detector(model_path: Path, train: Path, out: Path, *, overwrite: bool = False) -> dict:
    """Write ``out``: the state model of ``model_path`` with its contact detector calibrated on ``train`` (a
    labelled recording at the model's sample rate with the detector's channels and a ``collaborative`` state);
    returns the new detector's settings. Nothing is written when a check fails."""
    from phri.contract import check_wrench_convention
    from phri.io import read_recording
    from phri.models import load_state_model
    from phri.models.contact_calibration import detector_for_recording
    from phri.models.contact_detector import DETECTOR_CHANNELS

    if out.exists() and not overwrite:
        raise PhriInputError("--out", str(out), "a file that does not exist yet (or --overwrite)")
    if not train.is_file():
        raise PhriInputError("--train", str(train), "an existing labelled recording file (.h5 or .csv)")
    model = load_state_model(model_path)
    recording = read_recording(train)     # (both files checked as files first: a bad one is named, never run)
    if getattr(model, "model", None) != "context":
        raise PhriInputError("--model", str(model_path), "a context model file (the kind that carries a contact detector)")
    if float(recording.sample_rate_hz) != float(model.sample_rate_hz):
        raise PhriInputError("--train", f"{train} at {recording.sample_rate_hz:g} Hz",
                             f"a recording at the model's {model.sample_rate_hz:g} Hz")
    if tuple(recording.label_names or ()) != tuple(model.label_names_):
        raise PhriInputError("--train", f"{train} with states {list(recording.label_names or ())}",
                             f"the model's states {list(model.label_names_)}")
    check_wrench_convention(recording, getattr(model, "wrench_convention_", None), where="training recording (--train)")
    detector = detector_for_recording(recording)
    if detector is None:
        raise PhriInputError("--train", str(train), f"a recording with the channels {list(DETECTOR_CHANNELS)} "
                             "and the 'collaborative' state")
    model.contact_detector_ = detector
    run = dict(model.file_extra_.get("training_run") or {})
    run["detector_recalibrated_on"] = str(train)
    model.save(out, overwrite=overwrite, extra={"training_run": run})
    return detector["config"]


@model_app.command("recalibrate-detector")
def recalibrate_detector_cmd(
    model: Path = typer.Option(..., "--model", "-m", help="Context model file (phri train) whose network is kept."),
    train: Path = typer.Option(..., "--train", help="Labelled training recording the detector is calibrated on "
                               "(the model's own training stream)."),
    out: Path = typer.Option(..., "--out", "-o", help="Model file to write."),
    overwrite: bool = typer.Option(False, help="Replace OUT if it exists."),
) -> None:
    """Calibrate MODEL's contact detector afresh on TRAIN (as phri train does) and write it with the same network to OUT."""
    config = recalibrate_detector(model, train, out, overwrite=overwrite)
    console.print(f"wrote {out}: detector threshold {config['threshold']:g}, release level {config['release_level']:g}, "
                  f"force gate {config['onset_force_n']:g} / {config['release_force_n']:g} N")
