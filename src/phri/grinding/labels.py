"""Ground-truth grinding states from the simulated state variables.

The five states of Chen et al. (Table 1) are read off the physics, per sample. Two rules
(``GrindingConfig.label_rule``; the reasons and the measured effect are in docs/grinding-simulator.md):

``"hysteresis"`` (default): process phases a sensor can see, from present and past samples only.

* Two signals, each a trailing mean over ``label_window_revolutions`` whole wheel revolutions (cancels
  the blade and unbalance periodicity; no look-ahead, a lag of half the window):
  the embedding rate ``sigma' = x' - x_r'`` and the removal excess ``e = x_r' / v_f - 1 = F_g / F* - 1``
  (the contact force relative to the pass's steady force; Preston's law makes them the same).
* ``collaborative`` from ``|F_h| > human_contact_onset_n`` until ``|F_h| < human_contact_offset_n``;
* ``idle`` without contact (``sigma <= 0``);
* ``cutting_in`` only from idle, at contact (the plunge): entered while ``sigma' > eps_hi v_f``, left when
  ``sigma' < eps_lo v_f``. A spring-back after a push is therefore never a cutting-in;
* ``deformation_release`` entered when ``e > eps_hi``, left for ``stable_cutting`` when ``e < eps_lo``
  (``eps_hi = release_enter_excess``, ``eps_lo = release_exit_excess``);
* unlabelled (-1) in contact while the robot retracts (not one of the paper's states).

``"legacy"`` (the rule before hysteresis): ``|F_h| > human_force_threshold_n`` is collaborative; in contact,
``sigma'`` averaged (centred: it looks half its width ahead) over ``label_smoothing_revolutions`` against
``+-stable_rate_fraction v_f`` gives cutting-in, release or stable, sample by sample.

Under both rules any run of one state shorter than ``min_state_ms`` is finally marked unlabelled.
"""

from __future__ import annotations

import numba
import numpy as np

from phri.recording import UNLABELLED

__all__ = ["GRINDING_STATES", "LABEL_RULES", "drop_short_runs", "hysteresis_labels", "legacy_labels", "state_labels"]

GRINDING_STATES: tuple[str, ...] = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")
IDLE, CUTTING_IN, RELEASE, STABLE, COLLABORATIVE = range(5)
#: The selectable labelling rules (``GrindingConfig.label_rule``).
LABEL_RULES: tuple[str, ...] = ("hysteresis", "legacy")


def _centred_mean(x: np.ndarray, width: int) -> np.ndarray:
    if width <= 1:
        return x.copy()
    c = np.concatenate([[0.0], np.cumsum(x)])
    half = width // 2
    lo = np.clip(np.arange(x.size) - half, 0, x.size)
    hi = np.clip(np.arange(x.size) - half + width, 0, x.size)
    return (c[hi] - c[lo]) / np.maximum(hi - lo, 1)


def drop_short_runs(labels: np.ndarray, min_len: int) -> np.ndarray:
    """Mark runs of one label shorter than ``min_len`` samples as unlabelled (returns a copy)."""
    out = labels.copy()
    if min_len <= 1 or labels.size == 0:
        return out
    edges = np.flatnonzero(np.diff(labels)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [labels.size]])
    for a, b in zip(starts, stops):
        if b - a < min_len:
            out[a:b] = UNLABELLED
    return out


@numba.njit(cache=True)
def _phase_machine(sigma, sigma_rate, removal, human, retracting, width, feed_rate, enter, exit_, onset, offset):
    """The hysteresis state machine over one pass; every input array has shape (n,). Returns int64 labels (n,).

    The two signals are trailing means over ``width`` samples (fewer at the start), kept as running sums.
    """
    n = sigma.shape[0]
    out = np.empty(n, dtype=np.int64)
    phase = IDLE          # the process phase underneath a contact
    touching = False      # the person's hysteresis state
    rate_sum = 0.0
    removal_sum = 0.0
    rate_hi, rate_lo = enter * feed_rate, exit_ * feed_rate
    for k in range(n):
        rate_sum += sigma_rate[k]
        removal_sum += removal[k]
        if k >= width:
            rate_sum -= sigma_rate[k - width]
            removal_sum -= removal[k - width]
        count = min(k + 1, width)
        rate = rate_sum / count
        excess = removal_sum / (count * feed_rate) - 1.0
        if sigma[k] <= 0.0:
            phase = IDLE
        elif phase == IDLE:
            # First contact: the plunge is a cutting-in while the embedding grows fast enough.
            if rate > rate_hi:
                phase = CUTTING_IN
            elif excess > enter:
                phase = RELEASE
            else:
                phase = STABLE
        elif phase == CUTTING_IN:
            if rate < rate_lo:
                phase = RELEASE if excess > enter else STABLE
        elif phase == RELEASE:
            if excess < exit_:
                phase = STABLE
        elif excess > enter:          # stable -> release (e.g. after a push the tool springs back in)
            phase = RELEASE
        f = abs(human[k])
        touching = f > offset if touching else f > onset
        if touching:
            out[k] = COLLABORATIVE
        elif sigma[k] > 0.0 and retracting[k]:
            out[k] = UNLABELLED
        else:
            out[k] = phase
    return out


def _samples_per(revolutions: float, wheel_speed_rpm: float, sample_rate_hz: float) -> int:
    return round(revolutions * 60.0 / wheel_speed_rpm * sample_rate_hz)


def hysteresis_labels(sigma_m: np.ndarray, sigma_rate_m_per_s: np.ndarray, removal_m_per_s: np.ndarray,
                      human_force_n: np.ndarray, retracting: np.ndarray, *, sample_rate_hz: float, wheel_speed_rpm: float,
                      feed_rate_m_per_s: float, window_revolutions: float, release_enter_excess: float,
                      release_exit_excess: float, human_contact_onset_n: float, human_contact_offset_n: float) -> np.ndarray:
    """Process-phase labels with hysteresis (the module docstring's ``"hysteresis"`` rule), before dropping short runs."""
    def f64(a):
        return np.ascontiguousarray(a, dtype=np.float64)

    return _phase_machine(f64(sigma_m), f64(sigma_rate_m_per_s), f64(removal_m_per_s), f64(human_force_n),
                          np.ascontiguousarray(retracting, dtype=np.bool_),
                          max(_samples_per(window_revolutions, wheel_speed_rpm, sample_rate_hz), 1), feed_rate_m_per_s,
                          release_enter_excess, release_exit_excess, human_contact_onset_n, human_contact_offset_n)


def legacy_labels(sigma_m: np.ndarray, sigma_rate_m_per_s: np.ndarray, human_force_n: np.ndarray, retracting: np.ndarray, *,
                  sample_rate_hz: float, wheel_speed_rpm: float, feed_rate_m_per_s: float, human_force_threshold_n: float,
                  stable_rate_fraction: float, label_smoothing_revolutions: float) -> np.ndarray:
    """The rule before hysteresis (centred rate average, one threshold per side), before dropping short runs."""
    rate = _centred_mean(sigma_rate_m_per_s, _samples_per(label_smoothing_revolutions, wheel_speed_rpm, sample_rate_hz))
    eps = stable_rate_fraction * feed_rate_m_per_s
    contact = sigma_m > 0.0
    labels = np.full(sigma_m.shape, STABLE, dtype=np.int64)
    labels[rate > eps] = CUTTING_IN
    labels[rate < -eps] = RELEASE
    labels[contact & retracting] = UNLABELLED
    labels[~contact] = IDLE
    labels[np.abs(human_force_n) > human_force_threshold_n] = COLLABORATIVE
    return labels


def state_labels(config, params, sigma_m: np.ndarray, sigma_rate_m_per_s: np.ndarray, removal_m_per_s: np.ndarray,
                 human_force_n: np.ndarray, retracting: np.ndarray) -> np.ndarray:
    """Per-sample state index into :data:`GRINDING_STATES` (or -1) by ``config.label_rule``.

    ``config`` is a :class:`~phri.grinding.GrindingConfig`, ``params`` the episode's drawn
    :class:`~phri.grinding.schedule.EpisodeParams` (wheel speed, feed rate); the arrays have shape (n,), SI units.
    """
    common = {"sample_rate_hz": config.sample_rate_hz, "wheel_speed_rpm": params.wheel_speed_rpm,
              "feed_rate_m_per_s": params.feed_rate_m_per_s}
    if config.label_rule == "legacy":
        labels = legacy_labels(sigma_m, sigma_rate_m_per_s, human_force_n, retracting, **common,
                               human_force_threshold_n=config.human_force_threshold_n,
                               stable_rate_fraction=config.stable_rate_fraction,
                               label_smoothing_revolutions=config.label_smoothing_revolutions)
    else:
        labels = hysteresis_labels(sigma_m, sigma_rate_m_per_s, removal_m_per_s, human_force_n, retracting, **common,
                                   window_revolutions=config.label_window_revolutions,
                                   release_enter_excess=config.release_enter_excess,
                                   release_exit_excess=config.release_exit_excess,
                                   human_contact_onset_n=config.human_contact_onset_n,
                                   human_contact_offset_n=config.human_contact_offset_n)
    return drop_short_runs(labels, round(config.min_state_ms * config.sample_rate_hz / 1000.0))
