"""How soon a force-only detector could tell a released handle from a held one: a likelihood-ratio bound.

After the hand lets go the force sensor reads the handle's inertia and its own noise; while a hand holds it
reads the contact force too. With the handle's inertia taken off exactly (the true handle mass times the slide's
true acceleration) and the sensor's bias drift known (an oracle: the drift of :mod:`phri.intent.plant.sensor`,
recovered from the same draws with ``drift_scale = 0``), the compensated force ``y`` is under "released" the
sensor's noise alone and under "held" the contact force plus that noise. Each hypothesis is a Gaussian
autoregressive model of order :data:`AR_ORDER` (:func:`fit_ar`): "released" fitted to the episode's own sensor noise,
"held" to the same episode's held force (in-sample: generous to the detector). A CUSUM of the per-tick
log-likelihood ratio of the two models' innovations (:func:`llr_per_tick`, :func:`cusum_alarms`) decides "released"
above a level set so that it raises at most one false release per minute on the held data
(:func:`false_release_level`); its delay after each release is what a force-only detector of this model class,
given the bias, would need. A Gaussian AR model is not the optimal test for every process, so the delay is a
measured figure of a strong detector, not a proof that none is faster.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> quiet, loud = fit_ar(rng.normal(0, 0.1, 5000)), fit_ar(rng.normal(0, 0.3, 5000))
>>> y = np.concatenate([rng.normal(0, 0.3, 2000), rng.normal(0, 0.1, 500)])    # held, then released at 2000
>>> alarms = cusum_alarms(llr_per_tick(y, quiet, loud), 10.0)
>>> bool(alarms.size >= 1 and 2000 <= alarms[0] < 2050)
True
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

__all__ = ["AR_ORDER", "ArModel", "compensated_force", "cusum_alarms", "false_release_level", "fit_ar", "llr_per_tick"]

#: the order of the autoregressive models (20 ms at 1 kHz: the coloured noise's 5-50 ms and the tremor's 8-12 Hz)
AR_ORDER = 20

#: a Gaussian AR(p) model: mean (N), coefficients (p,) on the past samples (newest first), innovation variance (N^2)
ArModel = namedtuple("ArModel", ["mean", "coef", "var"])


def fit_ar(y: np.ndarray, order: int = AR_ORDER) -> ArModel:
    """Least-squares AR(``order``) fit of ``y`` (n,) about its mean."""
    y = np.asarray(y, dtype=float)
    mu = float(np.mean(y))
    z = y - mu
    lags = np.column_stack([z[order - i - 1:z.size - i - 1] for i in range(order)])     # (n - p, p), newest first
    coef, *_ = np.linalg.lstsq(lags, z[order:], rcond=None)
    resid = z[order:] - lags @ coef
    return ArModel(mu, coef, float(max(np.mean(resid**2), 1e-12)))


def _innovations(y: np.ndarray, model: ArModel) -> np.ndarray:
    p = model.coef.size
    z = y - model.mean
    out = np.zeros(y.size)
    lags = np.column_stack([z[p - i - 1:z.size - i - 1] for i in range(p)])
    out[p:] = z[p:] - lags @ model.coef
    return out


def llr_per_tick(y: np.ndarray, released: ArModel, held: ArModel) -> np.ndarray:
    """Per tick (n,), the log-likelihood ratio of "released" against "held" of sample ``k`` given the ones before
    it (0 for the first ``p``)."""
    a, b = _innovations(y, released), _innovations(y, held)
    out = -0.5 * np.log(released.var / held.var) - 0.5 * (a**2 / released.var - b**2 / held.var)
    out[:max(released.coef.size, held.coef.size)] = 0.0
    return out


def cusum_alarms(llr: np.ndarray, level: float) -> np.ndarray:
    """Ticks where the CUSUM ``S_k = max(0, S_{k-1} + llr_k)`` passes ``level``; it restarts at 0 after each."""
    s, alarms = 0.0, []
    for k, x in enumerate(llr):
        s = max(0.0, s + x)
        if s > level:
            alarms.append(k)
            s = 0.0
    return np.asarray(alarms, dtype=int)


def false_release_level(held_llrs: list[np.ndarray], rate_hz: float, per_minute: float = 1.0,
                        levels=np.geomspace(1.0, 1e4, 81)) -> float:
    """The lowest of ``levels`` at which the CUSUM raises at most ``per_minute`` alarms per minute over the held
    records ``held_llrs`` (each (n_i,), per-tick LLRs of a hand holding)."""
    minutes = sum(x.size for x in held_llrs) / rate_hz / 60.0
    for level in levels:
        if sum(cusum_alarms(x, level).size for x in held_llrs) <= per_minute * minutes:
            return float(level)
    return float(levels[-1])


def compensated_force(f_measured_n: np.ndarray, v_m_per_s: np.ndarray, handle_mass_kg: float, dt_s: float) -> np.ndarray:
    """The measured force (n,) with the handle's inertia taken off exactly: the sensor at tick ``k`` reads the
    previous tick's ``f_c - m_handle x''`` plus its noise, so ``f_meas[k] + m_handle a[k-1]`` is the previous tick's
    contact force plus the noise (``a[j] = (v[j] - v[j-1]) / dt``, the slide's own step)."""
    a = np.zeros_like(v_m_per_s)
    a[1:] = np.diff(v_m_per_s) / dt_s
    out = np.asarray(f_measured_n, dtype=float).copy()
    out[1:] += handle_mass_kg * a[:-1]
    return out
