"""Fast signal generators shared by the simulators (numba): sums of sinusoids and Gaussian white noise.

``sum_of_sinusoids`` returns ``sum_i a_i cos(2 pi f_i t_k + phi_i)`` for
``t_k = k dt``. Each component is a unit phasor rotated by a fixed increment per
sample (four multiplies instead of a ``cos``), renormalised every 1,024 samples
so rounding never accumulates; agreement with ``np.cos`` is ~1e-12.

``standard_normal_jit`` draws one Gaussian inside a compiled loop (a ziggurat on splitmix64, below), so
per-sample noise needs no array filled beforehand; ``standard_normal`` is the same draw as an array.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["noise_state", "standard_normal", "standard_normal_jit", "sum_of_sinusoids"]


@numba.njit(cache=True)
def _sum_of_sinusoids(n, dt, freqs_hz, amps, phases_rad):
    m = freqs_hz.shape[0]
    step = 2.0 * np.pi * freqs_hz * dt
    cs, sn = np.cos(step), np.sin(step)
    re, im = np.empty(m), np.empty(m)
    out = np.empty(n)
    # Samples outer, components inner: each sample's sum stays in a register (one pass over ``out``),
    # added in component order as before.
    for k in range(n):
        total = 0.0
        for i in range(m):
            if k % 1024 == 0:
                # Exact restart: no drift of amplitude or phase.
                angle = phases_rad[i] + step[i] * k
                re[i], im[i] = np.cos(angle), np.sin(angle)
            total += amps[i] * re[i]
            re[i], im[i] = re[i] * cs[i] - im[i] * sn[i], re[i] * sn[i] + im[i] * cs[i]
        out[k] = total
    return out


def sum_of_sinusoids(n_samples: int, dt_s: float, freqs_hz, amps, phases_rad) -> np.ndarray:
    """``sum_i amps[i] * cos(2 pi freqs_hz[i] k dt_s + phases_rad[i])`` for k in 0..n-1, shape (n_samples,).

    >>> import numpy as np
    >>> y = sum_of_sinusoids(5000, 1e-3, [3.0, 50.0], [1.0, 0.5], [0.2, 1.0])
    >>> t = np.arange(5000) * 1e-3
    >>> bool(np.allclose(y, np.cos(2 * np.pi * 3 * t + 0.2) + 0.5 * np.cos(2 * np.pi * 50 * t + 1.0), atol=1e-10))
    True
    """
    return _sum_of_sinusoids(int(n_samples), float(dt_s), np.asarray(freqs_hz, dtype=np.float64),
                             np.asarray(amps, dtype=np.float64), np.asarray(phases_rad, dtype=np.float64))


# -- Gaussian white noise inside compiled loops ------------------------------------------------------------------
# A simulator that needs a Gaussian per sample inside a numba loop draws it here instead of filling an array
# with numpy first: splitmix64 (a 64-bit generator that passes BigCrush) feeds Marsaglia & Tsang's ziggurat
# (2000) with 256 layers. The layer index, the sign and the 53-bit abscissa come from disjoint bits of one
# 64-bit draw (Doornik 2005: sharing them biases the classic 32-bit version). About 99 % of draws take the
# fast path: one generator step, one multiply, one compare.

_ZIG_R = 3.6541528853610088       # start of the tail for 256 layers
_ZIG_V = 0.00492867323399         # area of each layer (and of the base strip + tail)


def _ziggurat_tables() -> tuple[np.ndarray, np.ndarray]:
    """Layer edges ``x`` (257,), decreasing from the base strip's width to 0, and ``f = exp(-x^2/2)`` at them."""
    x = np.empty(257)
    f_r = np.exp(-0.5 * _ZIG_R**2)
    x[0] = _ZIG_V / f_r
    x[1] = _ZIG_R
    for i in range(1, 256):
        y = np.exp(-0.5 * x[i] ** 2) + _ZIG_V / x[i]
        x[i + 1] = np.sqrt(-2.0 * np.log(y)) if y < 1.0 else 0.0
    x[256] = 0.0
    return x, np.exp(-0.5 * x**2)


_ZIG_X, _ZIG_F = _ziggurat_tables()
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31 = np.uint64(30), np.uint64(27), np.uint64(31)
_S8, _S11 = np.uint64(8), np.uint64(11)
_LOW8, _ONE = np.uint64(0xFF), np.uint64(1)
_TO_UNIT = 2.0**-53


@numba.njit(cache=True, inline="always")
def _splitmix64(state):
    """Advance ``state`` (a uint64 array of one) and return the next 64-bit output."""
    state[0] += _GOLDEN
    z = state[0]
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@numba.njit(cache=True, inline="always")
def _unit(state):
    """A uniform in (0, 1): 53 random bits, never 0 (it feeds a logarithm)."""
    return ((_splitmix64(state) >> _S11) + _ONE) * _TO_UNIT


@numba.njit(cache=True)
def standard_normal_jit(state):
    """One N(0, 1) draw from the generator ``state`` (a uint64 array of one, see :func:`noise_state`)."""
    while True:
        u = _splitmix64(state)
        i = int(u & _LOW8)
        x = ((u >> _S11) * _TO_UNIT) * _ZIG_X[i]
        negative = ((u >> _S8) & _ONE) == _ONE
        if x < _ZIG_X[i + 1]:
            return -x if negative else x
        if i == 0:
            # the tail beyond r (Marsaglia 1964)
            while True:
                a = -np.log(_unit(state)) / _ZIG_R
                b = -np.log(_unit(state))
                if b + b > a * a:
                    return -(_ZIG_R + a) if negative else _ZIG_R + a
        # the wedge between layer i's rectangle and the curve
        if _ZIG_F[i] + _unit(state) * (_ZIG_F[i + 1] - _ZIG_F[i]) < np.exp(-0.5 * x * x):
            return -x if negative else x


def noise_state(rng: np.random.Generator) -> np.ndarray:
    """A generator state for :func:`standard_normal_jit`, seeded by one 64-bit draw from ``rng``."""
    return np.array([rng.integers(0, 2**64, dtype=np.uint64, endpoint=False)], dtype=np.uint64)


@numba.njit(cache=True)
def _fill_normal(state, out):
    for k in range(out.shape[0]):
        out[k] = standard_normal_jit(state)


def standard_normal(n_samples: int, rng: np.random.Generator) -> np.ndarray:
    """``n_samples`` N(0, 1) draws from the compiled generator, seeded from ``rng``, shape (n_samples,).

    >>> import numpy as np
    >>> z = standard_normal(200_000, np.random.default_rng(0))
    >>> bool(abs(z.mean()) < 0.01 and abs(z.std() - 1) < 0.01)
    True
    """
    out = np.empty(int(n_samples))
    _fill_normal(noise_state(rng), out)
    return out
