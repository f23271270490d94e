"""The wrench's sign convention in the data contract: declared by the data, recorded by the model, mismatches refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri.cli import app
from phri.contract import PHRI_CONVENTION, convert_wrench, parse_convention, wrench_convention_of
from phri.errors import PhriInputError
from phri.models import load_state_model
from phri.online import OnlineClassifier
from phri.recording import WRENCH_CHANNELS, Recording
from phri.sensors.replay import RecordingReplay

OTHER = "z=toward_robot,wrench=tool_on_robot"


def _declared(rec: Recording, convention: str | None) -> Recording:
    meta = {k: v for k, v in rec.metadata.items() if k != "wrench_convention"}
    if convention is not None:
        meta["wrench_convention"] = convention
    return dataclasses.replace(rec, metadata=meta)


def test_simulators_declare_their_conventions(online_files):
    from phri.experiments.independent_grinding import simulate_passes

    assert wrench_convention_of(online_files["rec"]) == PHRI_CONVENTION
    assert wrench_convention_of(simulate_passes(n_passes=1, seed=3)) == OTHER


def test_a_model_records_its_training_data_convention_and_refuses_another(online_files):
    model = load_state_model(online_files["model"])
    assert model.wrench_convention_ == PHRI_CONVENTION and model.contract()["wrench_convention"] == PHRI_CONVENTION
    rec = online_files["rec"]
    with pytest.raises(PhriInputError, match="wrench_convention: got 'z=toward_robot,wrench=tool_on_robot'"):
        model.bind_recording(_declared(rec, OTHER))
    with pytest.raises(PhriInputError, match="for the source"):
        OnlineClassifier(model).check_source(RecordingReplay(_declared(rec, OTHER)))
    model.bind_recording(_declared(rec, None))  # undeclared data is taken as it is
    OnlineClassifier(model).check_source(RecordingReplay(rec))


def test_conversion_is_a_proper_frame_change_and_round_trips():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(20, 6))
    rec = Recording(x, 1000.0, WRENCH_CHANNELS, metadata={"wrench_convention": PHRI_CONVENTION})
    for other in ("z=toward_robot,wrench=robot_on_tool", "z=toward_part,wrench=tool_on_robot", OTHER):
        there = convert_wrench(rec, other)
        back = convert_wrench(there, PHRI_CONVENTION)
        np.testing.assert_array_equal(back.samples, x)
        assert wrench_convention_of(there) == other and wrench_convention_of(back) == PHRI_CONVENTION
        # forces and torques change alike (a rotation and a sense), so the torque of a force at a lever
        # r = (0, 0, L) keeps the relation t = r x f in the new frame with r turned the same way
        signs = there.samples[0] / x[0]
        np.testing.assert_allclose(signs[:3], signs[3:])
        assert np.prod(np.sign(signs[:3])) == (1 if "robot_on_tool" in other else -1)  # a turn keeps handedness
    turned = convert_wrench(rec, "z=toward_robot,wrench=robot_on_tool")
    np.testing.assert_array_equal(turned.samples[:, [0, 3]], x[:, [0, 3]])  # a half turn about x keeps x


def test_bad_conventions_and_mixtures_are_named():
    with pytest.raises(PhriInputError, match="wrench_convention: got 'z=toward_part'"):
        parse_convention("z=toward_part")
    rec = Recording(np.zeros((3, 6)), 1000.0, WRENCH_CHANNELS)
    with pytest.raises(PhriInputError, match="wrench_convention: got None"):
        convert_wrench(rec, PHRI_CONVENTION)
    a, b = _declared(rec, PHRI_CONVENTION), _declared(rec, OTHER)
    with pytest.raises(PhriInputError, match=r"recordings\[1\].metadata.wrench_convention"):
        Recording.concatenate([a, b])


def test_convert_command_declares_and_converts(tmp_path):
    from typer.testing import CliRunner

    from phri.io import read_recording, write_recording

    rec = Recording(np.tile([1.0, 2.0, 3.0, 0.1, 0.2, 0.3], (4, 1)), 1000.0, WRENCH_CHANNELS)
    write_recording(rec, tmp_path / "raw.h5")
    runner = CliRunner()
    r = runner.invoke(app, ["convert", str(tmp_path / "raw.h5"), "-o", str(tmp_path / "declared.h5"), "--from", OTHER,
                            "--wrench-convention", OTHER])
    assert r.exit_code == 0, r.output
    declared = read_recording(tmp_path / "declared.h5")
    assert wrench_convention_of(declared) == OTHER and np.array_equal(declared.samples, rec.samples)
    r = runner.invoke(app, ["convert", str(tmp_path / "declared.h5"), "-o", str(tmp_path / "phri.h5"),
                            "--wrench-convention", PHRI_CONVENTION])
    assert r.exit_code == 0, r.output
    out = read_recording(tmp_path / "phri.h5")
    assert out.samples[0].tolist() == [-1.0, 2.0, 3.0, -0.1, 0.2, 0.3]
    r = runner.invoke(app, ["convert", str(tmp_path / "raw.h5"), "-o", str(tmp_path / "x.h5"),
                            "--wrench-convention", "z=up"])
    assert r.exit_code != 0 and not (tmp_path / "x.h5").exists()


def test_a_source_that_knows_no_convention_is_declared_by_its_user(online_files):
    """A Net F/T knows no convention (the tool transform set in it decides): its user declares one, and a model
    trained on another then refuses the sensor, as it refuses a declared recording."""
    from phri.sensors import open_source
    from phri.sensors.netft_sim import NetFTSimulator

    model = OnlineClassifier(load_state_model(online_files["model"]))
    rec = Recording(np.tile([1.0, 2, 3, 0.1, 0.2, 0.3], (70, 1)), 7000.0, WRENCH_CHANNELS)
    with NetFTSimulator(rec) as sim:
        url = f"netft://{sim.address[0]}:{sim.address[1]}"
        with open_source(url) as undeclared:
            assert wrench_convention_of(undeclared) is None
            model.check_source(undeclared)  # undeclared: taken as it is
        with open_source(url, wrench_convention="wrench=tool_on_robot,z=toward_robot") as other:
            assert other.wrench_convention == OTHER  # canonical
            with pytest.raises(PhriInputError, match="for the source"):
                model.check_source(other)
    with pytest.raises(PhriInputError, match="wrench_convention: got 'z=up'"):
        open_source(url, wrench_convention="z=up")


def test_a_declaration_that_contradicts_the_recording_or_is_dropped_is_refused(online_files, tmp_path):
    from phri.io import write_recording
    from phri.sensors import open_source
    from phri.sensors.base import register_scheme, unregister_scheme

    path = tmp_path / "undeclared.h5"
    write_recording(_declared(online_files["rec"], None), path)
    assert RecordingReplay(path, wrench_convention=OTHER).wrench_convention == OTHER  # declared by its user
    with pytest.raises(PhriInputError, match="the one the recording declares itself, 'z=toward_part"):
        RecordingReplay(online_files["recording"], wrench_convention=OTHER)

    def open_plain(url, *, realtime=True):  # a plug-in scheme that takes no wrench_convention
        return RecordingReplay(path, realtime=realtime)

    register_scheme("plainconv", open_plain)
    try:
        with pytest.raises(PhriInputError, match="the plainconv scheme takes no wrench_convention"):
            open_source("plainconv:x", wrench_convention=OTHER)
    finally:
        unregister_scheme("plainconv")


def test_stream_and_record_carry_the_declared_convention_into_their_files(online_files, tmp_path):
    from typer.testing import CliRunner

    from phri.io import read_recording, write_recording
    from phri.online.stream_log import read_stream_log

    path = tmp_path / "undeclared.h5"
    write_recording(_declared(online_files["rec"], None), path)
    runner = CliRunner()
    r = runner.invoke(app, ["record", f"replay:{path}", "--fast", "-o", str(tmp_path / "rec.h5"),
                            "--wrench-convention", PHRI_CONVENTION])
    assert r.exit_code == 0, r.output
    assert wrench_convention_of(read_recording(tmp_path / "rec.h5")) == PHRI_CONVENTION
    r = runner.invoke(app, ["stream", "-m", str(online_files["model"]), "-s", f"replay:{path}", "--fast",
                            "--log", str(tmp_path / "log.h5"), "--wrench-convention", PHRI_CONVENTION])
    assert r.exit_code == 0, r.output
    assert read_stream_log(tmp_path / "log.h5")["metadata"]["wrench_convention"] == PHRI_CONVENTION
    r = runner.invoke(app, ["stream", "-m", str(online_files["model"]), "-s", f"replay:{path}", "--fast",
                            "--log", str(tmp_path / "refused.h5"), "--wrench-convention", OTHER])
    assert isinstance(r.exception, PhriInputError) and "for the source" in str(r.exception)  # exit 2 from phri's main
    assert not (tmp_path / "refused.h5").exists()
