"""Models: the time-series classifiers, the model pipeline, the registry of model kinds, the model file.

Estimators follow scikit-learn's contract on windows ``(n_windows, n_channels,
n_timesteps)``. :class:`StateModel` is the pipeline (windows -> features ->
estimator, one model file); :mod:`~phri.models.registry` declares each model kind
once (:func:`register_model_kind`). See ``docs/models.md`` for the architectures,
the training schedule, the model file and ONNX export, and ``docs/architecture.md``
for adding a model kind.

The names below are imported on first use (PEP 562): ``import phri.models.registry`` (the kind names, for
``--help``) loads neither torch nor scikit-learn.
"""

from __future__ import annotations

from phri._lazy import lazy_names

_LAZY = {
    "group_steps": "phri.models._steps", "samples_per_step": "phri.models._steps",
    "LSTMClassifier": "phri.models.classifier", "LSTMFCNClassifier": "phri.models.classifier",
    "NeuralClassifier": "phri.models.classifier", "RawLSTMClassifier": "phri.models.classifier",
    "ModelFile": "phri.models.export", "export_onnx": "phri.models.export", "load_model": "phri.models.export",
    "onnx_max_abs_diff": "phri.models.export", "save_model": "phri.models.export",
    "FeatureSet": "phri.models.feature_sets", "feature_set": "phri.models.feature_sets",
    "feature_sets": "phri.models.feature_sets", "register_feature_set": "phri.models.feature_sets",
    "registered_feature_set": "phri.models.feature_sets",
    "LSTMNetwork": "phri.models.lstm", "AttentionLSTM": "phri.models.lstm_fcn", "LSTMFCNNetwork": "phri.models.lstm_fcn",
    "accuracy": "phri.models.metrics", "classification_scores": "phri.models.metrics",
    "confusion_matrix": "phri.models.metrics", "NumpyLSTM": "phri.models.numpy_inference",
    "StateModel": "phri.models.pipeline", "load_state_model": "phri.models.pipeline",
    "ModelKind": "phri.models.registry", "model_kind": "phri.models.registry", "model_kinds": "phri.models.registry",
    "register_model_kind": "phri.models.registry", "registered_model_kind": "phri.models.registry",
    "unregister_model_kind": "phri.models.registry",
    "TrainingConfig": "phri.models.training", "TrainingResult": "phri.models.training",
    "learning_rate_at": "phri.models.training", "train_network": "phri.models.training",
}

__all__ = ["LSTMClassifier", "LSTMFCNClassifier", "RawLSTMClassifier", "NeuralClassifier", "LSTMNetwork",
           "LSTMFCNNetwork", "AttentionLSTM", "NumpyLSTM", "TrainingConfig", "TrainingResult", "learning_rate_at",
           "train_network", "save_model", "load_model", "ModelFile", "export_onnx", "onnx_max_abs_diff", "group_steps",
           "samples_per_step", "StateModel", "load_state_model", "ModelKind", "model_kind", "model_kinds",
           "register_model_kind", "registered_model_kind", "unregister_model_kind", "accuracy",
           "classification_scores", "confusion_matrix", "FeatureSet", "feature_set", "feature_sets",
           "register_feature_set", "registered_feature_set"]

__getattr__, __dir__ = lazy_names("phri.models", globals(), _LAZY)
