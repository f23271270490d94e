"""The model registry: a new model kind is one registration plus its class, and runs through all of phri."""

import numpy as np
import pytest
import torch
from torch import nn

from phri.errors import PhriInputError
from phri.grinding import simulate, window_dataset
from phri.models import (ModelKind, NeuralClassifier, StateModel, TrainingConfig, load_state_model, model_kind,
                         model_kinds, registered_model_kind)
from phri.models.one_window import torch_network
from phri.models.workflow import evaluate_state_model
from phri.online import OnlineClassifier
from phri.online.evaluate import stream_recording


class MeanNetwork(nn.Module):
    """A toy network: each input's mean over the steps, then one linear layer."""

    def __init__(self, n_inputs: int, n_classes: int):
        super().__init__()
        self.out = nn.Linear(n_inputs, n_classes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:          # (batch, inputs, steps)
        return self.out(x.mean(dim=2))                          # (batch, n_classes)


class MeanClassifier(NeuralClassifier):
    """A toy model kind's estimator: only ``__init__`` and the network, as a user would write it."""

    default_training = TrainingConfig(n_iterations=60, learning_rate=5e-2, lr_decay=0.0, batch_size=128,
                                      clip_grad_norm=None, n_iter_no_change=10, device="cpu", n_threads=1)

    def __init__(self, *, training: TrainingConfig | None = None, random_state: int | None = 0):
        self.training = training
        self.random_state = random_state

    def _build_network(self, n_channels, n_timesteps, n_classes):
        kwargs = {"n_inputs": n_channels, "n_classes": n_classes}
        return self._network_from_kwargs(kwargs), kwargs

    def _network_from_kwargs(self, kwargs):
        return MeanNetwork(**kwargs)


TOY = ModelKind(name="toy-mean", estimator=MeanClassifier, reads="raw", online={"torch": torch_network},
                description="mean of each raw channel, one linear layer")


@pytest.fixture(scope="module")
def recording():
    return simulate(n_episodes=3, seed=2)


def test_a_registered_toy_kind_trains_saves_loads_runs_online_and_evaluates(recording, tmp_path):
    ws = window_dataset(recording, 5, n_windows=500, seed=0)
    with registered_model_kind(TOY):
        assert "toy-mean" in model_kinds(savable=True)
        sm = StateModel(model="toy-mean", channels=("fz_n", "fy_n")).fit_windows(ws)
        path = sm.save(tmp_path / "toy.pt")
        loaded = load_state_model(path)
        assert loaded.model == "toy-mean" and isinstance(loaded.classifier_, MeanClassifier)
        np.testing.assert_allclose(loaded.predict_proba(ws.X[:50]), sm.predict_proba(ws.X[:50]), rtol=0, atol=1e-6)
        # online: the kind's own torch path, equal to the batch model on the probe stream
        clf = OnlineClassifier(path)
        assert clf.path_.name == "raw+torch" and clf.probe_max_abs_diff_ < 1e-5
        trace = stream_recording(clf, recording.episode_recording(int(recording.episodes[0])), block_size=7)
        assert trace.n_decisions > 100 and not trace.fault[-10:].any()
        # and the batch scores through the same registry
        scores = evaluate_state_model(loaded, recording)
        assert 0.0 <= scores["accuracy"] <= 1.0 and scores["label_names"] == list(ws.label_names)
    assert "toy-mean" not in model_kinds()                         # the registration ended with the block
    with pytest.raises(PhriInputError, match="toy-mean.*register"):
        load_state_model(path)                                     # a file of an unregistered kind: a clear error


def test_refit_forgets_the_previous_label_names():
    rng = np.random.default_rng(0)
    params = {"n_iterations": 5, "hidden_size": 4, "dense_size": 4}
    X = rng.normal(size=(60, 6, 35))
    sm = StateModel(model="lstm", model_params=params, channel_names=("fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm"),
                    sample_rate_hz=7000.0)
    sm.fit(X[:40], np.arange(40) % 2, label_names=("a", "b"))
    assert sm.label_names_ == ("a", "b")
    sm.fit(X, np.arange(60) % 3, label_names=("x", "y", "z"))
    assert sm.label_names_ == ("x", "y", "z") and len(sm.classes_) == 3
    sm.fit(X, np.arange(60) % 3)                                   # no names given: the classes, not the old names
    assert sm.label_names_ == ("0", "1", "2")


def test_the_built_in_kinds_declare_their_store_and_fast_paths():
    # the list of kinds is not pinned (a plug-in adds to it): test_models_plugins walks whatever is registered
    assert {"lstm", "lstm-fcn", "raw-lstm", "context"} <= set(model_kinds(savable=True))
    assert {model_kind(k).store for k in model_kinds(savable=True)} <= {"torch", "arrays", "skops"}
    assert model_kind("lstm").store == model_kind("context").store == "torch"
    assert list(model_kind("lstm").online) == ["numba", "numpy", "torch"]
    assert list(model_kind("context").online) == ["numba", "numpy", "torch"]
    assert model_kind("minirocket").savable and model_kind("minirocket").store == "arrays"   # plain arrays


def test_registry_errors_name_the_field():
    with pytest.raises(PhriInputError, match="registered"):
        from phri.models import register_model_kind
        register_model_kind(ModelKind(name="lstm", estimator=MeanClassifier, reads="raw"))
    with pytest.raises(PhriInputError, match="reads"):
        ModelKind(name="odd", estimator=MeanClassifier, reads="pixels")
    with pytest.raises(PhriInputError, match="model"):
        StateModel(model="nope").fit(np.zeros((4, 6, 35)), [0, 1, 0, 1])


class ChannelMeans:
    """A toy feature set's transformer: each channel's mean over the window, one step."""

    def fit(self, X, y=None):
        return self

    def transform(self, X):
        return np.asarray(X, dtype=np.float64).mean(axis=2, keepdims=True)    # (n, channels, 1)


def test_a_registered_feature_set_feeds_a_model_kind_batch_and_online(recording, tmp_path):
    from phri.models.feature_sets import FeatureSet, feature_sets, registered_feature_set

    with registered_feature_set(FeatureSet(name="channel-means", build=lambda model: ChannelMeans())):
        kind = ModelKind(name="toy-means", estimator=MeanClassifier, reads="channel-means",
                         online={"torch": torch_network})
        with registered_model_kind(kind):
            ws = window_dataset(recording, 5, n_windows=400, seed=1)
            sm = StateModel(model="toy-means").fit_windows(ws)
            assert sm.network_inputs(ws.X[:3]).shape == (3, 6, 1)
            loaded = load_state_model(sm.save(tmp_path / "means.pt"))
            np.testing.assert_allclose(loaded.predict_proba(ws.X[:20]), sm.predict_proba(ws.X[:20]), atol=1e-6)
            clf = OnlineClassifier(loaded)
            assert clf.path_.name == "batch+torch" and clf.probe_max_abs_diff_ < 1e-5
    assert "channel-means" not in feature_sets()


def test_refit_after_fit_windows_does_not_keep_the_old_names(recording, tmp_path):
    """The bug of issue 10: a 5-state model refit on 3 classes saved the 5 old names."""
    ws = window_dataset(recording, 5, n_windows=300, seed=0)
    sm = StateModel(model="lstm", model_params={"n_iterations": 3, "hidden_size": 4, "dense_size": 4}).fit_windows(ws)
    assert len(sm.label_names_) == 5
    keep = ws.y < 3
    sm.fit(ws.X[keep], ws.y[keep])
    assert sm.label_names_ == ("0", "1", "2")
    assert load_state_model(sm.save(tmp_path / "refit.pt")).label_names_ == ("0", "1", "2")


def test_a_bare_array_needs_its_channel_names_and_rate():
    """No silent fz_n / 7 kHz / wrench-axes default: a bare array's names and rate must be given; the default
    channels are all of them."""
    X = np.random.default_rng(0).normal(size=(40, 6, 35))
    y = np.arange(40) % 2
    params = {"n_iterations": 3, "hidden_size": 4, "dense_size": 4}
    with pytest.raises(PhriInputError, match="channel_names"):
        StateModel(model="lstm", model_params=params, sample_rate_hz=7000.0).fit(X, y)
    with pytest.raises(PhriInputError, match="sample_rate_hz"):
        StateModel(model="lstm", model_params=params, channel_names=list("abcdef")).fit(X, y)
    sm = StateModel(model="lstm", model_params=params, channel_names=list("abcdef"), sample_rate_hz=1000.0).fit(X, y)
    assert sm.input_channels == tuple("abcdef") and sm.n_features_ == 6 * 7


def test_a_training_config_in_model_params_round_trips_through_the_file(recording, tmp_path):
    ws = window_dataset(recording, 5, n_windows=200, seed=0)
    training = TrainingConfig(n_iterations=3, device="cpu", n_threads=1)
    sm = StateModel(model="lstm", model_params={"hidden_size": 4, "dense_size": 4, "training": training}).fit_windows(ws)
    assert sm.classifier_.training == training and sm.classifier_.n_iter_ == 3
    loaded = load_state_model(sm.save(tmp_path / "m.pt"))
    assert loaded.classifier_.training == training
    assert StateModel(**loaded.get_params()).fit_windows(ws).classifier_.training == training     # refits the same way
