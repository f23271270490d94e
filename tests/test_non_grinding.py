"""Data that is not grinding: another rate, other channel names, uneven classes, through the CLI with default options.

The data are a stand-in for another robot task's force/torque set as a user would write it: a foreign CSV
(header only, no phri comment line), 47.6 Hz (a 21 ms step), 15 samples per instance, one episode id per
instance, six axes named ``Fx .. Tz``, three classes of 60, 36 and 24 instances. Each class pushes along its
own axis, so a working pipeline separates them; what is tested is that every default follows the data.
"""

import json

import numpy as np
import pytest

from phri.cli import run
from phri.models import load_state_model

AXES = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
CLASSES = {"push": (60, 2), "slide": (36, 0), "twist": (24, 5)}      # instances, the axis each one loads
STEP_S = 0.021                                                       # 47.6 Hz
PER_INSTANCE = 15


def _err(capsys) -> str:
    return " ".join(capsys.readouterr().err.split())                # the console wraps long lines


def _write_csv(path, seed, *, episode=True, axes=AXES, names=None, scale=1.0, step_s=STEP_S):
    """``axes``: the columns written, in this order; ``names``: what they are called (default the axes)."""
    rng = np.random.default_rng(seed)
    plan = [name for name, (n, _) in CLASSES.items() for _ in range(int(n * scale))]
    rng.shuffle(plan)
    ramp = np.sin(np.linspace(0, np.pi, PER_INSTANCE))               # the load rises and falls within an instance
    lines = [",".join(["time_s", *(["episode"] if episode else []), *(names or axes), "label"])]
    k = 0
    for i, name in enumerate(plan):
        x = rng.normal(0.0, 0.5, size=(PER_INSTANCE, 6))
        x[:, CLASSES[name][1]] += rng.uniform(4.0, 8.0) * ramp
        for row in x:
            cols = [repr(k * step_s), *([str(i)] if episode else []), *(repr(float(row[AXES.index(a)])) for a in axes), name]
            lines.append(",".join(cols))
            k += 1
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("task")
    return _write_csv(folder / "train.csv", 0), _write_csv(folder / "held_out.csv", 1, scale=0.25), folder


def test_train_and_evaluate_with_default_options(data, tmp_path, capsys):
    train_csv, held_out_csv, _ = data
    model = tmp_path / "task.pt"
    assert run(["train", str(train_csv), "--window-ms", "300", "--out", str(model)]) == 0
    err = _err(capsys)
    assert "window_ms=300 is 14.29 samples at 47.62 Hz: rounded to 14 samples (294 ms at 47.62 Hz)" in err
    assert "Fx, Fy, Fz, Tx, Ty, Tz (all the recording has)" in err
    assert "the most the data allow" in err and "held out" in err
    sm = load_state_model(model)
    assert sm.sample_rate_hz == pytest.approx(1 / STEP_S) and sm.n_timesteps_in_ == 14
    assert sm.input_channels == AXES and set(sm.label_names_) == set(CLASSES)
    run_info = sm.file_extra_["training_run"]
    # the smallest class (24 instances x 2 windows of 14 in 15 samples) sets the balanced limit
    assert run_info["n_windows"] == 3 * 48 and run_info["balance"] is True
    scores = tmp_path / "scores.json"
    assert run(["evaluate", str(model), str(held_out_csv), "--out", str(scores)]) == 0
    result = json.loads(scores.read_text())
    assert result["n_windows"] == 30 and result["accuracy"] >= 0.9     # 30 held-out instances, one window each


def test_select_names_all_features_and_no_balance(data, tmp_path):
    train_csv, _, folder = data
    pairs = tmp_path / "pairs.pt"
    assert run(["train", str(train_csv), "-l", "294", "-o", str(pairs), "--iterations", "50",
                "--features", "Fz:mean,Tz:variance,Fx:average_amplitude", "--protocol", "none"]) == 0
    sm = load_state_model(pairs)
    assert sm.input_channels == ("Fx", "Fz", "Tz")                     # only the channels the pairs name
    assert "test" not in sm.file_extra_["training_run"]
    # evaluation needs only those channels, in any order
    only = _write_csv(folder / "three_axes.csv", 2, axes=("Tz", "Fz", "Fx"), scale=0.25)
    assert run(["evaluate", str(pairs), str(only)]) == 0
    everything = tmp_path / "all.pt"
    assert run(["train", str(train_csv), "-l", "294", "-o", str(everything), "--iterations", "20",
                "--features", "all", "--channels", "Fz", "--no-balance"]) == 0
    info = load_state_model(everything).file_extra_["training_run"]
    assert info["balance"] is False and info["n_windows"] == 2 * 120  # every valid window: 2 per instance
    assert len(load_state_model(everything).features) == 16


def test_messages_name_the_real_limits(data, tmp_path, capsys):
    train_csv, _, _ = data
    out = tmp_path / "m.pt"
    assert run(["train", str(train_csv), "-l", "300", "-o", str(out), "--n-windows", "14300"]) == 2
    err = _err(capsys)
    assert "at most 144" in err and "smallest class 'twist' has 48" in err and not out.exists()
    assert run(["train", str(train_csv), "-l", "330", "-o", str(out)]) == 2
    err = _err(capsys)
    assert "16 samples (336 ms" in err and "15 samples (315 ms" in err and "335.99" not in err
    assert run(["train", str(train_csv), "-l", "300", "-o", str(out), "--channels", "fz_n"]) == 2
    assert "['Fx', 'Fy', 'Fz', 'Tx', 'Ty', 'Tz']" in _err(capsys)
    assert run(["train", str(train_csv), "-l", "300", "-o", str(out), "--features", "fz_n:mean"]) == 2
    assert "fz_n:mean" in _err(capsys)


def test_evaluate_lists_the_recordings_channels(data, tmp_path, capsys):
    train_csv, _, folder = data
    model = tmp_path / "m.pt"
    assert run(["train", str(train_csv), "-l", "294", "-o", str(model), "--iterations", "5",
                "--channels", "Fx,Tz", "--protocol", "none"]) == 0
    other = _write_csv(folder / "renamed.csv", 3, names=("fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm"), scale=0.25)
    capsys.readouterr()
    assert run(["evaluate", str(model), str(other)]) == 2
    err = _err(capsys)
    assert "Fx" in err and "'fx_n', 'fy_n', 'fz_n', 'tx_nm', 'ty_nm', 'tz_nm'" in err


def test_a_csv_without_episodes_is_warned_about(data, tmp_path, capsys):
    _, _, folder = data
    flat = _write_csv(folder / "flat.csv", 4, episode=False, scale=0.5)
    assert run(["train", str(flat), "-l", "294", "-o", str(tmp_path / "m.pt"), "--iterations", "5",
                "--protocol", "none"]) == 0
    err = _err(capsys)
    assert "no 'episode' column" in err and "windows may span separate instances" in err


def test_another_rate_is_an_error_naming_both_or_resampled(data, tmp_path, capsys):
    train_csv, _, folder = data
    model = tmp_path / "m.pt"
    assert run(["train", str(train_csv), "-l", "294", "-o", str(model), "--iterations", "5",
                "--protocol", "none"]) == 0
    faster = _write_csv(folder / "50hz.csv", 5, scale=0.25, step_s=0.02)
    capsys.readouterr()
    assert run(["evaluate", str(model), str(faster)]) == 2
    err = _err(capsys)
    assert "sample_rate_hz: got 50" in err and "47.619" in err and "--resample" in err
    assert run(["evaluate", str(model), str(faster), "--resample"]) == 0
    assert "resampling the recording from 50 Hz" in _err(capsys)


# -- issue 22's done-when: 3 channels, 100 Hz, 4 uneven classes, every command with its default options ----
UNEVEN = {"rest": 0.4, "push": 0.3, "pull": 0.2, "shake": 0.1}      # share of the instances


def _write_three_channel_csv(path, seed, n_instances):
    """Instances of 0.8-1.6 s at 100 Hz on channels ``a b c``: push raises a, pull lowers b, shake shakes c."""
    rng = np.random.default_rng(seed)
    names = list(UNEVEN)
    plan = rng.choice(len(names), size=n_instances, p=list(UNEVEN.values()))
    lines, k = ["time_s,episode,a,b,c,label"], 0
    for i, c in enumerate(plan):
        n = int(rng.integers(80, 160))
        x = rng.normal(0.0, 0.3, (n, 3))
        x[:, 0] += 3.0 * (c == 1)
        x[:, 1] -= 3.0 * (c == 2)
        x[:, 2] += 3.0 * (c == 3) * np.sin(1.3 * np.arange(n))
        for row in x:
            lines.append(",".join([repr(k * 0.01), str(i), *(repr(float(v)) for v in row), names[c]]))
            k += 1
    path.write_text("\n".join(lines) + "\n")
    return path


def test_issue22_commands_work_on_a_three_channel_100hz_csv_with_default_options(tmp_path, monkeypatch, capsys):
    from phri.io import read_recording

    monkeypatch.chdir(tmp_path)                                      # the commands exactly as written
    data = _write_three_channel_csv(tmp_path / "data.csv", 0, 60)
    _write_three_channel_csv(tmp_path / "other.csv", 1, 20)
    assert data.exists()
    assert run(["train", "data.csv", "--window-ms", "50", "-o", "m.pt"]) == 0
    sm = load_state_model(tmp_path / "m.pt")
    assert sm.input_channels == ("a", "b", "c") and set(sm.label_names_) == set(UNEVEN) and sm.sample_rate_hz == 100
    capsys.readouterr()
    assert run(["evaluate", "m.pt", "other.csv"]) == 0
    scores = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert scores["accuracy"] > 0.9                                  # the classes are separable: a pipeline that works
    assert run(["plot", "data.csv", "-o", "x.png"]) == 0
    assert (tmp_path / "x.png").stat().st_size > 10_000
    assert run(["stream", "-m", "m.pt", "-s", "replay:other.csv", "--fast"]) == 0
    out = capsys.readouterr().out
    assert "accuracy vs the replay's labels" in out and "the source ended" in out
    assert run(["record", "replay:other.csv", "--seconds", "2", "-o", "r.h5"]) == 0
    rec = read_recording(tmp_path / "r.h5")
    assert rec.channels == ("a", "b", "c", "status") and rec.sample_rate_hz == 100
    # two seconds of a real-time replay: about 200 samples (the host may lag a little, never run ahead)
    assert 150 <= rec.n_samples <= 200
    other = read_recording(tmp_path / "other.csv")
    np.testing.assert_allclose(rec.select(("a", "b", "c")).samples, other.select(("a", "b", "c")).samples[:rec.n_samples])
    # the replay's true labels come along: the recording can be evaluated on (and trained on)
    assert [rec.label_names[k] for k in rec.labels] == [other.label_names[k] for k in other.labels[:rec.n_samples]]
    capsys.readouterr()
    assert run(["evaluate", "m.pt", "r.h5"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["n_windows"] > 0
