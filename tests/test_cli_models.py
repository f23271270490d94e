import contextlib
import dataclasses
import importlib.util
import io
import json

import numpy as np
import pytest

from phri.cli import run
from phri.grinding import simulate
from phri.io import write_recording
from phri.models import load_state_model

FAST = ["--iterations", "10", "--n-windows", "300", "--batch-size", "64"]
NAMES = ("rest", "bite", "release", "grind", "hand-guided")       # a user's own label names


@pytest.fixture(scope="module")
def recording_file(tmp_path_factory):
    rec = dataclasses.replace(simulate(n_episodes=4, seed=5), label_names=NAMES)
    path = tmp_path_factory.mktemp("rec") / "user.h5"
    write_recording(rec, path)
    return path


@pytest.fixture(scope="module")
def trained(recording_file, tmp_path_factory):
    """``phri train`` with no --kind on ``recording_file`` (and --onnx where onnx is installed), run once for the
    tests that read its model or what it said: ``{"model", "onnx", "err"}``."""
    d = tmp_path_factory.mktemp("trained")
    model, onnx, err = d / "m.pt", d / "m.onnx", io.StringIO()
    args = ["train", str(recording_file), "--window-ms", "5", "--out", str(model), *FAST, "--protocol", "episode"]
    if importlib.util.find_spec("onnx"):
        args += ["--onnx", str(onnx)]
    with contextlib.redirect_stderr(err):
        assert run(args) == 0
    return {"model": model, "onnx": onnx, "err": " ".join(err.getvalue().split())}


def test_train_then_evaluate_round_trip(trained, recording_file, tmp_path, capsys):
    model, onnx = trained["model"], trained["onnx"]
    sm = load_state_model(model)
    # no --model on a stream of 9 s passes: phri's recommended context model (2 s of causal context), ONNX too
    assert sm.label_names_ == NAMES and sm.model == "context" and sm.window_ms == 2000
    assert sm.file_extra_["training_run"]["window_samples"] == 35     # scored at the newest sample of 5 ms windows
    test = sm.file_extra_["training_run"]["test"]
    assert sum(map(sum, test["confusion"])) == test["n_windows"] > 0
    if importlib.util.find_spec("onnx") and importlib.util.find_spec("onnxruntime"):
        assert onnx.read_bytes() and "max |ONNX - PyTorch|" in trained["err"]
    scores = tmp_path / "scores.json"
    assert run(["evaluate", str(model), str(recording_file), "--out", str(scores)]) == 0
    result = json.loads(scores.read_text())
    assert result["label_names"] == list(NAMES)
    confusion = np.array(result["confusion"])
    assert confusion.sum() == result["n_windows"] and set(result["per_class"]) == set(NAMES)
    assert result["accuracy"] == pytest.approx(np.trace(confusion) / confusion.sum())          # fractions
    for name, row in zip(NAMES, confusion):
        if row.sum():
            assert result["per_class"][name]["recall"] == pytest.approx(row[NAMES.index(name)] / row.sum())
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["n_windows"] == result["n_windows"]


def test_raw_lstm_trains_on_all_windows(recording_file, tmp_path):
    model = tmp_path / "raw.pt"
    assert run(["train", str(recording_file), "-l", "5", "-o", str(model), "--kind", "raw-lstm", *FAST,
                "--protocol", "none", "--channels", "fz_n,fx_n"]) == 0
    sm = load_state_model(model)
    assert sm.model == "raw-lstm" and sm.classifier_.n_channels_in_ == 2
    assert "test" not in sm.file_extra_["training_run"]


@pytest.mark.parametrize("extra, field", [(["--kind", "svm"], "--kind"), (["--features", "mean,colour"], "features: got 'colour'"),
                                          (["--protocol", "random"], "--protocol"), (["--window-ms", "-5"], "--window-ms")])
def test_bad_train_input_is_one_clear_error(recording_file, tmp_path, capsys, extra, field):
    out = tmp_path / "m.pt"
    assert run(["train", str(recording_file), "-l", "5", "-o", str(out), *FAST, *extra]) == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err and not out.exists()


def test_missing_files_and_unknown_labels(trained, recording_file, tmp_path, capsys):
    assert run(["train", str(tmp_path / "nope.h5"), "-l", "5", "-o", str(tmp_path / "m.pt")]) == 2
    assert "RECORDING" in capsys.readouterr().err
    assert run(["evaluate", str(tmp_path / "nope.pt"), str(recording_file)]) == 2
    model = trained["model"]
    other = tmp_path / "other.h5"
    write_recording(simulate(n_episodes=1, seed=0), other)            # the simulator's own label names
    capsys.readouterr()
    assert run(["evaluate", str(model), str(other)]) == 2
    assert "label_names" in capsys.readouterr().err


def test_reproduce_rejects_bad_options(tmp_path, capsys):
    assert run(["grinding", "reproduce", "--table", "7", "--out-dir", str(tmp_path)]) == 2
    assert "table" in capsys.readouterr().err
    assert run(["grinding", "reproduce", "--lengths", "5,x", "--out-dir", str(tmp_path)]) == 2
    assert run(["grinding", "reproduce", "--protocol", "all", "--out-dir", str(tmp_path)]) == 2
    assert list(tmp_path.iterdir()) == []


def test_evaluate_needs_only_the_channels_the_model_reads(recording_file, tmp_path, capsys):
    from phri.io import read_recording

    model = tmp_path / "fz.pt"
    assert run(["train", str(recording_file), "-l", "5", "-o", str(model), *FAST, "--channels", "fz_n"]) == 0
    assert load_state_model(model).input_channels == ("fz_n",)
    rec = read_recording(recording_file)
    only_fz = tmp_path / "fz_only.h5"
    write_recording(rec.select(["fz_n"]), only_fz)
    assert run(["evaluate", str(model), str(only_fz)]) == 0
    no_fz = tmp_path / "no_fz.h5"
    write_recording(rec.select(["fx_n", "fy_n"]), no_fz)
    capsys.readouterr()
    assert run(["evaluate", str(model), str(no_fz)]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "fz_n" in err and "['fx_n', 'fy_n']" in err and "Traceback" not in err


def test_default_channels_are_all_the_recording_has(recording_file, tmp_path, capsys):
    model = tmp_path / "all.pt"
    assert run(["train", str(recording_file), "-l", "5", "-o", str(model), *FAST, "--kind", "lstm"]) == 0
    sm = load_state_model(model)
    assert sm.input_channels == ("fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm")
    assert sm.n_features_ == 6 * 7                                   # the paper's seven features on every channel
    assert "(all the recording has)" in capsys.readouterr().err


def test_no_model_named_follows_the_data(trained, recording_file):
    """No --model: the recommended context model on a stream (episodes >= its 2 s context), the paper's LSTM on
    short instances; either way the choice is said."""
    from phri.io import read_recording
    from phri.models.workflow import choose_model_kind

    rec = read_recording(recording_file)
    assert choose_model_kind(rec)[0] == "context"
    short = dataclasses.replace(rec, episode=(np.arange(rec.n_samples) // 700).astype(np.int64))   # 100 ms instances
    kind, why = choose_model_kind(short)
    assert kind == "lstm" and "shorter" in why
    assert load_state_model(trained["model"]).model == "context"     # `phri train` without --kind (and --protocol
    assert "model: context (phri's recommended" in trained["err"]       # episode, its default) said so
