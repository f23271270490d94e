"""The robot + tool + contact + person dynamics along the tool normal (Eq. 1, 3, 4, 8, 9).

``M x'' = K (x_cmd - x) + C (x_cmd' - x') - F_g - F_d + F_h + F_r + F_e``

* ``K, C``: the robot's position control around the commanded feed (Eq. 1's ``C x' + K x``);
* ``F_g = K_e sigma^alpha`` (Eq. 3), ``sigma = x - s`` where the surface ``s`` advances
  at the removal rate (Eq. 4: ``sigma' = x' - x_r'``);
* ``F_d = kappa F_g (1 + |sigma'|/v_f)^beta w(t)``: the periodic cutting force (Eq. 5-6,
  :mod:`phri.grinding.process`), ``sigma'`` low-passed at 5 Hz (the previous step's value);
* ``F_h = g(t) [-D_h(t) x' + K_h(t) (x_d(t) - x) + tremor]`` (Eq. 9, the limb law of
  :mod:`phri.human` with no limb mass), ``g`` the person's grip 0..1;
* ``F_r``: structural disturbance; ``F_e``: wheel unbalance.

Positive ``x`` points into the workpiece; ``x = 0`` is the untouched surface.
Integrated with semi-implicit (symplectic) Euler at the sample rate: stable for
``omega_n dt`` well below 1 (about 0.03 with the defaults).
"""

from __future__ import annotations

import numba
import numpy as np

from phri.grinding.contact import hertz_force, removal_rate
from phri.human import limb_force_jit

__all__ = ["integrate"]


@numba.njit(cache=True)
def integrate(dt, mass, stiffness, damping, contact_stiffness, contact_exponent, removal_coefficient, surface_speed,
              fluctuation_ratio, speed_exponent, feed_rate, x_cmd, v_cmd, waveform, eccentric, disturbance, grip, push, human_k, human_d, tremor,
              x0):
    """Step the normal-axis dynamics; every input array has shape (n,). Returns a (8, n) array of
    x, x', sigma, F_g, F_d, F_h, removal rate, x'' (SI units): its first 7 rows are the episode's state."""
    n = x_cmd.shape[0]
    out = np.empty((8, n))
    x = x0
    v = 0.0
    surface = 0.0
    rate_lp = 0.0
    lp = 1.0 - np.exp(-2.0 * np.pi * 5.0 * dt)
    inv_mass = 1.0 / mass
    inv_feed = 1.0 / feed_rate
    for k in range(n):
        # Eq. 6's feed factor (1 + |sigma'|/v_f)^beta reads the 5 Hz low-passed rate of the step before (143 us
        # older: a phase lag of 0.3 degrees at 5 Hz); computed apart from this step's contact force it leaves the
        # step's chain of dependent operations one power shorter (1.5x faster; F_g differs by < 1e-7 relative).
        gain = fluctuation_ratio * np.exp(speed_exponent * np.log1p(abs(rate_lp) * inv_feed))
        sigma = x - surface
        f_g = hertz_force(sigma, contact_stiffness, contact_exponent)
        r = removal_rate(f_g, removal_coefficient, surface_speed)
        rate_lp += lp * ((v - r) - rate_lp)
        f_d = gain * f_g * waveform[k]
        f_h = 0.0
        if grip[k] > 0.0:
            # Eq. 9 (Eq. 5 with M = 0, x_d' = 0) with the person's set point x_d = x_cmd - push, plus tremor.
            f_h = grip[k] * (limb_force_jit(0.0, human_d[k], human_k[k], 0.0, -v, x_cmd[k] - push[k] - x) + tremor[k])
        a = (stiffness * (x_cmd[k] - x) + damping * (v_cmd[k] - v) - f_g - f_d + f_h + disturbance[k] + eccentric[k]) * inv_mass
        out[0, k] = x
        out[1, k] = v
        out[2, k] = sigma
        out[3, k] = f_g
        out[4, k] = f_d
        out[5, k] = f_h
        out[6, k] = r
        out[7, k] = a
        v += a * dt
        x += v * dt
        surface += r * dt
    return out
