"""Model-based intention estimation: a Kalman filter on the limb model of Eq. 5 (beyond the paper).

The state is the person's intention ``s = [x_hd, x_hd', x_hd'']`` (m, m/s, m/s^2), driven by white jerk
(a constant-acceleration model, spectral density ``q_jerk``). Eq. 5 with fixed nominal limb parameters
``M, C, G`` makes one linear measurement of it per tick::

    z = f + G x + C x' + M x''  =  [G, C, M] . s  + noise

``f`` the measured force, ``x, x'`` the robot's position and velocity and ``x''`` its acceleration
(differenced from ``x'``). The robot then tracks the estimate (position, velocity and, fed forward,
acceleration). The real person's ``M_H, C_H, G_H`` wander over wide ranges (:mod:`phri.human`); the
nominal values only shape the filter, and the loop drives the remaining force towards 0.

Nominal limb (:class:`LimbModel`), within the literature ranges of :mod:`phri.human`:
``M = 2 kg`` (endpoint mass 1-3 kg, Tsuji et al. 1995; Rahman et al. 2002), ``C = 20 N*s/m`` (5-40,
Tsuji et al. 1995), ``G = 800 N/m`` (100-1,500, Mussa-Ivaldi et al. 1985; Perreault et al. 2004).

:func:`kalman_step` is the allocation-free compiled kernel (numba; no scikit-learn); the 1 kHz loops
call it directly. :class:`IntentionKalmanFilter` wraps it as ``update(f, x, x') -> intended velocity``.

Examples
--------
>>> kf = IntentionKalmanFilter()
>>> for k in range(2000):                 # a hand 5 mm ahead of a handle at rest: f = G_H * 0.005
...     v = kf.update(4.0, 0.0, 0.0)
>>> round(kf.position_m, 4), abs(v) < 1e-3     # G = 800 N/m: 4 N means 5 mm
(0.005, True)
"""

from __future__ import annotations

import numba
import numpy as np

from phri.intent.config import KalmanConfig, LimbModel

__all__ = ["IntentionKalmanFilter", "KalmanConfig", "LimbModel", "filter_step", "kalman_args", "kalman_step",
           "kalman_step_coloured"]


def kalman_args(config: KalmanConfig, dt_s: float = 1e-3, *, coloured_rms_n: float = 0.0,
                coloured_time_s: float = 0.0, handle_mass_kg: float = 0.0) -> np.ndarray:
    """``(M, C, G, q, r, rv, ra, phi, qb, m_handle)`` as the compiled loops take them: the first seven are the last
    seven arguments of :func:`kalman_step`; ``phi``, ``qb`` the coloured-noise state's per-tick retention and drive
    variance (:func:`kalman_step_coloured`; both 0 without one); ``m_handle`` the handle's mass beyond the force
    sensor in the filter's measurement model (:func:`filter_step`; 0 = none)."""
    lm = config.limb
    keep = lambda tau: float(np.exp(-dt_s / tau)) if tau > 0 else 1.0
    phi = keep(coloured_time_s) if coloured_time_s > 0 and coloured_rms_n > 0 else 0.0
    qb = coloured_rms_n**2 * (1.0 - phi * phi) if phi > 0 else 0.0
    return np.array([lm.mass_kg, lm.damping_ns_per_m, lm.stiffness_n_per_m, config.jerk_psd, config.force_noise_n**2,
                     keep(config.velocity_decay_s), keep(config.acceleration_decay_s), phi, qb, handle_mass_kg])


@numba.njit(cache=True, inline="always")
def _add_jerk_noise(P, q, dt):
    """``P += Q``: white jerk of density ``q`` over one tick on the (position, velocity, acceleration) block."""
    d2, d3, d4, d5 = dt * dt, dt * dt * dt, dt**4, dt**5
    P[0, 0] += q * d5 / 20.0
    P[0, 1] += q * d4 / 8.0
    P[0, 2] += q * d3 / 6.0
    P[1, 1] += q * d3 / 3.0
    P[1, 2] += q * d2 / 2.0
    P[2, 2] += q * dt


@numba.njit(cache=True, inline="always")
def kalman_step(s, P, f, x, v, a, dt, mass, damping, stiffness, q, r, rv, ra):
    """One predict + update of the intention filter, in place on ``s`` (3,) and ``P`` (3, 3); no allocation.

    ``f`` measured force (N), ``x, v, a`` the robot's position, velocity, acceleration; ``rv``, ``ra`` the
    per-step retention of the intended velocity and acceleration (1 = the constant-acceleration model).
    Returns the normalised innovation squared (dimensionless, ~1 when the model fits; the divergence
    monitor's input).
    """
    h2 = 0.5 * dt * dt
    # predict: s = F s, P = F P F^T + Q, F the constant-acceleration transition with decay rv, ra
    s[0] += dt * s[1] + h2 * s[2]
    s[1] = rv * s[1] + dt * s[2]
    s[2] *= ra
    for i in range(3):                          # rows: F P
        P[0, i] += dt * P[1, i] + h2 * P[2, i]
        P[1, i] = rv * P[1, i] + dt * P[2, i]
        P[2, i] *= ra
    for i in range(3):                          # columns: (F P) F^T
        P[i, 0] += dt * P[i, 1] + h2 * P[i, 2]
        P[i, 1] = rv * P[i, 1] + dt * P[i, 2]
        P[i, 2] *= ra
    _add_jerk_noise(P, q, dt)
    P[1, 0], P[2, 0], P[2, 1] = P[0, 1], P[0, 2], P[1, 2]
    # update with z = [G, C, M] . s
    innovation = f + stiffness * x + damping * v + mass * a - (stiffness * s[0] + damping * s[1] + mass * s[2])
    ph0 = P[0, 0] * stiffness + P[0, 1] * damping + P[0, 2] * mass
    ph1 = P[1, 0] * stiffness + P[1, 1] * damping + P[1, 2] * mass
    ph2 = P[2, 0] * stiffness + P[2, 1] * damping + P[2, 2] * mass
    S = stiffness * ph0 + damping * ph1 + mass * ph2 + r
    k0, k1, k2 = ph0 / S, ph1 / S, ph2 / S
    s[0] += k0 * innovation
    s[1] += k1 * innovation
    s[2] += k2 * innovation
    P[0, 0] -= k0 * ph0
    P[0, 1] -= k0 * ph1
    P[0, 2] -= k0 * ph2
    P[1, 1] -= k1 * ph1
    P[1, 2] -= k1 * ph2
    P[2, 2] -= k2 * ph2
    P[1, 0], P[2, 0], P[2, 1] = P[0, 1], P[0, 2], P[1, 2]
    return innovation * innovation / S


@numba.njit(cache=True)
def kalman_step_coloured(s, P, f, x, v, a, dt, mass, damping, stiffness, q, r, rv, ra, phi, qb):
    """:func:`kalman_step` with a fourth state, the sensor's coloured noise ``b`` (N), on ``s`` (4,), ``P`` (4, 4).

    ``b`` is first order (Gauss-Markov): ``b_{k+1} = phi b_k + w``, ``Var(w) = qb``; the measurement is
    ``z = [G, C, M, 1] . s + white``, so a force the noise model explains moves the noise state, not the intention.
    Returns the normalised innovation squared.
    """
    h2 = 0.5 * dt * dt
    s[0] += dt * s[1] + h2 * s[2]
    s[1] = rv * s[1] + dt * s[2]
    s[2] *= ra
    s[3] *= phi
    for i in range(4):                          # rows: F P
        P[0, i] += dt * P[1, i] + h2 * P[2, i]
        P[1, i] = rv * P[1, i] + dt * P[2, i]
        P[2, i] *= ra
        P[3, i] *= phi
    for i in range(4):                          # columns: (F P) F^T
        P[i, 0] += dt * P[i, 1] + h2 * P[i, 2]
        P[i, 1] = rv * P[i, 1] + dt * P[i, 2]
        P[i, 2] *= ra
        P[i, 3] *= phi
    _add_jerk_noise(P, q, dt)
    P[3, 3] += qb
    P[1, 0], P[2, 0], P[2, 1] = P[0, 1], P[0, 2], P[1, 2]
    innovation = f + stiffness * x + damping * v + mass * a - (stiffness * s[0] + damping * s[1] + mass * s[2] + s[3])
    ph0 = P[0, 0] * stiffness + P[0, 1] * damping + P[0, 2] * mass + P[0, 3]
    ph1 = P[1, 0] * stiffness + P[1, 1] * damping + P[1, 2] * mass + P[1, 3]
    ph2 = P[2, 0] * stiffness + P[2, 1] * damping + P[2, 2] * mass + P[2, 3]
    ph3 = P[3, 0] * stiffness + P[3, 1] * damping + P[3, 2] * mass + P[3, 3]
    S = stiffness * ph0 + damping * ph1 + mass * ph2 + ph3 + r
    ph = (ph0, ph1, ph2, ph3)
    for i in range(4):
        s[i] += ph[i] / S * innovation
    for i in range(4):
        for j in range(i, 4):
            P[i, j] -= ph[i] * ph[j] / S
            P[j, i] = P[i, j]
    return innovation * innovation / S


@numba.njit(cache=True, inline="always")
def filter_step(s, P, f, x, v, a, dt, mass, kf):
    """One tick of the filter of row ``kf`` (:func:`kalman_args`) with limb mass ``mass``: the three-state
    :func:`kalman_step`, or :func:`kalman_step_coloured` where ``s`` carries the coloured-noise state.

    With a handle mass ``m_h = kf[9]`` beyond the sensor in the model, the sensor reads the hand's force less the
    handle's inertia, ``f = f_hand - m_h x''``, and the hand's force is Eq. 5's, so the measurement is
    ``f + G x + C x' + mass x'' = G x_hd + C x_hd' + (mass - m_h) x_hd''`` (at most ``mass`` of it moved to the
    intention's side): the robot-side mass term stays ``mass`` (what moves rigidly with the handle sets the loop's
    stability) and tracking the intention with no force on the hand is the filter's fixed point."""
    if kf.shape[0] > 9 and kf[9] > 0.0:
        m_int = max(mass - kf[9], 0.0)
        f += (mass - m_int) * a
        mass = m_int
    if s.shape[0] > 3:
        return kalman_step_coloured(s, P, f, x, v, a, dt, mass, kf[1], kf[2], kf[3], kf[4], kf[5], kf[6], kf[7], kf[8])
    return kalman_step(s, P, f, x, v, a, dt, mass, kf[1], kf[2], kf[3], kf[4], kf[5], kf[6])


@numba.njit(cache=True)
def _update(s, P, prev, f, x, v, dt, params):
    a = (v - prev[0]) / dt if prev[1] > 0.0 else 0.0
    prev[0], prev[1] = v, 1.0
    prev[2] = kalman_step(s, P, f, x, v, a, dt, params[0], params[1], params[2], params[3], params[4], params[5], params[6])
    return s[1]


def initial_covariance(n_states: int = 3, coloured_variance_n2: float = 0.0) -> np.ndarray:
    """Prior covariance of the intention: 1 cm, 0.1 m/s, 1 m/s^2 (the intention starts at the handle, at rest);
    with ``n_states = 4`` the coloured noise's stationary variance (N^2) as the fourth."""
    return np.diag([1e-4, 1e-2, 1.0, coloured_variance_n2][:n_states])


class IntentionKalmanFilter:
    """Streaming intention estimator: ``update(force_n, x_m, v_m_per_s) -> intended velocity (m/s)``.

    Each call is one tick of ``dt_s``; the robot's acceleration is differenced from the velocities.
    State after a call: ``position_m``, ``velocity_m_per_s``, ``acceleration_m_per_s2`` (the intention),
    ``nis`` (the normalised innovation squared). ``reset(x_m)`` starts it at rest at ``x_m``.

    Examples
    --------
    >>> kf = IntentionKalmanFilter(dt_s=1e-3)
    >>> kf.update(0.0, 0.1, 0.0), kf.position_m
    (0.0, 0.1)
    """

    def __init__(self, config: KalmanConfig | None = None, *, dt_s: float = 1e-3):
        config = KalmanConfig() if config is None else config
        self.config = config
        self.dt_s = dt_s
        self._params = kalman_args(config, dt_s)
        self._s = np.zeros(3)
        self._P = np.empty((3, 3))
        self._prev = np.zeros(3)
        self._started = False

    def reset(self, x_m: float = 0.0) -> None:
        self._s[:] = (x_m, 0.0, 0.0)
        self._P[:] = initial_covariance()
        self._prev[:] = 0.0
        self._started = True

    def update(self, force_n: float, x_m: float, v_m_per_s: float) -> float:
        if not self._started:
            self.reset(float(x_m))
        return _update(self._s, self._P, self._prev, float(force_n), float(x_m), float(v_m_per_s), self.dt_s, self._params)

    @property
    def position_m(self) -> float:
        return float(self._s[0])

    @property
    def velocity_m_per_s(self) -> float:
        return float(self._s[1])

    @property
    def acceleration_m_per_s2(self) -> float:
        return float(self._s[2])

    @property
    def nis(self) -> float:
        return float(self._prev[2])
