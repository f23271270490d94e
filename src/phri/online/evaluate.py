"""The online classifier on continuous episodes: accuracy, reaction time, false human decisions, time to fault.

A labelled recording is streamed through an :class:`~phri.online.OnlineClassifier`
in blocks (:func:`stream_recording`) - the episodes back to back, as one
continuous stream, not pre-cut windows - and each decision is scored against the
label of its newest sample (:class:`DecisionTrace`). :func:`evaluate_online` reports:

accuracy
    of the non-fault decisions whose newest sample is labelled (``coverage``: the
    fraction of labelled decisions that are not faults).
reaction time
    for each true state change ``a -> b`` (consecutive labelled runs; the change
    is at the first sample labelled ``b``), the time from that sample to the
    first *stable* correct decision: the ``stable_decisions``-th of that many
    consecutive decisions ``b`` inside the run. A run that ends first is *missed*.
    Median and p95 per transition type, over the detected ones.
false collaborative
    decisions ``collaborative`` while the newest sample is robot-only grinding
    (``cutting_in``, ``deformation_release``, ``stable_cutting``), per minute of
    such decisions; and the number of such episodes of one or more in a row.
time to fault
    :func:`time_to_fault` injects a sensor failure and measures the time from it to
    the first fault decision.

Blocks get ``receive_time_s`` equal to their newest sample's time: the host clock
is simulated, so the results do not depend on the machine's speed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Sequence

import numpy as np

from phri.models.metrics import classification_scores
from phri.online.classifier import OnlineClassifier
from phri.recording import UNLABELLED, WRENCH_CHANNELS, Recording
from phri.sensors.base import SampleBlock

__all__ = ["DecisionTrace", "stream_recording", "evaluate_online", "reaction_times", "time_to_fault", "FAILURES",
           "human_contact_summary",
           "GRINDING_ONLY"]

FAILURES = ("nan", "saturation", "status", "sequence_gap", "stale")
GRINDING_ONLY = ("cutting_in", "deformation_release", "stable_cutting")


@dataclasses.dataclass(frozen=True, eq=False)
class DecisionTrace:
    """The decisions of one stream as arrays, with the true label of each decision's newest sample.

    ``label`` and ``true_label`` index ``label_names``; ``label`` is -1 on a fault,
    ``true_label`` -1 where the sample is unlabelled.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.online import Decision
    >>> ds = [Decision(i / 1e3, i, i, "idle", 0, np.array([0.9, 0.1]), False, False, None, 0.0) for i in (6, 13)]
    >>> tr = DecisionTrace.from_decisions(ds, np.array([0] * 10 + [1] * 10), ("idle", "cutting_in"), 1e-3, 2)
    >>> tr.n_decisions, tr.true_label.tolist(), tr.label.tolist()
    (2, [0, 1], [0, 0])
    """

    time_s: np.ndarray
    index: np.ndarray
    label: np.ndarray
    fault: np.ndarray
    probabilities: np.ndarray  # (n, n_classes); NaN on faults
    true_label: np.ndarray
    latency_s: np.ndarray
    label_names: tuple[str, ...]
    hop_s: float

    @classmethod
    def from_decisions(cls, decisions: Sequence, true_labels: np.ndarray | None, label_names: Sequence[str],
                       hop_s: float, n_classes: int) -> DecisionTrace:
        n = len(decisions)
        index = np.fromiter((d.index for d in decisions), np.int64, n)
        probs = np.full((n, n_classes), np.nan)
        for i, d in enumerate(decisions):
            if d.probabilities is not None:
                probs[i] = d.probabilities
        true = np.full(n, UNLABELLED, np.int64) if true_labels is None else np.asarray(true_labels)[index]
        return cls(time_s=np.fromiter((d.time_s for d in decisions), float, n), index=index,
                   label=np.fromiter((d.label for d in decisions), np.int64, n),
                   fault=np.fromiter((d.fault for d in decisions), bool, n), probabilities=probs, true_label=true,
                   latency_s=np.fromiter((d.latency_s for d in decisions), float, n), label_names=tuple(label_names),
                   hop_s=float(hop_s))

    @property
    def n_decisions(self) -> int:
        return self.index.size


def _arrays(recording: Recording) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from phri.sensors.replay import _continuous_time

    n = recording.n_samples
    return (_continuous_time(recording), recording.select(WRENCH_CHANNELS).samples.copy(),
            np.arange(n, dtype=np.int64), np.zeros(n, np.uint32))


def _blocks(time_s, wrench, sequence, status, block_size: int) -> Iterator[SampleBlock]:
    for a in range(0, sequence.size, block_size):
        b = min(a + block_size, sequence.size)
        yield SampleBlock(time_s=time_s[a:b], samples=wrench[a:b], sequence=sequence[a:b], status=status[a:b],
                          receive_time_s=float(time_s[b - 1]))


def stream_recording(classifier: OnlineClassifier, recording: Recording, *, block_size: int = 7) -> DecisionTrace:
    """Stream ``recording`` (its episodes back to back) through ``classifier`` (reset first) in blocks."""
    classifier.reset()
    decisions = []
    for block in _blocks(*_arrays(recording), block_size):
        decisions.extend(classifier.update(block))
    return DecisionTrace.from_decisions(decisions, recording.labels, recording.label_names or classifier.label_names_,
                                        classifier.hop_s, len(classifier.classes_))


def _runs(labels: np.ndarray) -> list[tuple[int, int, int]]:
    """(label, start, stop) of each run of one label, unlabelled runs left out."""
    if labels.size == 0:
        return []
    edges = np.flatnonzero(np.diff(labels)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [labels.size]])
    return [(int(labels[a]), int(a), int(b)) for a, b in zip(starts, stops) if labels[a] != UNLABELLED]


def _percentile(x: list[float], q: float) -> float | None:
    return float(np.percentile(x, q)) if x else None


def reaction_times(trace: DecisionTrace, labels: np.ndarray, sample_rate_hz: float, *,
                   stable_decisions: int = 3) -> dict[str, dict]:
    """Per transition type ``"a->b"``: n, detected, missed, median/p95/max reaction time and every time, in ms.

    See the module docstring for the definitions.
    """
    k = int(stable_decisions)
    runs = _runs(np.asarray(labels))
    names = trace.label_names
    out: dict[str, dict] = {}
    times: dict[str, list[float]] = {}
    for (a, _, _), (b, start, stop) in zip(runs[:-1], runs[1:]):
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
    rows = {k: v for k, v in reaction.items() if k.endswith("->collaborative")}
    times = [t for r in rows.values() for t in r.get("times_ms", [])]
    return {"n": sum(r["n"] for r in rows.values()), "missed": sum(r["missed"] for r in rows.values()),
            "detected": len(times), "median_ms": float(np.median(times)) if times else None,
            "p95_ms": float(np.percentile(times, 95)) if times else None,
            "within_10ms": float(np.mean(np.array(times) <= 10.0)) if times else None}


def _false_collaborative(trace: DecisionTrace) -> dict:
    names = trace.label_names
    grinding = np.isin(trace.true_label, [names.index(n) for n in GRINDING_ONLY if n in names])
    collab = names.index("collaborative") if "collaborative" in names else -2
    false = grinding & (trace.label == collab)
    minutes = grinding.sum() * trace.hop_s / 60.0
    onsets = int(np.count_nonzero(false[1:] & ~false[:-1]) + (false[0] if false.size else 0))
    return {"decisions": int(false.sum()), "episodes": onsets, "robot_only_minutes": float(minutes),
            "per_minute": float(false.sum() / minutes) if minutes else None,
            "episodes_per_minute": float(onsets / minutes) if minutes else None}


def time_to_fault(classifier: OnlineClassifier, recording: Recording, failure: str, *, at_s: float | None = None,
                  block_size: int = 7, gap_samples: int = 5) -> float | None:
    """Seconds from an injected sensor failure to the first fault decision (``None``: never).

    ``failure``: ``"nan"`` (one NaN sample), ``"saturation"`` (a sample at 10x the range),
    ``"status"`` (a non-zero status word), ``"sequence_gap"`` (``gap_samples`` lost),
    ``"stale"`` (the stream stops; the classifier is polled with ``predict(now_s)`` every
    0.1 ms of the simulated host clock). It happens at ``at_s`` (default: mid-recording).
    """
    if failure not in FAILURES:
        from phri.errors import PhriInputError
        raise PhriInputError("failure", failure, f"one of {list(FAILURES)}")
    classifier.reset()
    at = recording.n_samples // 2 if at_s is None else int(round(at_s * recording.sample_rate_hz))
    t, w, seq, st = _arrays(recording)
    warm = max(0, at - 4 * classifier.fault_config.recovery_samples)  # enough clean stream before the failure
    t, w, seq, st = t[warm:], w[warm:], seq[warm:], st[warm:]
    at -= warm
    t_fail = float(t[at])
    if failure == "stale":  # the stream stops before sample `at`
        for block in _blocks(t[:at], w[:at], seq[:at], st[:at], block_size):
            classifier.update(block)
        last = float(t[at - 1])
        for step in range(1, 100_000):
            now = last + 1e-4 * step
            if classifier.predict(now_s=now).fault:
                return now - t_fail
        return None
    if failure == "nan":
        w[at, 2] = np.nan
    elif failure == "saturation":
        w[at] = 10.0 * np.asarray(classifier.fault_config.wrench_range)
    elif failure == "status":
        st[at] = 0x80000000
    else:
        keep = np.ones(seq.size, bool)
        keep[at:at + gap_samples] = False
        t, w, seq, st = t[keep], w[keep], seq[keep], st[keep]
    for block in _blocks(t, w, seq, st, block_size):
        for d in classifier.update(block):
            if d.fault and d.time_s >= t_fail:
                return d.time_s - t_fail
    return None


def evaluate_online(classifier: OnlineClassifier, recording: Recording, *, stable_decisions: int = 3,
                    block_size: int = 7, failures: Sequence[str] = FAILURES) -> tuple[dict, DecisionTrace]:
    """All the measures of the module docstring on ``recording``; returns ``(summary, trace)``.

    ``summary`` is JSON-ready.
    """
    trace = stream_recording(classifier, recording, block_size=block_size)
    reaction = reaction_times(trace, recording.labels, recording.sample_rate_hz, stable_decisions=stable_decisions)
    labelled = (trace.true_label != UNLABELLED)
    scored = labelled & ~trace.fault
    scores = classification_scores(trace.true_label[scored], trace.label[scored], trace.label_names)
    per_state = {name: c["recall"] if c["support"] else None for name, c in scores["per_class"].items()}
    summary = {
        "n_decisions": trace.n_decisions,
        "decision_rate_hz": 1.0 / trace.hop_s,
        "accuracy": scores["accuracy"],
        "accuracy_per_state": per_state,
        "coverage": float(scored.sum() / labelled.sum()) if labelled.any() else None,
        "fault_decisions": int(trace.fault.sum()),
        "stable_decisions": int(stable_decisions),
        "reaction_time": reaction,
        "human_contact": human_contact_summary(reaction),
        "false_collaborative": _false_collaborative(trace),
        "time_to_fault_ms": {f: _ms(time_to_fault(classifier, recording, f, block_size=block_size)) for f in failures},
        "n_samples": int(recording.n_samples),
        "duration_s": float(recording.duration_s),
        "n_episodes": int(len(recording.episodes)),
    }
    classifier.reset()
    return summary, trace


def _ms(seconds: float | None) -> float | None:
    return None if seconds is None else 1e3 * float(seconds)
