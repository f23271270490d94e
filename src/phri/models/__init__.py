"""Neural time-series classifiers for grinding state recognition (Chen et al. 2022; Karim et al. 2018).

Estimators follow scikit-learn's contract on windows ``(n_windows, n_channels,
n_timesteps)``; see ``docs/models.md`` for the architectures, the training
schedule, the model file and ONNX export.
"""

from phri.models._steps import group_steps, samples_per_step
from phri.models.classifier import LSTMClassifier, LSTMFCNClassifier, RawLSTMClassifier
from phri.models.export import ModelFile, export_onnx, load_model, onnx_max_abs_diff, save_model
from phri.models.lstm import LSTMNetwork
from phri.models.lstm_fcn import AttentionLSTM, LSTMFCNNetwork
from phri.models.numpy_inference import NumpyLSTM
from phri.models.training import TrainingConfig, TrainingResult, learning_rate_at, train_network

__all__ = ["LSTMClassifier", "LSTMFCNClassifier", "RawLSTMClassifier", "LSTMNetwork", "LSTMFCNNetwork",
           "AttentionLSTM", "NumpyLSTM", "TrainingConfig", "TrainingResult", "learning_rate_at", "train_network",
           "save_model", "load_model", "ModelFile", "export_onnx", "onnx_max_abs_diff", "group_steps", "samples_per_step"]
