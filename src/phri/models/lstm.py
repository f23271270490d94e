"""The LSTM classifier network of Chen et al. 2022, Figure 6: one LSTM layer and two dense layers.

The network only defines the forward pass; the training loop is in
:mod:`phri.models.training` and the scikit-learn estimator in
:mod:`phri.models.classifier`.

Input is a batch of windows ``(batch, channels, timesteps)`` (phri's shape
convention, see :mod:`phri.recording`), read as a sequence of ``timesteps``
steps with ``channels`` inputs each. A window's feature vector laid out as
``(n_features, n_frames)`` therefore enters as ``n_frames`` steps of
``n_features`` inputs; ``n_frames=1`` is a single step holding the whole vector.
With ``samples_per_step=k`` every step holds ``k`` consecutive samples of every
channel instead of one (:func:`group_steps`): the raw-signal LSTM reads a 40 ms
window at 7 kHz as 40 steps of 7 samples rather than 280 steps of one. No
sample is dropped unless the window length is not a multiple of ``k``; then the
oldest ``timesteps mod k`` samples are, so the last step always ends at the
newest sample. The output is one logit per class (softmax is applied by the loss, and by
``predict_proba``).
"""

from __future__ import annotations

import torch
from torch import nn

from phri.models._steps import group_steps

__all__ = ["LSTMNetwork"]


class LSTMNetwork(nn.Module):
    """One LSTM layer, then dense(``dense_size``, ReLU), then dense(``n_classes``) logits.

    Parameters
    ----------
    n_inputs : int
        Inputs per time step (the window's channels, or features per frame).
    n_classes : int
        Number of output logits.
    hidden_size : int
        LSTM units.
    dense_size : int
        Units of the first dense layer.
    dropout : float
        Dropout between the LSTM output and the first dense layer (0 = none).
    samples_per_step : int
        Consecutive samples of each channel one step holds (``n_inputs`` is then
        ``channels * samples_per_step``); 1 = one sample (or frame) a step.

    Examples
    --------
    >>> import torch
    >>> net = LSTMNetwork(n_inputs=7, n_classes=4, hidden_size=16, dense_size=8)
    >>> net(torch.zeros(5, 7, 1)).shape      # 5 windows, 7 features, 1 frame
    torch.Size([5, 4])
    >>> net(torch.zeros(2, 7, 35)).shape     # or 35 frames of 7 features
    torch.Size([2, 4])
    """

    def __init__(self, n_inputs: int, n_classes: int, *, hidden_size: int = 64, dense_size: int = 32,
                 dropout: float = 0.0, samples_per_step: int = 1):
        super().__init__()
        self.samples_per_step = int(samples_per_step)
        self.lstm = nn.LSTM(input_size=n_inputs, hidden_size=hidden_size, num_layers=1, batch_first=True)
        self.dropout = nn.Dropout(dropout)
        self.dense = nn.Linear(hidden_size, dense_size)
        self.out = nn.Linear(dense_size, n_classes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        seq = group_steps(x, self.samples_per_step)  # (batch, steps, channels * samples_per_step)
        outputs, _ = self.lstm(seq)              # (batch, timesteps, hidden)
        last = outputs[:, -1, :]                 # (batch, hidden): state after the newest step
        h = torch.relu(self.dense(self.dropout(last)))  # (batch, dense)
        return self.out(h)                       # (batch, n_classes)
