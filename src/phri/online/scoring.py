"""Scores of a stream of decisions against the true states: continuous, per 1 ms decision.

Every function here reads a :class:`~phri.online.evaluate.DecisionTrace` (the
decisions of one continuous stream, each with the index of its newest sample) and
the recording's per-sample ``labels`` (and ``episode`` ids); nothing runs a model.

per-decision accuracy
    every decision whose newest sample is labelled; a fault decision counts as wrong
    (it is not the true state).
accuracy away from transitions
    the same over the decisions whose newest sample is at least ``away_ms`` (50 ms)
    from every true state change. A change is the first sample of a new labelled or
    unlabelled run, and the first sample of each episode after the first (the stream
    jumps there).
human-contact reaction
    for each true onset of ``collaborative`` (a *join*), the time from its first sample
    to the first *stable* correct decision (the ``k``-th of ``k`` consecutive
    ``collaborative`` decisions inside that run); a run that ends first is a missed join.
false collaborative
    ``collaborative`` decided while the newest sample is robot-only grinding
    (``cutting_in``, ``deformation_release``, ``stable_cutting``), per minute of
    robot-only grinding decisions; split into *near* (the newest sample within
    ``near_ms`` = 100 ms of a sample labelled ``collaborative``: the edges of a push)
    and *elsewhere* (both per minute of the same robot-only time, so they add up).
per-class recall
    per true state, the share of its decisions that name it (faults count as wrong).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from phri.models.metrics import distance_to  # noqa: F401  (re-exported: the scores' distances)
from phri.recording import UNLABELLED

__all__ = [
    "GRINDING_ONLY",
    "HUMAN_STATE",
    "change_points",
    "continuous_scores",
    "distance_to",
    "false_collaborative",
    "human_contact_summary",
    "reaction_times",
    "target_verdicts",
    "TARGETS",
]

#: The robot-only grinding states: a ``collaborative`` decision there is a false human contact.
GRINDING_ONLY = ("cutting_in", "deformation_release", "stable_cutting")
#: The state of human contact.
HUMAN_STATE = "collaborative"
#: What a robot can rely on (issue 21), per scenario: ``(figure, "min" | "max", bound)``. Both false-contact
#: figures have one: a false contact near a push (its edges) is cheaper than one far from any person, not free.
TARGETS: dict[str, tuple[tuple[str, str, float], ...]] = {
    "varied": (("per_decision_accuracy", "min", 0.95), ("accuracy_away_from_transitions", "min", 0.97),
               ("human_reaction_ms_p95", "max", 10.0), ("joins_missed", "max", 0.0),
               ("false_collaborative_per_min_elsewhere", "max", 1.0), ("false_collaborative_per_min_near", "max", 30.0)),
    "paper-setup": (("per_decision_accuracy", "min", 0.98), ("human_reaction_ms_p95", "max", 10.0),
                    ("false_collaborative_per_min_elsewhere", "max", 1.0),
                    ("false_collaborative_per_min_near", "max", 30.0)),
}


def _runs(labels: np.ndarray) -> list[tuple[int, int, int]]:
    """(label, start, stop) of each run of one label, unlabelled runs left out."""
    if labels.size == 0:
        return []
    edges = np.flatnonzero(np.diff(labels)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [labels.size]])
    return [(int(labels[a]), int(a), int(b)) for a, b in zip(starts, stops) if labels[a] != UNLABELLED]


def _percentile(x: Sequence[float], q: float) -> float | None:
    return float(np.percentile(x, q)) if len(x) else None


def reaction_times(trace, labels: np.ndarray, sample_rate_hz: float, *,
                   stable_decisions: int = 3) -> dict[str, dict]:
    """Per transition type ``"a->b"``: n, detected, missed, median/p95/max reaction time and every time, in ms.

    For each true change ``a -> b`` between consecutive labelled runs (at the first
    sample labelled ``b``): the time to the ``stable_decisions``-th of that many
    consecutive decisions ``b`` inside the ``b`` run; a run that ends first is missed.
    """
    k = int(stable_decisions)
    runs = _runs(np.asarray(labels))
    names = trace.label_names
    out: dict[str, dict] = {}
    times: dict[str, list[float]] = {}
    for (a, _, _), (b, start, stop) in itertools.pairwise(runs):
        if a == b:
            continue
        key = f"{names[a]}->{names[b]}"
        lo, hi = np.searchsorted(trace.index, [start, stop])
        hit = trace.label[lo:hi] == b
        streak = np.convolve(hit.astype(np.int64), np.ones(k, np.int64), "full")[:hit.size] if hit.size else hit
        first = np.flatnonzero(streak >= k)
        out.setdefault(key, {"n": 0, "missed": 0})
        out[key]["n"] += 1
        if first.size:
            times.setdefault(key, []).append(1e3 * (trace.index[lo + first[0]] - start) / sample_rate_hz)
        else:
            out[key]["missed"] += 1
    for key, row in out.items():
        ms = times.get(key, [])
        row.update(detected=len(ms), median_ms=_percentile(ms, 50), p95_ms=_percentile(ms, 95),
                   max_ms=max(ms) if ms else None, times_ms=ms)
    return dict(sorted(out.items()))


def human_contact_summary(reaction: dict) -> dict:
    """Reaction times into ``collaborative`` (human contact), pooled over the states it came from."""
    rows = {k: v for k, v in reaction.items() if k.endswith(f"->{HUMAN_STATE}")}
    times = [t for r in rows.values() for t in r.get("times_ms", [])]
    return {"n": sum(r["n"] for r in rows.values()), "missed": sum(r["missed"] for r in rows.values()),
            "detected": len(times), "median_ms": _percentile(times, 50), "p95_ms": _percentile(times, 95),
            "within_10ms": float(np.mean(np.array(times) <= 10.0)) if times else None}


def change_points(labels: np.ndarray, episode: np.ndarray | None = None) -> np.ndarray:
    """Sample indices where a new run starts: the label changes, or a new episode begins (index 0 left out).

    >>> change_points(np.array([0, 0, 1, 1, -1, 1]), np.array([0, 0, 0, 1, 1, 1])).tolist()
    [2, 3, 4, 5]
    """
    labels = np.asarray(labels)
    new = np.diff(labels) != 0
    if episode is not None:
        new |= np.diff(np.asarray(episode)) != 0
    return np.flatnonzero(new) + 1


def false_collaborative(trace, labels: np.ndarray, sample_rate_hz: float, *, near_ms: float = 100.0,
                        episode: np.ndarray | None = None) -> dict:
    """``collaborative`` decided on robot-only grinding: counts, episodes, and per minute near a contact / elsewhere;
    with ``episode`` (per sample) also ``by_pass``: each pass that has any, in stream order, with its decisions near
    and elsewhere and the stream times of its first and last (where in the stream a false contact lies: one held
    through a pass, or a few ms at many pushes' edges).

    >>> from phri.online import Decision
    >>> from phri.online.evaluate import DecisionTrace
    >>> names = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")
    >>> labels, decided = np.repeat([3, 3], 100), [3] * 150 + [4] * 20 + [3] * 30
    >>> ds = [Decision(i / 1e3, i, i, names[k], k, None, False, False, None, 0.0) for i, k in enumerate(decided)]
    >>> out = false_collaborative(DecisionTrace.from_decisions(ds, labels, names, 1e-3, 5), labels, 1000.0,
    ...                           episode=np.repeat([0, 1], 100))
    >>> out["decisions_elsewhere"], out["by_pass"]
    (20, [{'pass': 1, 'decisions_near': 0, 'decisions_elsewhere': 20, 'first_s': 0.15, 'last_s': 0.169}])
    """
    names = trace.label_names
    labels = np.asarray(labels)
    grinding = np.isin(trace.true_label, [names.index(n) for n in GRINDING_ONLY if n in names])
    collab = names.index(HUMAN_STATE) if HUMAN_STATE in names else -2
    false = grinding & (trace.label == collab)
    near = distance_to(trace.index, np.flatnonzero(labels == collab)) <= near_ms * 1e-3 * sample_rate_hz
    minutes = grinding.sum() * trace.hop_s / 60.0
    onsets = int(np.count_nonzero(false[1:] & ~false[:-1]) + (false[0] if false.size else 0))

    def per_minute(n: int) -> float | None:
        return float(n / minutes) if minutes else None

    n_near = int(np.count_nonzero(false & near))
    n_else = int(np.count_nonzero(false & ~near))
    out = {"decisions": int(false.sum()), "episodes": onsets, "robot_only_minutes": float(minutes),
           "per_minute": per_minute(int(false.sum())), "episodes_per_minute": per_minute(onsets),
           "near_contact_ms": float(near_ms), "decisions_near": n_near, "decisions_elsewhere": n_else,
           "per_minute_near": per_minute(n_near), "per_minute_elsewhere": per_minute(n_else)}
    if episode is not None:
        passes = np.asarray(episode)[trace.index][false]
        times, by_near = trace.time_s[false], near[false]
        out["by_pass"] = []
        for e in dict.fromkeys(passes.tolist()):     # stream order
            mine = passes == e
            out["by_pass"].append({"pass": int(e), "decisions_near": int(np.count_nonzero(by_near[mine])),
                                   "decisions_elsewhere": int(np.count_nonzero(~by_near[mine])),
                                   "first_s": round(float(times[mine][0]), 3),
                                   "last_s": round(float(times[mine][-1]), 3)})
    return out


def continuous_scores(trace, labels: np.ndarray, sample_rate_hz: float, *, episode: np.ndarray | None = None,
                      stable_decisions: int = 3, away_ms: float = 50.0, near_ms: float = 100.0) -> dict[str, Any]:
    """The continuous scores of the module docstring, JSON-ready, under the names ``evaluate-online --json`` prints.

    Examples
    --------
    A 100-sample idle run, then 100 samples of contact; one decision per sample, all ``idle``
    until 10 samples after the onset:

    >>> import numpy as np
    >>> from phri.online import Decision
    >>> from phri.online.evaluate import DecisionTrace
    >>> names = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")
    >>> labels = np.repeat([0, 4], 100)
    >>> decided = [0] * 110 + [4] * 90
    >>> ds = [Decision(i / 1e3, i, i, names[k], k, None, False, False, None, 0.0) for i, k in enumerate(decided)]
    >>> s = continuous_scores(DecisionTrace.from_decisions(ds, labels, names, 1e-3, 5), labels, 1000.0)
    >>> s["per_decision_accuracy"], s["accuracy_away_from_transitions"], s["human_reaction_ms_p50"], s["joins_missed"]
    (0.95, 1.0, 12.0, 0)
    """
    labels = np.asarray(labels)
    true, decided = trace.true_label, np.where(trace.fault, UNLABELLED, trace.label)
    labelled = true != UNLABELLED
    right = labelled & (decided == true)
    far = distance_to(trace.index, change_points(labels, episode)) >= away_ms * 1e-3 * sample_rate_hz
    reaction = reaction_times(trace, labels, sample_rate_hz, stable_decisions=stable_decisions)
    human = human_contact_summary(reaction)
    false = false_collaborative(trace, labels, sample_rate_hz, near_ms=near_ms, episode=episode)
    recall = {name: (float(right[true == k].mean()) if np.any(true == k) else None)
              for k, name in enumerate(trace.label_names)}
    latency_us = 1e6 * trace.latency_s[np.isfinite(trace.latency_s)]

    def share(mask: np.ndarray) -> float | None:
        return float(right[mask].mean()) if mask.any() else None

    return {
        "per_decision_accuracy": share(labelled),
        "accuracy_away_from_transitions": share(labelled & far),
        "human_reaction_ms_p50": human["median_ms"],
        "human_reaction_ms_p95": human["p95_ms"],
        "joins_missed": human["missed"],
        "false_collaborative_per_min_elsewhere": false["per_minute_elsewhere"],
        "false_collaborative_per_min_near": false["per_minute_near"],
        "decision_latency_us_p99": _percentile(latency_us, 99),
        "decision_latency_us_p50": _percentile(latency_us, 50),
        "joins": human["n"],
        "per_class_recall": recall,
        "n_scored_decisions": int(labelled.sum()),
        "n_decisions_away_from_transitions": int((labelled & far).sum()),
        "away_from_transitions_ms": float(away_ms),
        "reaction_time": reaction,
        "human_contact": human,
        "false_collaborative": false,
    }


def target_verdicts(summary: dict[str, Any], scenario: str = "varied") -> dict[str, dict]:
    """Per target of ``scenario`` (:data:`TARGETS`; another scenario: ``varied``'s): the bound, the value and
    whether it is met, also by the whole 95 % interval where ``summary`` has ``<figure>_ci95``.

    >>> target_verdicts({"joins_missed": 0, "joins_missed_ci95": [0, 1]})["joins_missed"]
    {'bound': 'max', 'target': 0.0, 'value': 0, 'met': True, 'met_by_ci95': False}
    """
    out = {}
    for key, side, bound in TARGETS.get(scenario, TARGETS["varied"]):
        if key not in summary:
            continue
        value, ci = summary[key], summary.get(f"{key}_ci95")

        def ok(v):
            return None if v is None else bool(v >= bound if side == "min" else v <= bound)

        out[key] = {"bound": side, "target": bound, "value": value, "met": ok(value),
                    "met_by_ci95": None if ci is None else ok(ci[0] if side == "min" else ci[1])}
    return out
