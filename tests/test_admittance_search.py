"""The retuned admittance peer's search: it reaches a better pair outside its grid, skips diverging pairs and says why it stopped."""

from __future__ import annotations

import numpy as np

from phri.intent.experiments.admittance_search import RETUNE_BOUNDS, RETUNE_GRID, search_admittance


def _bowl(m0: float, c0: float):
    calls = []

    def f(m: float, c: float) -> float:
        calls.append((m, c))
        return 1.0 + np.log2(m / m0) ** 2 + 0.5 * np.log2(c / c0) ** 2
    return f, calls


def test_the_search_leaves_the_grid_corner_for_a_lighter_minimum():
    f, calls = _bowl(0.125, 0.25)                      # both below the grid's lightest corner (0.5 kg, 2 N*s/m)
    s = search_admittance(f)
    assert (s.mass_kg, s.damping_ns_per_m) == (0.125, 0.25) and s.stopped_by == "interior"
    assert np.isclose(s.mean_abs_force_n, 1.0)
    grid = [(m, c, st) for m, c, _, st in s.path if st == "grid"]
    assert len(grid) == len(RETUNE_GRID[0]) * len(RETUNE_GRID[1])
    assert len(calls) == len(set(calls)) == len(s.path)    # every pair tried once, all recorded
    # the pair chosen is better than every pair of the grid, and than each of its four neighbours
    assert s.mean_abs_force_n < min(f for _, _, f, st in s.path if st == "grid")
    for m, c in ((0.25, 0.25), (0.0625, 0.25), (0.125, 0.5), (0.125, 0.125)):
        assert (m, c) in calls


def test_an_interior_grid_minimum_is_kept_and_a_heavier_one_is_reached():
    s = search_admittance(_bowl(2.0, 10.0)[0])
    assert (s.mass_kg, s.damping_ns_per_m, s.stopped_by) == (2.0, 10.0, "interior")
    s = search_admittance(_bowl(16.0, 80.0)[0])
    assert (s.mass_kg, s.damping_ns_per_m, s.stopped_by) == (16.0, 80.0, "interior")


def test_a_diverging_pair_is_skipped_and_named_as_the_boundary():
    f, _ = _bowl(0.125, 0.25)

    def diverging_below_half_a_kg(m: float, c: float) -> float:
        return float("inf") if m < 0.5 else f(m, c)
    s = search_admittance(diverging_below_half_a_kg)
    assert (s.mass_kg, s.damping_ns_per_m) == (0.5, 0.25)
    assert s.stopped_by == "lighter M_d diverges"
    assert any(m == 0.25 and force is None for m, _, force, _ in s.path)     # tried, recorded as diverged
    info = s.info()
    assert info["tuning_mean_abs_force_n"]["0.25 kg, 0.25 N*s/m"] is None
    assert info["search"]["stopped_by"] == "lighter M_d diverges" and len(info["search"]["path"]) == len(s.path)


def test_the_search_stops_at_its_floor():
    s = search_admittance(lambda m, c: 1.0 + m + c)     # always lighter is better: the floors stop it
    assert (s.mass_kg, s.damping_ns_per_m) == (0.0625, 0.0625)       # halvings of 0.5 and 2 above the 0.05 floors
    assert min(RETUNE_BOUNDS[0]) <= s.mass_kg and min(RETUNE_BOUNDS[1]) <= s.damping_ns_per_m
    assert s.stopped_by == "lower C_d below the floor 0.05 N*s/m; lighter M_d below the floor 0.05 kg"
