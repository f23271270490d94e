"""The handle beyond the force sensor: identify its mass once with nobody holding it, then give the hand its force.

The sensor sits between the carriage and the handle, so it reads ``f_meas = f_hand - m_handle x''``: the hand's
force minus the force that accelerates the handle. An estimator that drives the *measured* force to zero leaves
the hand pushing the handle's inertia (0.2-0.6 kg in the realistic population), and a compliant limb (a few
hundred N/m) gives way under it: the limb, and the robot following it, lag the intention (issue 19, (b): the
worst-episode lags of 11-13 ms are this, measured in ``docs/intent.md``).

:func:`identify_handle_mass` is the commissioning step: the robot moves the unheld handle (any motion with
accelerations well above the sensor's noise, e.g. :func:`~phri.intent.plant.sensor.unheld_excitation`), and the
mass is the least-squares fit of ``-f_meas`` on the encoder's twice-differenced acceleration, both low-passed
alike, with a constant for the sensor's offset. It uses only what the robot measures (force and encoder), never
the simulator's parameters. The closed loop then adds ``m_handle`` times the robot's acceleration, low-passed at
``KalmanConfig.handle_cutoff_hz``, to the measured force (``closed_loop.simulate_kernel``): unfiltered, that
acceleration feedback destabilises a stiff grip on a light handle (measured); at 1 Hz it covers the reaches'
and fast operation's accelerations and stays clear of the 30-60 Hz contact resonance.

Examples
--------
>>> import numpy as np
>>> t = np.arange(3000) * 1e-3
>>> x = np.floor(0.05 * np.sin(2 * np.pi * 2.0 * t) / 1e-6 + 0.5) * 1e-6     # a 1 um encoder
>>> a = -0.05 * (2 * np.pi * 2.0) ** 2 * np.sin(2 * np.pi * 2.0 * t)
>>> f = -0.4 * a + 0.3 + np.random.default_rng(0).normal(0.0, 0.1, t.size)   # a 0.4 kg handle, 0.3 N offset
>>> round(identify_handle_mass(f, x, 1e-3), 2)
0.4
"""

from __future__ import annotations

import numba
import numpy as np

from phri.errors import PhriInputError

__all__ = ["identify_handle_mass", "soft_dead_zone"]


@numba.njit(cache=True, inline="always")
def soft_dead_zone(c: float, noise_n: float) -> float:
    """``c min(|c| / noise_n, 1)``: a compensation term ``c`` (N) given back whole above ``noise_n``, below it only in
    proportion (quadratic in ``c``; slope ``2 |c| / noise_n``), so that what is smaller than the force noise the
    filter assumes is hardly fed back (``KalmanConfig.handle_excess_soft``); ``noise_n <= 0``: ``c``."""
    if noise_n <= 0.0:
        return c
    return c * min(abs(c) / noise_n, 1.0)


def _low_pass(signal: np.ndarray, alpha: float) -> np.ndarray:
    """Two first-order low-passes in series, forwards (causal, as a controller would run it)."""
    out = np.empty_like(signal)
    y1 = y2 = signal[0]
    for k, s in enumerate(signal):
        y1 += alpha * (s - y1)
        y2 += alpha * (y1 - y2)
        out[k] = y2
    return out


def identify_handle_mass(f_n: np.ndarray, x_m: np.ndarray, dt_s: float, *, cutoff_hz: float = 10.0,
                         settle_s: float = 0.5) -> float:
    """The handle's mass (kg, >= 0) from an unheld motion: measured force ``f_n`` (n,) and encoder position ``x_m`` (n,).

    Both are low-passed alike (two first-order stages at ``cutoff_hz``; the acceleration is the position
    differenced twice), the first ``settle_s`` dropped, then ``-f = m a + c`` is fitted by least squares.
    """
    f = np.asarray(f_n, dtype=float)
    x = np.asarray(x_m, dtype=float)
    if f.ndim != 1 or f.shape != x.shape or f.size < 10:
        raise PhriInputError("f_n/x_m", f"shapes {f.shape}, {x.shape}", "two 1-D signals of equal length >= 10")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(x))):
        raise PhriInputError("f_n/x_m", "non-finite samples", "finite force and position")
    a = np.zeros_like(x)
    a[2:] = (x[2:] - 2.0 * x[1:-1] + x[:-2]) / dt_s**2
    alpha = 1.0 - np.exp(-2.0 * np.pi * cutoff_hz * dt_s)
    fl, al = _low_pass(f, alpha), _low_pass(a, alpha)
    k0 = min(int(round(settle_s / dt_s)), f.size // 2)
    A = np.column_stack([al[k0:], np.ones(f.size - k0)])
    (mass, _), *_ = np.linalg.lstsq(A, -fl[k0:], rcond=None)
    return max(float(mass), 0.0)
