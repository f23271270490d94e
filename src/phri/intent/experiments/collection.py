"""The 50 Hz logger of the closed loop: episodes sampled every k-th tick into one
:class:`~phri.recording.Recording` (one episode id per episode), and the paper's data collection (each intended
motion run once under one outer loop: :func:`collect`). The 1-D slide's channels are
:data:`~phri.intent.experiments.closed_loop.CHANNELS`; the 2-D arm's logger calls :func:`logged_recording` with its own.
"""

from __future__ import annotations

import numpy as np

from phri.intent.config import IntentConfig
from phri.intent.control.rbf_network import RBFNetworkRegressor
from phri.intent.experiments.closed_loop import CHANNELS, EpisodeResult, run_episode
from phri.intent.experiments.motions import IntendedMotion
from phri.recording import Recording

__all__ = ["collect", "logged_recording", "to_recording"]


def logged_recording(episodes: list[tuple[np.ndarray, np.ndarray]], step: int, sample_rate_hz: float,
                     channels: tuple[str, ...], metadata: dict) -> Recording:
    """Every ``step``-th tick of each episode's ``(time_s (n,), samples (n, n_channels))``, as a logger at
    ``sample_rate_hz`` records it, into one Recording with one episode id per episode."""
    parts, times, ids = [], [], []
    sl = slice(step - 1, None, step)
    for i, (time_s, samples) in enumerate(episodes):
        parts.append(samples[sl])
        times.append(time_s[sl])
        ids.append(np.full(parts[-1].shape[0], i))
    return Recording(np.concatenate(parts), sample_rate_hz, channels, time_s=np.concatenate(times),
                     episode=np.concatenate(ids), metadata=metadata)


def to_recording(episodes: list[EpisodeResult], sample_rate_hz: float, metadata: dict) -> Recording:
    """Sample episodes at ``sample_rate_hz`` (every k-th tick, as a 50 Hz logger) into one Recording."""
    step = int(round(episodes[0].rate_hz / sample_rate_hz)) if episodes else 1
    columns = [(ep.time_s, np.column_stack([ep.f_measured_n, ep.x_m, ep.v_m_per_s, ep.v_intended_m_per_s, ep.x_intended_m,
                                            ep.v_ref_m_per_s])) for ep in episodes]
    return logged_recording(columns, step, sample_rate_hz, CHANNELS, metadata)


def collect(config: IntentConfig, motions: list[IntendedMotion], rng: np.random.Generator,
            network: RBFNetworkRegressor | None = None, metadata: dict | None = None) -> tuple[Recording, list[EpisodeResult]]:
    """Run each motion once; the 50 Hz Recording and the 1 kHz episodes."""
    episodes = [run_episode(config, m, rng, network) for m in motions]
    meta = {"source": "phri.intent.experiments.closed_loop", "method": episodes[0].method if episodes else "",
            "motions": [m.name for m in motions], **(metadata or {})}
    return to_recording(episodes, config.collection.sample_rate_hz, meta), episodes
