"""The built-in model kinds: the paper's LSTM, the LSTM-FCN, the raw-signal LSTM, the MiniRocket peer and
phri's recommended causal-context MLP.

Each is registered by name in :mod:`phri.models.registry` (:data:`~phri.models.registry.BUILT_IN_KINDS`:
``"phri.models.kinds:LSTM"`` ...), so listing the kinds (``phri train --help``) never imports this module
and torch; the first use of a kind imports it.
"""

from __future__ import annotations

from phri.models.classifier import LSTMClassifier, LSTMFCNClassifier, RawLSTMClassifier
from phri.models.context import MLP_PATHS, ContextMLPClassifier, fit_context_model
from phri.models.minirocket import MiniRocketClassifier
from phri.models.one_window import LSTM_PATHS, torch_network
from phri.models.registry import ModelKind

__all__ = ["CONTEXT", "LSTM", "LSTM_FCN", "MINIROCKET", "RAW_LSTM"]

LSTM = ModelKind(
    name="lstm", estimator=LSTMClassifier, reads="features", online=LSTM_PATHS,
    description="the paper's LSTM (one LSTM layer, two dense layers) on the selected features")
LSTM_FCN = ModelKind(
    name="lstm-fcn", estimator=LSTMFCNClassifier, reads="features", online={"torch": torch_network},
    keeps=("hidden_size",),   # Karim et al.'s 8 LSTM cells, whatever a table sets for the LSTMs
    description="LSTM-FCN (Karim et al. 2018): attention LSTM beside three conv blocks, on the selected features")
RAW_LSTM = ModelKind(
    name="raw-lstm", estimator=RawLSTMClassifier, reads="raw", online=LSTM_PATHS,
    description="the paper's Table 5 baseline: the same LSTM on the raw samples, no feature extraction")
MINIROCKET = ModelKind(
    name="minirocket", estimator=MiniRocketClassifier, reads="raw", extra="aeon",
    description="aeon's MiniRocket on the raw samples (the peer of the Table 5 runs; stored as plain arrays)")
CONTEXT = ModelKind(
    name="context", estimator=ContextMLPClassifier, reads="context", online=MLP_PATHS,
    fit_recording=fit_context_model,
    description="phri's recommended model: causal multi-scale context (5 ms ... 2 s, six axes) into a small MLP")
