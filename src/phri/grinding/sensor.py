"""The wrench sensor between tool and flange: what an ATI-class F/T sensor reports.

Sensor frame: ``z`` along the tool axis (compression positive), ``y`` along the
spindle axis, ``x`` along the cutting direction. The sensor carries the tool, so
it reads the external forces on the tool plus the tool's inertia:

* the grinding force at the wheel contact ``(0, y_c, L)``: the normal force ``F_n = F_g + F_d`` along
  the workpiece normal, which the wheel tilt ``theta`` (spindle axis out of the surface plane) turns
  into ``(0, F_n sin theta, F_n cos theta)``, and the wheel friction ``F_t = mu F_n`` along the cutting
  direction ``x``; the tool's inertia ``m_t x''`` acts along the same normal;
* the person's push at a handle off the tool axis, ``(rho cos phi, rho sin phi, L_h)``: its axial part
  ``-F_h`` (the person pushes against the feed, ``F_h < 0``, so both contacts load the sensor the same
  way, as in the paper) plus a lateral share; being off the axis, it makes torque about ``x`` and ``y``;
* the wheel unbalance ``F_e`` rotating in the wheel plane (``x``, ``z``) at the wheel, ``(0, 0, L)``;
* torques ``r x F`` of each force about the sensor origin.

Then residual bias (one taring per recording, drawn by the caller), white noise, quantisation to
the resolution and saturation at the range are applied per axis.
"""

from __future__ import annotations

import numba
import numpy as np

from phri._signals import noise_state, standard_normal_jit

__all__ = ["digitise", "draw_bias", "sensor_wrench"]


@numba.njit(cache=True)
def _wrench_kernel(f_normal, f_tangential, f_human, lateral, inertia, ecc_x, ecc_z, tool_length, contact_offset,
                   clamp_offset, tilt_sin, tilt_cos, handle_x, handle_y, out):
    for k in range(f_normal.shape[0]):
        normal = f_normal[k] + inertia[k]
        gx = f_tangential[k]
        gy = normal * tilt_sin
        gz = normal * tilt_cos
        push = -f_human[k]                            # the person's load on the sensor (F_h < 0 pushes back)
        hx = push * lateral[k, 0]
        hy = push * lateral[k, 1]
        ex = ecc_x[k]
        ez = -ecc_z[k]
        out[k, 0] = gx + hx + ex
        out[k, 1] = gy + hy
        out[k, 2] = gz + push + ez
        # r x F: contact at (0, y_c, L), handle at (handle_x, handle_y, L_h), unbalance at (0, 0, L).
        out[k, 3] = (contact_offset * gz - tool_length * gy) + (handle_y * push - clamp_offset * hy)
        out[k, 4] = tool_length * gx + (clamp_offset * hx - handle_x * push) + tool_length * ex
        out[k, 5] = -contact_offset * gx + (handle_x * hy - handle_y * hx)


def sensor_wrench(f_normal: np.ndarray, f_tangential: np.ndarray, f_human: np.ndarray, human_lateral: np.ndarray,
                  inertia: np.ndarray, eccentric_x: np.ndarray, eccentric_z: np.ndarray, *, tool_length_m: float,
                  contact_offset_m: float, clamp_offset_m: float, wheel_tilt_deg: float = 0.0,
                  handle_radius_m: float = 0.0, handle_azimuth_deg: float = 0.0) -> np.ndarray:
    """The true wrench (n, 6) in N and N*m, before sensor errors. ``f_human`` is F_h along the feed (negative = pushing back).

    With ``wheel_tilt_deg = handle_radius_m = 0`` this is the frame before the tilt and the handle were added.

    >>> import numpy as np
    >>> one, zero = np.ones(1), np.zeros(1)
    >>> w = sensor_wrench(10 * one, 4 * one, -5 * one, np.zeros((1, 2)), zero, zero, zero, tool_length_m=0.1,
    ...                   contact_offset_m=0.0, clamp_offset_m=0.05, handle_radius_m=0.04)
    >>> w.round(3).tolist()   # fz = 10 + 5; the push 4 cm off the axis (at +x) turns about y
    [[4.0, 0.0, 15.0, 0.0, 0.2, 0.0]]
    """
    out = np.empty((f_normal.shape[0], 6))
    tilt = np.deg2rad(wheel_tilt_deg)
    azimuth = np.deg2rad(handle_azimuth_deg)
    _wrench_kernel(f_normal, f_tangential, f_human, np.ascontiguousarray(human_lateral), inertia, eccentric_x,
                   eccentric_z, tool_length_m, contact_offset_m, clamp_offset_m, np.sin(tilt), np.cos(tilt),
                   handle_radius_m * np.cos(azimuth), handle_radius_m * np.sin(azimuth), out)
    return out


def draw_bias(rng: np.random.Generator, *, force_bias_n: float, torque_bias_nm: float) -> np.ndarray:
    """The residual bias after one taring, shape (6,): uniform in +-``force_bias_n`` (forces), +-``torque_bias_nm``."""
    return np.concatenate([rng.uniform(-force_bias_n, force_bias_n, 3), rng.uniform(-torque_bias_nm, torque_bias_nm, 3)])


@numba.njit(cache=True)
def _digitise_kernel(wrench, state, sd, bias, step, limit, out):
    inv_step = np.zeros(6)
    for c in range(6):
        if step[c] > 0.0:
            inv_step[c] = 1.0 / step[c]
    for k in range(wrench.shape[0]):
        for c in range(6):
            v = wrench[k, c] + sd[c] * standard_normal_jit(state) + bias[c]
            if step[c] > 0.0:
                v = np.round(v * inv_step[c]) * step[c]
            out[k, c] = min(max(v, -limit[c]), limit[c])


def digitise(wrench: np.ndarray, rng: np.random.Generator, *, bias: np.ndarray, force_noise_n: float, torque_noise_nm: float,
             force_resolution_n: float, torque_resolution_nm: float, force_range_n: float, torque_range_nm: float) -> np.ndarray:
    """Add ``bias`` (6,) and white noise, quantise and saturate a wrench (n, 6); returns a new C-ordered (n, 6) array.

    The noise is drawn inside the compiled loop (:func:`phri._signals.standard_normal_jit`, seeded from ``rng``).
    """
    sd = np.array([force_noise_n] * 3 + [torque_noise_nm] * 3)
    step = np.array([force_resolution_n] * 3 + [torque_resolution_nm] * 3)
    limit = np.array([force_range_n, force_range_n, 2.0 * force_range_n] + [torque_range_nm] * 3)
    out = np.empty((wrench.shape[0], 6))
    _digitise_kernel(np.ascontiguousarray(wrench), noise_state(rng), sd, np.asarray(bias, dtype=np.float64), step, limit, out)
    return out
