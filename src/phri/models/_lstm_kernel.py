"""A compiled forward pass of one window through a :class:`~phri.models.numpy_inference.NumpyLSTM`'s weights.

The same arithmetic as ``NumpyLSTM`` (float64 on the float32 weights, gates i, f,
g, o, sigmoid as ``0.5 tanh(z / 2) + 0.5``), written as loops so that one window
costs a few microseconds instead of the ~25 of numpy's per-call overhead
(measured in ``benchmarks/bench_online_latency.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from phri.models._numeric import EPS, WINDOW_NORMALIZATIONS

__all__ = ["CompiledLSTM"]

_NORMALIZATIONS = {name: i for i, name in enumerate(WINDOW_NORMALIZATIONS)}  # none 0, center 1, zscore 2
_EPS = EPS


@njit(cache=True, nogil=True)
def _forward(x, mean, scale, norm, spp, w_cat, b, w_dense, b_dense, w_out, b_out, xs, h, c, z, dense,
             out):  # pragma: no cover - compiled
    """``xs`` ``(C, T)``, ``h``, ``c`` ``(H,)``, ``z`` ``(4 H,)``, ``dense`` ``(D,)``: scratch (nothing allocated)."""
    C, T = x.shape
    H = w_cat.shape[1] // 4
    for j in range(C):
        mu = 0.0
        sd = 0.0
        if norm > 0:
            for t in range(T):
                mu += x[j, t]
            mu /= T
            if norm == 2:
                for t in range(T):
                    d = x[j, t] - mu
                    sd += d * d
                sd = np.sqrt(sd / T) + _EPS
        for t in range(T):
            v = x[j, t] - mu
            if norm == 2:
                v = v / sd
            xs[j, t] = (v - mean[j]) / scale[j]
    h[:] = 0.0
    c[:] = 0.0
    first = T % spp                     # the oldest T mod spp samples are dropped (phri.models.lstm.group_steps)
    for step in range(T // spp):
        for q in range(4 * H):
            z[q] = b[q]
        for ch in range(C):
            for j in range(spp):        # input ch * spp + j of the step: channel ch, sample first + step * spp + j
                v = xs[ch, first + step * spp + j]
                for q in range(4 * H):
                    z[q] += v * w_cat[ch * spp + j, q]
        for r in range(H):
            v = h[r]
            for q in range(4 * H):
                z[q] += v * w_cat[C * spp + r, q]
        for k in range(H):
            i_g = 0.5 * np.tanh(0.5 * z[k]) + 0.5
            f_g = 0.5 * np.tanh(0.5 * z[H + k]) + 0.5
            g_g = np.tanh(z[2 * H + k])
            o_g = 0.5 * np.tanh(0.5 * z[3 * H + k]) + 0.5
            c[k] = f_g * c[k] + i_g * g_g
            h[k] = o_g * np.tanh(c[k])
    D = w_dense.shape[1]
    for q in range(D):
        s = b_dense[q]
        for k in range(H):
            s += h[k] * w_dense[k, q]
        dense[q] = 0.0 if s <= 0.0 else s  # ReLU; a NaN stays NaN, as in torch
    K = w_out.shape[1]
    zmax = -np.inf
    for q in range(K):
        s = b_out[q]
        for k in range(D):
            s += dense[k] * w_out[k, q]
        out[q] = s
        zmax = max(zmax, s)
    total = 0.0
    for q in range(K):
        out[q] = np.exp(out[q] - zmax)
        total += out[q]
    for q in range(K):
        out[q] /= total


class CompiledLSTM:
    """Class probabilities of one window from a :class:`~phri.models.numpy_inference.NumpyLSTM`'s weights.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.models import LSTMClassifier, TrainingConfig
    >>> from phri.models.numpy_inference import NumpyLSTM
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(20, 3, 4)); y = (X[:, 0, 0] > 0).astype(int)
    >>> ref = NumpyLSTM.from_estimator(LSTMClassifier(hidden_size=4, dense_size=4, training=TrainingConfig(n_iterations=5)).fit(X, y))
    >>> bool(np.allclose(CompiledLSTM(ref).predict_proba_one(X[0]), ref.predict_proba_one(X[0]), rtol=0, atol=1e-12))
    True
    """

    def __init__(self, net):
        self.net = net
        c = np.ascontiguousarray
        self._args = (c(net.mean.ravel(), dtype=np.float64), c(net.scale.ravel(), dtype=np.float64),
                      _NORMALIZATIONS[net.window_normalization], int(net.samples_per_step),
                      c(net.w_cat, dtype=np.float64),
                      c(net.b, dtype=np.float64), c(net.w_dense, dtype=np.float64), c(net.b_dense, dtype=np.float64),
                      c(net.w_out, dtype=np.float64), c(net.b_out, dtype=np.float64))
        self.n_classes = net.w_out.shape[1]
        H, D = net.w_cat.shape[1] // 4, net.w_dense.shape[1]
        self._scratch = (np.zeros(H), np.zeros(H), np.empty(4 * H), np.empty(D))
        self._xs = np.empty((0, 0))  # (channels, timesteps) of the window; sized on first use

    def predict_proba_one(self, window: np.ndarray) -> np.ndarray:
        """Probabilities ``(n_classes,)`` of one window ``(channels, timesteps)`` (float64)."""
        return self.predict_proba_into(np.asarray(window, dtype=np.float64), np.empty(self.n_classes))

    def predict_proba_into(self, window: np.ndarray, out: np.ndarray) -> np.ndarray:
        """:meth:`predict_proba_one` into ``out`` ``(n_classes,)``; allocates nothing after the first window of
        this shape (``window`` float32 or float64)."""
        if self._xs.shape != window.shape:
            self._xs = np.empty(window.shape)
        h, c, z, d = self._scratch
        _forward(window, *self._args, self._xs, h, c, z, d, out)
        return out
