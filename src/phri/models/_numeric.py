"""The numpy arithmetic every inference path shares: window normalisation, standardisation, softmax.

One copy, used by the estimators (:mod:`phri.models.classifier`), the numpy forward pass
(:mod:`phri.models.numpy_inference`) and the online torch path. The torch twin of the
normalisation is :class:`phri.models.classifier.Preprocess` (a module, so that it is part of the
saved and exported network); the compiled kernel (:mod:`phri.models._lstm_kernel`) repeats it
inside numba, which cannot call these.
"""

from __future__ import annotations

import numpy as np

__all__ = ["EPS", "WINDOW_NORMALIZATIONS", "window_normalize", "standardize", "softmax"]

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
