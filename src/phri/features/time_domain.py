"""The paper's 13 time-domain features of a force window, numbered 1-13 in its order.

Windows follow phri's shape convention (see :mod:`phri.recording`); here a
single channel, ``(n_windows, n_timesteps)``, gives ``(n_windows, 13)``.
With ``x`` one window of ``N`` samples, ``mu`` its mean and
``m_k = (1/N) sum (x - mu)^k`` its central moments:

==  =========================  ==================================  =========
 #  name                       formula                             unit
==  =========================  ==================================  =========
 1  ``mean``                   ``mu = (1/N) sum x``                channel
 2  ``variance``               ``m_2`` (population, ``ddof=0``)    channel^2
 3  ``average_amplitude``      ``A = (1/N) sum |x|``               channel
 4  ``energy``                 ``E = sum x^2`` (summed, not mean)  channel^2
 5  ``rms``                    ``R = sqrt((1/N) sum x^2)``         channel
 6  ``root_square_amplitude``  ``Q = ((1/N) sum sqrt|x|)^2``       channel
 7  ``std``                    ``sqrt(m_2)`` (population)          channel
 8  ``peak_coefficient``       ``max|x| / R`` (crest factor)       1
 9  ``shape_coefficient``      ``R / A``                           1
10  ``skewness``               ``m_3 / m_2^1.5`` (biased, g1)      1
11  ``impulse_factor``         ``max|x| / A``                      1
12  ``margin_factor``          ``max|x| / Q``                      1
13  ``kurtosis``               ``m_4 / m_2^2`` (biased, Pearson:    1
                               Gaussian = 3, *not* excess)
==  =========================  ==================================  =========

Choices: energy is the summed ``sum x^2`` (tsfresh's ``abs_energy``); it grows
with the window length, which is harmless because every model sees one length.
Variance and SD are population values (``numpy.var``/``std``; tsfresh's too).
Skewness and kurtosis are the biased moment ratios of condition monitoring
(``scipy.stats.skew(bias=True)``, ``scipy.stats.kurtosis(fisher=False,
bias=True)``), defined from two samples on and with no small-sample correction.

Edge windows (defined values, never NaN or inf):

* numerically constant windows (``m_2 <= (1e-10 max|x|)^2``, including every
  window of one sample): variance = SD = 0, skewness = 0, kurtosis = 0 (a value
  outside the attainable range ``[1, inf)``, so a model can tell it apart);
  the amplitude ratios 8, 9, 11, 12 are exactly 1 (``R = A = Q = max|x|``);
* the all-zero window: every feature 0 (the ratios 8, 9, 11, 12 have a zero
  denominator only then, and are set to 0);
* two distinct samples: skewness exactly 0 and kurtosis exactly 1 (what the
  formulas give in exact arithmetic; set so that rounding cannot leave 1e-17).

Computation: one compiled (numba) pass for the sums and maximum, a second for the
central moments about the window mean (two-pass: accurate when the mean is far
larger than the spread, as for a loaded force sensor); everything in float64
whatever the input dtype. :func:`finish_time_domain` turns those statistics into
the 13 features and is shared with the streaming form (:mod:`phri.features.streaming`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from phri._kernel_types import any_layout_kernel
from phri.errors import PhriInputError

__all__ = ["TIME_DOMAIN_FEATURES", "time_domain_features", "finish_time_domain"]

#: Names of the 13 time-domain features; position ``i`` is the paper's feature ``i + 1``.
TIME_DOMAIN_FEATURES: tuple[str, ...] = (
    "mean", "variance", "average_amplitude", "energy", "rms", "root_square_amplitude", "std",
    "peak_coefficient", "shape_coefficient", "skewness", "impulse_factor", "margin_factor", "kurtosis",
)

#: Relative spread below which a window counts as constant (see the module docstring).
CONSTANT_RTOL = 1e-10
#: Variance below which a window also counts as constant: its third and fourth moments would be
#: below the float64 range (m2**2 < 1e-300), so skewness and kurtosis could not be formed. A spread
#: of 1e-75 is far below any sensor's resolution.
TINY_VARIANCE = 1e-150


@njit(cache=True, nogil=True)
def finish_time_domain(n, mean, m2, m3, m4, sum_abs, sum_sqrt_abs, sum_sq, max_abs, out):  # pragma: no cover - compiled
    """Fill ``out[0:13]`` from a window's statistics (``m_k`` are central moments, divided by ``n``)."""
    if m2 <= (CONSTANT_RTOL * max_abs) ** 2 or m2 < TINY_VARIANCE:  # numerically constant (or one sample)
        m2 = 0.0
    avg_abs = sum_abs / n
    rms = np.sqrt(sum_sq / n)
    rsa = (sum_sqrt_abs / n) ** 2
    if m2 == 0.0 and max_abs > 0.0:
        # A constant window: |x| is the same everywhere; use it exactly so the ratios are exactly 1.
        avg_abs = max_abs
        rms = max_abs
        rsa = max_abs
    out[0] = mean
    out[1] = m2
    out[2] = avg_abs
    out[3] = sum_sq
    out[4] = rms
    out[5] = rsa
    out[6] = np.sqrt(m2)
    if max_abs > 0.0:
        out[7] = max_abs / rms
        out[8] = rms / avg_abs
        out[10] = max_abs / avg_abs
        out[11] = max_abs / rsa
    else:
        out[7] = 0.0
        out[8] = 0.0
        out[10] = 0.0
        out[11] = 0.0
    if m2 > 0.0 and n <= 2:  # two distinct samples: exactly symmetric, kurtosis exactly 1
        out[9] = 0.0
        out[12] = 1.0
    elif m2 > 0.0:
        out[9] = m3 / m2 ** 1.5
        out[12] = m4 / (m2 * m2)
    else:
        out[9] = 0.0
        out[12] = 0.0


def _time_domain_kernel_py(X, out):  # pragma: no cover - compiled
    """``X`` float32 or float64 in any layout (one compile per dtype: :mod:`phri._kernel_types`)."""
    n_windows, n = X.shape
    for w in range(n_windows):
        s = 0.0
        s_abs = 0.0
        s_sqrt = 0.0
        s_sq = 0.0
        mx = 0.0
        for i in range(n):
            v = np.float64(X[w, i])
            a = abs(v)
            s += v
            s_abs += a
            s_sqrt += np.sqrt(a)
            s_sq += v * v
            if a > mx:
                mx = a
        mean = s / n
        c2 = 0.0
        c3 = 0.0
        c4 = 0.0
        for i in range(n):
            d = np.float64(X[w, i]) - mean
            d2 = d * d
            c2 += d2
            c3 += d2 * d
            c4 += d2 * d2
        # n as a float, as the streaming kernel passes it: one compile of finish_time_domain (the same values)
        finish_time_domain(np.float64(n), mean, c2 / n, c3 / n, c4 / n, s_abs, s_sqrt, s_sq, mx, out[w])


_time_domain_kernel = any_layout_kernel(_time_domain_kernel_py, 2, (types.float64[:, ::1],), nogil=True)


def time_domain_features(X: np.ndarray) -> np.ndarray:
    """The 13 time-domain features of each window of one channel.

    Parameters
    ----------
    X : array, shape (n_windows, n_timesteps)
        One channel of a window batch, any float dtype, at least one sample per
        window; values are trusted to be finite (validated by the callers at
        phri's boundaries).

    Returns
    -------
    float64 array, shape (n_windows, 13), columns in :data:`TIME_DOMAIN_FEATURES` order.

    Examples
    --------
    >>> import numpy as np
    >>> f = time_domain_features(np.array([[1.0, -1.0, 1.0, -1.0]]))
    >>> named = dict(zip(TIME_DOMAIN_FEATURES, f[0].tolist()))
    >>> named["energy"], named["peak_coefficient"], named["kurtosis"]
    (4.0, 1.0, 1.0)
    >>> time_domain_features(np.zeros((1, 3)))[0].tolist() == [0.0] * 13
    True
    """
    if X.ndim != 2 or X.shape[1] < 1:
        raise PhriInputError("X", f"array of shape {X.shape}", "one channel of windows, (n_windows, n_timesteps >= 1)", where="time_domain_features")
    if X.dtype not in (np.float32, np.float64):
        X = X.astype(np.float64)          # the kernel reads every value as float64 anyway
    out = np.empty((X.shape[0], len(TIME_DOMAIN_FEATURES)), dtype=np.float64)
    _time_domain_kernel(X, out)
    return out
