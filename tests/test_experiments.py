import json

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.experiments.cells import train_cell
from phri.experiments.data import load_length, prepare_length
from phri.experiments.outputs import write_outputs
from phri.experiments.tables import ReproduceConfig, run_table, table_cells
from phri.features import FEATURE_NAMES, PAPER_SELECTION, FrameFeatures
from phri.grinding import simulate, window_dataset
from phri.models import StateModel

TINY = {"n_iterations": 8, "hidden_size": 8, "dense_size": 8, "batch_size": 64}


@pytest.fixture(scope="module")
def windows():
    return window_dataset(simulate(n_episodes=4, seed=1), 5, n_windows=400, seed=1)


@pytest.fixture(scope="module")
def length_file(windows, tmp_path_factory):
    return prepare_length(windows, tmp_path_factory.mktemp("cache") / "l5.npz", n_frames=(1, 5), seed=2)


def test_splits_are_disjoint_and_cover_the_windows(windows, length_file):
    arrays, info = load_length(length_file)
    n = windows.n_windows
    for protocol in ("paper", "episode"):
        train, test = arrays[f"train_{protocol}"], arrays[f"test_{protocol}"]
        assert np.intersect1d(train, test).size == 0
        assert np.array_equal(np.sort(np.concatenate([train, test])), np.arange(n))
        assert 0.15 < test.size / n < 0.45
    ep = arrays["episode"]
    assert set(ep[arrays["train_episode"]]).isdisjoint(ep[arrays["test_episode"]])
    # the shuffled split mixes episodes: some episode has windows on both sides
    assert set(ep[arrays["train_paper"]]) & set(ep[arrays["test_paper"]])
    assert info["window_ms"] == 5 and info["feature_names"] == list(FEATURE_NAMES)
    assert arrays["raw"].shape == (n, 1, 35) and arrays["features_f5"].shape == (n, 16, 5)


def test_cached_feature_columns_equal_the_transformer_on_that_subset(windows, length_file):
    arrays, _ = load_length(length_file, ["features_f5"])
    subset = ["slope", "mean", "kurtosis"]
    direct = FrameFeatures(n_frames=5, features=subset, channels="fz_n", channel_names=list(windows.channels),
                           sample_rate_hz=windows.sample_rate_hz).fit_transform(windows.X)
    cached = arrays["features_f5"][:, [FEATURE_NAMES.index(f) for f in subset], :]
    np.testing.assert_allclose(cached, direct, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("model", ["lstm", "raw-lstm"])
def test_a_cell_trains_the_network_a_state_model_would(windows, length_file, model):
    table_params = ReproduceConfig().model_params(model)          # the raw LSTM's samples_per_step comes from here
    params = dict(TINY, **{k: v for k, v in table_params.items() if k == "samples_per_step"})
    cell = {"cache": str(length_file), "protocol": "episode", "model": model, "n_frames": 1, "model_params": params,
            "features": list(PAPER_SELECTION) if model == "lstm" else None, "seed": 3, "table": 5, "length_ms": 5.0,
            "column": model}
    result = train_cell(cell)
    arrays, _ = load_length(length_file)
    train, test = arrays["train_episode"], arrays["test_episode"]
    sm = StateModel(model=model, channels="fz_n", model_params=dict(TINY, device="cpu"), random_state=3).fit_windows(
        windows.subset(train))
    if model == "raw-lstm":
        assert sm.classifier_.samples_per_step == 7                 # StateModel's default: 1 ms a step at 7 kHz
    expected = np.mean(sm.predict(windows.X[test]) == windows.y[test])     # accuracy: a fraction
    assert result["accuracy"] == pytest.approx(expected)
    confusion = np.array(result["confusion"])
    assert confusion.sum() == test.size == result["n_test"]
    assert np.trace(confusion) / test.size == pytest.approx(result["accuracy"])
    assert "cache" not in result and result["fit_s"] > 0


def test_tiny_table3_run_end_to_end(tmp_path):
    cfg = ReproduceConfig(table=3, lengths_ms=(5, 10), prefixes=(2, 13), n_episodes=3, n_windows=300,
                          n_iterations=5, hidden_size=8)
    results = run_table(cfg, cache_dir=tmp_path / "cache", n_workers=1)
    written = write_outputs(results, tmp_path / "out")
    saved = json.loads((tmp_path / "out" / "results.json").read_text())
    assert len(saved["cells"]) == 2 * 2 * 2 + 2           # + the Figure 8 cell per protocol
    assert {c["column"] for c in saved["cells"] if c["table"] == 3} == {2, 13}
    assert all(0 <= c["accuracy"] <= 1 for c in saved["cells"])
    assert saved["config"]["seed"] == 0 and "torch" in saved["versions"]
    md = (tmp_path / "out" / "table3.md").read_text()
    assert "(84.7)" in md and "(90.9)" in md and "protocol: episode" in md   # the paper's 5 ms, k=2 and k=13
    for key in ("heatmap_paper", "heatmap_episode", "figure8_paper", "figure8_episode"):
        assert written[key].read_bytes()[:4] == b"\x89PNG"
    # the cache is reused: a second run prepares nothing new and gives the same accuracies
    again = run_table(cfg, cache_dir=tmp_path / "cache", n_workers=1)
    assert [c["accuracy"] for c in again["cells"]] == [c["accuracy"] for c in results["cells"]]


def test_tiny_table5_with_the_papers_selection(tmp_path):
    cfg = ReproduceConfig(table=5, lengths_ms=(5,), protocols=("episode",), n_episodes=3, n_windows=300,
                          n_iterations=3, hidden_size=8, selection="paper", models=("lstm", "raw-lstm", "minirocket"))
    results = run_table(cfg, cache_dir=tmp_path, n_workers=1)
    models = [c["model"] for c in results["cells"]]
    try:
        import aeon  # noqa: F401
        assert models == ["lstm", "raw-lstm", "minirocket"] and not results["skipped"]
    except ImportError:
        assert models == ["lstm", "raw-lstm"] and "minirocket" in results["skipped"][0]
    assert results["cells"][0]["features"] == list(PAPER_SELECTION) and results["cells"][1]["features"] is None
    assert set(results["tables"]["episode"][5.0]) == set(models)


def test_table_cells_layout():
    cache = {5: "a.npz", 40: "b.npz"}
    cells = table_cells(ReproduceConfig(table=4, lengths_ms=(5, 40), prefixes=(3,), protocols=("paper",)), {}, cache)
    assert cells[0]["features"] == ["mean", "variance", "average_amplitude", "slope", "slope_rate", "slope_range"]
    assert [c["table"] for c in cells] == [4, 4, 8] and cells[-1]["length_ms"] == 5.0
    cells = table_cells(ReproduceConfig(table=5, lengths_ms=(40,), models=("lstm-fcn", "raw-lstm")),
                        {(40.0, "paper"): ["mean", "slope"]}, cache)
    assert [c["model"] for c in cells] == ["lstm-fcn", "raw-lstm"] * 2
    assert cells[0]["features"] == ["mean", "slope"] and cells[1]["features"] is None
    assert cells[2]["features"] == list(PAPER_SELECTION)          # no selection for episode: the paper's
    assert cells[0]["model_params"] == {"n_iterations": 2000, "batch_size": 256}
    assert cells[3]["model_params"] == {"n_iterations": 2000, "batch_size": 256, "hidden_size": 64,
                                        "samples_per_step": 7}      # raw LSTM: 1 ms a step at 7 kHz


@pytest.mark.parametrize("kwargs, field", [({"table": 6}, "table"), ({"protocols": ("random",)}, "protocol"),
                                           ({"n_episodes": 1}, "episodes"), ({"selection": "best"}, "selection"),
                                           ({"models": ("svm",)}, "models"), ({"prefixes": (14,)}, "prefixes"),
                                           ({"lengths_ms": (0,)}, "lengths_ms")])
def test_bad_config_is_a_clear_error(kwargs, field):
    with pytest.raises(PhriInputError, match=field):
        ReproduceConfig(**kwargs).validate()


def test_sweep_on_a_local_ray_instance(optional_module):
    optional_module("ray")
    from phri.experiments.sweep import run_sweep

    cells = [{"i": i, "protocol": p} for i, p in enumerate(("paper", "episode", "paper"))]
    seen = []
    out = run_sweep(dict, cells, backend="ray", ray_address="local", progress=seen.append)
    assert out == cells and out is not cells and len(seen) == 3     # cell order kept, one progress tick each


def test_demo_reduced_table5_prints_ours_beside_the_paper(tmp_path, capsys):
    from phri.cli.demo import DEMO_LENGTHS_MS, table5_step

    by = table5_step(tmp_path / "t5", 3, 0, False, scenarios=("varied",), n_windows=300, n_iterations=3,
                     hidden_size=8, recommended_iterations=3)
    results = by["varied"]
    for protocol in ("paper", "episode"):
        assert sorted(results["tables"][protocol]) == sorted(float(L) for L in DEMO_LENGTHS_MS)
    assert {c["model"] for c in results["cells"]} == {"lstm", "context"}   # the paper's LSTM, phri's recommended
    printed = capsys.readouterr().err                           # phri's console writes to stderr
    assert "(97.0)" in printed and "(98.5)" in printed         # the paper's LSTM at 5 and 40 ms beside ours
    assert list((tmp_path / "t5").rglob("table5.md")) and list((tmp_path / "t5").rglob("figure8_episode*.png"))


def test_max_train_draws_that_many_training_windows_and_keeps_the_test_set(length_file):
    cell = {"cache": str(length_file), "protocol": "episode", "model": "lstm", "features": ["mean", "slope"],
            "n_frames": 1, "model_params": dict(TINY), "seed": 1, "table": 5, "length_ms": 5.0, "column": "lstm"}
    whole = train_cell(cell)
    drawn = train_cell({**cell, "max_train": 50})
    assert drawn["n_train"] == 50 < whole["n_train"] and drawn["n_test"] == whole["n_test"]
    assert ReproduceConfig(models=("minirocket",)).minirocket_max_train == 4000
    with pytest.raises(PhriInputError, match="minirocket_max_train"):
        ReproduceConfig(minirocket_max_train=1).validate()


TINY_T3 = {"table": 3, "lengths_ms": (5,), "prefixes": (2, 3), "n_episodes": 3, "n_windows": 300, "n_iterations": 3,
           "hidden_size": 8, "figure8": False}


def test_a_killed_sweep_resumes_with_only_the_unfinished_cells(tmp_path, monkeypatch):
    import dataclasses

    import phri.experiments.tables as tables
    from phri.experiments.store import open_out_dir

    cfg = ReproduceConfig(**TINY_T3)                               # 2 prefixes x 2 protocols = 4 cells
    settings = {"configs": [cfg.settings()]}
    real, calls = tables.train_cell, []

    def killed_after_two(cell):
        if len(calls) == 2:
            raise KeyboardInterrupt                                # the run is killed during its third training
        calls.append(cell)
        return real(cell)

    monkeypatch.setattr(tables, "train_cell", killed_after_two)
    store = open_out_dir(tmp_path / "out", settings)
    with pytest.raises(KeyboardInterrupt):
        run_table(cfg, cache_dir=tmp_path / "cache", n_workers=1, store=store)
    assert len(store) == 2                                         # each finished cell was written at once

    def counting(cell):
        calls.append(cell)
        return real(cell)

    calls.clear()
    monkeypatch.setattr(tables, "train_cell", counting)
    store = open_out_dir(tmp_path / "out", settings, resume=True)   # same settings: accepted
    resumed = run_table(cfg, cache_dir=tmp_path / "cache", n_workers=1, store=store)
    assert len(calls) == 2 and resumed["resumed_cells"] == 2 and len(store) == 4
    fresh = run_table(cfg, cache_dir=tmp_path / "cache", n_workers=1)      # no store: all four trained again
    assert [c["accuracy"] for c in resumed["cells"]] == [c["accuracy"] for c in fresh["cells"]]
    assert len(calls) == 6
    with pytest.raises(PhriInputError, match=r"configs\.0\.n_iterations \(3 there, 4 now\)"):   # named, short
        open_out_dir(tmp_path / "out", {"configs": [dataclasses.replace(cfg, n_iterations=4).settings()]},
                     resume=True)
    # Table 5's model settings do not decide a Table 3 run: another default model kind does not block a resume
    open_out_dir(tmp_path / "out", {"configs": [dataclasses.replace(cfg, models=("lstm",)).settings()]}, resume=True)


def test_an_existing_out_dir_is_refused_and_overwrite_removes_the_old_figures(tmp_path):
    from phri.experiments.store import open_out_dir

    out = tmp_path / "out"
    open_out_dir(tmp_path / "empty", {"a": 1})                     # a new folder is taken
    (out / "varied").mkdir(parents=True)
    (out / "varied" / "results.json").write_text("{}")
    (out / "table3_paper.png").write_bytes(b"old")
    (out / "cache").mkdir()
    (out / "cache" / "length_5ms.npz").write_bytes(b"kept")
    (out / "notes.txt").write_text("the user's own file")
    with pytest.raises(PhriInputError, match="--overwrite"):
        open_out_dir(out, {"a": 1})
    with pytest.raises(PhriInputError, match="run.json"):
        open_out_dir(out, {"a": 1}, resume=True)                   # nothing to resume there
    open_out_dir(out, {"a": 1}, overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == ["cache", "notes.txt", "run.json"]
    assert (out / "cache" / "length_5ms.npz").read_bytes() == b"kept"


def test_reproduce_cli_refuses_before_work_writes_scenario_folders_and_resumes(tmp_path, monkeypatch, capsys):
    import phri.experiments.tables as tables
    from phri.cli import run

    out = tmp_path / "out"
    out.mkdir()
    (out / "table5_episode.png").write_bytes(b"old")
    args = ["grinding", "reproduce", "--table", "3", "--lengths", "5", "--prefixes", "2", "--protocol", "episode",
            "--episodes", "3", "--n-windows", "300", "--iterations", "3", "--n-workers", "1", "--no-figure8",
            "--config", "varied", "--out-dir", str(out)]

    def no_work(*a, **k):
        raise AssertionError("worked before refusing the out-dir")

    monkeypatch.setattr("phri.experiments.scenarios.run_table", no_work)
    assert run(args) == 2 and "--overwrite" in capsys.readouterr().err
    monkeypatch.undo()
    assert run(args + ["--overwrite"]) == 0
    assert not (out / "table5_episode.png").exists()               # no old figure beside the new results
    assert (out / "varied" / "results.json").exists() and (out / "varied" / "table3_episode.png").exists()
    assert "1-2 (varied)" in (out / "table3.md").read_text()
    assert any((out / "cache").glob("length_5ms_varied-*.npz"))     # the cache lives inside the out-dir
    calls = []
    monkeypatch.setattr(tables, "train_cell", lambda cell: calls.append(cell))
    assert run(args + ["--resume"]) == 0 and calls == []            # every cell finished: nothing trained again


def test_two_scenarios_side_by_side(tmp_path):
    from phri.experiments.scenarios import run_scenarios, write_scenario_outputs

    custom = tmp_path / "stiff.toml"
    custom.write_text("robot_stiffness_n_per_m = 6.0e5\n")
    cfg = ReproduceConfig(**{**TINY_T3, "prefixes": (2,), "protocols": ("episode",)})
    by_scenario = run_scenarios(cfg, ("varied", str(custom)), cache_dir=tmp_path / "cache", n_workers=1)
    assert [r["scenario"] for r in by_scenario.values()] == ["varied", str(custom)]
    assert by_scenario[str(custom)]["grinding_config"]["robot_stiffness_n_per_m"] == 6.0e5
    assert len(list((tmp_path / "cache").glob("length_5ms_*.npz"))) == 2     # one cache per scenario config
    written = write_scenario_outputs(by_scenario, tmp_path / "out")
    md = written["markdown"].read_text()
    assert "| ms | 1-2 (varied) | 1-2 (" + str(custom) + ") |" in md and "(84.7)" in md
    assert (tmp_path / "out" / "stiff" / "table3_episode.png").exists()


def test_a_kind_with_its_own_feature_set_trains_on_the_cached_recording(tmp_path):
    from phri.models import LSTMClassifier
    from phri.models.feature_sets import FeatureSet, registered_feature_set
    from phri.models.registry import ModelKind, registered_model_kind

    class Means:
        def fit(self, X, y=None):
            return self

        def transform(self, X):
            return np.asarray(X, dtype=np.float64).mean(axis=2, keepdims=True)      # (n, channels, 1)

    with registered_feature_set(FeatureSet(name="toy-means", build=lambda model: Means())), \
            registered_model_kind(ModelKind(name="toy-context", estimator=LSTMClassifier, reads="toy-means",
                                            savable=False)):
        cfg = ReproduceConfig(table=5, lengths_ms=(5,), protocols=("episode",), n_episodes=3, n_windows=300,
                              n_iterations=3, hidden_size=8, selection="paper", models=("lstm", "toy-context"))
        results = run_table(cfg, cache_dir=tmp_path, n_workers=1)
    lstm, toy = results["cells"]
    assert toy["model"] == "toy-context" and "recording" not in toy and toy["features"] is None
    assert list(tmp_path.glob("recording_varied-*.h5"))
    assert 0 <= toy["accuracy"] <= 1 and sum(map(sum, toy["confusion"])) == toy["n_test"]
    assert toy["n_test"] == lstm["n_test"] and toy["n_train"] == lstm["n_train"]   # the same windows and split
    assert set(results["tables"]["episode"][5.0]) == {"lstm", "toy-context"}


def test_the_recommended_context_model_is_trained_at_the_training_windows_instants_only(tmp_path):
    from phri.models.registry import model_kind

    if model_kind("context").fit_recording is None:
        pytest.skip("the context kind trains on windows")
    cfg = ReproduceConfig(table=5, lengths_ms=(5,), protocols=("episode",), n_episodes=3, n_windows=300,
                          n_iterations=3, hidden_size=8, selection="paper", models=("lstm", "context"),
                          recommended_iterations=5)
    assert cfg.model_params("context") == {"n_iterations": 5}       # not the paper's LSTM settings
    results = run_table(cfg, cache_dir=tmp_path, n_workers=1)
    lstm, context = results["cells"]
    arrays, info = load_length(next(tmp_path.glob("length_5ms_*.npz")))
    ends = arrays["start"] + info["n_timesteps"] - 1
    full = ends >= context["context_samples"] - 1                     # a full context behind the instant
    assert context["n_train"] == np.count_nonzero(full[arrays["train_episode"]]) <= lstm["n_train"]
    assert context["n_test"] == np.count_nonzero(full[arrays["test_episode"]]) <= lstm["n_test"]
    assert 0 <= context["accuracy"] <= 1 and sum(map(sum, context["confusion"])) == context["n_test"]


def test_streamed_cells_score_every_decision_of_the_held_out_passes(tmp_path):
    import dataclasses

    from phri.experiments.scenarios import side_by_side_markdown

    cfg = ReproduceConfig(table=5, lengths_ms=(5,), protocols=("paper", "episode"), n_episodes=3, n_windows=300,
                          n_iterations=3, hidden_size=8, selection="paper", models=("lstm", "raw-lstm"),
                          online_models=("lstm",))
    results = run_table(cfg, cache_dir=tmp_path / "cache", n_workers=1)
    streamed = [c for c in results["cells"] if "online" in c]
    assert [(c["model"], c["protocol"]) for c in streamed] == [("lstm", "episode")]   # held-out passes exist there only
    online = streamed[0]["online"]
    arrays, _ = load_length(next((tmp_path / "cache").glob("length_5ms_*.npz")))
    assert online["n_passes"] == np.unique(arrays["episode"][arrays["test_episode"]]).size >= 1
    assert 0 <= online["per_decision_accuracy"] <= 1 and online["joins"] >= online["joins_missed"] >= 0
    assert online["path"].endswith("numba") or online["path"].endswith("numpy")
    # the streamed cell trained the same network as an unstreamed one: same accuracy on the test windows
    plain = run_table(dataclasses.replace(cfg, online_models=()), cache_dir=tmp_path / "cache", n_workers=1)
    assert [c["accuracy"] for c in plain["cells"]] == [c["accuracy"] for c in results["cells"]]
    md = side_by_side_markdown({"varied": results})
    assert "per decision %" in md and "| varied | 5 | lstm |" in md
