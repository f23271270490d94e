import dataclasses

import numpy as np
import pytest

from phri.grinding import GrindingConfig, simulate, simulate_episode
from phri.grinding.label_stats import label_runs, label_statistics
from phri.grinding.labels import (
    GRINDING_STATES,
    drop_short_runs,
    hysteresis_labels,
    legacy_labels,
)

IDLE, CUT_IN, RELEASE, STABLE, COLLAB = range(5)
LEGACY = {"sample_rate_hz": 1000.0, "wheel_speed_rpm": 60000.0, "feed_rate_m_per_s": 1e-3, "human_force_threshold_n": 2.0,
          "stable_rate_fraction": 0.1, "label_smoothing_revolutions": 1.0}
# 1 ms a sample, 1 ms a revolution: a one-sample window, so the rules can be read sample by sample
HYST = {"sample_rate_hz": 1000.0, "wheel_speed_rpm": 60000.0, "feed_rate_m_per_s": 1e-3, "window_revolutions": 1.0,
        "release_enter_excess": 0.12, "release_exit_excess": 0.10, "human_contact_onset_n": 1.0, "human_contact_offset_n": 0.5}


def names(labels):
    return [GRINDING_STATES[k] if k >= 0 else None for k in labels]


def test_legacy_rules_in_priority_order():
    sigma = np.array([-1, 1, 1, 1, 1, 1, -1], dtype=float) * 1e-4
    rate = np.array([0, 5e-3, -5e-3, 1e-5, 0, 0, 0])
    human = np.array([0, 0, 0, 0, 3.0, 0, 3.0])
    retract = np.array([0, 0, 0, 0, 0, 1, 0], dtype=bool)
    labels = legacy_labels(sigma, rate, human, retract, **LEGACY)
    assert names(labels) == ["idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative", None, "collaborative"]


def test_legacy_threshold_is_relative_to_feed():
    labels = legacy_labels(np.full(2, 1e-4), np.array([0.09e-3, 0.11e-3]), np.zeros(2), np.zeros(2, bool), **LEGACY)
    assert names(labels) == ["stable_cutting", "cutting_in"]


def test_legacy_smoothing_cancels_a_whole_revolution():
    # 10 samples per revolution; a periodic embedding rate averages to zero -> stable, not flicker.
    kw = LEGACY | {"wheel_speed_rpm": 6000.0}
    rate = 5e-3 * np.sin(2 * np.pi * np.arange(100) / 10)
    labels = legacy_labels(np.full(100, 1e-4), rate, np.zeros(100), np.zeros(100, bool), **kw)
    assert set(labels[10:-10].tolist()) == {STABLE}


def test_short_runs_become_unlabelled():
    labels = np.array([0, 0, 0, 1, 0, 0, 0, 2, 2, 2])
    assert drop_short_runs(labels, 2).tolist() == [0, 0, 0, -1, 0, 0, 0, 2, 2, 2]
    assert drop_short_runs(labels, 1).tolist() == labels.tolist()


def pass_signals():
    """A schematic pass at 1 kHz: idle, plunge, release (exponential, with noise across the band), stable, a push."""
    n = 1000
    t = np.arange(n)
    sigma = np.where(t >= 50, 1e-4, -1e-4)
    rate = np.where((t >= 50) & (t < 100), 5e-3, -1e-5)          # the plunge, then slow shrinking
    excess = np.where(t < 100, 0.0, 0.5 * np.exp(-(t - 100) / 100.0))
    excess = excess + 0.008 * np.sin(0.7 * t) * (t >= 100)      # wobble of +-0.8 %: peak to peak inside the 2 % band
    removal = (1.0 + excess) * 1e-3
    human = np.zeros(n)
    human[600:700] = -np.concatenate([np.linspace(0.0, 10.0, 50), np.linspace(10.0, 0.0, 50)])
    # after the push the tool springs back in: the embedding grows, but this is no plunge
    rate[700:740] = 3e-3
    return sigma, rate, removal, human, np.zeros(n, bool)


def test_hysteresis_one_run_per_phase():
    labels = hysteresis_labels(*pass_signals(), **HYST)
    runs, lengths = label_runs(labels, np.zeros(labels.size))
    assert names(runs) == ["idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative", "stable_cutting"]
    # release entered at the plunge's end, left once the excess is below 10 % (+ the wobble): ~ 100 ln(5) samples
    assert lengths[2] == pytest.approx(100 * np.log(0.5 / 0.10), abs=15)


def test_legacy_rule_flickers_on_the_same_wobble():
    sigma, rate, removal, human, retract = pass_signals()
    wobbly_rate = rate + 1.5e-4 * np.sin(0.7 * np.arange(rate.size))    # +-0.15 v_f of vibration on the rate
    labels = legacy_labels(sigma, wobbly_rate, human, retract, **LEGACY)
    assert label_runs(labels, np.zeros(labels.size))[0].size > 20
    assert label_runs(hysteresis_labels(sigma, wobbly_rate, removal, human, retract, **HYST),
                      np.zeros(rate.size))[0].size == 6


def test_spring_back_after_a_push_is_not_cutting_in():
    labels = hysteresis_labels(*pass_signals(), **HYST)
    assert CUT_IN not in labels[100:]
    assert np.all(labels[700:740] != CUT_IN)


def test_human_contact_hysteresis():
    sigma, rate, removal, human, retract = pass_signals()
    labels = hysteresis_labels(sigma, rate, removal, human, retract, **HYST)
    touch = np.flatnonzero(labels == COLLAB)
    force = np.abs(human)
    assert force[touch[0]] > 1.0 >= force[touch[0] - 1]           # onset above 1 N
    assert force[touch[-1]] > 0.5 >= force[touch[-1] + 1]         # offset below 0.5 N, not back at 1 N
    assert np.all(force[touch] > 0.5)


def test_hysteresis_labels_use_no_future_sample():
    signals = pass_signals()
    full = hysteresis_labels(*signals, **HYST)
    for stop in (75, 130, 420, 650, 720):
        head = hysteresis_labels(*(s[:stop] for s in signals), **HYST)
        np.testing.assert_array_equal(head, full[:stop])


def test_retract_in_contact_is_unlabelled():
    sigma, rate, removal, human, retract = pass_signals()
    retract[900:] = True
    labels = hysteresis_labels(sigma, rate, removal, human, retract, **HYST)
    assert np.all(labels[900:] == -1)


@pytest.mark.parametrize("field, value", [("release_enter_excess", 0.05), ("human_contact_onset_n", 0.1)])
def test_hysteresis_thresholds_must_be_ordered(field, value):
    from phri.config import validate_config
    from phri.errors import PhriInputError

    with pytest.raises(PhriInputError, match=field):
        validate_config(dataclasses.replace(GrindingConfig(), **{field: value}))


def flicker_runs(rec) -> int:
    """Release/stable runs under 100 ms between two release/stable runs: flips inside the process."""
    runs, lengths = label_runs(rec.labels, rec.episode)
    phase = np.isin(runs, [RELEASE, STABLE])
    inner = phase[1:-1] & phase[:-2] & phase[2:] & (lengths[1:-1] < 0.1 * rec.sample_rate_hz)
    return int(inner.sum())


def test_simulated_release_and_stable_do_not_flicker():
    # The structural disturbance F_r shakes the tool; the phases it cannot change must not flip with it.
    flicker, short_cut_in = {}, {}
    for rule in ("hysteresis", "legacy"):
        rec = simulate(dataclasses.replace(GrindingConfig(), label_rule=rule), n_episodes=4, seed=0)
        flicker[rule] = flicker_runs(rec)
        short_cut_in[rule] = label_statistics(rec)["states"]["cutting_in"]["runs_under_100ms"]
    assert flicker["hysteresis"] == 0 and short_cut_in["hysteresis"] == 0
    assert flicker["legacy"] > 10                     # the same passes under the old rule


def test_one_cutting_in_per_pass():
    for seed in range(3):
        ep = simulate_episode(GrindingConfig(), np.random.default_rng(seed))
        runs, _ = label_runs(ep.labels, np.zeros(ep.labels.size))
        assert list(runs).count(CUT_IN) == 1
