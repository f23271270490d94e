"""Models: the time-series classifiers, the model pipeline, the registry of model kinds, the model file.

Estimators follow scikit-learn's contract on windows ``(n_windows, n_channels,
n_timesteps)``. :class:`StateModel` is the pipeline (windows -> features ->
estimator, one model file); :mod:`~phri.models.registry` declares each model kind
once (:func:`register_model_kind`). See ``docs/models.md`` for the architectures,
the training schedule, the model file and ONNX export, and ``docs/architecture.md``
for adding a model kind.
"""

from phri.models._steps import group_steps, samples_per_step
from phri.models.classifier import LSTMClassifier, LSTMFCNClassifier, NeuralClassifier, RawLSTMClassifier
from phri.models.export import ModelFile, export_onnx, load_model, onnx_max_abs_diff, save_model
from phri.models import kinds as _kinds  # noqa: F401 - registers the built-in model kinds
from phri.models.feature_sets import FeatureSet, feature_set, feature_sets, register_feature_set, registered_feature_set
from phri.models.lstm import LSTMNetwork
from phri.models.lstm_fcn import AttentionLSTM, LSTMFCNNetwork
from phri.models.metrics import accuracy, classification_scores, confusion_matrix
from phri.models.numpy_inference import NumpyLSTM
from phri.models.pipeline import StateModel, load_state_model
from phri.models.registry import (ModelKind, model_kind, model_kinds, register_model_kind, registered_model_kind,
                                  unregister_model_kind)
from phri.models.training import TrainingConfig, TrainingResult, learning_rate_at, train_network

__all__ = ["LSTMClassifier", "LSTMFCNClassifier", "RawLSTMClassifier", "NeuralClassifier", "LSTMNetwork",
           "LSTMFCNNetwork", "AttentionLSTM", "NumpyLSTM", "TrainingConfig", "TrainingResult", "learning_rate_at",
           "train_network", "save_model", "load_model", "ModelFile", "export_onnx", "onnx_max_abs_diff", "group_steps",
           "samples_per_step", "StateModel", "load_state_model", "ModelKind", "model_kind", "model_kinds",
           "register_model_kind", "registered_model_kind", "unregister_model_kind", "accuracy",
           "classification_scores", "confusion_matrix", "FeatureSet", "feature_set", "feature_sets",
           "register_feature_set", "registered_feature_set"]
