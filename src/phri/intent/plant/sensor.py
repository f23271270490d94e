"""What the robot measures: the handle's force sensor (white and coloured noise, bias drift) and the encoder.

The force sensor sits between the carriage and the handle, so it reads the force the hand puts on the handle
minus the handle's own inertia (``f_meas = f_c - m_handle x''``), plus :func:`force_noise`: white noise, a
first-order coloured component and a bias that drifts from 0 over the episode (a smooth ramp plus a slow random
walk). The encoder quantises the position to ``quantum_m``; the controller's velocity and acceleration are then
backward differences of the quantised position (:data:`SensorTrace.quantum_m` = 0: the true position, and the
velocity exact, as in the nominal loop).

Ranges of the realistic population and their sources: ``docs/intent-population.md``.

Examples
--------
>>> import numpy as np
>>> trace = draw_sensor(SensorDraw(), 20000, 1e-3, np.random.default_rng(0))
>>> trace.noise_n.shape, bool(0.0 < trace.quantum_m <= 1e-6), bool(0.2 <= trace.handle_mass_kg <= 0.6)
((20000,), True, True)
>>> bool(abs(np.mean(trace.noise_n[-1000:])) < 1.5)       # the bias has drifted by at most about 1 N
True
"""

from __future__ import annotations

import dataclasses
from collections import namedtuple
from dataclasses import field

import numpy as np

from phri.config import bounds

__all__ = ["SensorDraw", "SensorTrace", "force_noise", "draw_sensor", "ideal_sensor", "unheld_excitation"]

#: what the compiled loop needs of the sensor for one episode: the additive force error (n,), the encoder's
#: quantum (m; 0 = exact position and velocity) and the handle's mass beyond the sensor (kg)
SensorTrace = namedtuple("SensorTrace", ["noise_n", "quantum_m", "handle_mass_kg"])


@dataclasses.dataclass(frozen=True)
class SensorDraw:
    """Ranges of the realistic sensor, handle and encoder (each drawn uniformly per episode; SI units)."""

    white_noise_n: tuple[float, float] = field(default=(0.05, 0.15), metadata=bounds(0.0, 100.0, "white noise RMS per 1 kHz sample"))
    coloured_noise_n: tuple[float, float] = field(default=(0.05, 0.2), metadata=bounds(0.0, 100.0, "first-order coloured noise RMS"))
    coloured_time_s: tuple[float, float] = field(default=(0.005, 0.05), metadata=bounds(1e-4, 10.0, "its correlation time"))
    bias_drift_n: tuple[float, float] = field(default=(0.0, 1.0), metadata=bounds(0.0, 100.0, "bias at the episode's end (either sign)"))
    quantum_m: tuple[float, float] = field(default=(1e-7, 1e-6), metadata=bounds(0.0, 1e-2, "encoder resolution"))
    handle_mass_kg: tuple[float, float] = field(default=(0.2, 0.6), metadata=bounds(0.0, 10.0, "handle beyond the force sensor"))
    #: measurement hooks (``phri.intent.experiments.ceilings``, ``follower_bound``): the same draws, the drift scaled, the
    #: coloured part white, the noise or the handle scaled
    drift_scale: float = field(default=1.0, metadata=bounds(0.0, 1.0, "the drawn bias drift times this (0: a constant "
                                                                      "zero bias, every other draw unchanged)"))
    coloured_white: bool = field(default=False, metadata={"doc": "the coloured component replaced by white noise of the "
                                                          "same RMS, from the same random draws"})
    noise_scale: float = field(default=1.0, metadata=bounds(0.0, 1.0, "the drawn white and coloured noise RMS times this "
                                                                      "(0: none, every draw unchanged)"))
    handle_scale: float = field(default=1.0, metadata=bounds(0.0, 1.0, "the drawn handle mass times this (0: no handle "
                                                                       "beyond the sensor, every draw unchanged)"))


def force_noise(n: int, dt_s: float, rng: np.random.Generator, *, white_n: float, coloured_n: float, coloured_time_s: float,
                drift_n: float, coloured_white: bool = False) -> np.ndarray:
    """The sensor's additive error (n,): white + first-order coloured noise + a bias drifting from 0 to about ``drift_n``.

    ``coloured_white``: the coloured component's driving draws, scaled to its RMS, in its place (white, the same
    RMS and the same random stream)."""
    white = rng.normal(0.0, white_n, n)
    keep = np.exp(-dt_s / coloured_time_s)
    drive = rng.normal(0.0, coloured_n * np.sqrt(1.0 - keep**2), n)
    coloured = np.empty(n)
    acc = rng.normal(0.0, coloured_n)
    for k in range(n):                       # AR(1): stationary with RMS coloured_n
        acc = keep * acc + drive[k]
        coloured[k] = acc
    if coloured_white:
        coloured = drive / np.sqrt(1.0 - keep**2)
    t = np.arange(n) / max(n - 1, 1)
    walk = np.cumsum(rng.normal(0.0, 1.0, n))
    walk = (walk - walk[0]) / (np.max(np.abs(walk - walk[0])) + 1e-12)
    bias = drift_n * (0.7 * t * t * (3.0 - 2.0 * t) + 0.3 * walk * t) * rng.choice((-1.0, 1.0))
    return white + coloured + bias


def draw_sensor(draw: SensorDraw, n: int, dt_s: float, rng: np.random.Generator) -> SensorTrace:
    """One episode's sensor, encoder and handle (draw order: white, coloured, time, drift, quantum, handle, noise)."""
    u = lambda r: float(rng.uniform(*r)) if r[1] > r[0] else float(r[0])    # noqa: E731
    white, coloured, tc, drift, quantum, handle = (u(draw.white_noise_n), u(draw.coloured_noise_n), u(draw.coloured_time_s),
                                                  u(draw.bias_drift_n), u(draw.quantum_m), u(draw.handle_mass_kg))
    noise = force_noise(n, dt_s, rng, white_n=white * draw.noise_scale, coloured_n=coloured * draw.noise_scale,
                        coloured_time_s=tc, drift_n=drift * draw.drift_scale, coloured_white=draw.coloured_white)
    return SensorTrace(noise, quantum, handle * draw.handle_scale)


def ideal_sensor(noise_n: np.ndarray) -> SensorTrace:
    """The nominal loop's sensor: the given white noise, exact encoder, no handle mass beyond the sensor."""
    return SensorTrace(np.ascontiguousarray(noise_n, dtype=float), 0.0, 0.0)


def unheld_excitation(sensor: SensorTrace, dt_s: float, *, rest_s: float = 2.0, amplitude_m: float = 0.05,
                      frequency_hz: float = 2.0, duration_s: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """What the robot measures in a commissioning run with nobody holding the handle: ``rest_s`` at rest, then
    ``duration_s`` of ``amplitude_m (1 - cos(2 pi frequency_hz t))``; ``(f_meas (n,), encoder position (n,))``.
    The run of :func:`phri.intent.control.handle.identify_handle_mass` and
    :func:`phri.intent.control.sensor_noise.coloured_noise_at_rest`.

    The force is the handle's inertia plus a stretch of this sensor's own error (its first ``rest_s + duration_s``:
    the same white and coloured noise and drift the episode sees); the position is quantised to the encoder's quantum.
    """
    n_rest, n = int(round(rest_s / dt_s)), int(round((rest_s + duration_s) / dt_s))
    t = np.maximum(np.arange(n) - n_rest, 0) * dt_s
    w = 2.0 * np.pi * frequency_hz
    x = amplitude_m * (1.0 - np.cos(w * t))           # from rest with no step in the velocity
    a = amplitude_m * w * w * np.cos(w * t) * (np.arange(n) >= n_rest)
    error = np.resize(sensor.noise_n, n)
    q = sensor.quantum_m
    xq = np.floor(x / q + 0.5) * q if q > 0.0 else x
    return -sensor.handle_mass_kg * a + error, xq
