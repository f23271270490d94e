import numpy as np
import pytest

from phri import PhriInputError, episode_split
from phri.grinding import GRINDING_STATES, PAPER_WINDOW_MS, window_dataset


@pytest.mark.parametrize("window_ms", [5, 40, 100])
def test_balanced_pure_windows(grinding_recording, window_ms):
    ws = window_dataset(grinding_recording, window_ms, n_windows=1000, seed=1, channels=["fz_n", "fx_n"])
    assert ws.X.shape == (1000, 2, round(window_ms * 7))
    assert ws.class_counts() == {name: 200 for name in GRINDING_STATES}
    rec_labels = grinding_recording.labels
    for s, y in zip(ws.start[::50], ws.y[::50]):
        assert np.all(rec_labels[s:s + ws.n_timesteps] == y)
    assert ws.metadata["recording"]["seed"] == 3


def test_episode_ids_allow_disjoint_split(grinding_recording):
    ws = window_dataset(grinding_recording, 10, n_windows=500)
    train, test = episode_split(ws, seed=0)
    assert set(train.episode).isdisjoint(test.episode)


def test_too_many_windows_says_how_many_exist(grinding_recording):
    with pytest.raises(PhriInputError, match="cutting_in|simulate more"):
        window_dataset(grinding_recording, 100, n_windows=10_000_000)


def test_paper_lengths():
    assert PAPER_WINDOW_MS == (5, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100)
