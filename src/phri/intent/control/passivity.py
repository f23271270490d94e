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

The blend alone ran a debt (``E`` < 0; issue 19, seventh pass): starting from the robot's velocity, the passive
admittance inherits the momentum of a robot driven against the hand, and the blend hands out energy the tank no
longer holds (an estimator driving against a 5 N hand: -0.19 J at 1 m/s with a perfect inner loop, -0.74 J at 2 m/s
behind a 10 ms one, each time an active stretch ends), paid back only over the next 1.5 s by the admittance's
damping. So a passivity controller follows (Hannaford & Ryu 2002, in the admittance's causality: force in, velocity
out; ``PassivityConfig.controller``, off in the first to sixth passes' layer): the next tick's energy ``E + f v_d
dt``, the robot at its command, must not fall below zero. A command against the force is cut to what the tank still
holds (at an empty tank the robot stops moving against the hand), and a deficit already observed (the robot lagged
its command) is dissipated along the force through a conductance ``beta = -E / (f^2 dt)``, the exact H&R amount,
but no larger than ``1 / controller_damping_ns_per_m``: the controller's conductance is a massless admittance, and
behind a loop delay ``T`` one against a contact of stiffness ``k`` is stable only for a damping above ``2 k T /
pi`` (200 N*s/m: the stiffest grip of the realistic population, 15 kN/m, behind 20 ms: the 10 ms actuator lag, 5 ms
delay and 5 ms inner loop of the safety scenario "loop beyond the filter"; a bound of 50 N*s/m, the passive
admittance's damping, made that loop diverge). With a perfect inner loop the observed energy never falls below
zero; with one that lags by ``tau`` the debt stays within what the robot does against the force in one ``tau``
(``tests/test_intent_person.py``).

When the guard latches its fallback (:data:`~phri.intent.control.guard.LATCHED`), the loop the layer watched is
replaced for good by a fixed admittance: :func:`passivity_restart` then restarts the observer (the tank back to
``initial_j`` where it was lower). Passivity from that moment on is what bounds the energy of the rest of the run;
a deficit the filter ran up before it is history, and paying it back through the layer's heavy admittance would
load the hand for seconds (measured: 10 N for 2 s on ``TwoSegmentArm``, ``docs/intent.md``).

What is guaranteed and what is not: the layer bounds the *observed* energy, computed from the sensor's force and
the encoder's velocity, up to the inner loop's tracking error, which it dissipates afterwards at the conductance
above (a loop that cannot follow its reference at all, a 10 ms actuator lag, still runs a debt of joules: the
controller acts on the reference, not on the actuator); the handle mass between sensor and hand sits outside it.
The evaluation reports the lowest tank level reached and how often and how long the layer acted.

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
    """``(enabled, initial, max, low, mass, damping, controller conductance, controller on)`` as the compiled loops
    take them."""
    c = config
    return np.array([float(c.enabled), c.initial_j, c.max_j, c.low_j, c.mass_kg, c.damping_ns_per_m,
                     1.0 / c.controller_damping_ns_per_m, float(c.controller)])


#: the largest loop gain the passivity controller's dissipation may close through the handle's inertia at the tick
#: rate (:func:`with_handle`)
HANDLE_LOOP_GAIN = 0.5


def with_handle(pa: np.ndarray, handle_mass_kg: float, dt_s: float) -> np.ndarray:
    """``pa`` with the controller's conductance capped for a handle of ``handle_mass_kg`` beyond the force sensor.

    The dissipation adds ``dv = G f`` to the velocity command; the sensor reads the handle's inertia reaction
    ``-m_h x''`` of the robot's own acceleration, about ``dv / dt`` from one tick to the next (what a low-passed
    compensation gives back passes nothing at that rate), so the dissipation closes a loop of gain ``G m_h / dt`` at
    the tick rate, which alternates and grows above 1 (measured: 2.2 at 0.445 kg with ``G`` = 1/200, a safe mode's
    loop to 1e141 m in 0.15 s). ``G`` is capped at :data:`HANDLE_LOOP_GAIN` ``dt / m_h``; no handle: ``pa`` as it is."""
    if handle_mass_kg <= 0.0:
        return pa
    out = pa.copy()
    out[6] = min(out[6], HANDLE_LOOP_GAIN * dt_s / handle_mass_kg)
    return out


def passivity_state(pa: np.ndarray) -> np.ndarray:
    """A full tank at ``initial_j``, nothing active."""
    return np.array([pa[1], 0.0, 0.0, 0.0])


@numba.njit(cache=True, inline="always")
def passivity_step(t, f, v, x, x_d, v_d, a_d, dt, pa):
    """One tick: observe ``f v dt`` into the tank ``t``; return the reference ``(x_d, v_d, a_d)``, blended when low
    and, where the tank cannot pay for it, clipped and its deficit dissipated (the passivity controller)."""
    t[0] = min(t[0] + f * v * dt, pa[2])
    alpha = min(max(t[0] / pa[3], 0.0), 1.0)
    acted = alpha < 1.0
    if acted:
        vp, ap, _ = admittance_step(t[1], 0.0, f, dt, pa[4], pa[5], 0.0, 0.0, 1.0, 0.0)
        t[1] = vp
        x_d, v_d, a_d = alpha * x_d + (1.0 - alpha) * (x + dt * vp), alpha * v_d + (1.0 - alpha) * vp, alpha * a_d + (1.0 - alpha) * ap
    else:
        t[1] = v
    # the controller (Hannaford & Ryu 2002, admittance causality: force in, velocity out): the next tick's energy,
    # the robot at the commanded velocity, must not take the tank below zero. A command against the force is cut to
    # what the tank still holds; a deficit already observed (the robot lagged its command) is dissipated through a
    # conductance along the force, no larger than the passive admittance's 1 / damping
    p = f * v_d * dt
    if pa[7] > 0.0 and t[0] + p < 0.0:
        dv = 0.0
        if p < 0.0:
            dv = -v_d * (1.0 - max(t[0], 0.0) / -p)
        if t[0] < 0.0 and f != 0.0:
            dv += min(-t[0] / (f * f * dt), pa[6]) * f
        x_d, v_d = x_d + dt * dv, v_d + dv
        acted = True
    if acted:
        t[2] += 1.0
        t[3] += 1.0
    else:
        t[3] = 0.0
    return x_d, v_d, a_d


@numba.njit(cache=True, inline="always")
def passivity_restart(t, pa):
    """Restart the observer of tank ``t``: its energy back to ``initial_j`` where lower (the watched loop replaced)."""
    t[0] = max(t[0], pa[1])
