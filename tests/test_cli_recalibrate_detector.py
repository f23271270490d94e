"""``phri model recalibrate-detector``: the same network, the detector calibrated afresh as ``train`` does it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri.cli import run
from phri.io import write_recording
from phri.models import load_state_model
from phri.models.contact_calibration import detector_for_recording
from phri.online import OnlineClassifier
from phri.online.evaluate import stream_recording

@pytest.fixture(scope="module")
def files(tiny_context, tmp_path_factory):
    rec = tiny_context["rec"]
    d = tmp_path_factory.mktemp("recal")
    write_recording(rec, d / "train.h5")
    m = load_state_model(tiny_context["path"])
    config = m.contact_detector_["config"]
    # a detector from an older version: other settings than this version's calibration gives
    m.contact_detector_ = {**m.contact_detector_, "config": {k: v for k, v in config.items() if k != "lift_s"}
                           | {"threshold": 123.0, "onset_force_n": 0.0, "release_force_n": 0.0}}
    m.save(d / "old.pt", extra={"training_run": {"seed": 0}})
    return rec, d


def test_the_network_is_kept_and_the_detector_is_the_one_train_calibrates(files, capsys):
    rec, d = files
    out = d / "new.pt"
    assert run(["model", "recalibrate-detector", "-m", str(d / "old.pt"), "--train", str(d / "train.h5"),
                "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().err
    old, new = load_state_model(d / "old.pt"), load_state_model(out)
    assert old.contact_detector_["config"]["threshold"] == 123.0
    want = detector_for_recording(rec)
    got = new.contact_detector_["config"]
    assert {**got, "force_weights": tuple(got["force_weights"])} == want["config"] and got["threshold"] != 123.0
    assert "lift_s" in new.contact_detector_["config"]
    one = rec.episode_recording(0)      # the network's output, decision by decision, without the detector
    a = stream_recording(OnlineClassifier(old, contact_detector=False), one).probabilities
    b = stream_recording(OnlineClassifier(new, contact_detector=False), one).probabilities
    assert a.shape[0] > 5000 and np.array_equal(a, b, equal_nan=True)
    assert new.start_up_model_ is not None and new.start_up_model_.n_timesteps_in_ == old.start_up_model_.n_timesteps_in_
    run_info = new.file_extra_["training_run"]
    assert run_info["seed"] == 0 and run_info["detector_recalibrated_on"] == str(d / "train.h5")


def test_bad_input_is_refused_and_nothing_is_written(files, tmp_path, capsys):
    rec, d = files
    old = str(d / "old.pt")
    existing = tmp_path / "exists.pt"
    existing.write_bytes(b"keep")
    assert run(["model", "recalibrate-detector", "-m", old, "--train", str(d / "train.h5"), "-o", str(existing)]) == 2
    assert "--out" in capsys.readouterr().err and existing.read_bytes() == b"keep"
    out = tmp_path / "m.pt"
    assert run(["model", "recalibrate-detector", "-m", old, "--train", str(tmp_path / "nope.h5"), "-o", str(out)]) == 2
    assert "--train" in capsys.readouterr().err and not out.exists()
    other = tmp_path / "other.h5"
    write_recording(dataclasses.replace(rec, label_names=("a", "b", "c", "d", "e")), other)
    assert run(["model", "recalibrate-detector", "-m", old, "--train", str(other), "-o", str(out)]) == 2
    assert "the model's states" in capsys.readouterr().err and not out.exists()
    slow = tmp_path / "slow.h5"
    write_recording(rec.resampled(3500.0), slow)
    assert run(["model", "recalibrate-detector", "-m", old, "--train", str(slow), "-o", str(out)]) == 2
    assert "Hz" in capsys.readouterr().err and not out.exists()
