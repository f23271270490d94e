"""The near-push false contact and the late onsets decomposed by cause (phri.experiments.contact_decomposition)."""

from __future__ import annotations

import numpy as np
import pytest

from phri.experiments.contact_decomposition import decompose, diagnose
from phri.models.contact_detector import ContactDetectorConfig

FS = 7000.0
NAMES = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")


def _stream():
    """Robot-only grinding, then a push rising to 5 N over 0.2 s, held, falling over 0.2 s at a 5 cm lever arm;
    labels by the ground truth's rule (collaborative from 1 N until under 0.5 N)."""
    n = 21000
    rng = np.random.default_rng(3)
    t = np.arange(n) / FS
    fz = 20 + 2 * np.sin(2 * np.pi * 250 * t)
    x = np.column_stack([fz, 0.4 * fz, 0.05 * fz, -0.006 * fz, 0.05 * fz, 0 * fz])
    x += rng.normal(0, [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3], (n, 6))
    push = np.interp(np.arange(n), [14000, 15400, 17500, 18900], [0.0, 5.0, 5.0, 0.0])
    x[:, 0] += push
    x[:, 3] += 0.05 * push
    labels = np.full(n, 3)
    on = False
    for k in range(n):
        on = push[k] > 1.0 or (on and push[k] >= 0.5)
        labels[k] = 4 if on else 3
    return x, push, labels


@pytest.mark.parametrize(("config", "cause"), [
    # a CUSUM threshold the push needs long to sum to (the statistics learn it as grinding until it fires): held by it
    (ContactDetectorConfig(threshold=6e4, release_ratio=0.0), "cusum"),
    # a quick statistic behind a force gate at 3 N of a map reading the push (its tx per N, squared): held by the gate
    (ContactDetectorConfig(threshold=300.0, release_ratio=0.0, force_weights=(0.0, 0.0, 1 / 0.056 ** 2, 0.0, 0.0),
                           onset_force_n=3.0, release_force_n=0.5), "force_gate"),
])
def test_a_late_onset_is_given_the_condition_that_held_it(config, cause):
    x, push, labels = _stream()
    diag = diagnose(config, x, np.zeros(len(x), bool))
    r = decompose(diag, labels, NAMES, push, FS, onset_force_n=config.onset_force_n)
    (p,) = r["pushes"]
    assert p["onset_ms"] is not None and p["onset_ms"] > 10.0
    assert p["cause"] == cause
    assert p["entry_force_n"] > 1.0 and r["near_before_onset"] == 0.0    # late: nothing before the labels' onset
    assert r["late"][cause] == 1 and sum(r["late"].values()) == 1


def test_a_quick_detector_is_on_time_and_its_early_entry_is_counted_before_the_onset():
    x, push, labels = _stream()
    config = ContactDetectorConfig(threshold=300.0, release_ratio=0.0)
    diag = diagnose(config, x, np.zeros(len(x), bool))
    r = decompose(diag, labels, NAMES, push, FS, onset_force_n=0.0)
    (p,) = r["pushes"]
    assert p["onset_ms"] == 0.0 and p["cause"] is None and p["entry_force_n"] < 1.0   # the statistic sees < 1 N
    assert r["near_before_onset"] > 0.0 and r["near_other"] == 0.0
    assert np.array_equal(diag["contact"], diag["contact"].astype(bool))
    assert set(diag) >= {"S", "threshold", "force_n2", "release_force_n2", "hold_off", "d2", "route"}
    # by route: no comb, so the map's gate on a fresh push entered it, below the labels' 1 N; the split adds up
    (name,) = r["near_by_route"]
    row = r["near_by_route"][name]
    assert name == "map, fresh" and row["runs"] == 1 and p["route"] == 3
    assert row["before_onset"] + row["after_end"] + row["other"] == pytest.approx(r["near"])
    assert row["before_onset"] == pytest.approx(r["near_before_onset"]) and row["entry_force_n_p10_p50_p90"][1] < 1.0


def _diag_two_pushes():
    """1 kHz: push A labelled over 100-199, entered by the comb at 95 and held to 210; push B over 300-349, never
    entered. The force rises through 0.5 N at 96 and reaches the labels' 1 N at 100."""
    n = 500
    labels = np.full(n, 3)
    labels[100:200] = 4
    labels[300:350] = 4
    force = np.zeros(n)
    force[97:200] = 2.0
    force[300:350] = 3.0
    c = np.zeros(n, bool)
    c[95:210] = True
    diag = {"contact": c, "route": np.zeros(n), "comb_n": np.full(n, np.nan), "force_n2": np.zeros(n),
            "release_force_n2": np.full(n, np.nan), "ratio": np.full(n, np.nan)}
    diag["route"][95] = 1.0
    diag["comb_n"][95] = -0.6           # comb newtons 0.6 / 0.75 = 0.8 against the map's 0.9 N: scale 1.125
    diag["force_n2"][95] = 0.81
    diag["force_n2"][200] = 0.5625      # the map reads 0.75 N at the labels' end
    diag["release_force_n2"][200] = 0.36
    diag["ratio"][200] = 0.5
    return diag, labels, force


def test_per_push_starts_ends_and_scales_read_the_runs_at_the_labels_edges():
    from phri.experiments.contact_pushes import end_scales, push_ends, push_starts, summarize

    diag, labels, force = _diag_two_pushes()
    touch = labels == 4
    s = push_starts(diag["contact"], touch, force, 1000.0)
    assert s["early_ms"] == [5.0, 0.0]                  # A entered 5 ms before its onset; B never
    assert s["rise_ms"] == [3.0, 0.0]                   # A: the last sample under 0.5 N is 96, 3 samples before 99
    ends = push_ends(diag, touch, force, 1000.0, fz_share=0.78)
    assert [e["held"] for e in ends] == [True, False]
    a = ends[0]
    assert a["after_ms"] == 10.0 and a["read_at_end_n"] == pytest.approx(0.6) and a["map_at_end_n"] == pytest.approx(0.75)
    assert a["scale"] == pytest.approx(0.78 / 0.5)
    sc = end_scales(diag, touch, comb_share=0.75)
    assert sc["release"] == pytest.approx([0.6]) and sc["map_raw"] == pytest.approx([0.75])
    assert sc["map_over_comb_scale"] == pytest.approx([0.75 / 1.125])
    r = summarize(s, ends, sc, release_ms=3.0)
    assert r["pushes"] == 2 and r["entered_early"] == 1 and r["early_ms_sum"] == 5.0
    assert r["held"] == 1 and r["after_ms_within_release"] == 3.0 and r["after_ms_beyond_release"] == 7.0
    assert r["held_beyond_release"] == 1 and r["beyond_scale_above_1"] == 1 and r["beyond_read_at_end_n_p50"] == 0.6
    diag["route"][95] = 3.0             # entered by the map's gate: not one of the comb's scales
    assert end_scales(diag, touch, comb_share=0.75)["release"] == []


def test_per_push_starts_and_ends_agree_with_the_decomposition_on_a_stream():
    from phri.experiments.contact_pushes import push_ends, push_starts

    x, push, labels = _stream()
    config = ContactDetectorConfig(threshold=300.0, release_ratio=0.0)
    diag = diagnose(config, x, np.zeros(len(x), bool))
    r = decompose(diag, labels, NAMES, push, FS, onset_force_n=0.0)
    minutes = (labels == 3).sum() / FS / 60
    (early,) = push_starts(diag["contact"], labels == 4, push, FS)["early_ms"]
    assert early > 0.0 and early == pytest.approx(r["near_before_onset"] * minutes, abs=1e3 / FS)
    (end,) = push_ends(diag, labels == 4, push, FS, fz_share=config.fz_share)     # held past the labels' 0.5 N
    assert end["held"] and end["after_ms"] > 0.0
    assert end["after_ms"] == pytest.approx(r["near_after_end"] * minutes, abs=1e3 / FS)
