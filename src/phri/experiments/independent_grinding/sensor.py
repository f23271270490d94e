"""The 6-axis sensor: a causal FIR anti-alias filter on the 14 kHz physics, every second sample (7 kHz),
a residual bias after taring, a slow thermal drift, white noise and the converter's quantisation.

The filter is a windowed sinc (Hamming, 33 taps, cutoff 1.2-2 kHz), the kind of fixed digital low-pass a
strain-gauge sensor's electronics applies before it streams; causal, so it delays the signal by 16 samples of
the 14 kHz grid (1.1 ms). Noise 0.03-0.10 N (torques 3 % of it per metre), quantisation 1/80 N and
1/2000 N m: the order of an industrial 6-axis sensor's resolution.
"""

from __future__ import annotations

import numpy as np

from phri.experiments.independent_grinding.params import PassParams
from phri.experiments.independent_grinding.process import INTERNAL_RATE_HZ

__all__ = ["DECIMATION", "SENSOR_RATE_HZ", "read_sensor"]

DECIMATION = 2
SENSOR_RATE_HZ = INTERNAL_RATE_HZ / DECIMATION
_TAPS = 33


def _lowpass_taps(cutoff_hz: float) -> np.ndarray:
    k = np.arange(_TAPS) - (_TAPS - 1) / 2
    taps = np.sinc(2 * cutoff_hz / INTERNAL_RATE_HZ * k) * np.hamming(_TAPS)
    return taps / taps.sum()


def read_sensor(p: PassParams, wrench: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The sensor's 7 kHz reading ``(n // 2, 6)`` of the wrench through it ``(n, 6)`` at 14 kHz.

    >>> from phri.experiments.independent_grinding.params import draw_pass
    >>> p = draw_pass(np.random.default_rng(0))
    >>> out = read_sensor(p, np.zeros((1400, 6)), np.random.default_rng(1))
    >>> out.shape, bool(np.abs(out[:, :3]).max() < 1.0)
    ((700, 6), True)
    """
    taps = _lowpass_taps(p.filter_cutoff_hz)
    padded = np.concatenate([np.repeat(wrench[:1], _TAPS - 1, axis=0), wrench], axis=0)
    filtered = np.stack([np.convolve(padded[:, j], taps, mode="valid") for j in range(6)], axis=1)
    out = filtered[::DECIMATION]
    t = np.arange(out.shape[0]) / SENSOR_RATE_HZ
    noise = np.array([p.noise_n] * 3 + [0.03 * p.noise_n] * 3)
    out = out + rng.normal(0, 1, out.shape) * noise
    out[:, :3] += np.asarray(p.bias_n) + p.drift_n_per_s * t[:, None]
    out[:, 3:] += np.asarray(p.bias_nm)
    out[:, :3] = np.round(out[:, :3] * 80) / 80
    out[:, 3:] = np.round(out[:, 3:] * 2000) / 2000
    return out
