"""The pass's physics: commanded path, a 2-DOF flange + tool on the robot's position servo, a chip-thickness
force law with its own removal, wheel wear, runout, blade pulses, a person behind a hand compliance, the sensor.

Axis ``n`` is the surface normal into the part (``n = 0`` the untouched surface). The sensor frame's ``z``
points from the tool to the robot (``z = -n``): pressing reads ``fz > 0``, the mounting convention of the
recordings phri's models were trained on (the one thing taken from them).

The equations (per unit time; ``delta`` the tool's compression at the contact, ``w`` the depth already cut
under the wheel, ``r`` the wheel's radial wear):

* contact: ``F_c = K_e delta^1.5`` with ``delta = n_t - w - r + runout(t)`` ([P] Eq. 3, Hertz);
* removal from the chip-thickness law inverted ([M]): ``F_c = b F'_0 (h_eq / 1 um)^eps`` with
  ``h_eq = Q' / v_s``, so ``Q' = v_s (1 um) (F_c / (b F'_0))^(1/eps)``; the cut depth under the contact
  zone of length ``l_c`` is a mass balance, fresh material entering at ``v_w``:
  ``l_c dw/dt = Q' - w v_w``; in steady state ``Q' = w v_w``, the law's own ``h_eq = a_e v_w / v_s``;
* wear: ``dr/dt = Q' / (G pi d_s)`` (volume removed over the grinding ratio, spread on the periphery);
* structure: flange mass on the robot's servo stiffness to the commanded path, the tool on the sensor and
  spindle link; the sensor reads the link's force (so the tool's inertia is in ``fz``);
* person: ``F_h = F_int(t) - K_h (n_t - n_t0) - D_h n_t'`` along the normal (the hand's compliance about the
  point where the push began), the intended force's lateral part as drawn.
"""

from __future__ import annotations

import math

import numpy as np

from phri.experiments.independent_grinding.params import PassParams

__all__ = ["INTERNAL_RATE_HZ", "PassPhysics", "simulate_physics", "steady_force_n"]

#: The physics runs at twice the sensor's 7 kHz, so the sensor's anti-alias filter has something to remove.
INTERNAL_RATE_HZ = 14000.0
_H0_M = 1e-6


class PassPhysics:
    """The hidden truth of a simulated pass, at :data:`INTERNAL_RATE_HZ` (arrays of shape ``(n,)``)."""

    def __init__(self, **arrays: np.ndarray) -> None:
        self.__dict__.update(arrays)


def steady_force_n(p: PassParams, wear_m: np.ndarray | float) -> np.ndarray:
    """The pass's steady contact force (N) at the commanded depth, for a wheel worn by ``wear_m``.

    Solves ``a_cmd - r = F / k_series + (F / K_e)^(2/3) + (v_s h_0 / v_w) (F / (b F'_0))^(1/eps)`` (servo and
    link deflection + the tool's compression + the cut depth) by bisection; the right side rises with ``F``.

    >>> from phri.experiments.independent_grinding.params import draw_pass
    >>> f = steady_force_n(draw_pass(np.random.default_rng(0)), np.array([0.0, 1e-5]))
    >>> bool(f[0] > f[1] > 0)
    True
    """
    wear = np.atleast_1d(np.asarray(wear_m, dtype=float))
    k_series = 1.0 / (1.0 / p.robot_stiffness_n_per_m + 1.0 / p.link_stiffness_n_per_m)
    target = p.depth_cmd_m - wear
    lo, hi = np.zeros_like(target), np.full_like(target, 1e4)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        need = (mid / k_series + (mid / p.contact_stiffness_n_per_m15) ** (2 / 3)
                + p.wheel_speed_m_per_s * _H0_M / p.traverse_m_per_s
                * (mid / (p.width_m * p.specific_force_n_per_m)) ** (1 / p.chip_exponent))
        below = need < target
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def _commanded_path(p: PassParams, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The robot's commanded depth (m, into the part) and its rate: hold above, plunge, hold, retract."""
    plunge = np.clip((t - p.plunge_start_s) * p.plunge_m_per_s, 0, p.gap_m + p.depth_cmd_m)
    lift = np.clip((t - p.retract_start_s) * p.retract_m_per_s, 0, None)
    n_c = -p.gap_m + plunge - lift
    rate = np.gradient(n_c, t)
    return n_c, rate


def _blade_pulses(p: PassParams, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Multiplicative ripple: each blade's entry an exponentially decaying pulse (zero mean, RMS ``blade_ripple``),
    plus grit-scale noise (first-order band ~300 Hz, RMS ``grit_noise``)."""
    blade_period_s = 60.0 / (p.spindle_rpm * p.n_blades)
    phase = np.mod(t / blade_period_s, 1.0)
    pulse = np.exp(-phase / p.blade_decay)
    pulse = (pulse - pulse.mean()) / pulse.std()
    a = math.exp(-2 * math.pi * 300.0 / INTERNAL_RATE_HZ)
    white = rng.normal(0, 1, t.size)
    grit = np.empty_like(white)
    acc = 0.0
    for i, x in enumerate(white):
        acc = a * acc + x
        grit[i] = acc
    grit *= p.grit_noise / max(grit.std(), 1e-12)
    return 1.0 + p.blade_ripple * pulse + grit


def person_intended_force_n(p: PassParams, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The person's intended force magnitude (N) and whether the hand is on the handle, per instant.

    Each push: a neural drive held ``hold_s`` through second-order activation dynamics (rise
    ``1 - (1 + s/tau_on) e^(-s/tau_on)``, then a decay ``(1 + s/tau_off) e^(-s/tau_off)`` from where it was),
    times a slow wander and 8-12 Hz tremor; the hand leaves when the activation has fallen under 0.2 %.
    """
    force = np.zeros_like(t)
    on = np.zeros(t.size, dtype=bool)
    for q in p.pushes:
        s = t - q.start_s
        rising = (s >= 0) & (s < q.hold_s)
        act = np.where(rising, 1 - (1 + s / q.tau_on_s) * np.exp(-np.maximum(s, 0) / q.tau_on_s), 0.0)
        top = 1 - (1 + q.hold_s / q.tau_on_s) * math.exp(-q.hold_s / q.tau_on_s)
        d = s - q.hold_s
        falling = d >= 0
        act = np.where(falling, top * (1 + d / q.tau_off_s) * np.exp(-np.maximum(d, 0) / q.tau_off_s), act)
        act = np.where(s >= 0, act, 0.0)
        wander = q.wander_fraction * np.sin(2 * math.pi * q.wander_hz * s + q.azimuth_rad)
        tremor = q.tremor_fraction * np.sin(2 * math.pi * q.tremor_hz * s)
        force += q.peak_n * act * (1 + wander + tremor)
        on |= (s >= 0) & (act > 2e-3)
    return force, on


def simulate_physics(p: PassParams, rng: np.random.Generator) -> PassPhysics:
    """Integrate one pass (semi-implicit Euler at :data:`INTERNAL_RATE_HZ`); the truth and the wrench on the tool."""
    dt = 1.0 / INTERNAL_RATE_HZ
    t = np.arange(int(p.pass_s * INTERNAL_RATE_HZ)) * dt
    n_c, v_c = _commanded_path(p, t)
    omega = 2 * math.pi * p.spindle_rpm / 60.0
    spin = omega * t + float(rng.uniform(0, 2 * math.pi))
    runout = p.runout_m * np.cos(spin)
    ripple = _blade_pulses(p, t, rng)
    f_int, hand_on = person_intended_force_n(p, t)
    polar = np.zeros_like(t)
    azim = np.zeros_like(t)
    for q in p.pushes:
        inside = t >= q.start_s
        polar, azim = np.where(inside, q.polar_rad, polar), np.where(inside, q.azimuth_rad, azim)
    f_int_n = f_int * np.cos(polar)
    kr, mf, kl, mt = p.robot_stiffness_n_per_m, p.flange_mass_kg, p.link_stiffness_n_per_m, p.tool_mass_kg
    cr, cl = 2 * p.robot_damping_ratio * math.sqrt(kr * mf), 2 * p.link_damping_ratio * math.sqrt(kl * mt)
    ke, bf, inv_eps = p.contact_stiffness_n_per_m15, p.width_m * p.specific_force_n_per_m, 1.0 / p.chip_exponent
    q_scale, vw, lc = p.wheel_speed_m_per_s * _H0_M, p.traverse_m_per_s, p.contact_length_m
    wear_per_q = 1.0 / (p.grinding_ratio * math.pi * p.wheel_diameter_m)
    kh, dh = p.hand_stiffness_n_per_m, p.hand_damping_ns_per_m
    n = t.size
    link, contact, contact_smooth, hand, interf, cut, wear = (np.zeros(n) for _ in range(7))
    nf = nt = n_c[0]
    vf = vt = w = r = 0.0
    nt0, was_on = 0.0, False
    nc_l, vc_l, ro_l, rp_l, fi_l, on_l = (a.tolist() for a in (n_c, v_c, runout, ripple, f_int_n, hand_on))
    for i in range(n):
        d = nt - w - r + ro_l[i]
        fc_s = ke * d * math.sqrt(d) if d > 0 else 0.0
        fc = fc_s * rp_l[i]
        if fc_s > 0:
            qr = q_scale * (fc_s / bf) ** inv_eps
            w += dt * (qr - w * vw) / lc
            r += dt * qr * wear_per_q
        else:
            w -= dt * w * vw / lc
        if on_l[i]:
            if not was_on:
                nt0 = nt
            fh = fi_l[i] - kh * (nt - nt0) - dh * vt
        else:
            fh = 0.0
        was_on = on_l[i]
        fl = kl * (nf - nt) + cl * (vf - vt)
        vt += dt * (fl + fh - fc) / mt
        vf += dt * (kr * (nc_l[i] - nf) + cr * (vc_l[i] - vf) - fl) / mf
        nt += dt * vt
        nf += dt * vf
        link[i], contact[i], contact_smooth[i], hand[i] = fl, fc, fc_s, fh
        interf[i], cut[i], wear[i] = nt - w - r, w, r
    lateral = f_int * np.sin(polar)
    return PassPhysics(time_s=t, commanded_m=n_c, commanded_rate_m_per_s=v_c, link_n=link, contact_n=contact,
                       contact_smooth_n=contact_smooth, hand_normal_n=hand, hand_lateral_n=lateral,
                       hand_azimuth_rad=azim, hand_on=hand_on, interference_m=interf, cut_depth_m=cut, wear_m=wear,
                       spin_rad=spin)


def wrench_on_tool(p: PassParams, x: PassPhysics) -> np.ndarray:
    """The wrench through the sensor (N, N m) in its frame, ``(n, 6)``: ``fz`` the link's force; ``fx, fy`` and
    the torques the sum of ``r x F`` over the contact (normal + tangential), the hand and the disc's unbalance."""
    th, rho, length = p.contact_azimuth_rad, p.contact_radius_m, p.tool_length_m
    r_c = np.array([rho * math.cos(th), rho * math.sin(th), -length])
    # the part resists the wheel's surface velocity (rotation about +z): tangential force along -(-sin, cos)
    tangential = p.force_ratio * x.contact_n
    f_c = np.stack([tangential * math.sin(th), -tangential * math.cos(th), x.contact_n], axis=1)
    r_h = np.array([p.handle_radius_m * math.cos(p.handle_azimuth_rad),
                    p.handle_radius_m * math.sin(p.handle_azimuth_rad), -p.handle_height_m])
    f_h = np.stack([x.hand_lateral_n * np.cos(x.hand_azimuth_rad), x.hand_lateral_n * np.sin(x.hand_azimuth_rad),
                    -x.hand_normal_n], axis=1)
    unbalance = p.unbalance_n * (p.spindle_rpm / 2000.0) ** 2
    f_u = np.stack([unbalance * np.cos(x.spin_rad), unbalance * np.sin(x.spin_rad), np.zeros_like(x.spin_rad)], axis=1)
    forces = f_c + f_h + f_u
    torques = np.cross(r_c, f_c) + np.cross(r_h, f_h) + np.cross(np.array([0.0, 0.0, -length]), f_u)
    forces[:, 2] = x.link_n
    return np.concatenate([forces, torques], axis=1)
