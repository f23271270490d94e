"""The 1 kHz closed loop of person, handle, slide and controller; data collection at 50 Hz.

Per 1 ms tick (:func:`simulate_kernel`, compiled):

1. the force sensor reads the limb force of the previous tick plus white noise
   (optionally low-passed) - the controller always acts on ``f(t - lambda)``;
2. the outer controller turns force and state into a reference velocity:
   adaptive impedance (Eq. 6-7) or the RBF network's estimate of the intended
   velocity (its output smoothed by a 3 ms first-order filter, which also
   gives the reference acceleration);
3. the inner loop (Eq. 3-4) computes the actuator force;
4. slide and limb advance together (Eq. 1 + Eq. 5).

:func:`run_episode` wraps one intended motion; :func:`collect` runs several and
returns the 50 Hz :class:`~phri.recording.Recording` with channels
``f_n x_m v_m_per_s v_intended_m_per_s x_intended_m v_ref_m_per_s``.
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np

from phri.errors import PhriInputError
from phri.human import human_profile
from phri.intent.admittance import admittance_args, admittance_step
from phri.intent.config import IntentConfig
from phri.intent.motions import IntendedMotion
from phri.intent.rbf_network import RBFNetworkRegressor, rbf_predict_one
from phri.intent.robot import inner_loop_force, plant_args, slide_step
from phri.recording import Recording

__all__ = ["EpisodeResult", "network_trust", "network_reference_step", "simulate_kernel", "run_episode", "collect",
           "logged_recording", "to_recording", "CHANNELS", "ADMITTANCE", "NETWORK"]

ADMITTANCE, NETWORK = 0, 1
CHANNELS = ("f_n", "x_m", "v_m_per_s", "v_intended_m_per_s", "x_intended_m", "v_ref_m_per_s")
# columns of the kernel's output: x, v, f (true), f (measured), v_ref, omega
_X, _V, _F, _FM, _VREF, _OMEGA = range(6)


@numba.njit(cache=True, inline="always")
def network_trust(support, fallback):
    """How far the network is trusted, 0..1: ``support / fallback`` capped at 1; always 1 without a fallback (``fallback`` = 0)."""
    return min(support / fallback, 1.0) if fallback > 0.0 else 1.0


@numba.njit(cache=True, inline="always")
def network_reference_step(v_d, v_adm, omega, command, trust, f_meas, dt, ref_tc, adm):
    """One tick of the network-driven reference on one axis; returns ``(v_d, a_d, v_adm, omega)``.

    The network's ``command`` (m/s) is smoothed by a first-order filter of ``ref_tc`` seconds, which
    gives the reference acceleration ``a_d``. Below full :func:`network_trust` the command first
    blends towards a parallel adaptive impedance controller ``v_adm``; while the network is trusted
    that controller is held at the current reference ``v_d``, so it takes over bumplessly.
    ``adm`` = (M_d, C_d, f_d, eta, b).
    """
    if trust >= 1.0:
        v_adm, omega = v_d, 0.0
    else:
        v_adm, _, omega = admittance_step(v_adm, omega, f_meas, dt, adm[0], adm[1], adm[2], adm[3], adm[4])
        command = trust * command + (1.0 - trust) * v_adm
    a_d = (command - v_d) / ref_tc
    return v_d + dt * a_d, a_d, v_adm, omega


@numba.njit(cache=True)
def simulate_kernel(mode, dt, x_hd, v_hd, a_hd, m_h, c_h, g_h, f_extra, noise, plant, loop, adm, ref_tc, f_alpha,
                    fallback, mean, scale, low, high, centers, inv2s2, weights, intercept):
    """Run the loop over ``len(x_hd)`` ticks; returns (n, 7): x, v, f, f_meas, v_ref, omega, support.

    With the network, ``support`` is its largest Gaussian activation at the input; below ``fallback``
    (> 0) the command blends towards adaptive impedance (:func:`network_reference_step`).

    ``plant`` = (mass, viscous, coulomb, stiction, stribeck, smoothing, stroke);
    ``loop`` = (gain, gamma, adapt, model_error, network acceleration feed-forward 0/1); ``adm`` = (M_d, C_d, f_d, eta, b).
    """
    n = x_hd.shape[0]
    out = np.empty((n, 7))
    nominal = np.array([plant[0], plant[1], plant[2]])
    theta = nominal * (1.0 - loop[3])                 # the controller starts with a wrong model
    x, v = x_hd[0], 0.0
    x_d, v_d, a_d, omega = x, 0.0, 0.0, 0.0
    v_adm, support = 0.0, 1.0
    f_true, f_filt = 0.0, 0.0
    z = np.empty(3)
    y = np.empty(weights.shape[1])
    for k in range(n):
        f_raw = f_true + noise[k]
        f_filt = f_raw if f_alpha >= 1.0 else f_filt + f_alpha * (f_raw - f_filt)
        if mode == 0:
            v_d, a_d, omega = admittance_step(v_d, omega, f_filt, dt, adm[0], adm[1], adm[2], adm[3], adm[4])
        else:
            z[0], z[1], z[2] = f_filt, v, x
            support = rbf_predict_one(z, mean, scale, low, high, centers, inv2s2, weights, intercept, y)
            v_d, a_d, v_adm, omega = network_reference_step(v_d, v_adm, omega, y[0], network_trust(support, fallback), f_filt,
                                                            dt, ref_tc, adm)
        x_d = x_d + dt * v_d
        u = inner_loop_force(x, v, x_d, v_d, a_d if (mode == 0 or loop[4] > 0.0) else 0.0, f_filt, theta, loop[0], loop[1], plant[5], loop[2], nominal, dt)
        x, v, _, f_true = slide_step(x, v, u, dt, plant[0], plant[1], plant[2], plant[3], plant[4], plant[5], plant[6],
                                     m_h[k], c_h[k], g_h[k], x_hd[k], v_hd[k], a_hd[k], f_extra[k])
        out[k, 0], out[k, 1], out[k, 2], out[k, 3], out[k, 4], out[k, 5] = x, v, f_true, f_filt, v_d, omega
        out[k, 6] = support
    return out


@dataclasses.dataclass(frozen=True)
class EpisodeResult:
    """One episode at the control rate: each array (n_steps,)."""

    time_s: np.ndarray
    x_m: np.ndarray
    v_m_per_s: np.ndarray
    f_n: np.ndarray
    f_measured_n: np.ndarray
    v_ref_m_per_s: np.ndarray
    x_intended_m: np.ndarray
    v_intended_m_per_s: np.ndarray
    support: np.ndarray
    method: str
    motion: str

    @property
    def rate_hz(self) -> float:
        return 1.0 / (self.time_s[1] - self.time_s[0])


_EMPTY_NET = (np.zeros(3), np.ones(3), np.zeros(3), np.zeros(3), np.zeros((1, 3)), 1.0, np.zeros((1, 1)), np.zeros(1))


def network_args(network: RBFNetworkRegressor | None) -> tuple:
    return _EMPTY_NET if network is None else network.kernel_args()


def run_episode(config: IntentConfig, motion: IntendedMotion, rng: np.random.Generator,
                network: RBFNetworkRegressor | None = None) -> EpisodeResult:
    """Simulate one intended motion under adaptive impedance (``network=None``) or the network."""
    dt = 1.0 / config.control_rate_hz
    n = motion.n_steps
    person = human_profile(config.human, n, dt, rng)
    noise = rng.normal(0.0, config.sensor.force_noise_n, n)
    s = config.slide
    plant = np.array(plant_args(s))
    loop = np.array([s.loop_gain_ns_per_m, s.position_gain_per_s, s.adaptation_rate, s.model_error,
                     float(config.network.acceleration_feedforward)])
    adm = admittance_args(config.admittance)
    fc = config.sensor.force_cutoff_hz
    f_alpha = 1.0 if fc <= 0 else 1.0 - np.exp(-2 * np.pi * fc * dt)
    out = simulate_kernel(ADMITTANCE if network is None else NETWORK, dt, motion.x_m, motion.v_m_per_s,
                          motion.a_m_per_s2, person.mass_kg, person.damping_ns_per_m, person.stiffness_n_per_m,
                          person.tremor_n, noise, plant, loop, adm, config.sensor.reference_time_constant_s, f_alpha,
                          config.network.fallback_support, *network_args(network))
    if not np.all(np.isfinite(out)):
        k = int(np.argmax(~np.all(np.isfinite(out), axis=1)))
        raise PhriInputError("config", "the closed loop diverged", f"a stable loop (non-finite state at t = {k * dt:.3f} s "
                             f"under {'adaptive impedance' if network is None else 'the network'}; check M_d, C_d and the gains)")
    return EpisodeResult(np.arange(n) * dt, out[:, _X], out[:, _V], out[:, _F], out[:, _FM], out[:, _VREF],
                         motion.x_m, motion.v_m_per_s, out[:, 6], "adaptive impedance" if network is None else "RBF network",
                         motion.name)


def logged_recording(episodes: list[tuple[np.ndarray, np.ndarray]], step: int, sample_rate_hz: float,
                     channels: tuple[str, ...], metadata: dict) -> Recording:
    """Every ``step``-th tick of each episode's ``(time_s (n,), samples (n, n_channels))``, as a logger at
    ``sample_rate_hz`` records it, into one Recording with one episode id per episode."""
    parts, times, ids = [], [], []
    sl = slice(step - 1, None, step)
    for i, (time_s, samples) in enumerate(episodes):
        parts.append(samples[sl])
        times.append(time_s[sl])
        ids.append(np.full(parts[-1].shape[0], i))
    return Recording(np.concatenate(parts), sample_rate_hz, channels, time_s=np.concatenate(times),
                     episode=np.concatenate(ids), metadata=metadata)


def to_recording(episodes: list[EpisodeResult], sample_rate_hz: float, metadata: dict) -> Recording:
    """Sample episodes at ``sample_rate_hz`` (every k-th tick, as a 50 Hz logger) into one Recording."""
    step = int(round(episodes[0].rate_hz / sample_rate_hz)) if episodes else 1
    columns = [(ep.time_s, np.column_stack([ep.f_measured_n, ep.x_m, ep.v_m_per_s, ep.v_intended_m_per_s, ep.x_intended_m,
                                            ep.v_ref_m_per_s])) for ep in episodes]
    return logged_recording(columns, step, sample_rate_hz, CHANNELS, metadata)


def collect(config: IntentConfig, motions: list[IntendedMotion], rng: np.random.Generator,
            network: RBFNetworkRegressor | None = None, metadata: dict | None = None) -> tuple[Recording, list[EpisodeResult]]:
    """Run each motion once; the 50 Hz Recording and the 1 kHz episodes."""
    episodes = [run_episode(config, m, rng, network) for m in motions]
    meta = {"source": "phri.intent.closed_loop", "method": episodes[0].method if episodes else "",
            "motions": [m.name for m in motions], **(metadata or {})}
    return to_recording(episodes, config.collection.sample_rate_hz, meta), episodes
