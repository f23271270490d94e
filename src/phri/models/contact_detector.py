"""A causal human-contact detector built for latency: a CUSUM on the wrench the grinding cannot explain.

Physics (``phri.grinding.sensor``). Everything the wheel does loads the sensor through one point,
the contact, along directions fixed for a pass: the normal force ``F_n`` (with its blade ripple),
the friction ``mu F_n`` along ``x`` and the tilt's share ``F_n sin(theta)`` along ``y``, and their
torques about the sensor origin. So while only the robot grinds, the five *person-sensitive*
components ``y = (fx, fy, tx, ty, tz)`` are, to the noise and the wheel's unbalance, a linear
function of ``fz``: ``y = b fz + c``, with ``b`` the pass's ratios and ``c`` the taring bias. A person
pushes at the handle, off the tool axis and a few degrees off the normal: their push adds lateral
force and the torques of its lever arm (``r F_h``, 30-80 mN m per newton) in a direction the
grinding ratios do not have. The residual ``e = y - b fz - c`` is therefore near zero while the
robot grinds alone and moves the moment a person loads the handle, with none of the blade ripple
(that is in ``fz`` and cancels) - a 1 N push is 30-80 times the 1 ms torque noise.

The detector, per sample (O(1), compiled):

* ``b, c``: least squares of ``y`` on ``fz`` in the slow band (both low-passed at ``ratio_lowpass_hz``,
  exponentially weighted over ``ratio_adapt_s``, afresh from each plunge: idle, then the wheel's force rising
  from 0 to its stable level, the widest span of ``fz`` a pass has), frozen while in contact and until the
  low-passed copy is free of the contact's force. Not the ripple band: there ``fz`` also carries the wheel's
  unbalance (in ``fz`` and ``fx`` a quarter turn apart, so in the regressor and not in the ratios), which at a
  low wheel force is a third of ``fz``'s variance and dilutes the ratios (errors in variables: 0.25 for a true
  0.41); such ratios mispredict the wheel at another force, and a strong push is what moves it there (the
  feed goes on while the person holds the tool back; the wheel lands deeper when they let go), so the contact
  was held on after the push (measured in docs/models.md). Until the slow band's ``fz`` has spread
  ``ratio_min_spread_n``, the ripple band's regression (``adapt_s``; ``fast_adapt_s`` while the state model
  says the tool is idle or cutting in, where a new pass's ratios must be learnt within its plunge);
* ``z``: the residual low-passed over ``smooth_ms`` (1 ms: one decision);
* ``d2 = (z - m)^T C^{-1} (z - m)``: its squared Mahalanobis distance from its own robot-only mean
  ``m`` and covariance ``C`` (time constant ``noise_s``, frozen in contact): the whitening folds
  the unbalance's ripple (``fx`` and ``ty`` together) and each axis's noise into one scale;
* a CUSUM ``S = max(0, S + d2 - drift)`` for a lasting shift (Page 1954; the change-point detector of
  Haddadin et al. 2017's survey, on a residual): contact from ``S > threshold``; contact ends after
  ``release_ms`` with ``d2 < release_level``;
* after a release, the hand's letting-go tail (``drift < d2 < release_level``: the force still falling
  towards zero) must not re-fire the CUSUM: until ``d2`` is back below ``drift`` (robot-only again)
  the CUSUM's drift is ``release_level`` (``tail_drift``), so only a statistic rising above the
  release level again - a new press - accumulates. Without it a release level above ``drift``
  re-fires within a few ms of every release, which is what kept the calibrated release level low
  (40: the detector held contact until the push was down to 0.2-0.5 N, past the label's 0.5 N).

* the force estimate's error is a per-push scale (the push's geometry against the pass's ratios), the same at its
  onset and its end; the push also loads ``fz`` itself, with a steady share of its force, so the estimate over
  ``fz``'s shift since the onset (both through the slow band's two stages) measures this push's scale, and the
  release reads the estimate divided by it over the training pushes' median (``fz_share``): in this push's newtons;
* a held contact is ended by the gate only once it has been on for ``lift_s`` (the tool off the part), not by a
  flicker of the state model's idle under a push: counted as the gate's time within the contact, less its time off
  weighted ``lift_share / (1 - lift_share)`` (so a gate on for more than ``lift_share`` of the time ends it; 1: an
  unbroken spell, 0: the gate's total time in the contact);
* a gate spell under a push (the state model's idle) learns the push as grinding: the statistics of before it are kept
  and come back once they read the wrench as robot-only (:mod:`phri.models.contact_snapshot`, ``gate_snapshot``).

``drift``, ``threshold`` and ``release_level`` are calibrated at train time (:mod:`phri.models.contact_calibration`)
on the training stream: the smallest threshold whose false alarms on robot-only grinding stay below
a rate. The calibration is a JSON mapping (:meth:`ContactDetector.to_dict`) saved in the model file.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from phri.models.contact_detector_config import _N, _R, ContactDetectorConfig
from phri.models.contact_detector_step import run_block
from phri.models.contact_fz_comb import comb_lags, new_comb
from phri.models.contact_growth import growth_shape, new_ring
from phri.models.contact_snapshot import new_snapshot

__all__ = ["DETECTOR_CHANNELS", "ContactDetector", "ContactDetectorConfig", "detect_contact", "fused_label"]

#: The axis the grinding loads most (the regressor) and the person-sensitive components.
DETECTOR_CHANNELS = ("fz_n", "fx_n", "fy_n", "tx_nm", "ty_nm", "tz_nm")


def _alpha(seconds: float, rate_hz: float) -> float:
    return float(1.0 - np.exp(-1.0 / max(seconds * rate_hz, 1.0)))


def _new_state() -> dict[str, np.ndarray]:
    return {"reg": np.zeros(2 * _R),   # two regressions (ripple band, slow band): weight, fz, fz^2, y (5), fz y (5)
            "z": np.zeros(_N), "m": np.zeros(_N), "C": np.eye(_N) * 1e-6, "Ci": np.eye(_N) * 1e6,
            # S, contact, quiet count, samples since refresh, noise weight, hold-off left, in a tail,
            # tail samples left, this contact's release level, samples until the low-passed copy is free of the last
            # contact, samples the gate has been on for
            # the two low-pass stages of the force estimate, and their and fz's low-passed values at the onset,
            # the held contact's lift-off count (the gate's time in it, less the time off it weighted by ``lift_share``)
            # and the samples the robot-only learning has been held for (phri.models.contact_hold), and whether a
            # pass's ratios have been measured (primed: ContactDetectorConfig.prime_on_gate), and the samples since the
            # reset while not primed
            "scal": np.zeros(19),
            "d": np.zeros(_N), "R": np.zeros((_N, _N)),    # scratch of the compiled step: nothing allocated per block
            "lp": np.zeros(12),  # two first-order stages of the six channels (the ratios' regression)
            "snap": new_snapshot(),   # the statistics of before a gate spell (phri.models.contact_snapshot)
            "comb": new_comb()}       # fz's ring and the onset's reading from it (phri.models.contact_fz_comb)


#: The order of :func:`~phri.models.contact_detector_step.run_block`'s ``const`` array.
_CONSTANTS = ("a_slow", "a_fast", "a_z", "a_n", "a_b", "drift", "threshold", "release_level", "release_n", "holdoff_n",
              "tail_drift", "release_ratio", "a_lp", "a_ratio", "settle_n", "min_var", "reset_n",
              "onset_f2", "release_f2", "q_fx", "q_fy", "q_tx", "q_ty", "q_tz", "noise_ref_f2", "threshold_min",
              "lift_n", "fz_share", "fz_scale_min_n", "lift_leak", "snapshot_n", "growth_h", "release_floor",
              "learn_hold", "learn_hold_n", "comb_share", "comb_onset_f2", "comb_lo", "comb_hi", "comb_span",
              "comb_every", "comb_carry", "prime_on_gate", "prime_n")


class ContactDetector:
    """Streaming human-contact estimate of a wrench stream (the module docstring's CUSUM).

    ``push(samples, fast)``: samples ``(n, 6)`` in :data:`DETECTOR_CHANNELS` order, ``fast`` (bool, one
    value or ``(n,)``) while the tool is idle or cutting in; ``contact`` is the newest sample's estimate.

    Examples
    --------
    A robot-only grinding force with its blade ripple, then a 5 N push at a handle 5 cm off the axis:

    >>> rng = np.random.default_rng(0)
    >>> n = 7000
    >>> fz = 20 + 2 * np.sin(2 * np.pi * 250 * np.arange(n) / 7000)
    >>> w = np.stack([0.4 * fz, 0.05 * fz, -0.006 * fz, 0.05 * fz, 0 * fz], 1)
    >>> x = np.column_stack([fz, w]) + rng.normal(0, [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3], (n, 6))
    >>> x[5000:, 0] += 5; x[5000:, 3] += 0.25           # the push: fz and its lever arm's torque about x
    >>> det = ContactDetector(ContactDetectorConfig(threshold=60.0))
    >>> got = det.run(x)
    >>> bool(got[:5000].any()), int(np.argmax(got)) - 5000 < 14
    (False, True)
    """

    def __init__(self, config: ContactDetectorConfig | None = None):
        self.config = ContactDetectorConfig() if config is None else config
        self.config.check()
        c = self.config
        r = c.sample_rate_hz
        self._a = (_alpha(c.adapt_s, r), _alpha(c.fast_adapt_s, r), _alpha(c.smooth_ms * 1e-3, r), _alpha(c.noise_s, r),
                   _alpha(c.baseline_s, r))
        a_lp = float(1.0 - np.exp(-2.0 * np.pi * c.ratio_lowpass_hz / r)) if c.ratio_lowpass_hz > 0 else 0.0
        # two stages of time constant 1 / (2 pi f): a step is down to 0.1 % of itself after 10 of them
        self._settle_n = float(round(10.0 * r / (2.0 * np.pi * c.ratio_lowpass_hz))) if c.ratio_lowpass_hz > 0 else 0.0
        self._release_n = max(1.0, round(c.release_ms * 1e-3 * r))
        self._holdoff_n = float(round(c.holdoff_s * r))
        # the compiled step's constant arguments, made once (a block's push then builds no Python objects of its own)
        self._const = np.array([*self._a, c.drift, c.threshold, c.release_level, self._release_n, self._holdoff_n,
                                float(bool(c.tail_drift)), c.release_ratio, a_lp, _alpha(c.ratio_adapt_s, r),
                                self._settle_n, c.ratio_min_spread_n ** 2, max(1.0, round(c.ratio_reset_s * r)),
                                c.onset_force_n ** 2, c.release_force_n ** 2,
                                *(c.force_weights if len(c.force_weights) == _N else (0.0,) * _N),
                                c.noise_ref_n2 if len(c.force_weights) == _N else 0.0, c.threshold_min,
                                max(1.0, round(c.lift_s * r)),
                                c.fz_share if len(c.force_weights) == _N else 0.0, c.fz_scale_min_n,
                                np.inf if c.lift_share >= 1.0 else c.lift_share / (1.0 - c.lift_share),
                                max(1.0, round(c.noise_s * r)) if c.gate_snapshot else 0.0, c.growth_threshold,
                                float(bool(c.release_floor)), c.learn_hold, max(1.0, round(c.learn_hold_s * r)),
                                c.comb_share, c.comb_onset_n ** 2, *comb_lags(r), float(bool(c.comb_carry_scale)),
                                float(bool(c.prime_on_gate)), max(1.0, round(c.prime_s * r))],
                               dtype=np.float64)
        self._no_sq = np.zeros((0, _N + 1))
        self.reset()

    def reset(self) -> None:
        self._s = _new_state()
        s = self._s
        c = self.config
        w = max(1, round(c.growth_window_ms * 1e-3 * c.sample_rate_hz))
        self._state = (s["reg"], s["z"], s["m"], s["C"], s["Ci"], s["scal"], s["d"], s["R"], s["lp"], s["snap"],
                       new_ring(w), growth_shape(w), np.zeros(_N), s["comb"])
        self._buf_c = np.zeros(64, np.bool_)
        self._buf_d = np.zeros(64)
        self._buf_f = np.zeros(64, np.bool_)
        self._views: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # n -> the buffers' first n rows

    @property
    def contact(self) -> bool:
        return bool(self._s["scal"][1] > 0.5)

    @property
    def primed(self) -> bool:
        """Whether the detector has measured a pass's ratios since its reset (the slow band's ``fz`` spread by a plunge;
        without the slow band, its gate on for ``ratio_reset_s``), or ``prime_s`` has passed since it. With
        ``prime_on_gate`` it claims no contact before: a wrench it has never seen without a person is no evidence of
        one."""
        return bool(self._s["scal"][17] > 0.5)

    def push(self, samples: np.ndarray, fast=False) -> None:
        x = np.ascontiguousarray(samples, dtype=np.float64)
        n = x.shape[0]
        if n == 0:
            return
        if self._buf_c.size < n:
            self._buf_c = np.zeros(n, np.bool_)
            self._buf_d = np.zeros(n)
            self._buf_f = np.zeros(n, np.bool_)
            self._views = {}
        views = self._views.get(n)
        if views is None:
            views = self._views[n] = (self._buf_f[:n], self._buf_c[:n], self._buf_d[:n])
        f, out_c, out_d = views
        f[:] = fast     # one gate for the block (the online classifier's case) or one per sample, into the block's
        #                 own buffer: always the same writable array type for the compiled step (a read-only one is
        #                 another signature, compiled again)
        self._step(x, f, out_c, out_d)

    def _step(self, x, fast, out_c, out_d, out_sq=None) -> None:
        run_block(x, fast, self._const, *self._state, out_c, out_d, self._no_sq if out_sq is None else out_sq)

    def run(self, samples: np.ndarray, fast: np.ndarray | None = None, *, return_d2: bool = False,
            return_residual: bool = False, return_scale: bool = False):
        """The contact estimate ``(n,)`` of every sample of a whole stream (from a fresh state; the state stays);
        with ``return_d2`` also the statistic ``d2``, with ``return_residual`` also ``(d_j^2)`` ``(n, 5)``: the
        squared shift of each person-sensitive component from its robot-only mean (what the force map weighs), with
        ``return_scale`` also the held push's scale ``(n,)`` (NaN where none is measured; the config's ``fz_share``)."""
        x, f, out_c, out_d = self._fresh(samples, fast)
        sq = np.zeros((x.shape[0], _N + 1)) if return_residual or return_scale else None
        self._step(x, f, out_c, out_d, sq)
        out = (out_c,) + ((out_d,) if return_d2 else ()) + ((sq[:, :_N],) if return_residual else ())
        out += (sq[:, _N],) if return_scale else ()
        return out if len(out) > 1 else out_c

    def diagnose(self, samples: np.ndarray, fast: np.ndarray | None = None, *, comb: bool = False):
        """``(contact, d2, columns)`` of every sample of a whole stream (from a fresh state; the state stays): the
        contact estimate and the statistic ``(n,)``, and the compiled step's diagnosis ``(n, 11)``, with ``comb``
        ``(n, 13)``: each ``d_j^2`` (5), the push's scale, the CUSUM ``S``, its threshold, the force estimate and its
        release reading (N^2; NaN out of contact), the hold-off, and with ``comb`` the comb's reading of ``fz``'s shift
        (N; :mod:`phri.models.contact_fz_comb`, which then measures the wheel's period in the background: off unless
        asked) and each entry's route (on the entry sample, 1-4:
        :data:`~phri.models.contact_detector_step.ROUTE_NAMES`; 0 elsewhere)."""
        x, f, out_c, out_d = self._fresh(samples, fast)
        sq = np.zeros((x.shape[0], _N + 8 if comb else _N + 6))
        self._step(x, f, out_c, out_d, sq)
        return out_c, out_d, sq

    def _fresh(self, samples, fast):
        """A whole stream's step from a fresh state: ``(x, gate, contact, d2)``, the gate writable whatever the
        caller's array is (a read-only one is another signature of the compiled step)."""
        self.reset()
        x = np.ascontiguousarray(samples, dtype=np.float64)
        f = np.zeros(x.shape[0], np.bool_)
        if fast is not None:
            f[:] = fast
        return x, f, np.zeros(x.shape[0], np.bool_), np.zeros(x.shape[0])

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self.config)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ContactDetector:
        """A detector from a model file's settings (:meth:`ContactDetectorConfig.from_dict`)."""
        return cls(ContactDetectorConfig.from_dict(data))


def detect_contact(samples: np.ndarray, fast: np.ndarray | None, config: ContactDetectorConfig) -> np.ndarray:
    """:meth:`ContactDetector.run` of a fresh detector with ``config``."""
    return ContactDetector(config).run(samples, fast)


def fused_label(probabilities: np.ndarray, contact: bool, human: int) -> int:
    """The class index of a decision: ``human`` (collaborative) iff the detector says contact, else the state
    model's most probable other class.

    >>> fused_label(np.array([0.2, 0.5, 0.3]), False, 1), fused_label(np.array([0.6, 0.1, 0.3]), True, 1)
    (2, 1)
    """
    if contact or human < 0:
        return human if contact else int(np.argmax(probabilities))
    best, k = -1.0, 0
    for i in range(probabilities.size):
        if i != human and probabilities[i] > best:
            best, k = probabilities[i], i
    return k
