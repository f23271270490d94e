import json
import os

import h5py
import numpy as np
import pytest

from phri import PhriInputError, Recording
from phri.io import (
    read_csv,
    read_recording,
    read_windows,
    write_recording,
    write_windows,
)
from phri.windows import make_windows


@pytest.mark.parametrize("suffix", [".h5", ".csv"])
def test_round_trip_is_exact(tmp_path, small_recording, suffix):
    path = tmp_path / f"rec{suffix}"
    write_recording(small_recording, path)
    back = read_recording(path)
    assert back.equals(small_recording)


@pytest.mark.parametrize("suffix", [".h5", ".csv"])
def test_round_trip_unlabelled_and_awkward_floats(tmp_path, suffix):
    samples = np.array([[1e-300, -0.0], [np.pi, 1 / 3], [123456789.123456789, -2.5e17]])
    rec = Recording(samples, 1000.0, ["x_m", "v_m_per_s"], time_s=[0.1, 0.2, 0.30000000000000004])
    path = tmp_path / f"rec{suffix}"
    write_recording(rec, path)
    assert read_recording(path).equals(rec)


def test_simulated_round_trip(tmp_path, grinding_recording):
    rec = grinding_recording.episode_recording(0)
    for suffix in (".h5", ".csv"):
        write_recording(rec, tmp_path / f"g{suffix}")
        assert read_recording(tmp_path / f"g{suffix}").equals(rec)


@pytest.mark.parametrize("suffix", [".h5", ".csv"])
def test_existing_file_is_not_overwritten(tmp_path, small_recording, suffix):
    path = tmp_path / f"rec{suffix}"
    path.write_text("precious")
    with pytest.raises(PhriInputError, match="overwrite"):
        write_recording(small_recording, path)
    assert path.read_text() == "precious"
    write_recording(small_recording, path, overwrite=True)
    assert read_recording(path).equals(small_recording)


def test_failed_write_leaves_nothing(tmp_path, small_recording, monkeypatch):
    path = tmp_path / "rec.h5"
    path.write_text("old")

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(h5py.File, "create_dataset", boom)
    with pytest.raises(RuntimeError):
        write_recording(small_recording, path, overwrite=True)
    assert path.read_text() == "old"
    assert os.listdir(tmp_path) == ["rec.h5"]


def test_csv_refuses_reserved_channel_before_writing(tmp_path):
    rec = Recording(np.zeros((2, 1)), 10.0, ["label"])
    with pytest.raises(PhriInputError, match="channels"):
        write_recording(rec, tmp_path / "r.csv")
    assert not list(tmp_path.iterdir())


def test_corrupt_and_wrong_files(tmp_path, small_recording):
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"\x89HDF not really" * 10)
    with pytest.raises(PhriInputError, match="readable HDF5"):
        read_recording(junk)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["data"] = [1, 2, 3]
    with pytest.raises(PhriInputError, match="format"):
        read_recording(other)
    ws_path = tmp_path / "w.h5"
    write_windows(make_windows(small_recording, 1), ws_path)
    with pytest.raises(PhriInputError, match="phri.recording"):
        read_recording(ws_path)
    with pytest.raises(PhriInputError, match="path"):
        read_recording(tmp_path / "missing.csv")
    with pytest.raises(PhriInputError, match=".csv"):
        read_recording(tmp_path / "rec.txt")


def test_nan_in_file_is_rejected(tmp_path):
    path = tmp_path / "nan.csv"
    path.write_text("time_s,fz_n\n0.0,1.0\n0.001,nan\n")
    with pytest.raises(PhriInputError, match=r"fz_n \(row 2 of nan.csv\).*finite"):
        read_csv(path)


def test_foreign_csv_infers_rate_units_and_labels(tmp_path):
    path = tmp_path / "robot.csv"
    path.write_text("time_s,fz_n,tz_nm,label\n0.000,1,0.1,touch\n0.001,2,0.2,touch\n0.002,3,0.3,\n0.003,4,0.4,free\n")
    rec = read_csv(path)
    assert rec.sample_rate_hz == pytest.approx(1000.0)
    assert rec.units == ("N", "N*m")
    assert rec.label_names == ("touch", "free")
    assert rec.labels.tolist() == [0, 0, -1, 1]


@pytest.mark.parametrize(
    "body, field",
    [
        ("time_s,fz_n\n0.0,abc\n", "fz_n (row 1"),
        ("time_s,fz_n\n0.0\n", "row 1"),
        ("fz_n\n1.0\n", "header"),
        ("time_s,episode,fz_n\n0.0,1.5,2\n", "episode (row 1"),
        ("# phri-recording {\"label_names\": [\"a\"]}\ntime_s,fz_n,label\n0.0,1,b\n", "label (row 1"),
    ],
)
def test_bad_csv_cells(tmp_path, body, field):
    path = tmp_path / "bad.csv"
    path.write_text(body)
    with pytest.raises(PhriInputError) as err:
        read_csv(path)
    assert field in str(err.value)


def test_window_file_round_trip(tmp_path, small_recording):
    ws = make_windows(small_recording, 1, hop_ms=0.5)
    path = tmp_path / "w.h5"
    write_windows(ws, path)
    back = read_windows(path)
    np.testing.assert_array_equal(back.X, ws.X)
    for name in ("y", "episode", "start"):
        np.testing.assert_array_equal(getattr(back, name), getattr(ws, name))
    assert back.label_names == ws.label_names and back.window_ms == ws.window_ms
    assert json.loads(json.dumps(back.metadata)) == back.metadata


def test_a_killed_writers_temporary_is_removed_by_the_next_write(tmp_path, small_recording):
    """Fails on the old code (row 17: a kill -9 mid-write left a hidden .tmp behind for ever)."""
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True, check=True)
    pid = int(dead.stdout)                                           # a process that has ended
    stale = tmp_path / f".rec.h5.{pid}-abc123.tmp"
    stale.write_bytes(b"x" * 1000)
    legacy = tmp_path / ".rec.h5.k3j4h5.tmp"                         # an older phri's name (no pid)
    legacy.write_bytes(b"x")
    alive = tmp_path / f".rec.h5.{os.getpid()}-live.tmp"              # a writer still running: left alone
    alive.write_bytes(b"x")
    other = tmp_path / f".other.h5.{pid}-abc.tmp"                     # another target's: left alone
    other.write_bytes(b"x")
    write_recording(small_recording, tmp_path / "rec.h5")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["rec.h5", alive.name, other.name])


@pytest.mark.parametrize("overwrite", [False, True])
def test_writing_onto_a_folder_is_a_clear_error(tmp_path, small_recording, overwrite):
    """Fails on the old code with overwrite (row 10: --overwrite onto a directory gave a traceback)."""
    (tmp_path / "out.h5").mkdir()
    with pytest.raises(PhriInputError, match="folder"):
        write_recording(small_recording, tmp_path / "out.h5", overwrite=overwrite)
    assert (tmp_path / "out.h5").is_dir() and list(tmp_path.iterdir()) == [tmp_path / "out.h5"]


def flip_bit_at(path, needle: bytes, out, bit=0):
    """A copy of ``path`` with one bit flipped in the first occurrence of ``needle`` (raw file bytes)."""
    data = bytearray(path.read_bytes())
    i = bytes(data).find(needle)
    assert i >= 0, "the value is stored verbatim in the file"
    data[i] ^= 1 << bit
    out.write_bytes(bytes(data))
    return out


def test_a_bit_flip_in_a_recordings_arrays_or_attributes_is_a_clear_error(tmp_path):
    """Fails on the old code (row 12: a flipped HDF5 recording was read without complaint)."""
    samples = np.arange(600, dtype=np.float64).reshape(100, 6) + 0.25
    rec = Recording(samples, 7000.0, ["fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm"])
    path = write_recording(rec, tmp_path / "rec.h5")
    import struct

    in_samples = flip_bit_at(path, struct.pack("<d", 300.25), tmp_path / "a.h5")       # still finite: 300.25000...01
    with pytest.raises(PhriInputError, match="samples.*damaged"):
        read_recording(in_samples)
    in_attrs = flip_bit_at(path, b'"tx_nm"', tmp_path / "b.h5", bit=1)                 # a channel renamed
    with pytest.raises(PhriInputError, match="attrs_sha256"):
        read_recording(in_attrs)
    assert read_recording(path).equals(rec)


def test_a_bit_flip_in_a_window_file_is_a_clear_error(tmp_path, small_recording):
    import struct

    ws = make_windows(small_recording, 1.0)
    path = write_windows(ws, tmp_path / "w.h5")
    value = np.float32(ws.X[3, 2, 4])
    flipped = flip_bit_at(path, struct.pack("<f", value), tmp_path / "f.h5")
    with pytest.raises(PhriInputError, match="damaged"):
        read_windows(flipped)


def test_a_version_1_recording_without_checksums_still_loads(tmp_path, small_recording):
    path = tmp_path / "old.h5"
    with h5py.File(path, "w") as f:                                   # the layout phri wrote before checksums
        f.attrs.update({"format": "phri.recording", "format_version": 1, "sample_rate_hz": 7000.0,
                        "channels": json.dumps(list(small_recording.channels)),
                        "units": json.dumps(list(small_recording.units)),
                        "label_names": json.dumps(list(small_recording.label_names)),
                        "metadata": json.dumps(dict(small_recording.metadata))})
        for name in ("samples", "time_s", "episode", "labels"):
            f.create_dataset(name, data=getattr(small_recording, name))
    assert read_recording(path).equals(small_recording)


@pytest.mark.parametrize("cell", ["1e300", "-1e39", "nan", "inf", "-Infinity"])
def test_a_non_finite_or_overflowing_csv_cell_names_its_row_and_column(tmp_path, cell):
    """Fails on the old code (row 14: 1e300 was accepted here and reported later as "NaN/inf", the row not named)."""
    path = tmp_path / "r.csv"
    path.write_text("time_s,fx_n,fz_n\n0.0,1,2\n0.001,3,4\n0.002,5," + cell + "\n0.003,7,8\n")
    with pytest.raises(PhriInputError, match=r"fz_n \(row 3 of r.csv\)"):
        read_csv(path)


def test_a_huge_value_is_refused_by_the_recording_itself():
    with pytest.raises(PhriInputError, match=r"samples\[1, 0\].*overflow"):
        Recording(np.array([[0.0], [1e300]]), 100.0, ["fz_n"])
