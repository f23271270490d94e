"""Train and score a state model on labelled recordings: what ``phri grinding train | evaluate`` run.

:func:`train_state_model` draws the balanced window data set of one length from
any labelled recording (:func:`phri.windows.sample_windows`), holds out a test
part by protocol, fits a :class:`~phri.models.StateModel` of any registered kind
and scores it; :func:`evaluate_state_model` scores a fitted (or loaded) model on
the grid windows of other recordings, mapping the recording's label names onto
the model's by name. Scores are fractions (:mod:`phri.models.metrics`).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from phri.errors import PhriInputError
from phri.features import FEATURE_NAMES, PAPER_SELECTION
from phri.models.metrics import classification_scores
from phri.models.pipeline import StateModel
from phri.models.registry import model_kind
from phri.recording import Recording
from phri.windows import PROTOCOLS, WindowSet, make_windows, sample_windows, split_indices

__all__ = ["TrainedStateModel", "read_labelled", "train_state_model", "evaluate_state_model", "TRAIN_PROTOCOLS"]

#: Held-out test part of :func:`train_state_model`: the two protocols, or ``"none"`` (train on everything).
TRAIN_PROTOCOLS = (*PROTOCOLS, "none")


@dataclasses.dataclass(frozen=True, eq=False)
class TrainedStateModel:
    """What :func:`train_state_model` returns: the fitted model, the run's description and its test scores."""

    model: StateModel
    info: dict[str, Any]                       # protocol, seed, window counts, test scores (saved in the model file)
    test_scores: dict[str, Any] | None         # classification_scores on the held-out windows; None with "none"
    windows: WindowSet                         # the balanced window set (train and test parts)
    train: np.ndarray                          # its training indices
    test: np.ndarray                           # its held-out indices


def read_labelled(paths: Sequence[str | os.PathLike]) -> Recording:
    """Read and concatenate labelled recordings (``.h5`` / ``.csv``); a clear error when one is missing or unlabelled."""
    from phri.io import read_recording

    for p in paths:
        if not Path(p).exists():
            raise PhriInputError("RECORDING", str(p), "an existing .h5 or .csv recording")
    rec = Recording.concatenate([read_recording(p) for p in paths])
    if rec.labels is None:
        raise PhriInputError("RECORDING", [str(p) for p in paths], "a labelled recording (labels + label names)")
    return rec


def train_state_model(recording: Recording, window_ms: float, *, model: str = "lstm",
                      features: Sequence[str] | None = None, channels: str | Sequence[str] = "fz_n", n_frames: int = 1,
                      raw_step_ms: float = 1.0, model_params: dict[str, Any] | None = None, n_windows: int = 14_300,
                      protocol: str = "paper", seed: int = 0) -> TrainedStateModel:
    """Fit a :class:`StateModel` on the balanced windows of ``recording`` and score it on a held-out part.

    ``protocol``: ``"paper"`` (windows shuffled 3:1), ``"episode"`` (disjoint episodes) or ``"none"``.
    ``features`` default to the paper's selection. ``seed`` seeds the window draw, the split and the network.
    """
    model_kind(model)                                     # PhriInputError naming the registered kinds
    if protocol not in TRAIN_PROTOCOLS:
        raise PhriInputError("protocol", protocol, f"one of {TRAIN_PROTOCOLS}")
    if not window_ms > 0:
        raise PhriInputError("window_ms", window_ms, "a positive length in ms")
    names = list(PAPER_SELECTION) if features is None else list(features)
    if bad := [f for f in names if f not in FEATURE_NAMES]:
        raise PhriInputError("features", bad, f"names among {list(FEATURE_NAMES)}")
    ws = sample_windows(recording, window_ms, n_windows, seed=seed, balance=True, labelling="pure")
    if protocol == "none":
        train, test = np.arange(ws.n_windows), np.array([], dtype=int)
    else:
        train, test = split_indices(ws, protocol, seed=seed)
    sm = StateModel(model=model, features=names, channels=channels, n_frames=n_frames, raw_step_ms=raw_step_ms,
                    model_params=model_params, random_state=seed).fit_windows(ws.subset(train))
    info: dict[str, Any] = {"protocol": protocol, "seed": seed, "n_windows": int(ws.n_windows),
                            "n_train": int(train.size)}
    scores = None
    if test.size:
        scores = classification_scores(ws.y[test], sm.predict(ws.X[test]), list(sm.label_names_))
        info["test"] = scores
    return TrainedStateModel(model=sm, info=info, test_scores=scores, windows=ws, train=train, test=test)


def evaluate_state_model(model: StateModel, recording: Recording, *, hop_ms: float | None = None) -> dict[str, Any]:
    """Scores of ``model`` on the grid windows of ``recording`` (``hop_ms`` default: the window, no overlap).

    The recording's labels are mapped onto the model's label names **by name**; a
    state the model does not know, or a channel it needs that the recording lacks,
    is a clear error.
    """
    if model.window_ms is None:
        raise PhriInputError("model", "no window length", "a model that records its window length (fit_windows)")
    known = list(model.label_names_)
    if unknown := [n for n in (recording.label_names or ()) if n not in known]:
        raise PhriInputError("label_names", unknown, f"states the model knows: {known}")
    if missing := [c for c in (model.channel_names or ()) if c not in recording.channels]:
        raise PhriInputError("channels", missing, f"the model's channels {list(model.channel_names)} in the recording")
    ws = make_windows(recording, model.window_ms, hop_ms=hop_ms,
                      channels=list(model.channel_names) if model.channel_names else None)
    if ws.n_windows == 0:
        raise PhriInputError("recording", f"{recording.n_samples} samples",
                             f"at least one labelled {model.window_ms:g} ms window")
    y = np.array([known.index(recording.label_names[k]) for k in ws.y])   # the recording's labels -> the model's
    result = classification_scores(y, np.asarray(model.predict(ws.X)), known)
    result["window_ms"] = model.window_ms
    return result
