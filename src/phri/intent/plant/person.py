"""The person holding the handle, behind one protocol: ``force_n(time_s, x_m, v_m_per_s, a_m_per_s2)``.

Any object with that method is a :class:`Person`: the closed loop (:func:`phri.intent.experiments.closed_loop.run_episode`,
``person=...``) calls it once per 1 ms tick with the handle's position, velocity and acceleration after the
previous tick and applies the returned force (N, along +x, on the handle) during this tick. A person may keep
state (a limb, a reflex); it may be plain Python or call compiled code. Two built-in people:

* the nominal person, Eq. 5 of Liu & Hao with the limb mass rigidly on the handle (:mod:`phri.human`); the loop
  solves it implicitly with the slide (it is not an object here);
* :class:`RealisticPerson`: written from the physiology, not from the estimator's equations (``docs/intent-population.md``):
  a limb mass behind a soft hand-handle contact whose stiffness and damping rise with the grip level, a hardening
  time-varying muscle spring and damper (co-contraction), a stretch reflex behind a neural delay and tremor. Its
  step :func:`realistic_force` is compiled; the closed loop calls it inside its compiled kernel, and
  :meth:`RealisticPerson.force_n` calls the same function from Python (the two give the same episode).

Examples
--------
A person written in plain Python (a spring to an intended point 2 cm ahead, and some damping):

>>> class Spring:
...     def force_n(self, time_s, x_m, v_m_per_s, a_m_per_s2):
...         return 300.0 * (0.02 - x_m) - 10.0 * v_m_per_s
>>> isinstance(Spring(), Person)
True
"""

from __future__ import annotations

import dataclasses
from collections import namedtuple
from dataclasses import field
from typing import Protocol, runtime_checkable

import numba
import numpy as np

from phri.config import bounds
from phri.human import fluctuating, tremor

__all__ = ["Person", "RealisticDraw", "RealisticTrace", "RealisticPerson", "realistic_force", "contact_on_path",
           "draw_realistic", "free_space_stable", "realistic_people"]


@runtime_checkable
class Person(Protocol):
    """The force (N, along +x) a person applies to the handle at ``time_s``, given the handle's state."""

    def force_n(self, time_s: float, x_m: float, v_m_per_s: float, a_m_per_s2: float) -> float: ...


#: one realistic person over one episode, as the compiled loop takes it: the intention (n,) x3, the muscle
#: stiffness and damping (n,), the contact stiffness and damping (n,), the tremor (n,), and the scalars limb
#: mass (kg), stiffening length e0 (m), reflex gain (1), neural delay (ticks), tick (s)
RealisticTrace = namedtuple("RealisticTrace", ["x_hd", "v_hd", "a_hd", "stiffness", "damping", "contact_k", "contact_c",
                                               "tremor", "limb_mass", "e0", "rho", "delay", "dt"])


@numba.njit(cache=True)
def realistic_force(k, x, v, tr, st, hist):
    """Tick ``k`` of a realistic person: the contact force on the handle (N); advances the limb ``st`` = (x_l, v_l).

    ``hist`` (``tr.delay``,) is the ring of the intrinsic (linear) muscle force; the reflex adds ``tr.rho`` times
    its value ``tr.delay`` ticks ago.
    """
    xl, vl = st[0], st[1]
    fc = tr.contact_k[k] * (xl - x) + tr.contact_c[k] * (vl - v)
    e, ed = tr.x_hd[k] - xl, tr.v_hd[k] - vl
    f_lin = tr.stiffness[k] * e + tr.damping[k] * ed
    f_muscle = tr.limb_mass * tr.a_hd[k] + f_lin + tr.stiffness[k] * e * (e / tr.e0) ** 2
    j = k % hist.shape[0]
    reflex = tr.rho * hist[j]
    hist[j] = f_lin
    a_l = (f_muscle + reflex + tr.tremor[k] - fc) / tr.limb_mass
    vl += tr.dt * a_l
    st[0], st[1] = xl + tr.dt * vl, vl
    return fc


@numba.njit(cache=True)
def contact_on_path(tr, x_m, v_m_per_s):
    """The contact force (N, (n,)) of person ``tr`` when the handle is driven along ``x_m``, ``v_m_per_s`` (each (n,))
    whatever the person does (an infinitely stiff robot), the limb starting at rest on its intention: at tick ``k``
    :func:`realistic_force` with the handle at ``x_m[k]``. On the intention itself (``tr.x_hd``, ``tr.v_hd``) the
    limb's muscle cancels its own inertia and the contact carries only what the intention does not explain
    (tremor, and the reflex acting on the error that tremor makes)."""
    n = tr.x_hd.shape[0]
    st = np.array([tr.x_hd[0], tr.v_hd[0]])
    hist = np.zeros(max(tr.delay, 1))
    out = np.empty(n)
    for k in range(n):
        out[k] = realistic_force(k, x_m[k], v_m_per_s[k], tr, st, hist)
    return out


class RealisticPerson:
    """A :class:`Person` from a :class:`RealisticTrace` (one episode, the same steps the compiled loop takes).

    Examples
    --------
    >>> import numpy as np
    >>> n = 3000
    >>> tr = RealisticTrace(np.zeros(n), np.zeros(n), np.zeros(n), np.full(n, 500.0), np.full(n, 20.0),
    ...                     np.full(n, 3000.0), np.full(n, 30.0), np.zeros(n), 2.0, 0.05, 0.0, 1, 1e-3)
    >>> p = RealisticPerson(tr)
    >>> round(p.force_n(0.0, -0.01, 0.0, 0.0), 3)        # handle 1 cm behind the relaxed hand: the contact pulls
    30.0
    """

    def __init__(self, trace: RealisticTrace):
        self.trace = trace
        self.reset()

    def reset(self) -> None:
        self._state = np.array([float(self.trace.x_hd[0]), 0.0])
        self._hist = np.zeros(max(int(self.trace.delay), 1))

    def force_n(self, time_s: float, x_m: float, v_m_per_s: float, a_m_per_s2: float) -> float:
        k = min(int(round(time_s / self.trace.dt)), self.trace.x_hd.shape[0] - 1)
        return float(realistic_force(k, float(x_m), float(v_m_per_s), self.trace, self._state, self._hist))


@dataclasses.dataclass(frozen=True)
class RealisticDraw:
    """Ranges of the realistic population (``docs/intent-population.md`` gives each one's source; SI units).

    ``*_low`` / ``*_high``: the range of the relaxed (low) and co-contracted or firm-grip (high) end of each
    person's own interval.
    """

    limb_mass_kg: tuple[float, float] = field(default=(1.0, 3.0), metadata=bounds(0.01, 100.0, "limb endpoint mass"))
    stiffness_low_n_per_m: tuple[float, float] = field(default=(100.0, 400.0), metadata=bounds(0.0, 1e5, "relaxed limb stiffness"))
    stiffness_high_n_per_m: tuple[float, float] = field(default=(600.0, 1500.0), metadata=bounds(0.0, 1e5, "co-contracted limb stiffness"))
    damping_low_ns_per_m: tuple[float, float] = field(default=(5.0, 15.0), metadata=bounds(0.0, 1e4, "relaxed limb damping"))
    damping_high_ns_per_m: tuple[float, float] = field(default=(20.0, 40.0), metadata=bounds(0.0, 1e4, "co-contracted limb damping"))
    stiffening_m: tuple[float, float] = field(default=(0.02, 0.10), metadata=bounds(1e-3, 10.0, "e0 of G e (1 + (e/e0)^2)"))
    contact_k_low_n_per_m: tuple[float, float] = field(default=(1500.0, 3000.0), metadata=bounds(1.0, 1e6, "light-grip contact stiffness"))
    contact_k_high_n_per_m: tuple[float, float] = field(default=(5000.0, 15000.0), metadata=bounds(1.0, 1e6, "firm-grip contact stiffness"))
    contact_c_low_ns_per_m: tuple[float, float] = field(default=(10.0, 30.0), metadata=bounds(0.0, 1e4, "light-grip contact damping"))
    contact_c_high_ns_per_m: tuple[float, float] = field(default=(30.0, 80.0), metadata=bounds(0.0, 1e4, "firm-grip contact damping"))
    reflex_gain: tuple[float, float] = field(default=(0.0, 0.5), metadata=bounds(0.0, 5.0, "reflex force / intrinsic force"))
    neural_delay_s: tuple[float, float] = field(default=(0.02, 0.10), metadata=bounds(0.001, 1.0, "reflex loop delay"))
    tremor_hz: tuple[float, float] = field(default=(8.0, 12.0), metadata=bounds(0.0, 100.0, "physiological tremor band"))
    tremor_amplitude_n: tuple[float, float] = field(default=(0.05, 0.5), metadata=bounds(0.0, 100.0, "tremor force amplitude"))
    co_contraction_hz: float = field(default=1.0, metadata=bounds(0.01, 50.0, "bandwidth of the co-contraction level"))
    grip_hz: float = field(default=0.5, metadata=bounds(0.01, 50.0, "bandwidth of the grip level"))
    max_redraws: int = field(default=1000, metadata=bounds(1, 10**6, "redraws of an unstable person before giving up"))
    #: measurement hook (``phri.intent.experiments.follower_bound``): the same people, their tremor scaled
    tremor_scale: float = field(default=1.0, metadata=bounds(0.0, 1.0, "the drawn tremor force times this (0: no "
                                                                      "tremor, every draw unchanged)"))


def _u(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(*r)) if r[1] > r[0] else float(r[0])


def _level(n: int, dt: float, rng: np.random.Generator, bandwidth_hz: float) -> np.ndarray:
    """A smooth level wandering over a drawn sub-interval of [0, 1]."""
    a, b = np.sort(rng.uniform(0.0, 1.0, 2))
    return fluctuating(n, dt, a, max(b, a + 1e-3), rng, bandwidth_hz=bandwidth_hz)


def _draw_once(draw: RealisticDraw, x_hd, v_hd, a_hd, dt: float, rng: np.random.Generator) -> RealisticTrace:
    n = x_hd.shape[0]
    mass = _u(rng, draw.limb_mass_kg)
    g_lo, g_hi = _u(rng, draw.stiffness_low_n_per_m), _u(rng, draw.stiffness_high_n_per_m)
    c_lo, c_hi = _u(rng, draw.damping_low_ns_per_m), _u(rng, draw.damping_high_ns_per_m)
    kc_lo, kc_hi = _u(rng, draw.contact_k_low_n_per_m), _u(rng, draw.contact_k_high_n_per_m)
    cc_lo, cc_hi = _u(rng, draw.contact_c_low_ns_per_m), _u(rng, draw.contact_c_high_ns_per_m)
    e0, rho, delay = _u(rng, draw.stiffening_m), _u(rng, draw.reflex_gain), _u(rng, draw.neural_delay_s)
    co = _level(n, dt, rng, draw.co_contraction_hz)           # co-contraction raises stiffness and damping together
    grip = _level(n, dt, rng, draw.grip_hz)                    # grip raises the contact's stiffness and damping
    trem = tremor(n, dt, rng, band_hz=draw.tremor_hz, amplitude_n=_u(rng, draw.tremor_amplitude_n))
    if draw.tremor_scale != 1.0:
        trem = trem * draw.tremor_scale
    return RealisticTrace(np.ascontiguousarray(x_hd, dtype=float), np.ascontiguousarray(v_hd, dtype=float),
                          np.ascontiguousarray(a_hd, dtype=float), g_lo + (g_hi - g_lo) * co, c_lo + (c_hi - c_lo) * co,
                          kc_lo + (kc_hi - kc_lo) * grip, cc_lo + (cc_hi - cc_lo) * grip, trem, mass, e0, rho,
                          max(1, int(round(delay / dt))), float(dt))


def free_space_stable(trace: RealisticTrace, *, duration_s: float = 3.0, displacement_m: float = 0.01) -> bool:
    """The person alone (no handle, intention at rest, no tremor), the limb displaced and released: does it settle?

    Stable when the displacement's peak over the last second is below 10 % of the start and never exceeds it.
    """
    n = min(int(round(duration_s / trace.dt)), trace.stiffness.shape[0])
    z = np.zeros(n)
    alone = trace._replace(x_hd=z, v_hd=z, a_hd=z, stiffness=trace.stiffness[:n], damping=trace.damping[:n],
                           contact_k=z, contact_c=z, tremor=z)
    st, hist = np.array([displacement_m, 0.0]), np.zeros(trace.delay)
    e = np.empty(n)
    for k in range(n):
        realistic_force(k, 0.0, 0.0, alone, st, hist)
        e[k] = abs(st[0])
    if not np.all(np.isfinite(e)):
        return False
    last = e[-int(round(1.0 / trace.dt)):]
    return bool(last.max() < 0.1 * displacement_m and e.max() <= 1.5 * displacement_m)


def draw_realistic(draw: RealisticDraw, x_hd, v_hd, a_hd, dt_s: float, rng: np.random.Generator) -> tuple[RealisticTrace, int]:
    """One physiological person for one intended motion: (trace, how many unstable draws were rejected first)."""
    for rejected in range(draw.max_redraws):
        tr = _draw_once(draw, x_hd, v_hd, a_hd, dt_s, rng)
        if free_space_stable(tr):
            return tr, rejected
    from phri.errors import PhriInputError
    raise PhriInputError("realistic", draw, f"a population with stable people (none in {draw.max_redraws} draws)")


def realistic_people(draw: RealisticDraw, n_people: int, rng: np.random.Generator, *, duration_s: float = 3.0,
                     dt_s: float = 1e-3) -> dict:
    """Draw ``n_people`` at rest; how many were rejected as unstable and the spread of what was kept."""
    n = int(round(duration_s / dt_s))
    z = np.zeros(n)
    kept, rejected = [], 0
    for _ in range(n_people):
        tr, r = draw_realistic(draw, z, z, z, dt_s, rng)
        kept.append(tr)
        rejected += r
    return {"n_people": n_people, "rejected": rejected, "rejected_fraction": rejected / (rejected + n_people),
            "reflex_gain_max": max(t.rho for t in kept), "neural_delay_ms_max": 1e3 * max(t.delay * dt_s for t in kept)}
