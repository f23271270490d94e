"""The online classifier's decision path compiled before a live stream, on a copy (the classifier is untouched).

numba compiles a kernel at its first call (or loads it from its cache); on a fresh install that is seconds
inside the first blocks, where a live sensor's data would pile up. :func:`warm_up` runs a copy of the
classifier over a synthetic stream that takes every compiled step it would run (faults, features, network,
detector). :class:`~phri.online.classifier.OnlineClassifier` calls it at construction (``warm_up=True``).
"""

from __future__ import annotations

import copy

import numpy as np

from phri.sensors.base import SampleBlock

__all__ = ["warm_up"]


def warm_up(classifier, *, n_hops: int = 16) -> None:
    """Compile ``classifier``'s decision path: a copy decides on a synthetic stream; ``classifier`` is untouched.

    The copy takes a window and ``n_hops`` hops of small random forces on an even clock, one hop per block,
    then one non-finite sample and its recovery, then, in one last block, another non-finite sample and its
    recovery, so every compiled step (and each block length) it would run is ready before the first real sample.
    """
    twin = copy.deepcopy(classifier)
    twin.reset()
    hop, clean = classifier.hop_samples, classifier.n_timesteps + n_hops * classifier.hop_samples
    recovery = classifier.fault_config.recovery_samples
    recovered = clean + recovery + n_hops * hop
    n = recovered + recovery + 2 * hop  # the last block: a fault and its recovery
    X = np.random.default_rng(0).normal(0.0, 0.5, (n, len(classifier.channels_)))
    X[[clean, recovered]] = np.nan
    t = np.arange(n) / classifier.sample_rate_hz
    for a in [*range(0, recovered, hop), recovered]:
        b = min(a + hop, recovered) if a < recovered else n
        twin.update(SampleBlock(time_s=t[a:b].copy(), samples=X[a:b].copy(), sequence=np.arange(a, b),
                                status=np.zeros(b - a, np.uint32), receive_time_s=float(t[b - 1]),
                                channels=classifier.channels_))
