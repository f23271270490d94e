import warnings

import numpy as np
import pytest

from phri import (
    PhriInputError,
    Recording,
    WindowSet,
    episode_split,
    make_windows,
    sample_windows,
    shuffled_split,
)
from phri.windows import (
    WindowRoundingWarning,
    max_windows,
    split_indices,
    window_length,
)


def _rec(labels, episode=None, rate=1000.0):
    n = len(labels)
    return Recording(np.arange(n, dtype=float)[:, None] * [1.0, -1.0], rate, ["fz_n", "fx_n"], labels=np.array(labels),
                     label_names=("a", "b", "c"), episode=episode)


def test_shape_convention_and_content():
    rec = _rec([0] * 10)
    ws = make_windows(rec, 5)
    assert ws.X.shape == (2, 2, 5)
    np.testing.assert_array_equal(ws.X[1, 0], [5, 6, 7, 8, 9])
    np.testing.assert_array_equal(ws.X[1, 1], [-5, -6, -7, -8, -9])
    assert ws.start.tolist() == [0, 5]


def test_pure_labelling_drops_straddling_windows():
    rec = _rec([0] * 7 + [1] * 7)
    ws = make_windows(rec, 3, hop_ms=1)
    # starts 5 and 6 straddle the change at sample 7
    assert ws.start.tolist() == [0, 1, 2, 3, 4, 7, 8, 9, 10, 11]
    assert ws.y.tolist() == [0] * 5 + [1] * 5
    for x, y in zip(ws.X[:, 0], ws.y):
        assert np.all(rec.labels[x.astype(int)] == y)


def test_last_labelling_takes_newest_sample():
    rec = _rec([0] * 7 + [1] * 7)
    ws = make_windows(rec, 3, hop_ms=1, labelling="last")
    assert ws.n_windows == 12
    assert ws.y.tolist() == [int(rec.labels[s + 2]) for s in ws.start]


def test_unlabelled_samples_never_in_pure_windows():
    rec = _rec([0] * 5 + [-1] + [0] * 5)
    ws = make_windows(rec, 3, hop_ms=1)
    assert all(not (s <= 5 < s + 3) for s in ws.start)


def test_windows_never_cross_episodes():
    rec = _rec([0] * 12, episode=[0] * 5 + [1] * 7)
    ws = make_windows(rec, 3, hop_ms=1)
    for s, e in zip(ws.start, ws.episode):
        assert np.all(rec.episode[s:s + 3] == e)
    assert ws.n_windows == 3 + 5


def test_window_longer_than_every_episode():
    rec = _rec([0] * 12, episode=[0] * 5 + [1] * 7)
    with pytest.raises(PhriInputError, match="longest episode"):
        make_windows(rec, 8)
    with pytest.raises(PhriInputError, match="window_ms"):
        make_windows(rec, -1)
    with pytest.raises(PhriInputError, match="labelling"):
        make_windows(rec, 2, labelling="first")


def test_sample_windows_balanced_and_reproducible():
    rec = _rec([0] * 50 + [1] * 30 + [2] * 40)
    a = sample_windows(rec, 5, 30, seed=1)
    b = sample_windows(rec, 5, 30, seed=1)
    assert a.class_counts() == {"a": 10, "b": 10, "c": 10}
    np.testing.assert_array_equal(a.start, b.start)
    assert not np.array_equal(a.start, sample_windows(rec, 5, 30, seed=2).start)
    with pytest.raises(PhriInputError, match="at most 79 .*smallest class 'b' has 26 valid"):
        sample_windows(rec, 5, 90)


@pytest.mark.parametrize("sizes", [(50, 30, 40), (30, 50, 40), (40, 40, 6), (6, 40, 40), (9, 9, 9)])
def test_balanced_limit_is_the_real_limit(sizes):
    # the limit the message names can be drawn, one more cannot: the smallest class sets it, wherever it is
    labels = np.repeat([0, 1, 2], sizes)
    rec = _rec(labels, episode=np.repeat([0, 1, 2], sizes))
    limit = max_windows(rec, 5)
    assert limit >= 3 * (min(sizes) - 4)
    ws = sample_windows(rec, 5, limit)
    assert ws.n_windows == limit and max(ws.class_counts().values()) - min(ws.class_counts().values()) <= 1
    with pytest.raises(PhriInputError, match=f"at most {limit} "):
        sample_windows(rec, 5, limit + 1)
    everything = max_windows(rec, 5, balance=False)
    assert sample_windows(rec, 5, everything, balance=False).n_windows == everything == sum(s - 4 for s in sizes)
    with pytest.raises(PhriInputError, match=f"at most {everything} valid"):
        sample_windows(rec, 5, everything + 1, balance=False)


def test_lengths_that_are_not_whole_samples_are_rounded_and_said():
    rate = 1 / 0.021                                             # 47.6 Hz, as a foreign CSV's median step gives
    with pytest.warns(WindowRoundingWarning, match=r"window_ms=300 is 14.29 samples .*rounded to 14 samples \(294 ms"):
        assert window_length(300, rate) == 14
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert window_length(294, rate) == 14 and window_length(5, 7000) == 35   # whole: no warning
    with pytest.warns(WindowRoundingWarning, match="hop_ms=30"):
        window_length(30, rate, field="hop_ms")
    with pytest.raises(PhriInputError, match="hop_ms"):
        window_length(0, rate, field="hop_ms")


def test_too_long_window_names_samples_not_float_noise():
    rate = 1 / 0.021
    rec = _rec([0] * 30, episode=np.repeat([0, 1], 15), rate=rate)
    with pytest.warns(WindowRoundingWarning), pytest.raises(PhriInputError) as err:
        make_windows(rec, 330)
    msg = str(err.value)
    assert "got 330," in msg and "16 samples (336 ms" in msg and "longest episode 15 samples (315 ms" in msg
    assert "335.99" not in msg
    with pytest.warns(WindowRoundingWarning):
        assert make_windows(rec, 310).n_timesteps == 15                  # 14.76 samples -> 15, the whole instance


def test_episode_split_is_disjoint():
    labels = [0, 1, 2] * 40
    rec = _rec(labels, episode=np.repeat(np.arange(8), 15))
    ws = make_windows(rec, 1, labelling="last")
    train, test = episode_split(ws, test_size=0.25, seed=0)
    assert isinstance(train, WindowSet) and isinstance(test, WindowSet)
    assert set(train.episode).isdisjoint(test.episode)
    assert train.n_windows + test.n_windows == ws.n_windows
    assert 0.15 < test.n_windows / ws.n_windows < 0.4
    i_train, i_test = split_indices(ws, "episode", seed=0)             # the same split, as indices
    np.testing.assert_array_equal(ws.X[i_test], test.X)
    np.testing.assert_array_equal(ws.y[i_train], train.y)
    tr, te = shuffled_split(ws, test_size=0.25, seed=0)
    assert te.n_windows == 30 and set(tr.start).isdisjoint(te.start)
    np.testing.assert_array_equal(split_indices(ws, "paper", seed=0)[1], np.flatnonzero(np.isin(ws.start, te.start)))


def test_episode_split_of_one_episode_says_why():
    ws = make_windows(_rec([0, 1, 2] * 10), 1, labelling="last")
    with pytest.raises(PhriInputError, match="without episode ids is one episode"):
        episode_split(ws)
