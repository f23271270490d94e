"""The causal-context model: batch, recording pass and streaming twin agree; online decisions equal the batch model's."""

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.features.context import (
    FIRST_LADDER_MS,
    ContextFeatures,
    ContextStream,
    causal_context,
    context_horizons,
)
from phri.grinding import simulate
from phri.models import load_state_model, model_kind
from phri.models.context import (
    START_UP_RETARE,
    CompiledMLP,
    ContextMLPClassifier,
    NumpyMLP,
    fit_context_model,
)
from phri.online import OnlineClassifier
from phri.online.evaluate import stream_recording
from phri.recording import WRENCH_CHANNELS

RATE = 7000.0


def _force_like(n: int, seed: int = 0) -> np.ndarray:
    """A wrench-like stream (n, 6) float32: levels that step and drift, ripple, noise; one huge spike."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE
    level = np.array([3.0, -2.0, 40.0, 0.1, 0.2, 0.01]) * (1.0 + 0.5 * (t > t[n // 2]))[:, None]
    x = level * (1.0 + 0.05 * np.sin(2 * np.pi * 33.0 * t))[:, None]
    x = x + rng.normal(0.0, 1.0, (n, 6)) * [0.5, 0.5, 1.0, 0.01, 0.02, 0.003]
    x[n // 3] *= 1e4                                 # a spike far larger than the signal: running sums must not drift
    return x.astype(np.float32)


@pytest.fixture(scope="module")
def cf():
    return ContextFeatures(channel_names=list(WRENCH_CHANNELS), sample_rate_hz=RATE, context_ms=200.0,
                           features=["mean", "slope"]).fit(np.zeros((1, 6, 1400)))


def test_recording_pass_stream_and_windows_agree(cf):
    x = _force_like(20_000)
    ends = np.array([1399, 6666, 6667, 19_999, 9000])           # before and after the spike, unsorted
    windows = np.stack([x[e - 1399:e + 1].T for e in ends])
    batch = cf.transform(windows)[:, :, 0]
    np.testing.assert_allclose(causal_context(x, ends, cf), batch, rtol=1e-9, atol=1e-12)
    in_time = np.argsort(ends)                                 # in time order (a training draw): the in-place path
    np.testing.assert_allclose(causal_context(x, ends[in_time], cf), batch[in_time], rtol=1e-9, atol=1e-12)
    stream = ContextStream(cf)
    got, done = {}, 0
    for size in [1, 7, 13, 700, 3] * 400:                      # odd block sizes
        stop = min(done + size, x.shape[0])
        stream.push(np.ascontiguousarray(x[done:stop].T))
        for k, e in enumerate(ends):
            if done <= e < stop and e == stop - 1:
                got[k] = stream.values()
        done = stop
        if done == x.shape[0]:
            break
    assert got, "no instant ended a block"
    for k, v in got.items():
        np.testing.assert_allclose(v, batch[k], rtol=1e-9, atol=1e-12)


def test_constant_signal_has_no_spread_and_a_step_raises_the_level(cf):
    names = list(cf.get_feature_names_out())
    flat = np.full((1, 6, 1400), 5.0, dtype=np.float32)
    f = dict(zip(names, cf.transform(flat)[0, :, 0]))
    # the trend layout is scale-free: the three forces of 5 N share the scale sqrt(3 * 25)
    assert f["fz_n:rmean_200ms"] == pytest.approx(5.0 / np.sqrt(75.0)) and f["fz_n:rstd_200ms"] == 0.0
    assert f["fz_n:level_vs_200ms"] == 0.0 and f["fz_n:spread_vs_20ms"] == 0.0 and f["fz_n:level_20ms_vs_200ms"] == 0.0
    assert f["fz_n:excess_50ms_100ms_200ms"] == 0.0 and f["fz_n:steady_50ms_100ms_200ms"] == pytest.approx(5.0 / (5.0 + 0.01 * np.sqrt(75.0)))
    step = flat.copy()
    step[:, 2, -35:] = 7.0                                      # the newest 5 ms rise by 2 N
    g = dict(zip(names, cf.transform(step)[0, :, 0]))
    assert g["fz_n:level_vs_200ms"] > g["fz_n:level_vs_100ms"] > 0 and g["fx_n:level_vs_200ms"] == 0.0
    assert g["fz_n:rmean_5ms"] > g["fz_n:rmean_200ms"] > f["fz_n:rmean_200ms"]


def test_levels_layout_keeps_the_absolute_levels():
    old = ContextFeatures(channel_names=list(WRENCH_CHANNELS), sample_rate_hz=RATE, context_ms=200.0,
                          layout="levels").fit(np.zeros((1, 6, 1400)))
    flat = np.full((1, 6, 1400), 5.0, dtype=np.float32)
    f = dict(zip(old.get_feature_names_out(), old.transform(flat)[0, :, 0]))
    assert len(f) == 6 * 18 and f["fz_n:mean_200ms"] == pytest.approx(5.0) and f["fz_n:std_200ms"] == 0.0
    assert f["fz_n:level_vs_200ms"] == 0.0
    with pytest.raises(PhriInputError, match="layout"):
        ContextFeatures(channel_names=list(WRENCH_CHANNELS), sample_rate_hz=RATE, layout="x").fit(np.zeros((1, 6, 14_000)))


def test_the_decay_ratio_increases_with_tau_so_the_table_inverts_it():
    from phri.features.context import _decay_tables

    table = _decay_tables(context_horizons(2000.0, RATE), RATE)
    assert table.shape[0] == 5 and np.all(np.diff(table, axis=1) > 0)     # (20, 50, 100) ... (500, 1000, 2000) ms
    # the limit of a slow decay: R -> (a - b) / (b - c)
    assert table[-1, -1] == pytest.approx((0.5 - 1.0) / (1.0 - 2.0), rel=1e-2)


@pytest.mark.parametrize(("tau_s", "tag"), [(0.3, "100ms_200ms_500ms"), (1.0, "200ms_500ms_1000ms"),
                                           (3.0, "500ms_1000ms_2000ms")])
def test_decay_extrapolation_recovers_the_steady_force_of_an_exponential_release(tau_s, tag):
    """F = F* + u exp(-t / tau): three nested trailing means give F*, tau and the excess u / F*."""
    cf = ContextFeatures(channel_names=["fz_n"], sample_rate_hz=1000.0).fit(np.zeros((1, 1, 2000)))
    t = np.arange(2600) / 1000.0
    steady, u0 = 20.0, 15.0
    x = (steady + u0 * np.exp(-t / tau_s))[None, None, :]
    f = dict(zip(cf.get_feature_names_out(), cf.transform(x[:, :, -2000:])[0, :, 0]))
    true_excess = u0 * np.exp(-t[-1] / tau_s) / steady
    assert f[f"fz_n:log_tau_{tag}"] == pytest.approx(np.log(tau_s), abs=0.02)
    assert f[f"fz_n:excess_{tag}"] == pytest.approx(true_excess, rel=0.02, abs=1e-4)
    context = x[0, 0, -2000:]
    floor = 0.01 * np.sqrt(context.mean() ** 2 + context.var())    # 1 % of the channel's scale
    longest = x[0, 0, -int(tag.split("_")[2][:-2]):]               # the triple's longest horizon
    assert f[f"fz_n:steady_{tag}"] * (abs(longest.mean()) + floor) == pytest.approx(steady, rel=0.01)


def test_names_and_rate_come_from_the_data():
    with pytest.raises(PhriInputError, match="channel_names"):
        ContextFeatures(sample_rate_hz=RATE).fit(np.zeros((1, 6, 14_000)))
    with pytest.raises(PhriInputError, match="sample_rate_hz"):
        ContextFeatures(channel_names=list(WRENCH_CHANNELS)).fit(np.zeros((1, 6, 14_000)))
    with pytest.raises(PhriInputError, match="context length"):
        ContextFeatures(channel_names=list(WRENCH_CHANNELS), sample_rate_hz=RATE).fit(np.zeros((1, 6, 700)))
    assert context_horizons(100.0, 1000.0).tolist() == [5, 20, 50, 100]
    assert context_horizons(100.0, 1000.0, ladder_ms=FIRST_LADDER_MS).tolist() == [5, 20, 100]
    for bad in ((20.0, 100.0), (5.0, 100.0, 50.0), "fast"):
        with pytest.raises(PhriInputError, match="ladder_ms"):
            context_horizons(2000.0, RATE, ladder_ms=bad)


@pytest.fixture(scope="module")
def fitted():
    rec = simulate(n_episodes=3, seed=0)
    # the network alone: no test here reads the detector or the start-up model (tiny_context's tests do), and the
    # detector's calibration replays the passes dozens of times
    model = fit_context_model(rec, context_ms=300.0, n_per_class=300, contact_detector=False, start_up_ms=None,
                              model_params={"n_iterations": 80, "hidden_sizes": (16,), "n_threads": 1})
    return rec, model


def test_context_kind_is_registered_savable_and_trained_from_a_recording(fitted):
    rec, model = fitted
    kind = model_kind("context")
    assert kind.savable and kind.reads == "context" and kind.fit_recording is fit_context_model
    assert model.input_channels == WRENCH_CHANNELS and model.n_timesteps_in_ == 2100
    assert model.label_names_ == rec.label_names and len(model.training_instants_) > 0
    prior = np.asarray(model.classifier_.class_prior)               # the stream's class frequencies
    seen = rec.labels[2099:]
    np.testing.assert_allclose(prior, [np.mean(seen[seen >= 0] == k) for k in model.classes_])


def test_the_class_prior_shifts_the_logits_by_its_log():
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.normal(-1, 1.0, (60, 3)), rng.normal(1, 1.0, (60, 3))])
    y = [0] * 60 + [1] * 60
    plain = ContextMLPClassifier.build(hidden_sizes=(4,), n_iterations=30, n_threads=1).fit(X, y)
    shifted = ContextMLPClassifier.build(hidden_sizes=(4,), n_iterations=30, n_threads=1, class_prior=[0.9, 0.1]).fit(X, y)
    d = shifted.logits(X) - plain.logits(X)
    np.testing.assert_allclose(d[:, 0] - d[:, 1], np.log(9.0), atol=1e-5)
    with pytest.raises(PhriInputError, match="class_prior"):
        ContextMLPClassifier.build(n_iterations=2, class_prior=[1.0, 0.0]).fit(X, y)


def test_online_decisions_equal_the_batch_model_on_the_same_stream(fitted):
    _, model = fitted
    test = simulate(n_episodes=1, seed=7)
    clf = OnlineClassifier(model, contact_detector=False, start_up_model=False)  # the model alone (its file's
    assert clf.path_.name == "streaming+numba"                                # companions: test_online_start_up)
    trace = stream_recording(clf, test)
    ok = ~trace.fault
    pick = np.flatnonzero(ok)[:: max(1, ok.sum() // 60)]          # ~60 decisions across the pass
    x = test.samples.astype(np.float32)
    windows = np.stack([x[i - 2099:i + 1].T for i in trace.index[pick]])
    batch = model.predict_proba(windows)                          # the batch model: torch on the whole window
    np.testing.assert_allclose(trace.probabilities[pick], batch, atol=1e-5)
    np.testing.assert_array_equal(trace.label[pick], model.classes_[np.argmax(batch, axis=1)])


def test_numba_and_numpy_predictors_match_torch(fitted):
    _, model = fitted
    x = model.network_inputs(np.random.default_rng(0).normal(10.0, 2.0, (4, 6, 2100)))
    want = model.classifier_.predict_proba(x)
    for build in (CompiledMLP, NumpyMLP):
        p = build(model.classifier_)
        np.testing.assert_allclose(np.stack([p.predict_proba_one(xi) for xi in x]), want, atol=1e-6)


def test_a_non_finite_feature_gives_a_non_finite_output_on_every_predictor(fitted):
    """A NaN feature must not become a confident state: torch and numpy carry it through the ReLU, so must the
    compiled path (the online classifier faults on a non-finite output)."""
    _, model = fitted
    x = model.network_inputs(np.random.default_rng(1).normal(10.0, 2.0, (1, 6, 2100)))[0].copy()
    x[3] = np.nan
    for build in (CompiledMLP, NumpyMLP):
        assert not np.isfinite(build(model.classifier_).predict_proba_one(x)).all(), build.__name__


def test_model_file_round_trip_runs_online(fitted, tmp_path):
    rec, model = fitted
    path = model.save(tmp_path / "context.pt")
    loaded = load_state_model(path)
    X = np.stack([rec.samples[i - 2099:i + 1].T for i in (2099, 9000, 15_000)]).astype(np.float32)
    np.testing.assert_array_equal(loaded.predict_proba(X), model.predict_proba(X))
    assert OnlineClassifier(path).path_.name == "streaming+numba"


def test_a_context_file_from_before_the_trend_layout_loads_with_the_levels_layout(tmp_path):
    """Files written before ``feature_params`` existed computed the levels layout; they must load as such."""
    import json

    import torch

    from phri.models.export import content_hash

    rec = simulate(n_episodes=2, seed=0)
    old = fit_context_model(rec, context_ms=300.0, n_per_class=100, feature_params={"layout": "levels"},
                            model_params={"n_iterations": 5, "hidden_sizes": (4,), "n_threads": 1})
    path = old.save(tmp_path / "old.pt")
    payload = torch.load(path, weights_only=True)
    extra = json.loads(payload["extra"])
    del extra["params"]["feature_params"]                        # as the earlier phri wrote it
    payload["extra"] = json.dumps(extra)
    payload["sha256"] = content_hash(payload)
    torch.save(payload, tmp_path / "before.pt")
    loaded = load_state_model(tmp_path / "before.pt")
    assert loaded.features_.layout == "levels"
    X = np.stack([rec.samples[i - 2099:i + 1].T for i in (2099, 5000)]).astype(np.float32)
    np.testing.assert_allclose(loaded.predict_proba(X), old.predict_proba(X), atol=1e-6)
    with pytest.raises(PhriInputError, match="feature_params"):
        fit_context_model(rec, context_ms=300.0, n_per_class=50, feature_params={"horizons": 3},
                          model_params={"n_iterations": 2, "hidden_sizes": (4,), "n_threads": 1})


def test_a_file_from_before_the_ladder_was_recorded_loads_with_the_first_ladder(tmp_path):
    """Files written before ``ladder_ms`` computed the horizons 5, 20, 100, 500 ms and the context; they load so."""
    import json

    import torch

    from phri.models.export import content_hash

    rec = simulate(n_episodes=2, seed=0)
    old = fit_context_model(rec, context_ms=2000.0, n_per_class=100, feature_params={"ladder_ms": FIRST_LADDER_MS},
                            model_params={"n_iterations": 5, "hidden_sizes": (4,), "n_threads": 1}, start_up_ms=None)
    assert len(old.features_.feature_names_out_) == 6 * 32
    payload = torch.load(old.save(tmp_path / "old.pt"), weights_only=True)
    extra = json.loads(payload["extra"])
    del extra["params"]["feature_params"]["ladder_ms"]           # as the earlier phri wrote it
    payload["extra"] = json.dumps(extra)
    payload["sha256"] = content_hash(payload)
    torch.save(payload, tmp_path / "before.pt")
    loaded = load_state_model(tmp_path / "before.pt")
    assert tuple(loaded.features_.ladder_ms) == FIRST_LADDER_MS
    X = rec.samples[None, 6000:20000].transpose(0, 2, 1).astype(np.float32)
    np.testing.assert_allclose(loaded.predict_proba(X), old.predict_proba(X), atol=1e-6)


def test_train_state_model_trains_a_recording_kind_and_evaluate_scores_every_decision():
    from phri.models.workflow import evaluate_state_model, train_state_model

    rec = simulate(n_episodes=4, seed=3)
    said = []
    run = train_state_model(rec, 5, model="context", protocol="episode", n_windows=1000, seed=0, log=said.append,
                            model_params={"n_iterations": 40, "hidden_sizes": (8,), "n_threads": 1})
    assert run.model.model == "context" and run.model.window_ms == 2000.0
    assert run.test_scores["n_windows"] == run.test.size > 0 and any("trained from the recording" in s for s in said)
    held = np.unique(run.windows.episode[run.test])
    n_train_samples = int(np.isin(rec.episode, held, invert=True).sum())
    assert run.model.training_instants_.max() < n_train_samples          # drawn from the other episodes' stream
    result = evaluate_state_model(run.model, rec, hop_ms=10.0)
    labelled = rec.labels[np.arange(13_999, rec.n_samples, 70)] >= 0
    assert result["n_windows"] == int(labelled.sum())


def test_a_context_model_is_always_held_out_by_episode_and_episode_is_the_default():
    import inspect

    from phri.models.workflow import train_state_model

    assert inspect.signature(train_state_model).parameters["protocol"].default == "episode"
    rec = simulate(n_episodes=4, seed=3)
    said = []
    run = train_state_model(rec, 5, model="context", protocol="paper", n_windows=1000, seed=0, log=said.append,
                            model_params={"n_iterations": 5, "hidden_sizes": (4,), "n_threads": 1})
    assert (run.info["protocol"], run.info["protocol_asked"]) == ("episode", "paper")
    assert any("protocol paper asked, episode used" in s for s in said)
    held = set(np.unique(run.windows.episode[run.test]).tolist())
    assert held and held.isdisjoint(np.unique(run.windows.episode[run.train]).tolist())


def test_the_start_up_model_is_trained_on_each_pass_tared_anew(monkeypatch):
    """A training recording is tared once; the start-up model (100 ms: little but absolute levels) trains on its passes
    each shifted by its own offset (``retared``, :data:`START_UP_RETARE`), from no instant whose context straddles two
    passes' tarings; the main model on the recording as it is."""
    import phri.models.context as context

    rec = simulate(n_episodes=3, seed=0)
    calls = []
    real = context.retared
    monkeypatch.setattr(context, "retared", lambda *a, **k: calls.append((a[1:], k)) or real(*a, **k))
    model = fit_context_model(rec, context_ms=300.0, n_per_class=300, contact_detector=False, start_up_ms=100.0,
                              model_params={"n_iterations": 20, "hidden_sizes": (8,), "n_threads": 1})
    assert calls == [((699, *START_UP_RETARE), {"seed": 0})]         # the start-up model's fit only
    starts = np.flatnonzero(np.r_[True, np.diff(rec.episode) != 0])
    since = model.start_up_model_.training_instants_ - starts[np.searchsorted(starts, model.start_up_model_.training_instants_,
                                                                               side="right") - 1]
    assert since.min() >= 699 and since.min() < 2099                # each pass's first 100 ms left out, not its 300
    main = model.training_instants_ - starts[np.searchsorted(starts, model.training_instants_, side="right") - 1]
    assert main.min() < 699                                         # the main model: as before, across passes
