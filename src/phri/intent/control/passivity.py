"""A passivity layer on the outer loop's reference: a time-domain passivity observer with an energy tank.

The robot, seen from the hand, is a one-port: the hand pushes with ``f`` and the handle moves at ``v``. It is
passive when the energy the person has put in, ``E(t) = E_0 + sum f v dt``, never falls below zero: the robot
then never gives back more energy than it received, and no passive person can make the loop diverge
(Hannaford & Ryu 2002, the observer; Ferraguti et al. 2015, the tank and its upper bound ``E_max``, which keeps
a long stretch of dissipation from licensing a long burst of injection later).

:func:`passivity_step` observes ``E`` from the measured force and the robot's (measured) velocity. While the
tank holds more than ``low_j`` the estimator's reference passes unchanged. Below, the reference blends towards a
damped admittance (``mass_kg``, ``damping_ns_per_m``), itself passive, in proportion ``E / low_j``; that
admittance runs from the robot's velocity, so the switch is bumpless, and its damping refills the tank.

When the guard latches its fallback (:data:`~phri.intent.control.guard.LATCHED`), the loop the layer watched is
replaced for good by a fixed admittance: :func:`passivity_restart` then restarts the observer (the tank back to
``initial_j`` where it was lower). Passivity from that moment on is what bounds the energy of the rest of the run;
a deficit the filter ran up before it is history, and paying it back through the layer's heavy admittance would
load the hand for seconds (measured: 10 N for 2 s on ``TwoSegmentArm``, ``docs/intent.md``).

What is guaranteed and what is not: the layer bounds the *observed* energy, computed from the sensor's force and
the encoder's velocity; the inner loop's tracking error and the handle mass between sensor and hand sit outside
it. The evaluation reports the lowest tank level reached and how often and how long the layer acted.

Tank memory ``t`` (4,): energy (J), the passive admittance's velocity, ticks active, the current run of active ticks.

Examples
--------
>>> import numpy as np
>>> pa = passivity_args(PassivityConfig(enabled=True))
>>> t = passivity_state(pa)
>>> v, lowest = 0.1, 1.0
>>> for _ in range(5000):     # the estimator drives at 0.1 m/s against a hand pulling with 10 N (1 W out)
...     x_d, v, a_d = passivity_step(t, -10.0, v, 0.0, 0.0, 0.1, 0.0, 1e-3, pa)   # a perfect inner loop
...     lowest = min(lowest, t[0])
>>> bool(lowest > 0.0), int(t[2]) > 0, round(v, 6)   # the tank held; the layer acted; the robot stopped pushing
(True, True, 0.0)
"""

from __future__ import annotations

import numba
import numpy as np

from phri.intent.config import PassivityConfig
from phri.intent.control.admittance import admittance_step

__all__ = ["PassivityConfig", "passivity_args", "passivity_restart", "passivity_state", "passivity_step"]


def passivity_args(config: PassivityConfig) -> np.ndarray:
    """``(enabled, initial, max, low, mass, damping)`` as the compiled loops take them."""
    c = config
    return np.array([float(c.enabled), c.initial_j, c.max_j, c.low_j, c.mass_kg, c.damping_ns_per_m])


def passivity_state(pa: np.ndarray) -> np.ndarray:
    """A full tank at ``initial_j``, nothing active."""
    return np.array([pa[1], 0.0, 0.0, 0.0])


@numba.njit(cache=True, inline="always")
def passivity_step(t, f, v, x, x_d, v_d, a_d, dt, pa):
    """One tick: observe ``f v dt`` into the tank ``t``; return the reference ``(x_d, v_d, a_d)``, blended when low."""
    t[0] = min(t[0] + f * v * dt, pa[2])
    alpha = min(max(t[0] / pa[3], 0.0), 1.0)
    if alpha >= 1.0:
        t[1], t[3] = v, 0.0
        return x_d, v_d, a_d
    vp, ap, _ = admittance_step(t[1], 0.0, f, dt, pa[4], pa[5], 0.0, 0.0, 1.0, 0.0)
    t[1] = vp
    t[2] += 1.0
    t[3] += 1.0
    return alpha * x_d + (1.0 - alpha) * (x + dt * vp), alpha * v_d + (1.0 - alpha) * vp, alpha * a_d + (1.0 - alpha) * ap


@numba.njit(cache=True, inline="always")
def passivity_restart(t, pa):
    """Restart the observer of tank ``t``: its energy back to ``initial_j`` where lower (the watched loop replaced)."""
    t[0] = max(t[0], pa[1])
