"""Where the force goes under the guard (issue 19, twelfth pass): each tick of an episode by what the guard renders.

:class:`PhaseRecorder` is an ``on_tick`` callback of :func:`~phri.intent.experiments.closed_loop.run_episode` (a
person object, the loop run tick by tick): after each tick it reads the guard memory and files the tick, its
|force| (N) and whether the passivity layer acted, under one of :data:`PHASES`:

* ``filter``: engaged, the intention filter in command (``ENGAGED``);
* ``hold``: the release hold (``HOLD``);
* ``safe mode``: the safe mode between the filter's retries (``SAFE``; the recommended method's 4 kg, 40 N*s/m);
* ``latched heavy (window)``: latched, the heavy admittance while the guard waits for a calm loop
  (``g[M_LIGHT]`` = ``LIGHT_OPEN`` with a relaxation window);
* ``latched heavy (for good)``: latched, a heavy limb or a failed light loop seen (``LIGHT_FAILED``);
* ``ramp``: latched, the ramp from the heavy to the light admittance (``LIGHT_RELAXED``, within ``light_ramp_s``);
* ``latched light``: latched, the light admittance (after the ramp, or at once without a window).

It also notes the time of each divergence (the guard's divergence count going up) and of the latch. It reads the
memory only; the loop runs as without it.

Examples
--------
>>> PHASES[0], PHASES[-1]
('filter', 'latched light')
"""

from __future__ import annotations

import numpy as np

from phri.intent.control import guard as gd

__all__ = ["PHASES", "PhaseRecorder", "phase_of"]

PHASES = ("filter", "hold", "safe mode", "latched heavy (window)", "latched heavy (for good)", "ramp", "latched light")


def phase_of(g: np.ndarray, ga: np.ndarray) -> int:
    """The index in :data:`PHASES` of what the guard with memory ``g`` and parameters ``ga``
    (:func:`~phri.intent.control.guard.guard_args`) renders after a tick (the same choice as its
    ``_fallback_admittance``)."""
    mode = int(g[gd.M_MODE])
    if mode != gd.LATCHED:
        return (0, 1, 2)[mode]
    light = ga[gd.A_LIGHT_MASS] > 0.0 and g.shape[0] >= gd.N_MEMORY
    if not light or g[gd.M_LIGHT] == gd.LIGHT_FAILED:
        return 4
    if g[gd.M_LIGHT] == gd.LIGHT_OPEN and ga[gd.A_LIGHT_RELAX_TICKS] > 0.0:
        return 3
    if g[gd.M_LIGHT] == gd.LIGHT_RELAXED and ga[gd.A_LIGHT_RAMP_TICKS] > 0.0 and g[gd.M_TICKS] < ga[gd.A_LIGHT_RAMP_TICKS]:
        return 5
    return 6


class PhaseRecorder:
    """``on_tick(k, state)`` for :func:`~phri.intent.experiments.closed_loop.run_episode`: per tick the phase
    (:data:`PHASES`), and the divergence and latch times (s); :meth:`summary` splits time and force by phase.
    ``guard_args``: :func:`~phri.intent.control.guard.guard_args` of the episode's ``config.guard``."""

    def __init__(self, n_steps: int, dt_s: float, guard_args: np.ndarray):
        self.dt_s, self.ga = dt_s, guard_args
        self.phase = np.zeros(n_steps, dtype=np.int8)
        self.divergence_s: list[float] = []
        self.latch_s = float("nan")
        self._divergences = 0.0

    def __call__(self, k: int, state) -> None:
        g = state.g
        self.phase[k] = phase_of(g, self.ga)
        if g[gd.M_DIVERGENCES] > self._divergences:
            self._divergences = g[gd.M_DIVERGENCES]
            self.divergence_s.append(k * self.dt_s)
        if g[gd.M_MODE] == gd.LATCHED and not np.isfinite(self.latch_s):
            self.latch_s = k * self.dt_s

    def summary(self, f_n: np.ndarray, passivity_active: np.ndarray, skip: int = 0) -> dict:
        """Per phase over ticks ``skip..``: time (s), its fraction, the |f| integral (N*s), its fraction, the mean
        |f| (N) and the passivity layer's active fraction; plus the divergence and latch times (s)."""
        f, ph, act = np.abs(f_n[skip:]), self.phase[skip:], passivity_active[skip:]
        total_t, total_i = f.size * self.dt_s, float(np.sum(f)) * self.dt_s
        rows = {}
        for i, name in enumerate(PHASES):
            on = ph == i
            if not on.any():
                continue
            t, integral = float(on.sum()) * self.dt_s, float(np.sum(f[on])) * self.dt_s
            rows[name] = {"time_s": t, "time_fraction": t / total_t, "force_integral_ns": integral,
                          "force_fraction": integral / total_i if total_i > 0 else 0.0, "mean_abs_force_n": integral / t,
                          "passivity_active_fraction": float(np.mean(act[on]))}
        return {"phases": rows, "divergence_s": list(self.divergence_s), "latch_s": self.latch_s,
                "retries": max(len([d for d in self.divergence_s if not d > self.latch_s]) - 1, 0)
                if np.isfinite(self.latch_s) else len(self.divergence_s),
                "mean_abs_force_n": total_i / total_t}

