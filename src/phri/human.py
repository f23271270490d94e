"""The human limb as a time-varying mass-damper-spring, shared by both scenarios.

A person's arm impedance changes continuously as muscles co-contract and relax.
Both papers model the force a person applies through such an impedance:

* grinding (Chen et al. 2022, Eq. 9): ``F_h = -D_h(t) x' + K_h(t) (x_d(t) - x)``;
* intention (Liu & Hao, Eq. 5): ``M_H (x_hd'' - x'') + C_H (x_hd' - x') + G_H (x_hd - x) = f``.

This module is the one implementation of that limb model; both simulators
(:mod:`phri.grinding`, :mod:`phri.intent`) use it:

* :func:`limb_force` evaluates the general law (Eq. 5), of which Eq. 9 is the case
  ``M = 0`` with a motionless reference; :data:`limb_force_jit` is the same
  function compiled for the simulators' numba loops;
* :func:`human_profile` draws one person's parameter trajectories and tremor:
  :func:`fluctuating` gives the bounded, continuous, non-linear trajectories both
  papers assume, :func:`tremor` the physiological tremor (8-12 Hz) on top of
  voluntary force;
* :func:`draw_person` narrows the population's ranges to one person's own
  (the grinding episodes draw a person each; the intent scenario uses the
  population ranges directly).

Default ranges (SI units), from the arm-impedance literature:

* endpoint stiffness 100-1,500 N/m (Mussa-Ivaldi et al. 1985; Perreault et al.
  2004 report 200-1,000 N/m relaxed, rising several-fold with co-contraction);
* endpoint damping 5-40 N*s/m (Tsuji et al. 1995);
* endpoint effective mass 1-3 kg (Tsuji et al. 1995; Rahman et al. 2002);
* physiological tremor 8-12 Hz, force amplitude 0.05-0.5 N (Elble & Koller 1990).
"""

from __future__ import annotations

import dataclasses
from dataclasses import field

import numba
import numpy as np

from phri._signals import sum_of_sinusoids
from phri.config import bounds

__all__ = ["HumanImpedanceConfig", "HumanProfile", "fluctuating", "tremor", "limb_force", "limb_force_jit", "draw_person",
           "human_profile"]


@dataclasses.dataclass(frozen=True)
class HumanImpedanceConfig:
    """Ranges within which a person's arm impedance fluctuates (inclusive, SI units)."""

    stiffness_n_per_m: tuple[float, float] = field(default=(100.0, 1500.0), metadata=bounds(0.0, 1e5, "arm endpoint stiffness, relaxed to co-contracted"))
    damping_ns_per_m: tuple[float, float] = field(default=(5.0, 40.0), metadata=bounds(0.0, 1e4, "arm endpoint damping"))
    mass_kg: tuple[float, float] = field(default=(1.0, 3.0), metadata=bounds(0.0, 100.0, "arm endpoint effective mass"))
    fluctuation_bandwidth_hz: float = field(default=1.5, metadata=bounds(0.01, 50.0, "voluntary impedance changes are slower than ~2 Hz"))
    tremor_hz: tuple[float, float] = field(default=(8.0, 12.0), metadata=bounds(0.0, 100.0, "physiological tremor band"))
    tremor_amplitude_n: tuple[float, float] = field(default=(0.05, 0.5), metadata=bounds(0.0, 100.0, "tremor force amplitude"))


@dataclasses.dataclass(frozen=True)
class HumanProfile:
    """Sampled impedance trajectories of one person over one interval, each shape (n_samples,)."""

    stiffness_n_per_m: np.ndarray
    damping_ns_per_m: np.ndarray
    mass_kg: np.ndarray
    tremor_n: np.ndarray


def fluctuating(n_samples: int, dt_s: float, low: float, high: float, rng: np.random.Generator, *,
                bandwidth_hz: float = 1.5, n_components: int = 6) -> np.ndarray:
    """A smooth random trajectory that stays strictly inside ``(low, high)``.

    A sum of ``n_components`` sinusoids with random frequencies below
    ``bandwidth_hz`` and random phases, normalised to unit variance, is passed
    through a logistic function onto the interval: continuous, differentiable,
    non-linear and bounded, as Chen et al. assume for ``D_h``, ``K_h``.

    >>> import numpy as np
    >>> p = fluctuating(7000, 1 / 7000, 100.0, 1500.0, np.random.default_rng(0))
    >>> bool(p.min() > 100.0 and p.max() < 1500.0), p.shape
    (True, (7000,))
    """
    if high <= low:
        return np.full(n_samples, float(low))
    freqs = rng.uniform(0.05 * bandwidth_hz, bandwidth_hz, n_components)
    phases = rng.uniform(0.0, 2.0 * np.pi, n_components)
    amps = rng.uniform(0.5, 1.0, n_components)
    z = sum_of_sinusoids(n_samples, dt_s, freqs, amps / np.sqrt(0.5 * np.sum(amps**2)), phases)
    offset = rng.normal(0.0, 0.5)
    return low + (high - low) / (1.0 + np.exp(-1.5 * (z + offset)))


def tremor(n_samples: int, dt_s: float, rng: np.random.Generator, *, band_hz: tuple[float, float] = (8.0, 12.0),
           amplitude_n: float = 0.2) -> np.ndarray:
    """Physiological tremor force: narrow-band around a random frequency in ``band_hz``, slowly modulated.

    Returns shape (n_samples,) with RMS about ``amplitude_n / sqrt(2)``.
    """
    f0 = rng.uniform(*band_hz)
    weights = rng.dirichlet(np.ones(3))
    out = sum_of_sinusoids(n_samples, dt_s, f0 + rng.normal(0.0, 0.4, 3), np.sqrt(weights), rng.uniform(0, 2 * np.pi, 3))
    modulation = 1.0 + 0.3 * sum_of_sinusoids(n_samples, dt_s, [rng.uniform(0.1, 0.5)], [1.0], [rng.uniform(0, 2 * np.pi)])
    return amplitude_n * out * modulation / np.sqrt(np.mean(out**2) * 2.0 + 1e-12)


def limb_force(mass_kg, damping_ns_per_m, stiffness_n_per_m, accel_error_m_per_s2, velocity_error_m_per_s, position_error_m):
    """Force of the limb impedance, Eq. 5 of Liu & Hao: ``M e'' + C e' + G e`` with ``e = x_hd - x``.

    Chen et al.'s Eq. 9 is ``limb_force(0, D_h, K_h, 0, -x', x_d - x)``. Works on scalars or arrays (N).

    >>> limb_force(0.0, 10.0, 500.0, 0.0, -0.01, 0.02)
    9.9
    """
    return mass_kg * accel_error_m_per_s2 + damping_ns_per_m * velocity_error_m_per_s + stiffness_n_per_m * position_error_m


#: :func:`limb_force` compiled for the simulators' numba loops (scalars; same arithmetic, same order).
limb_force_jit = numba.njit(cache=True, inline="always")(limb_force)


def _uniform(rng: np.random.Generator, low: float, high: float) -> float:
    """A uniform draw in ``[low, high)``; ``low`` without a draw when the interval is empty."""
    return float(rng.uniform(low, high)) if high > low else float(low)


def _own_range(rng: np.random.Generator, population: tuple[float, float]) -> tuple[float, float]:
    """Low from the population range's lower half, high from its upper half."""
    mid = 0.5 * (population[0] + population[1])
    return _uniform(rng, population[0], mid), _uniform(rng, mid, population[1])


def draw_person(population: HumanImpedanceConfig, rng: np.random.Generator, *, massless: bool = False) -> HumanImpedanceConfig:
    """One person's own stiffness and damping ranges inside the population's; the other fields unchanged.

    Draws the stiffness range, then the damping range (a uniform per non-empty half). ``massless`` sets the
    mass to 0 without a draw: Chen et al.'s Eq. 9 has no limb mass.

    >>> import numpy as np
    >>> person = draw_person(HumanImpedanceConfig(), np.random.default_rng(0), massless=True)
    >>> bool(100.0 <= person.stiffness_n_per_m[0] <= 800.0 <= person.stiffness_n_per_m[1] <= 1500.0), person.mass_kg
    (True, (0.0, 0.0))
    """
    stiffness = _own_range(rng, population.stiffness_n_per_m)
    damping = _own_range(rng, population.damping_ns_per_m)
    mass = (0.0, 0.0) if massless else population.mass_kg
    return dataclasses.replace(population, stiffness_n_per_m=stiffness, damping_ns_per_m=damping, mass_kg=mass)


def human_profile(config: HumanImpedanceConfig, n_samples: int, dt_s: float, rng: np.random.Generator) -> HumanProfile:
    """Draw one person's impedance and tremor trajectories for ``n_samples`` steps of ``dt_s``.

    Draws, in this order: stiffness, damping and mass trajectories (:func:`fluctuating`; a range with
    ``low == high`` is held constant without a draw), the tremor amplitude, the tremor (:func:`tremor`).
    """
    bw = config.fluctuation_bandwidth_hz
    return HumanProfile(
        stiffness_n_per_m=fluctuating(n_samples, dt_s, *config.stiffness_n_per_m, rng, bandwidth_hz=bw),
        damping_ns_per_m=fluctuating(n_samples, dt_s, *config.damping_ns_per_m, rng, bandwidth_hz=bw),
        mass_kg=fluctuating(n_samples, dt_s, *config.mass_kg, rng, bandwidth_hz=bw),
        tremor_n=tremor(n_samples, dt_s, rng, band_hz=config.tremor_hz, amplitude_n=rng.uniform(*config.tremor_amplitude_n)),
    )
