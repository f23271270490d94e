"""Plug-ins, and every registered model kind and sensor scheme walked end to end.

A model kind wrapping scikit-learn's ``LogisticRegression`` and a ``sine:`` sensor scheme come from a
separate installed package (``tests/plugin_package.py`` writes it and its ``*.dist-info`` with
``entry_points.txt`` into a folder on ``sys.path``); nothing in phri names them. The walk then trains,
saves, loads (no pickle) and streams every registered kind, and streams every registered scheme.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys

import numpy as np
import pytest
import torch

import plugin_package
from phri._registry import PluginError, reset_plugins
from phri.grinding import simulate, window_dataset
from phri.io import write_recording
from phri.models import StateModel, load_state_model, model_kind, model_kinds, unregister_model_kind
from phri.models.registry import PLUGIN_GROUP as KIND_GROUP
from phri.online import OnlineClassifier
from phri.online.evaluate import stream_recording
from phri.recording import Recording
from phri.sensors import iter_blocks, open_source, registered_schemes, unregister_scheme
from phri.sensors.base import PLUGIN_GROUP as SCHEME_GROUP

# small settings every kind takes what it can of (ModelKind.estimator_params)
SMALL = {"n_iterations": 20, "hidden_size": 4, "dense_size": 4, "filters": (4, 4, 4), "hidden_sizes": (8,),
         "device": "cpu", "n_threads": 1}


def _prefix(rec: Recording, n: int) -> Recording:
    """The first ``n`` samples of ``rec``."""
    return Recording(rec.samples[:n], rec.sample_rate_hz, rec.channels, units=rec.units, time_s=rec.time_s[:n],
                     labels=rec.labels[:n], label_names=rec.label_names, episode=rec.episode[:n])


@pytest.fixture(scope="module")
def installed_plugin(tmp_path_factory):
    """The plug-in package installed (on sys.path) for this module's tests; uninstalled after."""
    folder = plugin_package.install(tmp_path_factory.mktemp("site-packages"))
    sys.path.insert(0, str(folder))
    importlib.invalidate_caches()
    for group in (KIND_GROUP, SCHEME_GROUP):
        reset_plugins(group)
    yield folder
    sys.path.remove(str(folder))
    for group in (KIND_GROUP, SCHEME_GROUP):
        reset_plugins(group)
    from phri.models.registry import _KINDS

    if "logreg" in _KINDS._items:
        unregister_model_kind("logreg")
    unregister_scheme("sine")
    sys.modules.pop(plugin_package.MODULE, None)
    for group in (KIND_GROUP, SCHEME_GROUP):
        reset_plugins(group)          # the next use reads the real environment again (without the plug-in)


@pytest.fixture(scope="module")
def recording():
    return simulate(n_episodes=3, seed=2)


def test_an_installed_plugin_adds_a_model_kind_and_a_scheme(installed_plugin):
    assert "logreg" in model_kinds(savable=True)                     # found through its entry point
    kind = model_kind("logreg")
    assert kind.store == "skops" and kind.trusted == (f"{plugin_package.MODULE}.LogisticKind",)
    assert registered_schemes()["sine"] == "sine:HZ"


def _train(name, recording, ws):
    kind = model_kind(name)
    params = kind.estimator_params(SMALL)
    if kind.fit_recording is not None:            # the context kind trains from the stream itself (here one pass)
        return kind.fit_recording(recording, model_params=params, n_per_class=300, seed=0)
    return StateModel(model=name, model_params=params).fit_windows(ws)


def test_every_registered_kind_trains_saves_loads_and_streams(installed_plugin, recording, tmp_path):
    ws = window_dataset(recording, 5, n_windows=400, seed=0)
    episode = recording.episode_recording(int(recording.episodes[0]))
    walked = []
    for name in model_kinds():
        kind = model_kind(name)
        if not kind.available:
            continue                               # an optional extra not installed here (aeon: minirocket)
        model = _train(name, episode if kind.fit_recording is not None else recording, ws)
        X = ws.X[:20] if model.n_timesteps_in_ == ws.n_timesteps else None
        if kind.savable:
            path = model.save(tmp_path / f"{name}.pt")
            payload = torch.load(path, weights_only=True)               # plain data only: no pickle
            assert payload["kind"] == name and payload["store"] == kind.store
            loaded = load_state_model(path)
            assert loaded.model == name and type(loaded.classifier_) is type(model.classifier_)
            if X is not None:
                np.testing.assert_allclose(loaded.predict_proba(X), model.predict_proba(X), rtol=0, atol=1e-6)
            model = path
        clf = OnlineClassifier(model)
        # 2.3 s: past the 2 s context of a context kind; a window kind's 5 ms windows decide from 0.3 s of it
        n = 16_100 if kind.fit_recording is not None else 2_100
        trace = stream_recording(clf, _prefix(episode, n), block_size=7)
        assert np.count_nonzero(~trace.fault) > 10, name          # decisions, not only fault decisions
        walked.append(name)
    built_in = {"lstm", "lstm-fcn", "raw-lstm", "context"} | ({"minirocket"} if model_kind("minirocket").available else set())
    assert "logreg" in walked and built_in <= set(walked)   # minirocket where aeon is installed (its own test
    #                                                         in test_models_persistence.py says when it is not)


def _netft_url(recording, tmp_path, stack):
    from phri.sensors.netft_sim import NetFTSimulator

    sim = stack.enter_context(NetFTSimulator(_prefix(recording, 2_100), rate_hz=7000.0))
    return f"netft://{sim.address[0]}:{sim.address[1]}", {"rate_hz": 7000.0}


def _bag_url(recording, tmp_path, stack):
    if importlib.util.find_spec("rosbags") is None:
        return None                                  # the optional extra 'ros' is not installed here
    from phri.io.rosbag import write_wrench_bag

    path = write_wrench_bag(_prefix(recording, 2_100), tmp_path / "w.bag")
    return f"bag:{path}?topic=/wrench", {"realtime": False}


def _replay_url(recording, tmp_path, stack):
    path = write_recording(_prefix(recording, 2_100), tmp_path / "r.h5")
    return f"replay:{path}", {"realtime": False}


def _sine_url(recording, tmp_path, stack):
    return "sine:20", {"realtime": False, "seconds": 0.3, "rate_hz": recording.sample_rate_hz}


#: How this test opens each scheme; a scheme registered without an entry here fails the walk (add one).
URLS = {"netft": _netft_url, "bag": _bag_url, "replay": _replay_url, "sine": _sine_url}


def test_every_registered_scheme_streams_into_a_model(installed_plugin, recording, tmp_path):
    import contextlib

    model = StateModel(model="lstm", model_params=model_kind("lstm").estimator_params(SMALL)).fit_windows(
        window_dataset(recording, 5, n_windows=200))
    assert set(registered_schemes()) <= set(URLS), f"no URL for {set(registered_schemes()) - set(URLS)} here"
    for scheme in registered_schemes():
        with contextlib.ExitStack() as stack:
            opened = URLS[scheme](recording, tmp_path, stack)
            if opened is None:
                continue
            url, options = opened
            source = stack.enter_context(contextlib.closing(open_source(url, **options)))
            if hasattr(source, "start"):
                source.start()
            clf = OnlineClassifier(model)
            n_decisions = 0
            for block in iter_blocks(source, n_samples=2_100, idle_stop_s=1.0) if scheme == "netft" \
                    else iter_blocks(source):
                n_decisions += len(clf.update(block))
            assert source.stats().n_samples > 0 and n_decisions > 0, scheme


def test_a_plugin_kind_trains_saves_and_streams_from_the_cli(installed_plugin, recording, tmp_path):
    from phri.cli import run

    data = write_recording(recording, tmp_path / "data.h5")
    model = tmp_path / "logreg.pt"
    assert run(["grinding", "train", str(data), "--window-ms", "5", "--model", "logreg", "--n-windows", "400",
                "-o", str(model)]) == 0
    assert torch.load(model, weights_only=True)["store"] == "skops"
    assert load_state_model(model).model == "logreg"
    assert run(["grinding", "stream", "-m", str(model), "-s", f"replay:{data}", "--fast", "--seconds", "1"]) == 0


def test_a_file_of_a_kind_that_is_not_installed_names_it(installed_plugin, recording, tmp_path):
    from phri.errors import PhriInputError

    path = StateModel(model="logreg").fit_windows(window_dataset(recording, 5, n_windows=200)).save(tmp_path / "m.pt")
    kind = model_kind("logreg")
    unregister_model_kind("logreg")
    try:
        with pytest.raises(PhriInputError, match="logreg.*install or import the package"):
            load_state_model(path)
    finally:
        from phri.models import register_model_kind

        register_model_kind(kind)


def test_a_skops_file_with_an_untrusted_type_is_refused_before_it_is_built(installed_plugin, recording, tmp_path):
    import dataclasses

    from phri.errors import PhriInputError
    from phri.models import registered_model_kind

    narrow = dataclasses.replace(model_kind("logreg"), name="logreg-narrow", trusted=())
    with registered_model_kind(narrow):
        model = StateModel(model="logreg-narrow").fit_windows(window_dataset(recording, 5, n_windows=200))
        path = model.save(tmp_path / "m.pt")
        with pytest.raises(PhriInputError, match="LogisticKind.*trusts"):
            load_state_model(path)


def test_a_broken_plugin_is_a_clear_error_naming_it(tmp_path):
    folder = plugin_package.install(tmp_path / "broken-site", broken=True)
    sys.path.insert(0, str(folder))
    importlib.invalidate_caches()
    reset_plugins(KIND_GROUP)
    try:
        with pytest.raises(PluginError, match="plug-in 'broken' of package 'phri-plugin-broken'.*"
                                              "phri_plugin_missing_module"):
            model_kinds()
        with pytest.raises(PluginError):             # and on every use after, until it is fixed or removed
            model_kind("nope")
    finally:
        sys.path.remove(str(folder))
        reset_plugins(KIND_GROUP)
    assert "lstm" in model_kinds()
