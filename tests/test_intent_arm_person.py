"""A second person written outside phri: a two-segment arm holding the handle, from the motor-control literature.

``TwoSegmentArm`` shares nothing with :mod:`phri.human` nor with ``SpringHand`` (``test_intent_person.py``); it was
written from the papers below without reading phri's realistic person. Its structure:

* a planar upper arm and forearm (Shadmehr & Mussa-Ivaldi 1994's segment masses, lengths and inertias), the
  shoulder 0.45 m behind the handle's rail; configuration-dependent inertia and Coriolis forces, no gravity
  (a horizontal arm);
* the hand holds the handle through a grasp spring and damper in both axes (the rail takes the lateral force);
* joint-space intrinsic stiffness and damping about the planned posture, scaled by a slowly varying
  co-contraction level (Mussa-Ivaldi et al. 1985, Gomi & Kawato 1997; damping 5-10 % of stiffness in seconds,
  Tsuji et al. 1995);
* an active torque: the inverse dynamics of the arm along the planned motion (an internal model, Shadmehr &
  Mussa-Ivaldi 1994) plus a Cartesian visual/proprioceptive tracking loop on the hand's position and velocity
  behind a 100-150 ms delay, multiplied by signal-dependent motor noise (Harris & Wolpert 1998), through a
  first-order activation lag, and scaled by a Hill-type force-velocity factor per joint (Hill 1938 for
  shortening, a 1.5x plateau for lengthening after Katz 1939).

The ranges are assumptions from those sources (not fitted to phri): ``ARM_RANGES``. A draw that is not stable alone
(the hand displaced 1 cm in free space, no handle) is rejected and redrawn; ``draw_arm`` says how many.

The tests pin what must hold whatever the numbers: no method diverges against this person, the recommended
method's guard catches the episodes its filter cannot hold (falling back, never diverging, latching), and what it
latches into loads the hand less than adaptive impedance.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import pytest

from phri.intent.config import IntentConfig
from phri.intent.control.recommended import TUNED_FALLBACK, recommended_config
from phri.intent.experiments.closed_loop import ADMITTANCE, KALMAN, VARIABLE, run_episode
from phri.intent.experiments.evaluation import OMEGA_LEAK_S, family_motions
from phri.intent.plant.person import Person

# Shadmehr & Mussa-Ivaldi (1994): upper arm, forearm + hand
M1, M2, L1, L2, R1, R2, I1, I2 = 1.93, 1.52, 0.33, 0.34, 0.165, 0.19, 0.0141, 0.0188
SHOULDER_Y_M = -0.45
#: (low, high) of each drawn parameter
ARM_RANGES = {"k_shoulder": (15.0, 40.0), "k_elbow": (10.0, 30.0), "k_cross": (3.0, 10.0),   # N*m/rad at full co-contraction
              "co_contraction": (0.3, 1.0), "co_contraction_hz": (0.1, 0.5), "damping_s": (0.05, 0.10),
              "grasp_k": (500.0, 3000.0), "grasp_c": (5.0, 30.0),                          # N/m, N*s/m
              "track_k": (10.0, 40.0), "track_c_s": (0.05, 0.2),                             # N/m; N*s/m per N/m
              "delay_s": (0.10, 0.15), "noise": (0.05, 0.15), "noise_tc_s": (0.02, 0.05),
              "activation_s": (0.03, 0.05), "w_max_rad_per_s": (8.0, 15.0)}
A1 = I1 + I2 + M1 * R1**2 + M2 * (L1**2 + R2**2)
A2 = M2 * L1 * R2
A3 = I2 + M2 * R2**2


def _ik(x, y):
    dx, dy = x, y - SHOULDER_Y_M
    c2 = (dx * dx + dy * dy - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q2 = math.acos(max(-1.0, min(1.0, c2)))
    return math.atan2(dy, dx) - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2)), q2


def _hand(q1, q2, w1, w2):
    """Hand position and velocity, and the Jacobian (J11, J12, J21, J22)."""
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    j = (-L1 * s1 - L2 * s12, -L2 * s12, L1 * c1 + L2 * c12, L2 * c12)
    return (L1 * c1 + L2 * c12, SHOULDER_Y_M + L1 * s1 + L2 * s12, j[0] * w1 + j[1] * w2, j[2] * w1 + j[3] * w2, j)


def _inverse_dynamics(q2, w1, w2, b1, b2):
    """M(q) q'' + C(q, q') q' for joint accelerations (b1, b2)."""
    c, s = math.cos(q2), math.sin(q2)
    return ((A1 + 2 * A2 * c) * b1 + (A3 + A2 * c) * b2 - A2 * s * (2 * w1 * w2 + w2 * w2),
            (A3 + A2 * c) * b1 + A3 * b2 + A2 * s * w1 * w1)


def _force_velocity(w_short, w_max):
    """Hill's factor for a shortening velocity ``w_short`` (rad/s; negative = lengthening, up to a 1.5x plateau)."""
    if w_short >= 0.0:
        return max(0.0, (1.0 - w_short / w_max) / (1.0 + w_short / (0.25 * w_max)))
    return 1.5 - 0.5 * (1.0 + w_short / w_max) / (1.0 - 7.56 * w_short / (0.25 * w_max)) if w_short > -w_max else 1.5


class TwoSegmentArm:
    """A :class:`~phri.intent.plant.person.Person`: a two-segment arm tracking the intended handle motion ``motion``
    (an :class:`~phri.intent.experiments.motions.IntendedMotion`), its parameters drawn from ``ARM_RANGES`` with
    ``rng`` (or given in ``params``)."""

    def __init__(self, motion, rng: np.random.Generator | None = None, *, params: dict | None = None, dt_s: float = 1e-3,
                 grasp: bool = True):
        rng = rng if rng is not None else np.random.default_rng(0)
        self.p = params if params is not None else {k: float(rng.uniform(*r)) for k, r in ARM_RANGES.items()}
        self.dt, self.grasp, self.motion = dt_s, grasp, motion
        n = motion.n_steps
        q = np.array([_ik(float(x), 0.0) for x in motion.x_m])            # the planned posture along the motion
        w = np.gradient(q, dt_s, axis=0)
        b = np.gradient(w, dt_s, axis=0)
        self.q_plan, self.w_plan = q, w
        self.tau_plan = np.array([_inverse_dynamics(q[k, 1], w[k, 0], w[k, 1], b[k, 0], b[k, 1]) for k in range(n)])
        lo, hi = ARM_RANGES["co_contraction"]
        u_lo = lo + (self.p["co_contraction"] - lo) * 0.5
        phase = float(rng.uniform(0.0, 2 * np.pi))
        t = np.arange(n) * dt_s
        self.level = u_lo + (self.p["co_contraction"] - u_lo) * 0.5 * (1 + np.sin(2 * np.pi * self.p["co_contraction_hz"] * t + phase))
        a = math.exp(-dt_s / self.p["noise_tc_s"])
        xi = np.empty(n)
        xi[0] = rng.normal()
        e = rng.normal(size=n) * math.sqrt(1 - a * a)
        for k in range(1, n):                                                  # unit-variance coloured noise
            xi[k] = a * xi[k - 1] + e[k]
        self.xi = np.stack([xi, np.roll(xi, n // 3)], axis=1)
        self.delay = int(round(self.p["delay_s"] / dt_s))
        self.reset()

    def reset(self, displacement_m: float = 0.0) -> None:
        q1, q2 = _ik(float(self.motion.x_m[0]) + displacement_m, 0.0)
        self.q, self.w = [q1, q2], [0.0, 0.0]
        self.act = list(self.tau_plan[0])
        self.ring = [None] * (self.delay + 1)

    def _plan_hand(self, k):
        return float(self.motion.x_m[k]), 0.0, float(self.motion.v_m_per_s[k]), 0.0

    def force_n(self, time_s: float, x_m: float, v_m_per_s: float, a_m_per_s2: float) -> float:
        p, dt = self.p, self.dt
        k = min(int(round(time_s / dt)), self.motion.n_steps - 1)
        (q1, q2), (w1, w2) = self.q, self.w
        hx, hy, hvx, hvy, j = _hand(q1, q2, w1, w2)
        if self.grasp:                                   # the grasp on the handle; the rail holds y = 0
            fx, fy = p["grasp_k"] * (x_m - hx) + p["grasp_c"] * (v_m_per_s - hvx), -p["grasp_k"] * hy - p["grasp_c"] * hvy
        else:
            fx = fy = 0.0
        # the delayed view of the hand, against the plan at the time it was seen
        self.ring[k % (self.delay + 1)] = (hx, hy, hvx, hvy, j, k)
        seen = self.ring[(k - self.delay) % (self.delay + 1)] if k >= self.delay else None
        if seen is not None:
            sx, sy, svx, svy, sj, ks = seen
            px, py, pvx, pvy = self._plan_hand(ks)
            gx = p["track_k"] * (px - sx) + p["track_c_s"] * p["track_k"] * (pvx - svx)
            gy = p["track_k"] * (py - sy) + p["track_c_s"] * p["track_k"] * (pvy - svy)
            fb = (sj[0] * gx + sj[2] * gy, sj[1] * gx + sj[3] * gy)          # J^T F
        else:
            fb = (0.0, 0.0)
        a = dt / p["activation_s"]
        for i in range(2):                               # signal-dependent noise, then the activation lag
            cmd = self.tau_plan[k, i] + fb[i]
            self.act[i] += a * (cmd * (1.0 + p["noise"] * self.xi[k, i]) - self.act[i])
        active = [self.act[i] * _force_velocity(math.copysign(1.0, self.act[i]) * self.w[i], p["w_max_rad_per_s"])
                  for i in range(2)]
        u = self.level[k]
        ks, ke, kx = u * p["k_shoulder"], u * p["k_elbow"], u * p["k_cross"]
        e1, e2 = self.q_plan[k, 0] - q1, self.q_plan[k, 1] - q2
        d1, d2 = self.w_plan[k, 0] - w1, self.w_plan[k, 1] - w2
        c = p["damping_s"]
        intrinsic = (ks * e1 + kx * e2 + c * (ks * d1 + kx * d2), kx * e1 + ke * e2 + c * (kx * d1 + ke * d2))
        ext = (j[0] * fx + j[2] * fy, j[1] * fx + j[3] * fy)                   # J^T of the grasp force on the hand
        tau = [active[i] + intrinsic[i] + ext[i] for i in range(2)]
        # M(q) q'' = tau - C(q, q') q'
        cq, sq = math.cos(q2), math.sin(q2)
        m11, m12, m22 = A1 + 2 * A2 * cq, A3 + A2 * cq, A3
        h1, h2 = -A2 * sq * (2 * w1 * w2 + w2 * w2), A2 * sq * w1 * w1
        r1, r2 = tau[0] - h1, tau[1] - h2
        det = m11 * m22 - m12 * m12
        b1, b2 = (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det
        self.w = [w1 + dt * b1, w2 + dt * b2]
        self.q = [q1 + dt * self.w[0], q2 + dt * self.w[1]]
        return -fx                                       # the hand's force on the handle along +x


def stable_alone(params: dict, *, duration_s: float = 3.0, displacement_m: float = 0.01) -> bool:
    """The arm alone (no handle, the plan at rest), its hand displaced 1 cm along x and released: does it settle
    within 10 % by the last second?"""
    from phri.intent.experiments.motions import IntendedMotion
    n = int(round(duration_s / 1e-3))
    z = np.zeros(n)
    arm = TwoSegmentArm(IntendedMotion(z, z, z, 1000.0, "rest"), params=params, grasp=False)
    arm.reset(displacement_m)
    err = np.empty(n)
    for k in range(n):
        arm.force_n(k * 1e-3, 0.0, 0.0, 0.0)
        hx, hy, *_ = _hand(*arm.q, *arm.w)
        err[k] = math.hypot(hx, hy)
    return bool(np.all(np.isfinite(err)) and err[-1000:].max() < 0.1 * displacement_m)


def draw_arm(motion, rng: np.random.Generator, max_redraws: int = 100) -> tuple[TwoSegmentArm, int]:
    """An arm stable alone for ``motion``: (the person, how many unstable draws were rejected first)."""
    for rejected in range(max_redraws):
        params = {k: float(rng.uniform(*r)) for k, r in ARM_RANGES.items()}
        if stable_alone(params):
            return TwoSegmentArm(motion, rng, params=params), rejected
    raise RuntimeError("no stable arm drawn")


def _motion(seed: int, test_s: float = 6.0):
    cfg = IntentConfig()
    cfg = dc.replace(cfg, collection=dc.replace(cfg.collection, test_s=test_s))
    return cfg, family_motions("random smooth", cfg, np.random.default_rng([seed, 11]), 1)[0]


def test_the_arm_is_a_person_stable_alone_and_some_draws_are_rejected():
    cfg, m = _motion(1)
    rng = np.random.default_rng(7)
    rejected = [draw_arm(m, rng)[1] for _ in range(6)]
    assert isinstance(draw_arm(m, rng)[0], Person)
    assert sum(rejected) > 0          # the tracking loop behind 100-150 ms destabilises some draws on their own
    # on a handle that follows the plan exactly the arm pushes only what its own noise and lag leave
    arm, _ = draw_arm(m, rng)
    f = [arm.force_n(k * 1e-3, m.x_m[k], m.v_m_per_s[k], m.a_m_per_s2[k]) for k in range(m.n_steps)]
    assert np.all(np.isfinite(f))


def _methods(cfg):
    m_d, c_d = TUNED_FALLBACK
    adm = cfg.admittance
    light = dc.replace(cfg, admittance=dc.replace(adm, mass_kg=m_d, damping_ns_per_m=c_d, update_rate=0.0,
                                                  update_damping_ns_per_m=c_d))
    return {"adaptive impedance": (ADMITTANCE, cfg),
            "leaky": (ADMITTANCE, dc.replace(cfg, admittance=dc.replace(adm, omega_leak_s=OMEGA_LEAK_S))),
            "tuned admittance": (ADMITTANCE, light), "variable admittance": (VARIABLE, light),
            "Kalman filter": (KALMAN, cfg), "recommended": (KALMAN, recommended_config(cfg))}


@pytest.mark.parametrize("seed", [0, 1])
def test_no_method_diverges_against_the_arm_and_the_guard_catches_what_the_filter_cannot_hold(seed):
    cfg, m = _motion(seed)
    eps = {}
    for name, (mode, c) in _methods(cfg).items():
        arm, _ = draw_arm(m, np.random.default_rng([seed, 6]))          # the same person for every method
        eps[name] = run_episode(c, m, np.random.default_rng([seed, 5]), mode=mode, person=arm)
        assert np.all(np.isfinite(eps[name].f_n)) and np.all(np.abs(eps[name].x_m) < cfg.slide.stroke_m), name
    rec = eps["recommended"]
    # the filter cannot hold this arm: the guard falls back, gives up on the filter (latched by the end), and what it
    # latched into loads the hand less than the paper's adaptive impedance does over the same stretch
    assert np.any(rec.guard_mode == 2) and np.all(rec.guard_mode[-2000:] == 3)
    late = {k: float(np.mean(np.abs(ep.f_n[-2000:]))) for k, ep in eps.items()}
    assert late["recommended"] < late["adaptive impedance"]
