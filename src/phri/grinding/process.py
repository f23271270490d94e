"""The periodic parts of the grinding force (Eq. 5-6) and the idle eccentricity force.

* Cutting force: each blade passing the contact gives one force pulse, so the
  cutting force is periodic with the blade period ``T_w = T / b`` (``T`` the
  revolution period, ``b`` the blade count). Blades are not identical, which puts
  once-per-revolution content under the blade harmonics. Its amplitude follows
  Eq. 6, ``F_d = F_p X^a X'^beta V_w^c S^d``: at one wheel speed and contact area
  phri keeps the depth dependence (through the normal force ``F_g``) and the feed
  dependence (through the embedding rate): ``F_d(t) = kappa F_g (1 + |sigma'|/v_f)^beta w(phi(t))``,
  with ``w`` a zero-mean unit-RMS waveform of the wheel angle ``phi``. So cutting-in
  and release fluctuate more than stable cutting (Table 2).
* Eccentricity: an unbalance ``m e`` spinning at ``omega`` pushes the spindle
  with ``m e omega^2`` rotating in the plane normal to the spindle axis — the
  periodic force of the idle tool (Table 1).
"""

from __future__ import annotations

import numpy as np

from phri._signals import sum_of_sinusoids

__all__ = ["cutting_waveform", "eccentric_force", "revolution_hz"]


def revolution_hz(wheel_speed_rpm: float) -> float:
    return wheel_speed_rpm / 60.0


def cutting_waveform(n_samples: int, dt_s: float, wheel_speed_rpm: float, blade_count: int, irregularity: float,
                     rng: np.random.Generator) -> np.ndarray:
    """Zero-mean, unit-RMS periodic shape of the cutting force, shape (n_samples,).

    Three blade-passing harmonics (b, 2b, 3b per revolution, amplitudes 1/h) plus
    ``irregularity`` of once- and twice-per-revolution content.
    """
    f_rev = revolution_hz(wheel_speed_rpm)
    orders = np.array([blade_count, 2 * blade_count, 3 * blade_count, 1, 2], dtype=float)
    amps = np.array([1.0, 1.0 / 2, 1.0 / 3, irregularity, 0.5 * irregularity])
    amps = amps / np.sqrt(0.5 * np.sum(amps**2))
    return sum_of_sinusoids(n_samples, dt_s, orders * f_rev, amps, rng.uniform(0.0, 2.0 * np.pi, orders.size))


def eccentric_force(n_samples: int, dt_s: float, wheel_speed_rpm: float, unbalance_kg_m: float, phase_rad: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(tangential, normal) components in N of the rotating unbalance force ``m e omega^2``."""
    omega = 2.0 * np.pi * revolution_hz(wheel_speed_rpm)
    magnitude = unbalance_kg_m * omega**2
    f = [revolution_hz(wheel_speed_rpm)]
    tangential = sum_of_sinusoids(n_samples, dt_s, f, [magnitude], [phase_rad - 0.5 * np.pi])
    normal = sum_of_sinusoids(n_samples, dt_s, f, [magnitude], [phase_rad])
    return tangential, normal
