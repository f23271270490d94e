import numpy as np
import pytest

from phri import PhriInputError, Recording
from phri.recording import WRENCH_CHANNELS, unit_of


def test_units_from_names():
    rec = Recording(np.zeros((3, 6)), 7000.0, WRENCH_CHANNELS)
    assert rec.units == ("N", "N", "N", "N*m", "N*m", "N*m")
    assert unit_of("v_m_per_s") == "m/s" and unit_of("x_m") == "m"


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"samples": np.zeros(5)}, "samples"),
        ({"samples": np.array([[0.0], [np.nan]])}, "samples[1, 0]"),
        ({"samples": np.array([[0.0], [np.inf]])}, "samples[1, 0]"),
        ({"sample_rate_hz": 0.0}, "sample_rate_hz"),
        ({"sample_rate_hz": float("nan")}, "sample_rate_hz"),
        ({"channels": ("a", "b")}, "channels"),
        ({"labels": np.array([0, 1])}, "label_names"),
        ({"labels": np.array([0, 5]), "label_names": ("a",)}, "labels"),
        ({"labels": np.array([0.0, 1.0]), "label_names": ("a", "b")}, "labels"),
        ({"episode": np.array([0])}, "episode"),
        ({"time_s": np.array([0.0, 0.0])}, "time_s[1]"),
    ],
)
def test_bad_input_names_the_field(kwargs, field):
    args = {"samples": np.zeros((2, 1)), "sample_rate_hz": 10.0, "channels": ("fz_n",)}
    args.update(kwargs)
    with pytest.raises(PhriInputError) as err:
        Recording(**args)
    assert err.value.field.startswith(field)
    assert "expected" in str(err.value)


def test_time_may_restart_between_episodes():
    rec = Recording(np.zeros((4, 1)), 10.0, ["fz_n"], time_s=[0.0, 0.1, 0.0, 0.1], episode=[0, 0, 1, 1])
    assert [e for e, _ in rec.episode_slices()] == [0, 1]


def test_select_and_channel(small_recording):
    sub = small_recording.select(["fz_n", "tx_nm"])
    assert sub.channels == ("fz_n", "tx_nm") and sub.units == ("N", "N*m")
    np.testing.assert_array_equal(sub.channel("fz_n"), small_recording.samples[:, 2])
    with pytest.raises(PhriInputError, match="channel"):
        small_recording.channel("fq_n")


def test_episode_recording_and_concatenate(small_recording):
    first = small_recording.episode_recording(0)
    second = small_recording.episode_recording(1)
    assert first.n_samples == second.n_samples == 30
    joined = Recording.concatenate([first, second])
    assert joined.equals(small_recording)
    with pytest.raises(PhriInputError):
        small_recording.episode_recording(7)
    other = Recording(np.zeros((2, 1)), 7000.0, ["fz_n"])
    with pytest.raises(PhriInputError, match="channels"):
        Recording.concatenate([small_recording, other])


def test_two_files_numbered_from_zero_keep_their_own_episodes(small_recording):
    """Two recordings (files), each with its episodes numbered from 0: joined, each episode stays its own (its time
    restarts with it), not a continuation of the other file's; the timing check that train runs passes."""
    from phri.contract import check_timing

    joined = Recording.concatenate([small_recording, small_recording])
    assert len(joined.episodes) == 2 * len(small_recording.episodes)
    for e in np.unique(joined.episode):
        assert np.all(np.diff(joined.time_s[joined.episode == e]) > 0)
    check_timing(joined)
    np.testing.assert_array_equal(joined.episode_recording(int(joined.episode.max())).samples,
                                  small_recording.episode_recording(int(small_recording.episode.max())).samples)
