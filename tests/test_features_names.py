"""parse_feature_names and (channel, feature) pair columns in extract_features / FrameFeatures."""

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.features import (
    FEATURE_NAMES,
    FrameFeatures,
    extract_features,
    parse_feature_names,
)
from phri.recording import WRENCH_CHANNELS


@pytest.mark.parametrize("text, expected", [
    ("all", FEATURE_NAMES),
    ("mean,variance", ("mean", "variance")),
    (["mean", "std"], ("mean", "std")),
    ("fy_n:variance, fz_n:mean", ("fy_n:variance", "fz_n:mean")),
    ("fz_n:mean std", ("fz_n:mean", "fx_n:std", "fy_n:std", "fz_n:std", "tx_nm:std", "ty_nm:std", "tz_nm:std")),
])
def test_parse_feature_names(text, expected):
    assert parse_feature_names(text, WRENCH_CHANNELS) == expected


@pytest.mark.parametrize("text, fragment", [
    ("", "'all'"), ("meen", "meen"), ("qx_n:mean", "qx_n:mean"), ("fz_n:meen", "fz_n:meen"),
    ("mean,mean", "once"), ("fz_n:mean fz_n:mean", "once"),
])
def test_parse_feature_names_refuses_bad_names(text, fragment):
    with pytest.raises(PhriInputError, match="features") as info:
        parse_feature_names(text, WRENCH_CHANNELS)
    assert fragment in str(info.value)


def test_pair_columns_equal_the_full_matrix_columns():
    X = np.random.default_rng(0).normal(5.0, 1.0, (7, 6, 35))
    pairs = ("ty_nm:slope", "fx_n:variance", "ty_nm:mean")
    fm = extract_features(X, features=pairs, channel_names=WRENCH_CHANNELS, sample_rate_hz=7000.0)
    full = extract_features(X, channel_names=WRENCH_CHANNELS, sample_rate_hz=7000.0)
    assert fm.names == pairs
    for k, name in enumerate(pairs):
        np.testing.assert_array_equal(fm.X[:, k], full.column(name))


def test_pairs_must_name_a_chosen_channel():
    with pytest.raises(PhriInputError, match="fx_n:mean"):
        extract_features(np.ones((2, 6, 35)), channels=["fz_n"], features=["fx_n:mean"], channel_names=WRENCH_CHANNELS,
                         sample_rate_hz=7000.0)


def test_frame_features_take_pairs():
    X = np.random.default_rng(1).normal(0.0, 1.0, (4, 6, 70))
    ff = FrameFeatures(features=["fy_n:std", "fz_n:mean"], channels="all", n_frames=2,
                       channel_names=list(WRENCH_CHANNELS), sample_rate_hz=7000.0).fit(X)
    assert list(ff.get_feature_names_out()) == ["fy_n:std", "fz_n:mean"]
    assert ff.transform(X).shape == (4, 2, 2)
