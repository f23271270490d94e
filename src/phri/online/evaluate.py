"""The online classifier on continuous episodes: every 1 ms decision scored, reaction times, time to fault.

A labelled recording is streamed through an :class:`~phri.online.OnlineClassifier`
in blocks (:func:`stream_recording`) - the episodes back to back, as one
continuous stream, not pre-cut windows - and each decision is scored against the
label of its newest sample (:class:`DecisionTrace`). :func:`evaluate_online` reports
the continuous scores of :mod:`phri.online.scoring` (per-decision accuracy, accuracy
away from transitions, human-contact reaction and missed joins, false
``collaborative`` near a contact and elsewhere, per-class recall, reaction times per
transition), the decision latency, and the time to fault: :func:`time_to_fault`
injects a sensor failure and measures the time from it to the first fault decision.

Each pass streams through a :class:`~phri.online.session.StreamSession` (the workflow of ``phri stream``:
:func:`~phri.online.runner.run_stream`), from a replay of the pass on a simulated host clock: every block
gets ``receive_time_s`` equal to its newest sample's time, so the scores do not depend on the machine's
speed. The decision latency is the one thing measured on the host: the wall time from the block leaving
the source to its decisions being handed on (the ``OnlineClassifier.update`` call: fault monitor,
features, model; and the loop's bookkeeping of that block), on whatever core the process runs.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from phri.models.metrics import classification_scores
from phri.online.classifier import START_UP_SOURCE, OnlineClassifier
from phri.online.scoring import (
    GRINDING_ONLY,
    continuous_scores,
    human_contact_summary,
    reaction_times,
    target_verdicts,
)
from phri.online.intervals import DEFAULT_RESAMPLES, bootstrap_ci95
from phri.recording import UNLABELLED, WRENCH_CHANNELS, Recording
from phri.sensors.base import SampleBlock, SourceStats

__all__ = [
    "DEFAULT_TEST_PASSES",
    "FAILURES",
    "GRINDING_ONLY",
    "DecisionTrace",
    "evaluate_online",
    "human_contact_summary",
    "reaction_times",
    "stream_recording",
    "time_to_fault",
]

FAILURES = ("nan", "saturation", "status", "sequence_gap", "stale")
#: Passes ``phri grinding evaluate-online`` streams by default: 10 passes hold under a minute of robot-only
#: grinding, too little for a figure per minute of it (issue 21).
DEFAULT_TEST_PASSES = 40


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
    latency_s: np.ndarray       # host seconds from a sample's arrival to its decision (see stream_recording)
    label_names: tuple[str, ...]
    hop_s: float
    source: np.ndarray | None = None  # which model made each decision (Decision.source)

    @classmethod
    def from_decisions(cls, decisions: Sequence, true_labels: np.ndarray | None, label_names: Sequence[str],
                       hop_s: float, n_classes: int, latency_s: np.ndarray | None = None) -> DecisionTrace:
        """``latency_s`` (one per decision) replaces the decisions' own ``latency_s`` when given."""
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
                   latency_s=(np.fromiter((d.latency_s for d in decisions), float, n) if latency_s is None
                              else np.asarray(latency_s, dtype=float)), label_names=tuple(label_names),
                   hop_s=float(hop_s), source=np.array([getattr(d, "source", "") for d in decisions], dtype=object))

    @property
    def n_decisions(self) -> int:
        return self.index.size


def _arrays(recording: Recording) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from phri.sensors.replay import _continuous_time

    n = recording.n_samples
    return (_continuous_time(recording), recording.select(WRENCH_CHANNELS).samples.copy(),
            np.arange(n, dtype=np.int64), np.zeros(n, np.uint32))


class _SampleClockReplay:
    """A pass's wrench as a sample source on a simulated host clock: a block arrives at its newest sample's time.

    As fast as it is read (``realtime`` False); ``read_done_s`` is the host time (``perf_counter``) the newest
    block left :meth:`read_block`, from which :class:`_HandedOnLatency` measures each decision's latency.
    """

    realtime = False
    channels = WRENCH_CHANNELS

    def __init__(self, time_s, wrench, sequence, status, *, sample_rate_hz: float, block_size: int):
        self._arrays = (time_s, wrench, sequence, status)
        self.sample_rate_hz = float(sample_rate_hz)
        self.block_size = int(block_size)
        self._next = 0
        self.read_done_s = 0.0

    @property
    def exhausted(self) -> bool:
        return self._next >= self._arrays[2].size

    def read_block(self, timeout_s: float | None = None) -> SampleBlock | None:
        if self.exhausted:
            return None
        time_s, wrench, sequence, status = self._arrays
        a = self._next
        b = self._next = min(a + self.block_size, sequence.size)
        block = SampleBlock(time_s=time_s[a:b], samples=wrench[a:b], sequence=sequence[a:b], status=status[a:b],
                            receive_time_s=float(time_s[b - 1]))
        self.read_done_s = time.perf_counter()
        return block

    def stats(self) -> SourceStats:
        return SourceStats(n_samples=self._next)

    def close(self) -> None:
        self._next = self._arrays[2].size

    def __iter__(self) -> Iterator[SampleBlock]:
        while (block := self.read_block()) is not None:
            yield block


class _HandedOnLatency:
    """A decision sink that keeps, per decision, the host seconds from its block leaving the source to here."""

    def __init__(self, source: _SampleClockReplay):
        self.source = source
        self.latency_s: list[float] = []

    def publish(self, block: SampleBlock, decisions: Sequence) -> None:
        dt = time.perf_counter() - self.source.read_done_s
        self.latency_s.extend([dt] * len(decisions))

    def close(self) -> None:
        pass


def stream_recording(classifier: OnlineClassifier, recording: Recording, *, block_size: int = 7) -> DecisionTrace:
    """Stream ``recording`` (its episodes back to back) through ``classifier`` (reset first) in blocks.

    The stream is a :class:`~phri.online.session.StreamSession` on a replay of the recording's wrench whose
    blocks arrive at their newest sample's time (no log). Each decision's ``latency_s`` in the trace is the
    wall time from its block leaving the replay to its decisions reaching the session's sinks (the
    ``update`` call that produced it, and the loop's bookkeeping): with the simulated host clock, the
    classifier's own latency (arrival to decision) would be meaningless.
    """
    from phri.online.session import StreamSession

    classifier.reset()
    source = _SampleClockReplay(*_arrays(recording), sample_rate_hz=recording.sample_rate_hz, block_size=block_size)
    latency = _HandedOnLatency(source)
    result = StreamSession(classifier, source, idle_stop_s=None, sinks=[latency]).run()
    if result.sink_errors:  # the latency sink cannot fail; if it did, the latencies would be misaligned
        raise RuntimeError(f"the latency sink failed: {result.sink_errors}")
    return DecisionTrace.from_decisions(result.run.decisions, recording.labels,
                                        recording.label_names or classifier.label_names_, classifier.hop_s,
                                        len(classifier.classes_), latency_s=np.array(latency.latency_s))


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
    at = recording.n_samples // 2 if at_s is None else round(at_s * recording.sample_rate_hz)
    t, w, seq, st = _arrays(recording)
    warm = max(0, at - 4 * classifier.fault_config.recovery_samples)  # enough clean stream before the failure
    t, w, seq, st = t[warm:], w[warm:], seq[warm:], st[warm:]
    at -= warm
    t_fail = float(t[at])

    def replay(*arrays) -> _SampleClockReplay:
        return _SampleClockReplay(*arrays, sample_rate_hz=recording.sample_rate_hz, block_size=block_size)

    if failure == "stale":  # the stream stops before sample `at`
        for block in replay(t[:at], w[:at], seq[:at], st[:at]):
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
    for block in replay(t, w, seq, st):
        for d in classifier.update(block):
            if d.fault and d.time_s >= t_fail:
                return d.time_s - t_fail
    return None


def evaluate_online(classifier: OnlineClassifier, recording: Recording, *, stable_decisions: int = 3,
                    block_size: int = 7, failures: Sequence[str] = FAILURES, away_ms: float = 50.0,
                    near_ms: float = 100.0, n_resamples: int = DEFAULT_RESAMPLES,
                    scenario: str = "varied", causal_ceiling: Callable[[Recording], dict | None] | None = None,
                    resample: bool = False) -> tuple[dict, DecisionTrace]:
    """All the measures of the module docstring on ``recording``; returns ``(summary, trace)``.

    ``summary`` is JSON-ready: the keys of :func:`phri.online.scoring.continuous_scores`
    (``per_decision_accuracy``, ``accuracy_away_from_transitions``, ``human_reaction_ms_p50``,
    ``human_reaction_ms_p95``, ``joins_missed``, ``false_collaborative_per_min_elsewhere``,
    ``false_collaborative_per_min_near``, ``decision_latency_us_p99``, ...), plus ``accuracy``
    over the non-fault decisions with its ``coverage``, and ``time_to_fault_ms``; beside each
    figure its 95 % interval ``<figure>_ci95`` from ``n_resamples`` bootstrap streams of whole passes
    (:func:`phri.online.intervals.bootstrap_ci95`; 0: none), ``start_up_model_share`` (the share of decisions
    the start-up model made; the start-up is scored like every other decision), and ``targets``: each of
    ``scenario``'s targets (:data:`phri.online.scoring.TARGETS`) with its verdict. ``release_stable_accuracy``:
    the decisions right on the samples labelled release or stable, beside ``causal_ceiling_release_stable``: an
    oracle's on the same samples, from ``causal_ceiling(recording)`` (the scenario's oracle, e.g.
    :func:`phri.grinding.ceiling.causal_ceiling_release_stable`: this module stays scenario-free; ``None``: not
    measured).
    A recording at another rate than the model's is an error (as in ``stream``) unless ``resample``: then it is
    resampled onto the model's grid first and ``resampled_from_hz`` says from what.
    """
    resampled_from = None
    if resample and recording.sample_rate_hz != classifier.sample_rate_hz:   # a sensor at another rate: onto the model's grid
        resampled_from = float(recording.sample_rate_hz)
        recording = recording.resampled(classifier.sample_rate_hz)
    classifier.check_source(recording)  # the rate check of `stream`: a 5 kHz recording is no 7 kHz stream
    trace = stream_recording(classifier, recording, block_size=block_size)
    score_kwargs = {"stable_decisions": stable_decisions, "away_ms": away_ms, "near_ms": near_ms}
    scores = continuous_scores(trace, recording.labels, recording.sample_rate_hz, episode=recording.episode,
                               **score_kwargs)
    start_up = trace.source == START_UP_SOURCE
    scores["start_up_model_share"] = float(start_up.mean()) if trace.n_decisions else None
    if n_resamples and recording.episode is not None:
        scores.update(bootstrap_ci95(trace, recording.labels, recording.sample_rate_hz, recording.episode,
                                     n_resamples=n_resamples, extra={"start_up_model_share": (start_up, _mean)},
                                     **score_kwargs))
    labelled = (trace.true_label != UNLABELLED)
    scored = labelled & ~trace.fault
    non_fault = classification_scores(trace.true_label[scored], trace.label[scored], trace.label_names)
    summary = {
        **scores,
        "n_decisions": trace.n_decisions,
        **_decision_rates(trace, recording),
        "accuracy": non_fault["accuracy"],
        "accuracy_per_state": {name: c["recall"] if c["support"] else None for name, c in non_fault["per_class"].items()},
        "coverage": float(scored.sum() / labelled.sum()) if labelled.any() else None,
        "fault_decisions": int(trace.fault.sum()),
        "stable_decisions": int(stable_decisions),
        "time_to_fault_ms": {f: _ms(time_to_fault(classifier, recording, f, block_size=block_size)) for f in failures},
        "n_samples": int(recording.n_samples),
        "duration_s": float(recording.duration_s),
        "n_episodes": len(recording.episodes),
    }
    pair = np.isin(trace.true_label, [trace.label_names.index(n) for n in ("deformation_release", "stable_cutting")
                                      if n in trace.label_names])
    summary["release_stable_accuracy"] = float(np.mean(trace.label[pair] == trace.true_label[pair])) if pair.any() else None
    ceiling = causal_ceiling(recording) if causal_ceiling is not None else None   # the scenario's oracle, if given
    summary["causal_ceiling_release_stable"] = None if ceiling is None else ceiling["accuracy"]
    summary["causal_ceiling"] = ceiling
    summary["resampled_from_hz"] = resampled_from
    summary["targets"] = target_verdicts(summary, scenario)
    classifier.reset()
    return summary, trace


def _decision_rates(trace: DecisionTrace, recording: Recording) -> dict:
    """Decisions per second of the stream's own clock, measured (not ``1 / hop``): over the whole recording and
    per minute of it (the sample clock: the stream is replayed faster than real time)."""
    duration_s = recording.n_samples / float(recording.sample_rate_hz)
    minute = np.floor((trace.index / float(recording.sample_rate_hz)) / 60.0).astype(np.int64)
    n_minutes = max(1, int(np.ceil(duration_s / 60.0)))
    counts = np.bincount(minute, minlength=n_minutes)[:n_minutes].astype(float)
    seconds = np.minimum(60.0, duration_s - 60.0 * np.arange(n_minutes))
    return {"decision_rate_hz": trace.n_decisions / duration_s if duration_s > 0 else 0.0,
            "decision_rate_hz_per_minute": (counts / seconds).tolist()}
def _mean(x: np.ndarray) -> float | None:
    return float(np.mean(x)) if x.size else None


def _ms(seconds: float | None) -> float | None:
    return None if seconds is None else 1e3 * float(seconds)
