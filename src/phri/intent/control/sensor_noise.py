"""The force sensor's coloured noise, estimated from a recording at rest, for the filter's noise state.

Beside its white noise a real force sensor shows a correlated component (cable, vibration and electronics
pick-up; ``docs/intent-population.md``). The intention filter reads any force it cannot explain as intention, so
that component moves the robot and the hand feels it. :func:`coloured_noise_at_rest` estimates a first-order
(Gauss-Markov, AR(1)) model of it from the force measured with nobody holding the handle and the robot still
(the commissioning run's first part, :func:`~phri.intent.plant.sensor.unheld_excitation`): the autocovariance at
lags 1..``max_lag`` (lag 0 holds the white noise too) is fitted by ``c(k) = sigma^2 phi^k`` in the log. It reads
the measured force only, never the simulator's parameters. The filter then carries the noise as a fourth state
(:func:`~phri.intent.control.kalman.kalman_step_coloured`).

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> keep, n = np.exp(-1e-3 / 0.02), 20000            # 0.15 N RMS, correlation time 20 ms, on 0.1 N white noise
>>> b = np.zeros(n)
>>> for k in range(1, n):
...     b[k] = keep * b[k - 1] + rng.normal(0.0, 0.15 * np.sqrt(1 - keep**2))
>>> rms, tau = coloured_noise_at_rest(b + rng.normal(0.0, 0.1, n), 1e-3)
>>> bool(0.12 < rms < 0.18), bool(0.014 < tau < 0.028)
(True, True)
"""

from __future__ import annotations

import numpy as np

from phri.errors import PhriInputError

__all__ = ["coloured_noise_at_rest"]


def coloured_noise_at_rest(f_n: np.ndarray, dt_s: float, *, max_lag: int = 10) -> tuple[float, float]:
    """``(coloured RMS (N), correlation time (s))`` of the force ``f_n`` (n,) at rest; ``(0, 0)`` where it has none."""
    f = np.asarray(f_n, dtype=float)
    if f.ndim != 1 or f.size < 10 * max_lag or not np.all(np.isfinite(f)):
        raise PhriInputError("f_n", f"shape {f.shape}", f"a finite 1-D force at rest of at least {10 * max_lag} samples")
    t = np.arange(f.size)
    f = f - np.polyval(np.polyfit(t, f, 1), t)     # the offset and its drift are not the noise
    c = np.array([np.mean(f[k:] * f[: f.size - k]) for k in range(1, max_lag + 1)])
    ok = c > 0.0
    if ok.sum() < 2 or c[0] <= 0.0:
        return 0.0, 0.0
    k = np.arange(1, max_lag + 1)[ok]
    slope, intercept = np.polyfit(k, np.log(c[ok]), 1)
    if slope >= 0.0:                      # no decay over the lags: no first-order component to model
        return 0.0, 0.0
    return float(np.sqrt(np.exp(intercept))), float(-dt_s / slope)
