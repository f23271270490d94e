"""The contact detector's calibration at train time: its threshold and release level from labelled training passes.

:func:`calibrate_detector` streams the first training passes through :class:`~phri.models.contact_detector.ContactDetector`
once per candidate pair and keeps the pair whose contact agrees most with the labels near the pushes among those
whose false alarms on robot-only grinding far from any push stay within a rate; :func:`detector_for_recording` is
what ``fit_context_model`` stores in the model file (plain JSON: settings, no code).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from phri.models.contact_detector import DETECTOR_CHANNELS, ContactDetector, ContactDetectorConfig, detect_contact
from phri.models.release_arbiter import DEFAULT_MARGIN, ReleaseArbiterConfig
from phri.models.release_observer import observer_settings

__all__ = ["CALIBRATION_PASSES", "LABEL_OFFSET_N", "LABEL_ONSET_N", "calibrate_detector", "calibrate_growth",
           "comb_readings", "detector_for_recording", "fit_force_map", "fit_fz_share"]

#: Training passes the calibration runs on (the first ones; each candidate pair streams them once).
CALIBRATION_PASSES = 30


#: The force gate's onset and release (N of the estimate): chosen on validation passes (seed 3000, never the test seed)
#: as the highest onset whose contact p95 stayed within 10 ms, the release the one that took the most of the late edge
#: (docs/models.md, "Measured: the person's force in newtons"). Below the labels' own 1 N / 0.5 N: the estimate's
#: error across passes (the handle's lever arm, the push's angle) is about x2.5 (p10-p90), and a pass whose map
#: underestimates would otherwise reach 1 N late.
FORCE_GATE_N = (0.7, 0.6)

#: The longest the robot-only learning pauses while the CUSUM holds evidence (``learn_hold_s``): the simulated person's
#: slowest join, a push building over 50-400 ms (``collaboration_ramp_s``); a push has reached its force by then,
#: and a change of the grinding that lasts longer is learnt (docs/models.md, "a push learnt as grinding").
LEARN_HOLD_S = 0.4

#: Whether new files are calibrated with the entry's gate from ``fz``'s per-revolution comb
#: (:mod:`phri.models.contact_fz_comb`) and with the push's scale carried across a release to a re-press
#: (``ContactDetectorConfig.comb_carry_scale``): the comb's first three designs were not adopted by the rule set before
#: the runs (docs/models.md, "the onset's force from fz's per-revolution comb"); the fourth, the carry, was (docs/models.md,
#: "the push's scale carried across a release"), so both on.
COMB_GATE = True
COMB_CARRY = True

#: Whether new files' detectors wait to be primed (``ContactDetectorConfig.prime_on_gate``: no contact claimed before the
#: pass's ratios are measured on a plunge; the model decides until then): docs/models.md, "the stream's first pass".
PRIME_ON_GATE = True

#: The ground truth's contact hysteresis (``phri.grinding.labels``): collaborative from ``|F_h| > 1 N`` until ``< 0.5 N``.
LABEL_ONSET_N, LABEL_OFFSET_N = 1.0, 0.5


def fit_force_map(squares: np.ndarray, labels: np.ndarray, human: int, *, onset_n: float = LABEL_ONSET_N,
                  offset_n: float = LABEL_OFFSET_N) -> tuple[float, ...]:
    """The weights ``q`` of the force estimate ``F = sqrt(sum_j q_j d_j^2)`` (N) from a labelled stream, no force truth
    needed: the labels are the force rule, so at each labelled onset ``|F_h|`` is ``onset_n`` and at each labelled
    end ``offset_n``. ``squares`` ``(n, 5)``: the detector's ``d_j^2`` per sample
    (:meth:`~phri.models.contact_detector.ContactDetector.run` with ``return_residual``). Non-negative least squares
    of the relative error ``F^2 / F_label^2 - 1`` over those edge samples, scaled so that the median edge's estimate
    is its label's force; ``()`` when the stream has no push.

    >>> rng = np.random.default_rng(0)
    >>> lab = np.tile(np.r_[np.zeros(50), np.full(50, 4)], 20).astype(int)
    >>> f = np.where(lab == 4, 1.0, 0.5)      # the force at each onset 1 N, at each end 0.5 N
    >>> sq = np.c_[(0.3 * f) ** 2, rng.uniform(0, 1e-6, lab.size), np.zeros((lab.size, 3))]
    >>> [round(q, 1) for q in fit_force_map(sq, lab, 4)]     # 1 / 0.3^2 on the component that carries the push
    [11.1, 0.0, 0.0, 0.0, 0.0]
    """
    from scipy.optimize import nnls

    touch = np.asarray(labels) == human
    on = np.flatnonzero(touch[1:] & ~touch[:-1]) + 1
    off = np.flatnonzero(touch[:-1] & ~touch[1:]) + 1
    if on.size + off.size == 0:
        return ()
    rows = np.r_[on, off]
    target = np.r_[np.full(on.size, onset_n ** 2), np.full(off.size, offset_n ** 2)]
    a = np.asarray(squares, dtype=np.float64)[rows] / target[:, None]
    scale = np.maximum(a.mean(0), 1e-300)        # columns of one order of magnitude for the solver
    q, _ = nnls(a / scale, np.ones(rows.size))
    q = q / scale
    middle = float(np.median(a @ q))       # least squares of a spread ratio sits low: the median edge at its label
    return tuple(float(v) for v in (q / middle if middle > 0 else q))


def fit_fz_share(scale: np.ndarray, labels: np.ndarray, human: int) -> float:
    """The median push's scale (``ContactDetectorConfig.fz_share``) from a detector's ``return_scale`` output on a
    labelled stream: per labelled push the last scale measured within it (its plateau behind it, where the release
    reads it), their median; 0 when no push has one.

    >>> lab = np.r_[np.zeros(5), np.full(5, 4), np.zeros(5), np.full(5, 4)].astype(int)
    >>> sc = np.full(lab.size, np.nan); sc[6:9] = 2.0; sc[16:18] = [1.0, 4.0]
    >>> fit_fz_share(sc, lab, 4)
    3.0
    """
    touch = np.asarray(labels) == human
    on = np.flatnonzero(np.diff(np.r_[0, touch.astype(np.int8)]) == 1)
    off = np.flatnonzero(np.diff(np.r_[touch.astype(np.int8), 0]) == -1) + 1
    last = []
    for a, b in zip(on, off):
        seen = np.flatnonzero(np.isfinite(scale[a:b]))
        if seen.size:
            last.append(scale[a + seen[-1]])
    return float(np.median(last)) if last else 0.0


def comb_readings(config, x: np.ndarray, fast: np.ndarray) -> np.ndarray:
    """The comb's reading of ``fz``'s shift (N) per sample of ``x`` ``(n, 6)`` under a fresh detector of ``config``
    with the gate ``fast`` (NaN where the CUSUM is at zero out of contact, or the comb cannot read)."""
    return ContactDetector(config).diagnose(x, fast, comb=True)[2][:, 11]


def _learn_hold(x, fast, cfg, quiet, hold_s, score, rate_max):
    """``(config, report)``: ``cfg`` with ``learn_hold`` at the CUSUM's largest value over the ``quiet`` samples
    (robot-only grinding far from a push, outside contact) as a share of its threshold, if its false alarms stay
    within ``rate_max`` (else ``cfg``)."""
    out_c, _, sq = ContactDetector(cfg).diagnose(x, fast)
    sel = quiet & ~out_c
    level = float(sq[sel, 6].max()) if sel.any() else 0.0
    share = min(max(level, cfg.drift) / cfg.threshold, 0.5)
    held = dataclasses.replace(cfg, learn_hold=share, learn_hold_s=float(hold_s))
    rate, agree = score(held)
    report = {"cusum_max_robot_only": level, "learn_hold": share, "learn_hold_s": float(hold_s),
              "false_alarms_per_min_elsewhere": rate, "agreement_near_contact": agree, "kept": rate <= rate_max}
    return (held if rate <= rate_max else cfg), report


def _comb_gate(x, fast, cfg, labels, human, score, rate_max, carry=False):
    """``(config, report)``: ``cfg`` with the comb's gate at the entry (:func:`~phri.models.contact_fz_comb.fit_comb`
    on the comb's readings at the labels' onsets; with ``carry`` the push's scale carried across a release), if its
    false alarms stay within ``rate_max`` (else ``cfg``)."""
    from phri.models.contact_fz_comb import fit_comb

    share, gate_n, pushes = fit_comb(comb_readings(cfg, x, fast), labels, human)
    if share <= 0:
        return cfg, {"pushes_read": 0, "kept": False}
    combed = dataclasses.replace(cfg, comb_share=share, comb_onset_n=gate_n, comb_carry_scale=bool(carry))
    rate, agree = score(combed)
    report = {"comb_share": share, "comb_onset_n": gate_n, "comb_carry_scale": bool(carry), "pushes_read": pushes,
              "false_alarms_per_min_elsewhere": rate,
              "agreement_near_contact": agree, "kept": rate <= rate_max}
    return (combed if rate <= rate_max else cfg), report


def _alarms(contact: np.ndarray) -> np.ndarray:
    """Sample indices where contact starts."""
    return np.flatnonzero(contact[1:] & ~contact[:-1]) + 1


def _streams(labels, names, sample_rate_hz, near_ms):
    """The labels' gate (idle or cutting in), robot-only grinding, the pushes, the samples within ``near_ms`` of one,
    and the minutes of robot-only grinding farther than that."""
    from phri.models.metrics import distance_to

    fast = np.isin(labels, [names.index(s) for s in ("idle", "cutting_in") if s in names])
    grinding = np.isin(labels, [names.index(s) for s in ("cutting_in", "deformation_release", "stable_cutting")
                                if s in names])
    touch = labels == names.index("collaborative")
    near = distance_to(np.arange(labels.size), np.flatnonzero(touch)) <= near_ms * 1e-3 * sample_rate_hz
    return fast, grinding, touch, near, max(np.count_nonzero(grinding & ~near) / sample_rate_hz / 60.0, 1e-9)


def _score(x, fast, cfg, grinding, touch, near, labels, minutes) -> tuple[float, float]:
    """A detector's false alarms per minute of robot-only grinding far from a push, and its agreement with the
    labels within the pushes' reach."""
    got = detect_contact(x, fast, cfg)
    start = _alarms(got)
    false = start[grinding[start] & ~near[start]]
    edges = near & (labels >= 0)
    agree = float(np.mean(got[edges] == touch[edges])) if edges.any() else 0.0
    return float(false.size / minutes), agree


def calibrate_growth(samples: np.ndarray, labels: np.ndarray, label_names, sample_rate_hz: float,
                     base: ContactDetectorConfig, *, false_alarms_per_min: float = 0.5, near_ms: float = 100.0,
                     thresholds=(50.0, 100.0, 200.0, 400.0, 800.0, 1600.0, 3200.0, 6400.0, 12800.0)
                     ) -> tuple[ContactDetectorConfig, dict[str, Any]]:
    """The growth-matched GLR's threshold (:mod:`phri.models.contact_growth`) beside ``base``'s calibrated CUSUM on
    a labelled training stream (as :func:`calibrate_detector`'s): the smallest of ``thresholds`` whose detector (both
    statistics, ``base``'s force gate) keeps its false alarms on robot-only grinding far from a push within
    ``false_alarms_per_min``; none: ``base`` unchanged (off). Returns ``(config, report)``."""
    names = list(label_names)
    labels = np.asarray(labels)
    fast, grinding, touch, near, minutes = _streams(labels, names, sample_rate_hz, near_ms)
    x = np.ascontiguousarray(samples, dtype=np.float64)
    rows, chosen = [], base
    for h in sorted(thresholds, reverse=True):      # from the highest: the rate grows as the threshold falls
        cfg = dataclasses.replace(base, growth_threshold=float(h))
        rate, agree = _score(x, fast, cfg, grinding, touch, near, labels, minutes)
        rows.append({"growth_threshold": float(h), "false_alarms_per_min_elsewhere": rate,
                     "agreement_near_contact": agree})
        if rate > false_alarms_per_min:
            break
        chosen = cfg
    return chosen, {"candidates": rows, "growth_threshold": chosen.growth_threshold,
                    "false_alarms_per_min_target": float(false_alarms_per_min)}


def calibrate_detector(samples: np.ndarray, labels: np.ndarray, label_names, sample_rate_hz: float, *,
                       false_alarms_per_min: float = 0.5, near_ms: float = 100.0,
                       thresholds=(250.0, 600.0, 1500.0, 4000.0, 10000.0, 25000.0),
                       release_levels=(10.0, 40.0, 150.0, 600.0, 2500.0),
                       base: ContactDetectorConfig | None = None,
                       force_gate_n: tuple[float, float] | None = FORCE_GATE_N,
                       fz_scale: bool = True, learn_hold_s: float = 0.0, comb_gate: bool = False,
                       comb_carry: bool = False) -> tuple[ContactDetectorConfig, dict[str, Any]]:
    """The detector's threshold and release level from a labelled training stream; returns ``(config, report)``.

    ``samples`` ``(n, 6)`` in :data:`DETECTOR_CHANNELS` order, ``labels`` per sample. The gate the online
    classifier gives (idle or cutting in) comes here from the labels. Among the pairs of ``thresholds`` x
    ``release_levels`` whose contact onsets on robot-only grinding farther than ``near_ms`` from any contact
    stay within ``false_alarms_per_min`` per minute of it, the one whose contact estimate agrees most with the
    labels' (on the labelled samples within ``near_ms`` of a contact: the edges of each push, where the
    1 N onset and 0.5 N offset of the ground truth are) is kept; none: the highest threshold. ``report`` has
    every pair's rates and agreement.

    ``force_gate_n`` ``(onset, release)`` (``None``: no gate): the force map is fitted at the labels' edges
    (:func:`fit_force_map`) and, on the pair the grid chose, contact is entered only once the estimate reaches
    ``onset`` and left once it is under ``release``. Then the noise scaling: ``noise_ref_n2`` is the estimate's mean square on the
    robot-only grinding far from any push, and in a stream noisier than that the CUSUM threshold falls by the ratio
    (the same push's whitened statistic is smaller by it), to no less than ``threshold_min``: the candidate one
    below the chosen threshold, if its false alarms stayed within the rate (the scaling moves the threshold by at
    most one step of the grid). It is kept only if the chosen pair's false alarms stay within the rate with it.
    Last, with the gate and ``fz_scale``, the median push's scale from its share of ``fz`` (:func:`fit_fz_share`;
    the release then reads each push in its own newtons).
    With ``learn_hold_s`` (0: off, the rule before), the robot-only learning pauses while the CUSUM is above the
    largest value it reaches on the robot-only grinding far from any push (``learn_hold``, that value as a share of the
    threshold: :mod:`phri.models.contact_hold`), for at most ``learn_hold_s``; kept only if the false alarms stay
    within the rate with it. Last, with the gate and ``comb_gate``, the entry's gate from ``fz``'s per-revolution comb
    (:func:`~phri.models.contact_fz_comb.fit_comb`: its share and gate at the labels' onsets; with ``comb_carry`` the
    push's scale carried across a release), kept only if the false alarms stay within the rate with it.
    """
    names = list(label_names)
    labels = np.asarray(labels)
    base = ContactDetectorConfig(sample_rate_hz=float(sample_rate_hz)) if base is None else base
    fast, grinding, touch, near, minutes = _streams(labels, names, sample_rate_hz, near_ms)
    x = np.ascontiguousarray(samples, dtype=np.float64)
    extra: dict[str, Any] = {}
    if force_gate_n is not None:
        _, squares = ContactDetector(base).run(x, fast, return_residual=True)
        q = fit_force_map(squares, labels, names.index("collaborative"))
        if q:
            f2 = squares @ np.asarray(q)
            quiet = grinding & ~near & ~fast
            t = np.flatnonzero(touch[1:] & ~touch[:-1]) + 1
            e = np.flatnonzero(touch[:-1] & ~touch[1:]) + 1
            extra = {"force_weights": list(q), "noise_ref_n2": float(f2[quiet].mean()) if quiet.any() else 0.0,
                     "estimate_at_onset_n_p10_p50_p90": np.percentile(np.sqrt(f2[t]), [10, 50, 90]).round(3).tolist(),
                     "estimate_at_end_n_p10_p50_p90": np.percentile(np.sqrt(f2[e]), [10, 50, 90]).round(3).tolist()}
            gate = {"force_weights": tuple(q), "onset_force_n": float(force_gate_n[0]),
                    "release_force_n": float(force_gate_n[1])}

    def score(cfg):
        return _score(x, fast, cfg, grinding, touch, near, labels, minutes)

    rows, best, best_agree = [], None, -1.0
    for h in thresholds:
        for r in release_levels:
            cfg = dataclasses.replace(base, threshold=float(h), release_level=float(r))
            rate, agree = score(cfg)
            rows.append({"threshold": float(h), "release_level": float(r), "false_alarms_per_min_elsewhere": rate,
                         "agreement_near_contact": agree})
            if rate <= false_alarms_per_min and agree > best_agree:
                best, best_agree = cfg, agree
    if best is None:
        best = dataclasses.replace(base, threshold=float(max(thresholds)), release_level=float(min(release_levels)))
    chosen: dict[str, Any] = {"threshold": best.threshold, "release_level": best.release_level}
    if extra:       # the gate on top of the statistic's own calibration (chosen with it, the grid preferred a release
        best = dataclasses.replace(best, **gate)    # level of 10 that held contacts on in the online stream)
        extra["with_force_gate"] = dict(zip(("false_alarms_per_min_elsewhere", "agreement_near_contact"), score(best)))
    ok = sorted({row["threshold"] for row in rows if row["false_alarms_per_min_elsewhere"] <= false_alarms_per_min})
    below = [h for h in ok if h < best.threshold]
    if extra.get("noise_ref_n2", 0.0) > 0 and below:
        scaled = dataclasses.replace(best, noise_ref_n2=extra["noise_ref_n2"], threshold_min=float(below[-1]))
        rate, agree = score(scaled)
        extra["noise_scaling"] = {"threshold_min": scaled.threshold_min, "false_alarms_per_min_elsewhere": rate,
                                  "agreement_near_contact": agree, "kept": rate <= false_alarms_per_min}
        if rate <= false_alarms_per_min:
            best = scaled
    if extra and fz_scale:
        _, scale = ContactDetector(best).run(x, fast, return_scale=True)
        share = fit_fz_share(scale, labels, names.index("collaborative"))
        if share > 0:
            best = dataclasses.replace(best, fz_share=share)
            extra["fz_share"] = share
            extra["push_scale_p10_p50_p90"] = np.nanpercentile(scale[touch], [10, 50, 90]).round(3).tolist()
    if learn_hold_s > 0:
        best, extra["learn_hold"] = _learn_hold(x, fast, best, grinding & ~near & ~fast, learn_hold_s, score,
                                                false_alarms_per_min)
    if comb_gate and extra:
        best, extra["comb"] = _comb_gate(x, fast, best, labels, names.index("collaborative"), score, false_alarms_per_min,
                                         comb_carry)
    chosen.update(extra)
    return best, {"candidates": rows, "chosen": chosen,
                  "robot_only_minutes_elsewhere": float(minutes), "false_alarms_per_min_target": float(false_alarms_per_min)}


def detector_for_recording(recording, *, n_passes: int = CALIBRATION_PASSES) -> dict[str, Any] | None:
    """The calibrated detector of a labelled training ``recording`` as the model file stores it, or ``None``
    when the recording lacks a channel of :data:`DETECTOR_CHANNELS` or the ``collaborative`` state; with it the
    release/stable arbiter's setting (:mod:`phri.models.release_arbiter`) and the release observer's
    (:mod:`phri.models.release_observer`), fused after the network beside it."""
    names = tuple(recording.label_names or ())
    if any(c not in recording.channels for c in DETECTOR_CHANNELS) or "collaborative" not in names:
        return None
    sel = recording.select(list(DETECTOR_CHANNELS))
    stop = sel.n_samples
    if recording.episode is not None:       # the first n_passes passes in stream order
        edges = np.flatnonzero(np.diff(np.asarray(recording.episode)) != 0) + 1
        if edges.size >= n_passes:
            stop = int(edges[n_passes - 1])
    x, labels = sel.samples[:stop], recording.labels[:stop]
    config, report = calibrate_detector(x, labels, names, float(recording.sample_rate_hz), learn_hold_s=LEARN_HOLD_S,
                                         comb_gate=COMB_GATE, comb_carry=COMB_CARRY)
    config = dataclasses.replace(config, prime_on_gate=PRIME_ON_GATE)   # the stream's start: not calibrated
    # the release/stable arbiter and the release observer are fused beside the detector (neither is calibrated: the
    # arbiter's margin is the network's jitter, the observer fits each pass's decay online)
    return {"config": dataclasses.asdict(config), "channels": list(DETECTOR_CHANNELS), "calibration": report,
            "release_arbiter": ReleaseArbiterConfig(margin=DEFAULT_MARGIN).to_dict(), **observer_settings()}
