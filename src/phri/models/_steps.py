"""How a window's samples become LSTM steps; shared by the torch network and its numpy twins (no torch import)."""

from __future__ import annotations

import math

from phri.errors import PhriInputError

__all__ = ["group_steps", "samples_per_step"]


def samples_per_step(step_ms: float, sample_rate_hz: float) -> int:
    """Samples in ``step_ms`` of signal at ``sample_rate_hz``, at least one (``step_ms=0``: one sample a step).

    >>> samples_per_step(1.0, 7000.0), samples_per_step(0.0, 7000.0)
    (7, 1)
    """
    if not isinstance(step_ms, (int, float)) or isinstance(step_ms, bool) or not math.isfinite(step_ms) or step_ms < 0:
        raise PhriInputError("raw_step_ms", step_ms, "a finite duration in ms >= 0 (0: one sample per LSTM step)")
    return max(1, round(step_ms * sample_rate_hz / 1000.0))


def group_steps(x, samples_per_step: int):
    """Windows ``(batch, channels, T)`` -> steps ``(batch, T // k, channels * k)``, newest samples kept.

    Input ``c * k + j`` of step ``s`` is channel ``c``'s sample ``r + s * k + j``
    with ``r = T mod k`` (the oldest ``r`` samples are dropped). Works on torch
    tensors and numpy arrays alike (``k = 1`` is a plain transpose).

    >>> import numpy as np
    >>> group_steps(np.arange(10).reshape(1, 2, 5), 2)[0].tolist()   # channel 0: 0..4, channel 1: 5..9
    [[1, 2, 6, 7], [3, 4, 8, 9]]
    """
    k = int(samples_per_step)
    batch, channels, T = x.shape
    x = x[:, :, T % k:]
    if hasattr(x, "unflatten"):                                             # a torch tensor
        return x.transpose(1, 2) if k == 1 else x.unflatten(2, (T // k, k)).permute(0, 2, 1, 3).flatten(2)
    return x.reshape(batch, channels, T // k, k).transpose(0, 2, 1, 3).reshape(batch, T // k, channels * k)
