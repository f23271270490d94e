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

from phri.models.contact_detector import DETECTOR_CHANNELS, ContactDetectorConfig, detect_contact

__all__ = ["CALIBRATION_PASSES", "calibrate_detector", "detector_for_recording"]

#: Training passes the calibration runs on (the first ones; each candidate pair streams them once).
CALIBRATION_PASSES = 30


def _alarms(contact: np.ndarray) -> np.ndarray:
    """Sample indices where contact starts."""
    return np.flatnonzero(contact[1:] & ~contact[:-1]) + 1


def calibrate_detector(samples: np.ndarray, labels: np.ndarray, label_names, sample_rate_hz: float, *,
                       false_alarms_per_min: float = 0.5, near_ms: float = 100.0,
                       thresholds=(250.0, 600.0, 1500.0, 4000.0, 10000.0, 25000.0),
                       release_levels=(10.0, 40.0, 150.0, 600.0, 2500.0),
                       base: ContactDetectorConfig | None = None) -> tuple[ContactDetectorConfig, dict[str, Any]]:
    """The detector's threshold and release level from a labelled training stream; returns ``(config, report)``.

    ``samples`` ``(n, 6)`` in :data:`DETECTOR_CHANNELS` order, ``labels`` per sample. The gate the online
    classifier gives (idle or cutting in) comes here from the labels. Among the pairs of ``thresholds`` x
    ``release_levels`` whose contact onsets on robot-only grinding farther than ``near_ms`` from any contact
    stay within ``false_alarms_per_min`` per minute of it, the one whose contact estimate agrees most with the
    labels' (on the labelled samples within ``near_ms`` of a contact: the edges of each push, where the
    1 N onset and 0.5 N offset of the ground truth are) is kept; none: the highest threshold. ``report`` has
    every pair's rates, agreement and onset/offset timing against the labels.
    """
    from phri.models.metrics import distance_to

    names = list(label_names)
    labels = np.asarray(labels)
    base = ContactDetectorConfig(sample_rate_hz=float(sample_rate_hz)) if base is None else base
    fast = np.isin(labels, [names.index(s) for s in ("idle", "cutting_in") if s in names])
    grinding = np.isin(labels, [names.index(s) for s in ("cutting_in", "deformation_release", "stable_cutting")
                                if s in names])
    touch = labels == names.index("collaborative")
    near = distance_to(np.arange(labels.size), np.flatnonzero(touch)) <= near_ms * 1e-3 * sample_rate_hz
    edges = near & (labels >= 0)
    minutes = max(np.count_nonzero(grinding & ~near) / sample_rate_hz / 60.0, 1e-9)
    x = np.ascontiguousarray(samples, dtype=np.float64)
    rows, best, best_agree = [], None, -1.0
    for h in thresholds:
        for r in release_levels:
            cfg = dataclasses.replace(base, threshold=float(h), release_level=float(r))
            got = detect_contact(x, fast, cfg)
            start = _alarms(got)
            false = start[grinding[start] & ~near[start]]
            agree = float(np.mean(got[edges] == touch[edges])) if edges.any() else 0.0
            row = {"threshold": float(h), "release_level": float(r),
                   "false_alarms_per_min_elsewhere": float(false.size / minutes), "agreement_near_contact": agree}
            rows.append(row)
            if row["false_alarms_per_min_elsewhere"] <= false_alarms_per_min and agree > best_agree:
                best, best_agree = cfg, agree
    if best is None:
        best = dataclasses.replace(base, threshold=float(max(thresholds)), release_level=float(min(release_levels)))
    return best, {"candidates": rows, "chosen": {"threshold": best.threshold, "release_level": best.release_level},
                  "robot_only_minutes_elsewhere": float(minutes), "false_alarms_per_min_target": float(false_alarms_per_min)}


def detector_for_recording(recording, *, n_passes: int = CALIBRATION_PASSES) -> dict[str, Any] | None:
    """The calibrated detector of a labelled training ``recording`` as the model file stores it, or ``None``
    when the recording lacks a channel of :data:`DETECTOR_CHANNELS` or the ``collaborative`` state."""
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
    config, report = calibrate_detector(x, labels, names, float(recording.sample_rate_hz))
    return {"config": dataclasses.asdict(config), "channels": list(DETECTOR_CHANNELS), "calibration": report}
