"""The model file's stores: an estimator made of named arrays (the ``arrays`` store, MiniRocket's) saves and
loads as plain tensors, never pickle, and predicts the same after the load."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.base import BaseEstimator, ClassifierMixin

from phri.models import ModelKind, StateModel, load_state_model, registered_model_kind
from phri.recording import WRENCH_CHANNELS, Recording
from phri.windows import WindowSet, make_windows


class NearestMean(ClassifierMixin, BaseEstimator):
    """Nearest class mean on the flattened window: its fitted state is one array (the arrays store's protocol)."""

    def __init__(self, *, scale: float = 1.0):
        self.scale = scale

    def fit(self, X, y):
        X = np.asarray(X, float).reshape(len(X), -1)
        self.classes_ = np.unique(y)
        self.means_ = np.stack([X[y == c].mean(axis=0) for c in self.classes_]) * self.scale
        return self

    def predict_proba(self, X):
        d = ((np.asarray(X, float).reshape(len(X), -1)[:, None] - self.means_[None] / self.scale) ** 2).sum(-1)
        e = np.exp(-(d - d.min(axis=1, keepdims=True)))
        return e / e.sum(axis=1, keepdims=True)

    def predict(self, X):
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    def arrays_(self):
        return {"means": self.means_}

    def set_arrays_(self, arrays):
        self.means_ = arrays["means"]
        return self


def _windows(n_per_class=40, seed=0) -> WindowSet:
    """20-sample windows of three classes, one episode each, the class shifting every axis."""
    rng = np.random.default_rng(seed)
    labels = np.repeat([0, 1, 2], 20 * n_per_class)
    rec = Recording(rng.normal(size=(labels.size, 6)) + labels[:, None], 1000.0, WRENCH_CHANNELS, labels=labels,
                    label_names=("a", "b", "c"), episode=np.repeat(np.arange(3 * n_per_class), 20))
    return make_windows(rec, 20.0, hop_ms=20.0)


def test_an_arrays_kind_saves_and_loads_as_plain_tensors(tmp_path):
    kind = ModelKind(name="nearest-mean", estimator=NearestMean, reads="raw")
    assert kind.store == "arrays" and kind.savable
    ws = _windows()
    with registered_model_kind(kind):
        model = StateModel(model="nearest-mean", model_params={"scale": 2.0}).fit_windows(ws)
        path = model.save(tmp_path / "nm.pt")
        payload = torch.load(path, weights_only=True)                  # plain data: no pickle
        assert payload["store"] == "arrays" and set(payload["arrays"]) == {"means"}
        loaded = load_state_model(path)
        assert type(loaded.classifier_) is NearestMean and loaded.classifier_.scale == 2.0
        np.testing.assert_array_equal(loaded.predict_proba(ws.X), model.predict_proba(ws.X))
        np.testing.assert_array_equal(loaded.classifier_.classes_, model.classifier_.classes_)
        payload["arrays"]["means"][0, 0] = float("nan")               # a damaged file is refused, never run
        torch.save(payload, tmp_path / "bad.pt")
        with pytest.raises(Exception, match="sha256|hash|NaN|finite"):
            load_state_model(tmp_path / "bad.pt")


def test_minirocket_saves_and_loads_as_plain_arrays(optional_module, tmp_path):
    optional_module("aeon.transformations.collection.convolution_based")     # skipped, with the reason, without aeon
    from phri.models.minirocket import ARRAYS

    ws = _windows(50)
    model = StateModel(model="minirocket", model_params={"n_kernels": 168}).fit_windows(ws)
    path = model.save(tmp_path / "mr.pt")
    payload = torch.load(path, weights_only=True)
    assert payload["kind"] == "minirocket" and payload["store"] == "arrays" and set(ARRAYS) <= set(payload["arrays"])
    loaded = load_state_model(path)
    X = _windows(20, seed=1).X
    np.testing.assert_array_equal(loaded.predict(X), model.predict(X))       # the same predictions after the load
    np.testing.assert_array_equal(loaded.classifier_.decision_function(loaded.network_inputs(X)),
                                  model.classifier_.decision_function(model.network_inputs(X)))
