"""How the ground-truth labels of a recording behave in time: flips per minute and run lengths per state.

A label that flips in 10-60 ms runs inside one process phase is flicker a sensor cannot see; these
statistics make it visible (``phri grinding label-stats``, and docs/grinding-simulator.md for the figures
before and after the hysteresis rule).
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from phri.grinding.labels import GRINDING_STATES
from phri.recording import UNLABELLED, WRENCH_CHANNELS, Recording

__all__ = ["label_runs", "label_statistics", "plot_label_rules"]

#: Runs shorter than this are counted apart: shorter than a person or a process phase can be told apart by.
SHORT_RUN_MS = 100.0


def label_runs(labels: np.ndarray, episode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Maximal runs of one label inside one episode: ``(label per run, length per run in samples)``.

    >>> label_runs(np.array([0, 0, 1, 1, 1, 1, 2]), np.array([0, 0, 0, 0, 1, 1, 1]))
    (array([0, 1, 1, 2]), array([2, 2, 2, 1]))
    """
    labels = np.asarray(labels)
    episode = np.asarray(episode)
    if labels.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    edges = np.flatnonzero((np.diff(labels) != 0) | (np.diff(episode) != 0)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [labels.size]])
    return labels[starts].astype(np.int64), (stops - starts).astype(np.int64)


def label_statistics(recording: Recording) -> dict:
    """Flips per minute and, per state (and unlabelled), time share, run count, median run and runs < 100 ms.

    A flip is a change of label between two consecutive samples of one episode (to or from unlabelled counts).
    Returns a JSON-ready dict::

        {"minutes": ..., "flips_per_min": ...,
         "states": {name: {"share", "runs", "median_run_ms", "runs_under_100ms", "time_in_runs_under_100ms"}}}
    """
    rate = recording.sample_rate_hz
    run_label, run_len = label_runs(recording.labels, recording.episode)
    n_episodes = np.unique(recording.episode).size
    minutes = recording.n_samples / rate / 60.0
    short = SHORT_RUN_MS * rate / 1000.0
    names = list(recording.label_names) + ["(unlabelled)"]
    states = {}
    for k, name in enumerate(names):
        value = UNLABELLED if k == len(names) - 1 else k
        lengths = run_len[run_label == value]
        total = int(lengths.sum())
        states[name] = {
            "share": total / max(recording.n_samples, 1),
            "runs": int(lengths.size),
            "median_run_ms": float(np.median(lengths) / rate * 1000.0) if lengths.size else 0.0,
            "runs_under_100ms": int(np.sum(lengths < short)),
            "time_in_runs_under_100ms": float(lengths[lengths < short].sum() / total) if total else 0.0,
        }
    return {"minutes": minutes, "flips_per_min": (run_len.size - n_episodes) / minutes if minutes else 0.0,
            "states": states}


def plot_label_rules(config, path: str | os.PathLike, *, seed: int = 0, episode: int = 0, overwrite: bool = True) -> None:
    """One simulated pass labelled by both rules, to PNG: panel "episode 0" the legacy rule, "episode 1" hysteresis.

    ``config`` is a :class:`~phri.grinding.GrindingConfig`; the pass is episode ``episode`` of
    ``simulate(config, seed=seed)`` (the labels are the only difference between the panels).
    """
    from phri.grinding.simulate import simulate_episode
    from phri.plots import plot_states

    child = np.random.SeedSequence(seed).spawn(episode + 1)[episode]
    eps = [simulate_episode(dataclasses.replace(config, label_rule=rule), np.random.default_rng(child))
           for rule in ("legacy", "hysteresis")]
    rec = Recording.concatenate([
        Recording(samples=ep.wrench, sample_rate_hz=config.sample_rate_hz, channels=WRENCH_CHANNELS,
                  labels=ep.labels, label_names=GRINDING_STATES, episode=np.full(ep.n_samples, k, dtype=np.int64))
        for k, ep in enumerate(eps)])
    plot_states(rec, path, channel="fz_n", episodes=[0, 1], overwrite=overwrite)
