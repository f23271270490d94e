"""The numpy arithmetic every inference path shares: window normalisation, standardisation, softmax.

One copy, used by the estimators (:mod:`phri.models.classifier`), the numpy forward pass
(:mod:`phri.models.numpy_inference`) and the online torch path. The torch twin of the
normalisation is :class:`phri.models.classifier.Preprocess` (a module, so that it is part of the
saved and exported network); the compiled kernel (:mod:`phri.models._lstm_kernel`) repeats it
inside numba, which cannot call these.
"""

from __future__ import annotations

import numpy as np

__all__ = ["EPS", "WINDOW_NORMALIZATIONS", "window_normalize", "channel_mean_std", "standardize", "softmax"]

#: Added to a window's standard deviation before dividing by it.
EPS = 1e-8
WINDOW_NORMALIZATIONS = ("none", "center", "zscore")


def window_normalize(X: np.ndarray, how: str) -> np.ndarray:
    """Per-window, per-channel normalisation along the last axis (time): ``"none"``, ``"center"``
    (subtract the mean) or ``"zscore"`` (also divide by the standard deviation + :data:`EPS`)."""
    if how == "none":
        return X
    X = X - X.mean(axis=-1, keepdims=True)
    if how == "zscore":
        X = X / (X.std(axis=-1, keepdims=True) + EPS)
    return X


def channel_mean_std(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each channel's mean and standard deviation over the windows and time of ``X`` ``(n, channels, timesteps)``,
    float64: ``X.mean(axis=(0, 2))`` and ``X.std(axis=(0, 2))``, on the channels-last 2-D view, the squared
    deviations summed a block of rows at a time. (``X.std`` makes a deviation array as large as ``X``: on a context
    model's (200000, 300, 1) training features a fresh 480 MB, whose pages the system zeroes first, 1.6-3 s.)

    >>> X = np.arange(12.0).reshape(2, 2, 3)
    >>> [a.tolist() for a in channel_mean_std(X)] == [X.mean(axis=(0, 2)).tolist(), X.std(axis=(0, 2)).tolist()]
    True
    """
    Z = np.moveaxis(np.asarray(X, dtype=np.float64), 1, -1).reshape(-1, X.shape[1])
    mean = Z.mean(axis=0)
    squares = np.zeros_like(mean)
    for a in range(0, Z.shape[0], _ROWS):
        d = Z[a:a + _ROWS] - mean
        squares += np.einsum("ij,ij->j", d, d)
    return mean, np.sqrt(squares / max(Z.shape[0], 1))


_ROWS = 4096    # rows of deviations at a time in channel_mean_std (a few MB)


def standardize(X: np.ndarray, mean: np.ndarray, scale: np.ndarray, how: str = "none") -> np.ndarray:
    """:func:`window_normalize`, then the per-channel standardisation ``(x - mean) / scale``;
    ``mean``/``scale`` broadcast against ``X`` ``(..., channels, timesteps)`` (shape ``(channels, 1)``)."""
    return (window_normalize(X, how) - mean) / scale


def softmax(logits: np.ndarray) -> np.ndarray:
    """Softmax over the last axis, float64, shifted by the maximum so that it never overflows.

    >>> softmax(np.array([[0.0, 0.0], [1000.0, 0.0]])).round(3).tolist()
    [[0.5, 0.5], [1.0, 0.0]]
    """
    z = np.array(logits, dtype=np.float64)
    z -= z.max(axis=-1, keepdims=True)
    np.exp(z, out=z)
    z /= z.sum(axis=-1, keepdims=True)
    return z
