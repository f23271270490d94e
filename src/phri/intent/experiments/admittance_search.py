"""The search for the best fixed admittance ``(M_d, C_d)`` by a criterion (the retuned peer of ``phri intent evaluate``).

The search first tries every pair of :data:`RETUNE_GRID`, then refines around the best pair by a compass search on
a log lattice: from the best pair it tries halving and doubling ``C_d`` and ``M_d`` (lighter first, the last
successful direction before the rest) and moves to the first neighbour that needs less force. It stops when no
neighbour needs less: each of the four neighbours needs more force, diverges (the criterion returns ``inf``), or
lies outside :data:`RETUNE_BOUNDS`. So the chosen pair is never a corner of the grid that a lighter or heavier
neighbour beats; it is a local minimum on the factor-2 lattice, or sits on a divergence boundary or a bound that
the search's ``stopped_by`` names. Every pair tried is recorded with its force, in the order tried.

Examples
--------
>>> bowl = lambda m, c: (np.log2(m / 0.25)) ** 2 + (np.log2(c / 0.5)) ** 2   # minimum at 0.25 kg, 0.5 N*s/m
>>> s = search_admittance(bowl)
>>> (s.mass_kg, s.damping_ns_per_m, s.stopped_by)
(0.25, 0.5, 'interior')
"""

from __future__ import annotations

import dataclasses as dc
from collections.abc import Callable

import numpy as np

__all__ = ["RETUNE_BOUNDS", "RETUNE_GRID", "AdmittanceSearch", "search_admittance"]

#: the initial grid (M_d kg x C_d N*s/m)
RETUNE_GRID = ((0.5, 1.0, 2.0, 4.0), (2.0, 5.0, 10.0, 20.0))
#: the search's bounds ((M_d min, max) kg, (C_d min, max) N*s/m): the floors 0.05 kg and 0.05 N*s/m (an admittance
#: with less inertia or damping than that is a velocity source with nothing left to tune), the caps 16x the grid's
RETUNE_BOUNDS = ((0.05, 64.0), (0.05, 320.0))
#: the refinement's step (a factor on M_d or C_d)
STEP = 2.0


@dc.dataclass(frozen=True)
class AdmittanceSearch:
    """The pair the search chose, its force, every pair tried (``(M_d, C_d, force or None if it diverged, stage)``)
    and why the refinement stopped (``"interior"`` or the neighbours that were not better, named).

    Examples
    --------
    >>> s = search_admittance(lambda m, c: m + c, grid=((1.0,), (1.0,)), bounds=((0.5, 4.0), (0.5, 4.0)))
    >>> s.mass_kg, s.damping_ns_per_m, s.stopped_by
    (0.5, 0.5, 'lower C_d below the floor 0.5 N*s/m; lighter M_d below the floor 0.5 kg')
    """

    mass_kg: float
    damping_ns_per_m: float
    mean_abs_force_n: float
    path: tuple[tuple[float, float, float | None, str], ...]
    stopped_by: str

    def info(self) -> dict:
        """A JSON-ready record: the chosen pair, ``tuning_mean_abs_force_n`` per pair tried (None: diverged), the path."""
        return {"mass_kg": self.mass_kg, "damping_ns_per_m": self.damping_ns_per_m,
                "tuning_mean_abs_force_n": {f"{m} kg, {c} N*s/m": f for m, c, f, _ in self.path},
                "search": {"path": [{"mass_kg": m, "damping_ns_per_m": c, "mean_abs_force_n": f, "stage": st}
                                    for m, c, f, st in self.path],
                           "stopped_by": self.stopped_by, "step_factor": STEP,
                           "bounds": {"mass_kg": list(RETUNE_BOUNDS[0]), "damping_ns_per_m": list(RETUNE_BOUNDS[1])}}}


# the four directions: (axis, factor exponent, name); lighter first
_DIRECTIONS = ((1, -1, "lower C_d"), (0, -1, "lighter M_d"), (1, 1, "higher C_d"), (0, 1, "heavier M_d"))


def search_admittance(criterion: Callable[[float, float], float], *, grid=RETUNE_GRID, bounds=RETUNE_BOUNDS,
                      progress: Callable[[str], None] = lambda s: None) -> AdmittanceSearch:
    """The ``(M_d, C_d)`` that minimises ``criterion(mass_kg, damping_ns_per_m)`` (``inf`` = the loop diverges):
    the grid, then the compass refinement of the module's docstring, until no neighbour is better."""
    forces: dict[tuple[float, float], float] = {}
    path: list[tuple[float, float, float | None, str]] = []

    def force(m: float, c: float, stage: str) -> float:
        key = (round(m, 9), round(c, 9))
        if key not in forces:
            f = float(criterion(key[0], key[1]))
            forces[key] = f if np.isfinite(f) else float("inf")
            path.append((key[0], key[1], forces[key] if np.isfinite(f) else None, stage))
        return forces[key]

    for m in grid[0]:
        for c in grid[1]:
            force(m, c, "grid")
    best = min(forces, key=forces.get)
    if not np.isfinite(forces[best]):
        raise ValueError("every pair of the admittance grid diverges")
    order = list(_DIRECTIONS)
    while True:
        why = {}
        for d in order:
            axis, sign, name = d
            cand = list(best)
            cand[axis] = best[axis] * STEP ** sign
            lo, hi = bounds[axis]
            unit = "kg" if axis == 0 else "N*s/m"
            if not lo - 1e-12 <= cand[axis] <= hi + 1e-12:
                why[name] = f"{name} {'below the floor' if sign < 0 else 'above the cap'} {lo if sign < 0 else hi} {unit}"
                continue
            f = force(cand[0], cand[1], "refine")
            if f < forces[best]:
                best = (round(cand[0], 9), round(cand[1], 9))
                order = [d] + [o for o in _DIRECTIONS if o != d]
                progress(f"admittance search: {best[0]} kg, {best[1]} N*s/m, {f:.4f} N")
                break
            why[name] = None if np.isfinite(f) else f"{name} diverges"
        else:
            named = [why[n] for _, _, n in _DIRECTIONS if why[n]]
            return AdmittanceSearch(best[0], best[1], forces[best], tuple(path), "; ".join(named) if named else "interior")
