"""The contact detector's settings (:class:`ContactDetectorConfig`), with their checks; the detector itself is
:mod:`phri.models.contact_detector`, which re-exports this class."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from phri.errors import PhriInputError

__all__ = ["ContactDetectorConfig"]

_N = 5  # person-sensitive components (fx, fy, tx, ty, tz): the force map's weights
_R = 3 + 2 * _N  # the sums of one regression of the five on fz (weight, fz, fz^2, y (5), fz y (5))


@dataclasses.dataclass(frozen=True)
class ContactDetectorConfig:
    """The detector's settings (SI units in the names; ``drift``, ``threshold``, ``release_level`` in units of the
    whitened residual's squared distance, whose mean is 5 on robot-only grinding).
    :func:`~phri.models.contact_calibration.calibrate_detector` sets ``threshold`` and ``release_level``; the
    defaults are what it chose on 20 ``varied`` passes (seed 5).

    ``tail_drift``: after a release the CUSUM's drift is the release level until the statistic is back at
    robot-only grinding (at most ``holdoff_s``), and the robot-only statistics do not learn from that tail.
    ``release_ratio``: each contact's release level is at least this share of its statistic at the onset;
    the statistic grows as the push's square, and the ground truth's contact begins at 1 N and ends at
    0.5 N (``phri.grinding``'s hysteresis), so ``(0.5 / 1)^2 = 0.25`` releases a push where the labels do,
    whatever the pass's lever arm (which scales the statistic, not the ratio). 0 switches it off.

    ``ratio_lowpass_hz``: the ratios ``b, c`` come from the channels low-passed here (two first-order stages; 5 Hz,
    below the wheel's unbalance at 26-43 Hz and its blades' ripple), learnt over ``ratio_adapt_s`` (the pass's
    geometry does not drift: a long memory keeps its plunge). The gate on for ``ratio_reset_s`` (idle or cutting
    in: a new pass) starts them afresh; a shorter spell is the state model's flicker, after which the plunge is
    still the pass's best evidence. Until that band's ``fz`` has spread ``ratio_min_spread_n`` (standard
    deviation: right after a reset; 25 times the 0.02 N that the unbalance and the noise leave below 5 Hz), and
    with ``ratio_lowpass_hz = 0``, the
    ripple band's regression of the module docstring decides. 0 switches the slow band off.

    ``lift_s``: a contact the detector holds is ended by the gate only once the gate has been on this long (the
    tool off the part, a new pass); a shorter spell is the state model's flicker, and under a push the state
    model's idle is no evidence against the push (a person pushing the idle tool is still a contact by the labels'
    rule). Without it (one sample, the rule before) 4 ms of a confident ``p(idle)`` dropped a 1.6 s push.
    ``lift_share`` (in [0, 1]): how ``lift_s`` is counted. Each gated sample adds one, each other sample takes
    ``lift_share / (1 - lift_share)`` (not below 0), so the contact ends once the gate has been on for more than
    ``lift_share`` of the time long enough: 1 is an unbroken spell of ``lift_s`` (the rule before), 0 the gate's total
    time within the contact. A state model whose idle flickers on and off keeps the count rising where an unbroken
    spell is never reached; a few ms of idle under a push adds only those ms. The defaults (0, and ``lift_s`` 0.2 s:
    below the shortest idle after a pass, 0.3 s; above the 117 ms of idle in 17 flickers that the state model gave
    under one 1.6 s validation push) were chosen on validation streams (docs/models.md, "the gate's time counted in
    total"). A file saved before ``lift_share`` loads with it at 1, the rule it was saved and measured with.

    ``gate_snapshot``: a contact held while the wrench is robot-only grinding by the statistics of before the last
    gate spell ends, and those statistics come back (:mod:`phri.models.contact_snapshot`: a spell under a push the
    state model decided idle learns the push as grinding). False: the rule before (docs/models.md, "the held false
    contact").

    ``growth_threshold`` (0: off) and ``growth_window_ms``: a second onset statistic beside the CUSUM, a GLR matched to
    a push's ``t^3`` rise over a sliding window (:mod:`phri.models.contact_growth`); either firing starts a contact
    (through the same force gate). Its threshold is calibrated on training passes only
    (:func:`~phri.models.contact_calibration.calibrate_growth`); off in what ships (docs/models.md, "a growth-matched
    onset").

    ``force_weights`` (5, on ``fx, fy, tx, ty, tz``): the person's force ``F = sqrt(sum_j q_j d_j^2)`` (N) from the
    residual's shift, fitted by :func:`~phri.models.contact_calibration.fit_force_map`; with it, contact is entered
    once the CUSUM has fired and ``F >= onset_force_n``, and left once ``F < release_force_n`` (or by the statistic's
    rule), each 0 for off. ``fz_share`` (0: off): the release reads the estimate in the held push's own newtons. The
    map's error is a per-push scale (the push's geometry against the pass's ratios), but the push also loads ``fz``
    with a steady share of its force (0.79-0.93 of ``|F_h|``, p10-p90, against 0.42-1.42 for the map at the labels'
    onsets), so the estimate over ``fz``'s shift since the onset, both low-passed at ``ratio_lowpass_hz`` (below the
    blades' ripple and the unbalance), is the push's scale times a constant; ``fz_share`` is that ratio's median over
    the training pushes (the map's median push), and the estimate is divided by this push's ratio over it once ``fz``
    has moved ``fz_scale_min_n``. ``release_floor``: where that scale is applied, it is applied to the estimate less
    its own robot-only floor ``sum_j q_j C_jj`` (the residual's robot-only variance through the map, frozen with the
    statistics in contact): the scale was measured on the estimate's shift since the onset, where the floor cancels,
    and near the labels' 0.5 N the floor (0.03-0.22 N^2 on validation passes, mostly ``fx``) is as large as the
    push's own 0.25 N^2, so a pass with a high floor was released late (docs/models.md, "the near-push edges and the
    onset, decomposed"); before the scale is measured the release reads as before. Measured on validation and not
    adopted (off: near-push false contacts fell, the onset stayed, per decision fell by 0.002-0.05 points). ``noise_ref_n2``: the estimate's robot-only mean square at calibration; in a noisier stream
    the threshold falls by the ratio, to no less than ``threshold_min`` (0: off).

    ``learn_hold`` (0: off) and ``learn_hold_s``: the robot-only statistics pause their learning while the CUSUM is
    above ``learn_hold`` of its threshold, for at most ``learn_hold_s`` in a row (:mod:`phri.models.contact_hold`: a
    slowly rising push is otherwise partly learnt as grinding before the CUSUM fires). The calibration sets it at the
    CUSUM's largest value on the training stream's robot-only grinding far from a push (0.477 of 10,000 on the 240
    training passes) with ``learn_hold_s`` 0.4 s; a file without it loads with it off, the rule it was measured with.

    ``comb_share`` (0: off) and ``comb_onset_n``: the force gate at the entry reads the push's force from ``fz``'s
    shift against the wheel's last revolution before the CUSUM's change point (:mod:`phri.models.contact_fz_comb`:
    the unbalance and the blades' ripple are periodic in the revolution and cancel), in newtons: the shift over
    ``comb_share`` (the shift per newton of push at the labels' onsets of the calibration passes, their median), and
    contact is entered once the CUSUM has fired and that reading is at least ``comb_onset_n``; where the comb cannot
    read (before the pass's wheel period is measured, a change point further back than its ring) the force map's gate
    decides as before. The release is unchanged. A file without it loads with it off.

    ``comb_carry_scale`` (with the comb's gate; False: off, the rule before): the push's scale measured at a comb entry
    (the map's newtons per comb newton) is kept across its release while the wrench has not returned to robot-only
    grinding (nor a new pass begun), and a re-entry then (not fresh: the comb's reference would lie inside the push)
    is gated on the map's estimate over that scale at ``comb_onset_n``, in the same newtons as the first entry, in
    place of the map's raw ``onset_force_n``, and released in them. A file without it loads with it off.

    ``prime_on_gate`` (False: off, the rule before): no contact is claimed until the detector is primed
    (:attr:`~phri.models.contact_detector.ContactDetector.primed`): it has measured a pass's ratios on a plunge, the
    slow band's ``fz`` spread ``ratio_min_spread_n`` since its reset (without the slow band: its gate on for
    ``ratio_reset_s``, a pass's start), or ``prime_s`` has passed since the reset (3 s: the start-up model decides at
    most the context's first 2 s, after which the main model's phase gates each pass's start; a stream begun mid-pass
    is then primed on what it learnt, as before the rule); its low-passed copy starts at the stream's first sample (not
    at 0: that rise is no plunge). A stream's first wrench is otherwise compared with whatever the detector learnt
    before it: a model that ranked a person first through the stream's first idle never gated it, and the plunge read
    as a push that the release never saw end (docs/models.md, "the stream's first pass"). The online classifier lets
    the model decide until then. A file without it loads with it off.

    Examples
    --------
    >>> cfg = ContactDetectorConfig(force_weights=(0.3, 16.6, 372.0, 0.0, 0.0), onset_force_n=0.7, release_force_n=0.6)
    >>> cfg.check(); cfg.threshold, cfg.onset_force_n
    (10000.0, 0.7)
    """

    sample_rate_hz: float = 7000.0
    adapt_s: float = 0.5
    fast_adapt_s: float = 0.02
    smooth_ms: float = 1.0
    noise_s: float = 1.0
    baseline_s: float = 0.2
    drift: float = 10.0
    threshold: float = 10000.0
    release_level: float = 40.0
    release_ms: float = 3.0
    holdoff_s: float = 0.25
    tail_drift: bool = True
    release_ratio: float = 0.25
    ratio_lowpass_hz: float = 5.0
    ratio_adapt_s: float = 5.0
    ratio_min_spread_n: float = 0.5
    ratio_reset_s: float = 0.1
    lift_s: float = 0.2
    lift_share: float = 0.0
    fz_share: float = 0.0
    fz_scale_min_n: float = 1.0
    force_weights: tuple = ()
    onset_force_n: float = 0.0
    release_force_n: float = 0.0
    noise_ref_n2: float = 0.0
    threshold_min: float = 0.0
    gate_snapshot: bool = True
    growth_window_ms: float = 10.0
    growth_threshold: float = 0.0
    release_floor: bool = False
    learn_hold: float = 0.0
    learn_hold_s: float = 0.3
    comb_share: float = 0.0
    comb_onset_n: float = 0.0
    comb_carry_scale: bool = False
    prime_on_gate: bool = False
    prime_s: float = 3.0

    @classmethod
    def from_dict(cls, data: Any) -> ContactDetectorConfig:
        """The settings a model file stores (``dataclasses.asdict``), each refused by name when of the wrong type;
        a file saved before ``lift_share`` keeps its unbroken-spell rule (1)."""
        known = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(data, dict) or sorted(set(data) - known):
            raise PhriInputError("contact_detector", data, f"a mapping of {sorted(known)}")

        def number(k, v):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise PhriInputError(f"contact_detector.{k}", v, "a number")
            return float(v)

        def value(k, v):
            if k in ("tail_drift", "gate_snapshot", "release_floor", "comb_carry_scale", "prime_on_gate"):
                if not isinstance(v, bool):
                    raise PhriInputError(f"contact_detector.{k}", v, "true or false")
                return v
            if k == "force_weights":
                if not isinstance(v, (list, tuple)):
                    raise PhriInputError("contact_detector.force_weights", v, "a list of numbers")
                return tuple(number(k, w) for w in v)
            return number(k, v)

        if "lift_s" in data and "lift_share" not in data:   # saved before lift_share: its unbroken-spell rule
            data = {**data, "lift_share": 1.0}
        return cls(**{k: value(k, v) for k, v in data.items()})

    def check(self) -> None:
        for name in ("sample_rate_hz", "adapt_s", "fast_adapt_s", "smooth_ms", "noise_s", "baseline_s", "drift", "threshold",
                     "release_level", "release_ms", "holdoff_s",
                     "ratio_adapt_s", "ratio_min_spread_n", "ratio_reset_s", "lift_s", "growth_window_ms",
                     "fz_scale_min_n", "learn_hold_s", "prime_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise PhriInputError(f"contact_detector.{name}", v, "a positive finite number")
        if self.growth_window_ms > 1000.0:      # its ring is allocated with the detector (a model file sets it)
            raise PhriInputError("contact_detector.growth_window_ms", self.growth_window_ms, "at most 1000 ms")
        if not (isinstance(self.release_ratio, (int, float)) and 0.0 <= self.release_ratio < 1.0):
            raise PhriInputError("contact_detector.release_ratio", self.release_ratio, "a number in [0, 1)")
        if not (isinstance(self.learn_hold, (int, float)) and 0.0 <= self.learn_hold < 1.0):
            raise PhriInputError("contact_detector.learn_hold", self.learn_hold,
                                 "0 (off) or a share of the CUSUM's threshold in (0, 1)")
        if not (isinstance(self.lift_share, (int, float)) and 0.0 <= self.lift_share <= 1.0):
            raise PhriInputError("contact_detector.lift_share", self.lift_share, "a share of the time in [0, 1]")
        if not (isinstance(self.ratio_lowpass_hz, (int, float)) and 0.0 <= self.ratio_lowpass_hz < 0.5 * self.sample_rate_hz):
            raise PhriInputError("contact_detector.ratio_lowpass_hz", self.ratio_lowpass_hz,
                                 "0 (off) or a frequency in Hz below half the sample rate")
        if not (isinstance(self.growth_threshold, (int, float)) and np.isfinite(self.growth_threshold)
                and self.growth_threshold >= 0):
            raise PhriInputError("contact_detector.growth_threshold", self.growth_threshold,
                                 "0 (off) or a positive finite GLR threshold")
        for name in ("onset_force_n", "release_force_n", "noise_ref_n2", "threshold_min", "fz_share", "comb_share",
                     "comb_onset_n"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise PhriInputError(f"contact_detector.{name}", v, "0 (off) or a force in N")
        w = self.force_weights
        if not (len(w) in (0, _N) and all(isinstance(v, (int, float)) and np.isfinite(v) and v >= 0 for v in w)):
            raise PhriInputError("contact_detector.force_weights", w, f"empty or {_N} non-negative finite numbers")
        if (self.onset_force_n > 0 or self.release_force_n > 0) and len(w) != _N:
            raise PhriInputError("contact_detector.force_weights", w, "the force map's 5 weights (a force gate is set)")
        if self.comb_carry_scale and not self.comb_share > 0:
            raise PhriInputError("contact_detector.comb_carry_scale", self.comb_carry_scale,
                                 "false without the comb's gate (comb_share is 0)")
        if self.comb_share > 0 and not self.comb_onset_n > 0:
            raise PhriInputError("contact_detector.comb_onset_n", self.comb_onset_n,
                                 "a positive force in N (the comb's gate: comb_share is set)")
