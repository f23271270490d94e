"""The sweep workers: one training (a table cell) or one feature selection, on a cached length file.

Cells are JSON-able dicts (they travel to pool processes and Ray tasks); each
worker reads the length's ``.npz`` of :mod:`phri.experiments.data`, so no window
array is pickled between processes.

A training cell::

    {"cache": ".../length_5ms.npz", "protocol": "paper" | "episode",
     "model": a registered model kind ("lstm", "lstm-fcn", "raw-lstm", "minirocket", ...),
     "features": [...] (feature models), "n_frames": 1, "model_params": {...}, "seed": 0,
     "max_train": 4000 (optional: fit on that many training windows, drawn by seed), ...}

Two kinds of model do not read the cached windows; both get the cached recording
(``"recording"``):

* ``"fit": "instants"`` - a kind trained from a recording (:attr:`phri.models.ModelKind.fit_recording`,
  the recommended causal-context model, whose 2 s of history per instant would not fit in a
  window set): it is fitted on the recording with labels kept only at the end instants of the
  cell's *training* windows, so it learns exactly the training windows' states with all the
  causal context behind them, and scored on the windows of the same model length that end at
  the *test* windows' end instants. Instants with less than a full context since the start of
  the recording (the first 2 s of the first pass) are left out on both sides; ``n_test`` counts
  what was scored.
* ``"fit": "workflow"`` - another feature set: trained as ``phri grinding train`` trains it,
  :func:`phri.models.workflow.train_state_model` (the balanced windows drawn with the same seed,
  split by the same protocol).

Any other keys (``table``, ``scenario``, ``length_ms``, ``column``) are passed through to the result.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from phri.experiments.data import load_length
from phri.models.metrics import confusion_matrix
from phri.models.registry import model_kind

__all__ = ["select_cell", "train_cell"]


def _inputs(cell: dict[str, Any]) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, Any]]:
    protocol = cell["protocol"]
    raw = model_kind(cell["model"]).reads == "raw"      # raw windows of the feature channel(s), or features per frame
    keys = ["y", f"train_{protocol}", f"test_{protocol}", "raw" if raw else f"features_f{cell.get('n_frames', 1)}"]
    arrays, info = load_length(cell["cache"], keys)
    if raw:
        return arrays["raw"], arrays, info
    index = [info["feature_names"].index(f) for f in cell["features"]]
    return arrays[f"features_f{cell.get('n_frames', 1)}"][:, index, :], arrays, info   # (n, n_features, n_frames)


def _estimator(cell: dict[str, Any]):
    kind = model_kind(cell["model"])
    params = _params(cell)
    if "random_state" in kind.parameter_names():
        params.setdefault("random_state", cell.get("seed", 0))
    return kind.build(**params)


def _result(cell: dict[str, Any], confusion: np.ndarray, **extra) -> dict[str, Any]:
    """The cell's settings (less its input paths) with its accuracy, confusion matrix (rows: true) and ``extra``."""
    confusion = np.asarray(confusion)
    out = {k: v for k, v in cell.items() if k not in ("cache", "recording")}
    n_test = int(confusion.sum())
    out.update(accuracy=float(np.trace(confusion) / n_test) if n_test else None, confusion=confusion.tolist(),
               n_test=n_test, **extra)
    out["predict_us_per_window"] = 1e6 * out["predict_s"] / max(n_test, 1) if out.get("predict_s") else None
    return out


def _params(cell: dict[str, Any]) -> dict[str, Any]:
    params = dict(cell.get("model_params") or {})
    if "device" in model_kind(cell["model"]).parameter_names():
        params.setdefault("device", "cpu")
    return params


def _train_at_instants(cell: dict[str, Any]) -> dict[str, Any]:
    import dataclasses
    import inspect

    from phri.io import read_recording
    from phri.recording import UNLABELLED

    kind = model_kind(cell["model"])
    protocol = cell["protocol"]
    arrays, info = load_length(cell["cache"], ["y", "start", f"train_{protocol}", f"test_{protocol}"])
    rec = read_recording(cell["recording"])
    ends = arrays["start"] + info["n_timesteps"] - 1                  # each window's newest sample
    train, test = arrays[f"train_{protocol}"], arrays[f"test_{protocol}"]
    labels = np.full(rec.n_samples, UNLABELLED, dtype=np.int64)
    labels[ends[train]] = arrays["y"][train]                          # the training windows' states, nothing else
    options = {"model_params": _params(cell), "seed": cell.get("seed", 0), "n_per_class": int(train.size)}
    accepted = inspect.signature(kind.fit_recording).parameters
    t0 = time.perf_counter()
    model = kind.fit_recording(dataclasses.replace(rec, labels=labels),
                               **{k: v for k, v in options.items() if k in accepted})
    fit_s = time.perf_counter() - t0
    T = int(model.n_timesteps_in_)
    test = test[ends[test] >= T - 1]                                  # a full context behind the instant
    samples = np.ascontiguousarray(rec.samples, dtype=np.float32)
    predicted = np.empty(test.size, dtype=np.int64)
    t0 = time.perf_counter()
    for a in range(0, test.size, 128):                                # (128, channels, T) at a time: 2 s windows are big
        chunk = ends[test[a:a + 128]]
        X = np.stack([samples[e - T + 1:e + 1].T for e in chunk])
        predicted[a:a + chunk.size] = model.predict(X)
    predict_s = time.perf_counter() - t0
    n_train = len(getattr(model, "training_instants_", np.flatnonzero(labels[T - 1:] >= 0)))
    return _result(cell, confusion_matrix(arrays["y"][test], predicted, len(info["label_names"])), n_train=n_train,
                   fit_s=fit_s, predict_s=predict_s, n_inputs=None, context_samples=T,
                   n_iterations_run=int(getattr(model.classifier_, "n_iter_", 0) or 0)), model


def _train_with_workflow(cell: dict[str, Any]) -> dict[str, Any]:
    from phri.io import read_recording
    from phri.models.workflow import train_state_model

    recording = read_recording(cell["recording"])
    t0 = time.perf_counter()
    trained = train_state_model(recording, cell["length_ms"], model=cell["model"], model_params=_params(cell),
                                n_windows=cell["n_windows"], protocol=cell["protocol"], seed=cell.get("seed", 0))
    fit_s = time.perf_counter() - t0                   # windows, the kind's features, training and the test scores
    return _result(cell, np.asarray(trained.test_scores["confusion"]), n_train=int(trained.train.size), fit_s=fit_s,
                   predict_s=None, n_inputs=None,
                   n_iterations_run=int(getattr(trained.model.classifier_, "n_iter_", 0) or 0)), trained.model


def _state_model(cell: dict[str, Any], info: dict[str, Any]):
    """The :class:`~phri.models.StateModel` a cell trains when it is also streamed (the same network, tested)."""
    from phri.features import PAPER_SELECTION
    from phri.models import StateModel

    return StateModel(model=cell["model"], features=cell["features"] or list(PAPER_SELECTION),
                      channels=list(info["channels"]), n_frames=cell.get("n_frames", 1), window_ms=info["window_ms"],
                      sample_rate_hz=info["sample_rate_hz"], channel_names=tuple(info["channels"]),
                      model_params=_params(cell), random_state=cell.get("seed", 0))


def _train_on_cache(cell: dict[str, Any]) -> tuple[dict[str, Any], Any]:
    X, arrays, info = _inputs(cell)
    y = arrays["y"]
    train, test = arrays[f"train_{cell['protocol']}"], arrays[f"test_{cell['protocol']}"]
    if cell.get("max_train") and train.size > cell["max_train"]:        # a random draw; the test set stays whole
        train = np.sort(np.random.default_rng(cell.get("seed", 0)).choice(train, cell["max_train"], replace=False))
    if cell.get("online"):              # a whole StateModel on the raw windows, to stream it afterwards
        X = load_length(cell["cache"], ["raw"])[0]["raw"]
        estimator = _state_model(cell, info)
        fit = lambda: estimator.fit(X[train], y[train], label_names=info["label_names"])  # noqa: E731
    else:
        estimator = _estimator(cell)
        fit = lambda: estimator.fit(X[train], y[train])  # noqa: E731
    t0 = time.perf_counter()
    fit()
    fit_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    predicted = np.asarray(estimator.predict(X[test]))
    predict_s = time.perf_counter() - t0
    n_classes = len(info["label_names"]) or int(y.max()) + 1
    out = _result(cell, confusion_matrix(y[test], predicted, n_classes), n_train=int(train.size),
                  n_inputs=list(X.shape[1:]), fit_s=fit_s, predict_s=predict_s,
                  n_iterations_run=int(getattr(getattr(estimator, "classifier_", estimator), "n_iter_", 0) or 0))
    training = getattr(getattr(estimator, "classifier_", estimator), "training_", None)
    if training is not None:    # the optimiser loop alone (fit_s also holds standardisation and set-up)
        out["train_loop_s"] = float(training.duration_s)
    return out, estimator


#: The continuous scores a streamed cell reports (:func:`phri.online.scoring.continuous_scores`).
ONLINE_KEYS = ("per_decision_accuracy", "accuracy_away_from_transitions", "human_reaction_ms_p50",
               "human_reaction_ms_p95", "joins", "joins_missed", "false_collaborative_per_min_near",
               "false_collaborative_per_min_elsewhere", "decision_latency_us_p99", "per_class_recall")


def _online(cell: dict[str, Any], model) -> dict[str, Any]:
    """``model`` on the cell's held-out passes, streamed back to back through the online classifier, every
    1 ms decision scored."""
    from phri.io import read_recording
    from phri.online import OnlineClassifier
    from phri.online.evaluate import stream_recording
    from phri.online.scoring import continuous_scores
    from phri.recording import Recording

    arrays, _ = load_length(cell["cache"], ["episode", f"test_{cell['protocol']}"])
    held_out = np.unique(arrays["episode"][arrays[f"test_{cell['protocol']}"]])
    rec = read_recording(cell["recording"])
    stream = Recording.concatenate([rec.episode_recording(int(e)) for e in held_out])
    t0 = time.perf_counter()
    clf = OnlineClassifier(model)
    trace = stream_recording(clf, stream)
    scores = continuous_scores(trace, stream.labels, stream.sample_rate_hz, episode=stream.episode)
    return {**{k: scores[k] for k in ONLINE_KEYS}, "n_passes": int(held_out.size), "n_decisions": trace.n_decisions,
            "path": clf.path_.name, "stream_s": time.perf_counter() - t0}


def train_cell(cell: dict[str, Any]) -> dict[str, Any]:
    """Train one model on one length and protocol; accuracy (a fraction), confusion matrix and timings.

    With ``"online": True`` (and ``"recording"``) the fitted model is then streamed through the
    online classifier over the cell's held-out passes and ``result["online"]`` holds the
    continuous scores (:data:`ONLINE_KEYS`).
    """
    if cell.get("fit") == "instants":
        out, model = _train_at_instants(cell)
    elif cell.get("fit") == "workflow":
        out, model = _train_with_workflow(cell)
    else:
        out, model = _train_on_cache(cell)
    if cell.get("online"):
        out["online"] = _online(cell, model)
    return out


def select_cell(cell: dict[str, Any]) -> dict[str, Any]:
    """Run the paper's feature selection (Spearman + RF-RFE) on the training windows of one length and protocol."""
    from phri.features import FeatureMatrix, select_features

    protocol = cell["protocol"]
    arrays, info = load_length(cell["cache"], ["features_f1", "y", f"train_{protocol}"])
    train = arrays[f"train_{protocol}"]
    fm = FeatureMatrix(arrays["features_f1"][train, :, 0], tuple(info["feature_names"]), y=arrays["y"][train],
                       window_ms=info["window_ms"], sample_rate_hz=info["sample_rate_hz"])
    t0 = time.perf_counter()
    report = select_features(fm, random_state=cell.get("seed", 0))
    out = {k: v for k, v in cell.items() if k != "cache"}
    out.update(selected=list(report.selected), spearman_kept=list(report.spearman_kept),
               ranking=dict(report.ranking), select_s=time.perf_counter() - t0)
    return out
