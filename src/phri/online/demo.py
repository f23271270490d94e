"""The end of ``phri demo``: a labelled recording through a simulated Net F/T into the online classifier.

:func:`online_demo` serves a labelled recording (the demo: freshly simulated grinding) with
:class:`~phri.sensors.netft_sim.NetFTSimulator` on 127.0.0.1 (an ephemeral port) at the
recording's rate, reads it back with :class:`~phri.sensors.netft.NetFTClient`
over RDT/UDP into an :class:`~phri.online.OnlineClassifier` (a :class:`~phri.online.session.StreamSession`,
the workflow of ``phri stream``), and scores the
decisions against the episode's labels (mapped through the RDT sequence numbers).
One status-word fault is injected at 80 % of the stream, so the run also shows
the time to fault over the real chain and the recovery after a clean window.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

from phri._atomic import atomic_path
from phri.models.metrics import accuracy
from phri.online.classifier import OnlineClassifier
from phri.online.evaluate import DecisionTrace, human_contact_summary, reaction_times
from phri.online.faults import FaultConfig, fault_config_for
from phri.online.session import StreamSession
from phri.online.timeline import plot_timeline
from phri.recording import Recording

__all__ = ["online_demo"]


def online_demo(model_path: str | os.PathLike, recording: Recording, out_dir: str | os.PathLike, *,
                seconds: float = 10.0, stable_decisions: int = 3) -> dict:
    """Replay the first ``seconds`` of a labelled ``recording`` through a loopback Net F/T into the online classifier.

    Writes ``online_demo.json`` and ``online_timeline.png`` to ``out_dir``; returns the
    summary: input rate, latency, lag, lost packets, accuracy, reaction times per
    transition (median / p95, ms), human-contact reactions and the time to fault.
    """
    from phri.models import load_state_model
    from phri.sensors import (
        FaultInjection,
        NetFTClient,
        NetFTSimulator,
        sensor_range_of,
    )

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rec = recording
    model = load_state_model(model_path)
    # the monitor's range is the recorded sensor's (the simulated one saturates at 580 N in z), not a default
    base = FaultConfig(recovery_samples=max(FaultConfig().recovery_samples, int(model.n_timesteps_in_)))
    clf = OnlineClassifier(model, fault_config=fault_config_for(sensor_range_of(rec.metadata) or {}, base))
    seed = rec.metadata.get("seed")
    n_rows = round(seconds * rec.sample_rate_hz)
    if rec.n_samples > n_rows:
        rec = dataclasses.replace(rec, samples=rec.samples[:n_rows], time_s=rec.time_s[:n_rows],
                                  episode=rec.episode[:n_rows], labels=rec.labels[:n_rows])
    fault_at = int(0.8 * rec.n_samples)
    start: dict = {}
    sim = NetFTSimulator(rec, faults=FaultInjection(status_words={fault_at: 0x80000000}),
                         on_stream_start=lambda t, sample, seq: start.update(sample=sample, seq=seq))
    with sim, NetFTClient(*sim.address, rate_hz=rec.sample_rate_hz) as client:
        client.start()
        run = StreamSession(clf, client, seconds=seconds + 3.0, idle_stop_s=0.5).run().run
    first_sample, first_seq = start.get("sample", 0), start.get("seq", 1)
    rows = [first_sample + d.sequence - first_seq for d in run.decisions]
    decisions = [dataclasses.replace(d, index=int(min(max(r, 0), rec.n_samples - 1))) for d, r in zip(run.decisions, rows)]
    trace = DecisionTrace.from_decisions(decisions, rec.labels, rec.label_names, clf.hop_s, len(clf.classes_))
    scored = (trace.true_label >= 0) & ~trace.fault
    reaction = reaction_times(trace, rec.labels, rec.sample_rate_hz, stable_decisions=stable_decisions)
    faulted = [d for d, r in zip(decisions, rows) if d.fault and r >= fault_at]
    stats = run.summary()
    summary = {
        "seconds": float(rec.duration_s), "seed": seed, "model": str(model_path), "path": clf.path_.name,
        "n_samples_received": run.n_samples, "n_samples_sent": int(rec.n_samples),
        "input_rate_hz": stats["input_rate_hz"], "decision_rate_hz": stats["decision_rate_hz"],
        "latency_us": stats["latency_us"], "lag_ms": stats["lag_ms"], "lost_packets": run.lost_packets,
        "accuracy": accuracy(trace.true_label[scored], trace.label[scored]),
        "stable_decisions": int(stable_decisions), "reaction_time": reaction,
        "human_contact": human_contact_summary(reaction),
        "time_to_fault_ms": (1e3 * (faulted[0].index - fault_at) / rec.sample_rate_hz) if faulted else None,
        "fault_reasons": stats["fault_reasons"], "fault_range": list(clf.fault_config.wrench_range),
    }
    with atomic_path(out / "online_demo.json", overwrite=True) as tmp:
        tmp.write_text(json.dumps(summary, indent=2, default=str))
    plot_timeline(trace, out / "online_timeline.png", seconds=None,
                  title=f"simulated Net F/T -> online classifier ({clf.path_.name}), seed {seed}")
    return summary
