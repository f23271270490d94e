"""One-window predictors for the online classifier: the network's input of one window in, probabilities out.

Each builder takes a fitted estimator and returns an object with
``predict_proba_one(x) -> (n_classes,)`` float64, ``x`` the network's input of one
window (``(n_features, n_frames)`` or ``(channels, n_timesteps)``). A model kind lists
the builders it supports, fastest first, in :attr:`phri.models.ModelKind.online`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from phri.models._numeric import softmax

__all__ = ["TorchOneWindow", "numpy_lstm", "compiled_lstm", "torch_network", "LSTM_PATHS"]


class TorchOneWindow:
    """The fitted torch network, eager, in ``torch.inference_mode``, one window at a time (any
    :class:`~phri.models.classifier.NeuralClassifier`)."""

    def __init__(self, estimator: Any):
        self.network = estimator.network_

    def predict_proba_one(self, x: np.ndarray) -> np.ndarray:
        import torch

        with torch.inference_mode():
            z = self.network(torch.from_numpy(np.ascontiguousarray(x[None], dtype=np.float32)))[0]
        return softmax(z.double().numpy())


def numpy_lstm(estimator: Any):
    """:class:`~phri.models.numpy_inference.NumpyLSTM` (LSTM networks only; ``PhriInputError`` otherwise)."""
    from phri.models.numpy_inference import NumpyLSTM

    return NumpyLSTM.from_estimator(estimator)


def compiled_lstm(estimator: Any):
    """:class:`~phri.models._lstm_kernel.CompiledLSTM`: the numpy LSTM's arithmetic compiled with numba."""
    from phri.models._lstm_kernel import CompiledLSTM

    return CompiledLSTM(numpy_lstm(estimator))


def torch_network(estimator: Any) -> TorchOneWindow:
    return TorchOneWindow(estimator)


#: The paths of an LSTM kind, fastest first.
LSTM_PATHS = {"numba": compiled_lstm, "numpy": numpy_lstm, "torch": torch_network}
