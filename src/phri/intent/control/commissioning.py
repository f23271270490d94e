"""What the integrator identifies once, with nobody holding the handle, before the person takes it.

One commissioning run (:func:`~phri.intent.plant.sensor.unheld_excitation`: the robot still for ``rest_s``, then
moving the unheld handle) gives the two things the recommended filter needs beyond the limb model: the handle's
mass beyond the force sensor (:func:`~phri.intent.control.handle.identify_handle_mass`, ``identify_handle``) and a
first-order model of the sensor's coloured noise (:func:`~phri.intent.control.sensor_noise.coloured_noise_at_rest`,
``noise_state``). Both read only the measured force and the encoder.

Examples
--------
>>> import numpy as np
>>> from phri.intent.config import KalmanConfig
>>> from phri.intent.plant.sensor import SensorDraw, draw_sensor
>>> sensor = draw_sensor(SensorDraw(), 6000, 1e-3, np.random.default_rng(0))
>>> c = commission(KalmanConfig(identify_handle=True, noise_state=True), sensor, 1e-3)
>>> bool(abs(c.handle_mass_kg - sensor.handle_mass_kg) < 0.02), c.coloured_rms_n > 0.0
(True, True)
"""

from __future__ import annotations

import dataclasses

from phri.intent.config import KalmanConfig
from phri.intent.control.handle import identify_handle_mass
from phri.intent.control.sensor_noise import coloured_noise_at_rest
from phri.intent.plant.sensor import SensorTrace, unheld_excitation

__all__ = ["Commissioning", "commission"]

#: the commissioning run's rest (s): the noise is estimated there
REST_S = 2.0


@dataclasses.dataclass(frozen=True)
class Commissioning:
    """What one commissioning run found (0 for what the config does not ask for)."""

    handle_mass_kg: float = 0.0
    coloured_rms_n: float = 0.0
    coloured_time_s: float = 0.0


def commission(config: KalmanConfig, sensor: SensorTrace, dt_s: float) -> Commissioning:
    """The handle's mass (``config.identify_handle``; else ``config.handle_mass_kg``) and the coloured noise
    (``config.noise_state``) from one unheld run of ``sensor``."""
    if not (config.identify_handle or config.noise_state):
        return Commissioning(handle_mass_kg=config.handle_mass_kg)
    f, x = unheld_excitation(sensor, dt_s, rest_s=REST_S)
    mass = identify_handle_mass(f, x, dt_s) if config.identify_handle else config.handle_mass_kg
    rms, tau = coloured_noise_at_rest(f[: int(round(REST_S / dt_s))], dt_s) if config.noise_state else (0.0, 0.0)
    return Commissioning(mass, rms, tau)
