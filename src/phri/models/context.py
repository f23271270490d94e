"""phri's recommended recognition model: causal multi-scale context into a small MLP (issue 11, part 5).

At each decision the network reads the context features of the newest sample
(:mod:`phri.features.context`: each channel's level and spread over 5 ms ... 2 s
and the newest level relative to each slower one, all causal and O(1) per sample
online) and a two-hidden-layer MLP gives the class probabilities. The pieces fit
phri's contracts:

* :class:`ContextMLPClassifier` is a :class:`~phri.models.NeuralClassifier`, so the
  model file, ONNX export and :class:`~phri.models.StateModel` take it unchanged;
* the feature set ``"context"`` (:mod:`phri.models.feature_sets`) gives the
  pipeline :class:`~phri.features.context.ContextFeatures` and the online classifier
  its streaming twin; the model's window is the context length (2 s);
* :class:`CompiledMLP` is the one-window forward pass compiled with numba (the
  online fast path), :class:`NumpyMLP` the same arithmetic in numpy;
* :func:`fit_context_model` trains it from a labelled recording: the features at
  balanced training instants come from one causal pass over the stream
  (:func:`~phri.features.context.causal_context`), so no 2 s window is ever
  materialised (14,000 samples x 6 channels each).

See ``docs/models.md`` ("The recommended model").
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from numba import njit
from torch import nn

from phri.contract import wrench_convention_of
from phri.errors import PhriInputError
from phri.features.context import CONTEXT_LADDER_MS, CONTEXT_MS, causal_context
from phri.models._numeric import softmax
from phri.models.classifier import NeuralClassifier
from phri.models.training import TrainingConfig

__all__ = [
    "MLP_PATHS",
    "START_UP_MS",
    "RETARE_PIECE_S",
    "START_UP_RETARE",
    "CompiledMLP",
    "ContextMLP",
    "ContextMLPClassifier",
    "NumpyMLP",
    "draw_instants",
    "fit_context_model",
    "retared",
]


#: The start-up model's context, ms: horizons 5, 20 and 100 ms (the ladder below it), blind for 100 ms only.
START_UP_MS = 100.0

#: The start-up model's training tarings (:func:`retared`): each training pass is shifted by an offset uniform in
#: +-0.6 N on each force and +-0.01 N m on each torque. A recording is tared once, so every pass of a training
#: recording shares one residual bias, and a 100 ms context reads little but absolute levels: trained on one taring,
#: it read an idle tool under another as a person's push (docs/models.md, "The start-up model across tarings"). The
#: range is twice the residual after one taring that ``phri.grinding`` draws (+-0.3 N, +-5 mN m: the sensor's, not
#: fitted to any score): two tarings differ by up to twice it.
START_UP_RETARE = (0.6, 0.01)

#: The longest stretch :func:`retared` gives one taring, s: a pass longer than it (or a recording of one long episode)
#: is cut into pieces no longer than it. Above every simulated pass (5.7-12.9 s in the 240-pass files).
RETARE_PIECE_S = 30.0


class ContextMLP(nn.Module):
    """``(batch, n_features, 1)`` standardised features -> ``hidden_sizes`` ReLU layers -> logits ``(batch, n_classes)``."""

    def __init__(self, n_inputs: int, n_classes: int, hidden_sizes: Sequence[int] = (64, 32), dropout: float = 0.3):
        super().__init__()
        layers: list[nn.Module] = []
        width = n_inputs
        for h in hidden_sizes:
            layers += [nn.Linear(width, int(h)), nn.ReLU()] + ([nn.Dropout(dropout)] if dropout > 0 else [])
            width = int(h)
        layers.append(nn.Linear(width, n_classes))
        self.layers = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:        # (batch, n_features, 1)
        return self.layers(x.flatten(1))                        # (batch, n_classes)


class ContextMLPClassifier(NeuralClassifier):
    """A small MLP on one feature vector per window (``X``: ``(n, n_features, 1)`` or ``(n, n_features)``).

    Per-feature standardisation is learnt in ``fit`` (:class:`~phri.models.NeuralClassifier`);
    training is :func:`phri.models.train_network` (Adam, mini-batches, time-based decay). The
    defaults (two layers of 64 and 32, dropout 0.3) were chosen on 7 of the training passes held
    out for validation (``docs/models.md``); without dropout the network memorises the passes.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = np.concatenate([rng.normal(-1, 0.3, (40, 3)), rng.normal(1, 0.3, (40, 3))])
    >>> from phri.models import TrainingConfig
    >>> training = TrainingConfig(n_iterations=60, learning_rate=3e-3, lr_decay=1e-3, batch_size=512)
    >>> clf = ContextMLPClassifier(hidden_sizes=(8,), training=training).fit(X, [0] * 40 + [1] * 40)
    >>> clf.score(X, [0] * 40 + [1] * 40)
    1.0
    """

    #: 12,000 steps of 512 at lr 3e-3, decay 1e-3 (docs/models.md: 4,000 until issue 21 measured the network
    #: under-trained on 240 passes)
    default_training = TrainingConfig(n_iterations=12000, learning_rate=3e-3, lr_decay=1e-3, batch_size=512)

    def __init__(self, *, hidden_sizes: tuple[int, ...] = (64, 32), dropout: float = 0.3,
                 class_prior: Sequence[float] | None = None, training: TrainingConfig | None = None,
                 random_state: int | None = 0):
        self.hidden_sizes = hidden_sizes
        self.dropout = dropout
        self.class_prior = class_prior
        self.training = training
        self.random_state = random_state

    def fit(self, X: Any, y: Any) -> ContextMLPClassifier:
        """Train (:meth:`NeuralClassifier.fit`), then shift the output bias by ``log(class_prior)``.

        A network trained on balanced classes gives posteriors under a uniform prior; adding the log
        of the classes' frequencies where it will decide (``class_prior``, in ``classes_`` order) to
        its logits gives the posteriors under that prior - the Bayes decision for per-decision
        accuracy. It is part of the weights, so every inference path (torch, ONNX, numba) has it.
        """
        super().fit(X, y)
        if self.class_prior is not None:
            prior = np.asarray(self.class_prior, dtype=np.float64)
            if prior.shape != self.classes_.shape or not np.all(np.isfinite(prior)) or np.any(prior <= 0):
                raise PhriInputError("class_prior", self.class_prior,
                                     f"{self.classes_.size} positive class frequencies, in classes_ order {self.classes_.tolist()}")
            last = [m for m in self.network_.network.layers if isinstance(m, nn.Linear)][-1]
            with torch.no_grad():
                last.bias += torch.as_tensor(np.log(prior / prior.sum()), dtype=last.bias.dtype, device=last.bias.device)
        return self

    def _build_network(self, n_channels: int, n_timesteps: int, n_classes: int) -> tuple[nn.Module, dict[str, Any]]:
        if n_timesteps != 1:
            raise PhriInputError("X.shape", f"{n_timesteps} steps", "one feature vector per window (n, n_features, 1)")
        sizes = [int(h) for h in self.hidden_sizes]
        if not sizes or min(sizes) < 1:
            raise PhriInputError("hidden_sizes", self.hidden_sizes, "one or more positive layer widths")
        kwargs = {"n_inputs": n_channels, "n_classes": n_classes, "hidden_sizes": sizes, "dropout": float(self.dropout)}
        return self._network_from_kwargs(kwargs), kwargs

    def _network_from_kwargs(self, kwargs: dict[str, Any]) -> nn.Module:
        return ContextMLP(**kwargs)


# -- one-window predictors --------------------------------------------------------------------------------
class NumpyMLP:
    """The fitted network's forward pass in numpy float64: standardise, ReLU layers, softmax."""

    def __init__(self, estimator: Any):
        net = estimator.network_
        if not isinstance(net.network, ContextMLP):
            raise PhriInputError("estimator", type(estimator).__name__, "a fitted ContextMLPClassifier")
        sd = {k: v.detach().cpu().double().numpy() for k, v in net.state_dict().items()}
        self.mean = sd["preprocess.mean"].ravel()
        self.scale = sd["preprocess.scale"].ravel()
        linear = [m for m in net.network.layers if isinstance(m, nn.Linear)]
        self.weights = [m.weight.detach().cpu().double().numpy().copy() for m in linear]   # (out, in)
        self.biases = [m.bias.detach().cpu().double().numpy().copy() for m in linear]

    def logits(self, x: np.ndarray) -> np.ndarray:
        h = (np.asarray(x, dtype=np.float64).ravel() - self.mean) / self.scale
        for k, (W, b) in enumerate(zip(self.weights, self.biases)):
            h = W @ h + b
            if k < len(self.weights) - 1:
                h = np.maximum(h, 0.0)
        return h

    def predict_proba_one(self, x: np.ndarray) -> np.ndarray:
        return softmax(self.logits(x))


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def _mlp_forward(x, mean, scale, flat, shapes, scratch, out):  # pragma: no cover - compiled
    """Layers packed in ``flat`` (W row-major then b, per layer; ``shapes`` (n_layers, 2) = (out, in));
    ``scratch`` ``(2, widest layer)``: the layers' values, alternating rows (nothing allocated); ``x`` the
    features, flat or ``(n_features, 1)`` (C-contiguous). Each row's dot product runs on 1-D views with
    reassociation allowed, so it vectorises (~5x faster at 426 inputs; the sums' order changes the result by
    ~1e-15; no-NaN assumptions are not made and the ReLU keeps a NaN, so a non-finite feature gives a non-finite
    output, which the online classifier faults on, as torch and numpy do)."""
    x = x.reshape(x.size)                   # a view
    n_in = x.size
    a = 0                                   # the row of scratch holding the current layer's input
    first = scratch[0]
    for i in range(n_in):
        first[i] = (x[i] - mean[i]) / scale[i]
    o = 0
    n_layers = shapes.shape[0]
    n_out = n_in
    for k in range(n_layers):
        n_out, n_in = shapes[k, 0], shapes[k, 1]
        src = scratch[a]
        dst = scratch[1 - a]
        bias = o + n_out * n_in
        for r in range(n_out):
            w = flat[o + r * n_in:o + (r + 1) * n_in]
            acc = 0.0
            for c in range(n_in):
                acc += w[c] * src[c]
            acc += flat[bias + r]
            dst[r] = 0.0 if k < n_layers - 1 and acc <= 0.0 else acc  # ReLU; a NaN stays NaN, as in torch
        o += n_out * n_in + n_out
        a = 1 - a
    res = scratch[a]
    m = -np.inf
    for r in range(n_out):
        m = max(m, res[r])
    total = 0.0
    for r in range(n_out):
        out[r] = np.exp(res[r] - m)
        total += out[r]
    for r in range(n_out):
        out[r] /= total


class CompiledMLP:
    """:class:`NumpyMLP`'s arithmetic compiled with numba for one window (the fast path).

    :meth:`predict_proba_into` allocates nothing (the online classifier's 1 ms path).
    """

    def __init__(self, estimator: Any):
        ref = NumpyMLP(estimator)
        self.mean, self.scale = ref.mean, ref.scale
        self.flat = np.concatenate([np.concatenate([W.ravel(), b]) for W, b in zip(ref.weights, ref.biases)])
        self.shapes = np.array([W.shape for W in ref.weights], dtype=np.int64)
        self.n_classes = int(self.shapes[-1, 0])
        self._scratch = np.empty((2, int(self.shapes.max())))
        self._out = np.empty(self.n_classes)

    def predict_proba_one(self, x: np.ndarray) -> np.ndarray:
        return self.predict_proba_into(np.ascontiguousarray(x, dtype=np.float64).ravel(), self._out).copy()

    def predict_proba_into(self, x: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Probabilities of the features ``x`` (``(n_features,)`` or ``(n_features, 1)``, float64, C-contiguous)
        into ``out`` ``(n_classes,)``."""
        _mlp_forward(x, self.mean, self.scale, self.flat, self.shapes, self._scratch, out)
        return out


def _torch(estimator: Any):
    from phri.models.one_window import torch_network

    return torch_network(estimator)


#: The context kind's online predictors, fastest first.
MLP_PATHS = {"numba": CompiledMLP, "numpy": NumpyMLP, "torch": _torch}


# -- training from a recording -------------------------------------------------------------------------------
def retared(recording, first: int, force_n: float, torque_nm: float, *, seed: int = 0, piece_s: float = RETARE_PIECE_S):
    """``(samples, labels)``: ``recording``'s samples (float32) with each pass shifted by its own offset, uniform in
    ``+-force_n`` on each force channel and ``+-torque_nm`` on each torque channel (``unit_of``: other channels
    unshifted) - as if the sensor had been tared anew before each pass - and its labels with the first ``first``
    samples of each piece unlabelled (a context there would straddle two tarings). A pass longer than ``piece_s`` is
    cut into equal pieces no longer than it, each with its own offset: one long recording (a single episode) is then
    many tarings, not one shifted.

    >>> import numpy as np
    >>> from phri.recording import Recording
    >>> rec = Recording(samples=np.zeros((6, 2)), time_s=np.arange(6) / 1e3, channels=("fz_n", "tz_nm"),
    ...                 sample_rate_hz=1e3, episode=np.array([0, 0, 0, 1, 1, 1]), labels=np.zeros(6, np.int64),
    ...                 label_names=("idle",))
    >>> x, y = retared(rec, 1, 0.6, 0.01)
    >>> bool(np.all(np.abs(x[:, 0]) <= 0.6) and np.all(np.abs(x[:, 1]) <= 0.01)), bool(x[0, 0] == x[2, 0] != x[3, 0]), y.tolist()
    (True, True, [-1, 0, 0, -1, 0, 0])
    >>> x, y = retared(rec, 1, 0.6, 0.01, piece_s=0.002)   # pieces of 2 samples at most: 3 samples in two pieces
    >>> len(set(x[:, 0].tolist())), y.tolist()
    (4, [-1, 0, -1, -1, 0, -1])
    """
    from phri.recording import UNLABELLED, unit_of

    span = np.array([force_n if unit_of(c) == "N" else torque_nm if unit_of(c) == "N*m" else 0.0
                     for c in recording.channels], dtype=np.float64)
    rng = np.random.default_rng([seed, 0x7A7E])
    x = np.array(recording.samples, dtype=np.float32)
    labels = np.array(recording.labels, copy=True)
    most = max(1, int(round(piece_s * float(recording.sample_rate_hz))))
    for _, part in recording.episode_slices():
        n_pieces = -(-(part.stop - part.start) // most)
        for piece in np.array_split(np.arange(part.start, part.stop), n_pieces):
            x[piece[0]:piece[-1] + 1] += rng.uniform(-span, span).astype(np.float32)
            labels[piece[0]:min(piece[0] + first, piece[-1] + 1)] = UNLABELLED
    return x, labels


def draw_instants(labels: np.ndarray, first: int, n_per_class: int, *, seed: int = 0) -> np.ndarray:
    """Sorted sample indices ``>= first`` with a label, ``n_per_class`` per class (all of a class that has fewer).

    >>> labels = np.array([-1, 0, 0, 1, 1, 1, 0])
    >>> draw_instants(labels, 1, 3).tolist(), draw_instants(labels, 1, 2).size
    ([1, 2, 3, 4, 5, 6], 4)
    """
    rng = np.random.default_rng(seed)
    labels = np.asarray(labels)
    chosen = []
    for k in np.unique(labels[first:]):
        if k < 0:
            continue
        pool = first + np.flatnonzero(labels[first:] == k)
        chosen.append(pool if pool.size <= n_per_class else rng.choice(pool, size=n_per_class, replace=False))
    return np.sort(np.concatenate(chosen)) if chosen else np.zeros(0, np.int64)


def fit_context_model(recording, *, context_ms: float = CONTEXT_MS, channels: Sequence[str] | None = None,
                      features: Sequence[str] = (), n_per_class: int = 40_000,
                      model_params: dict[str, Any] | None = None, feature_params: dict[str, Any] | None = None,
                      prior: str = "stream", contact_detector: bool = True,
                      start_up_ms: float | None = START_UP_MS, retare: tuple[float, float] | None = None,
                      seed: int = 0):
    """A fitted :class:`~phri.models.StateModel` of kind ``"context"`` trained on ``recording`` (labelled).

    The recording is one continuous stream, as the online classifier sees it (its
    episodes back to back). Training instants: ``n_per_class`` per class, drawn at
    random (``seed``) among the labelled samples with a full context behind them;
    each instant's label is its own sample's. Their features come from one causal
    pass (:func:`~phri.features.context.causal_context`), equal to what the model
    computes on the window ending there and to the online twin.

    ``channels``: default every channel of the recording (the six wrench axes);
    ``features``: the 16-feature set on the newest 5 ms, default none (context only);
    ``feature_params``: settings of :class:`~phri.features.context.ContextFeatures` (``{"layout": "levels"}``
    for the first layout; default the trend layout).
    ``prior``: ``"stream"`` (default): the network's output is corrected from the balanced
    training classes to the classes' frequencies in ``recording`` (labelled samples with a full
    context; :class:`ContextMLPClassifier` ``class_prior``), the Bayes decision per 1 ms;
    ``"balanced"``: no correction (``model_params["class_prior"]`` overrides both).
    ``contact_detector``: also calibrate the human-contact detector (:mod:`phri.models.contact_detector`) on
    the recording's first passes; the online classifier fuses it with the model (saved in the model file).
    ``start_up_ms``: also train the start-up model (``start_up_model_``): the same model on a context of this
    length, which decides until the full context is clean - at start-up and after a fault that damaged the
    window (:class:`~phri.online.OnlineClassifier`), trained with ``retare`` :data:`START_UP_RETARE`; ``None``: none.
    ``retare`` ``(force_n, torque_nm)``: train on the passes each shifted by its own offset (:func:`retared`: a
    taring per pass); ``None`` (the main model's default): on the recording as it is.
    """
    from phri.features.context import context_horizons
    from phri.models.pipeline import StateModel

    if recording.labels is None:
        raise PhriInputError("recording", "unlabelled", "a labelled recording")
    names = tuple(recording.channels)
    chans = names if channels is None else tuple(channels)
    params = dict(model_params or {})
    feature_params = {"ladder_ms": list(CONTEXT_LADDER_MS), **(feature_params or {})}   # the file says its horizons
    model = StateModel(model="context", features=list(features), channels=chans, window_ms=float(context_ms),
                       sample_rate_hz=float(recording.sample_rate_hz), channel_names=names,
                       model_params={**params, "n_iterations": 1}, feature_params=feature_params, random_state=seed)
    T = int(context_horizons(float(context_ms), float(recording.sample_rate_hz))[-1])
    samples, labels = recording.samples, recording.labels
    if retare is not None:
        samples, labels = retared(recording, T - 1, float(retare[0]), float(retare[1]), seed=seed)
    ends = draw_instants(labels, T - 1, int(n_per_class), seed=seed)
    y = labels[ends]
    classes, first = np.unique(y, return_index=True)
    if classes.size < 2:
        raise PhriInputError("recording", f"{recording.n_samples} samples",
                             f"labelled samples of two or more classes after the first {context_ms:g} ms")
    # StateModel.fit on one real window per class sets the pipeline up (channels, feature set, label names,
    # everything its fit records); then the network is refitted on the drawn instants' features, which
    # one causal pass gives without materialising a 2 s window per instant.
    probe = np.stack([samples[e - T + 1:e + 1].T for e in ends[first]]).astype(np.float32)
    model.fit(probe, classes, label_names=recording.label_names)
    F = causal_context(samples, ends, model.features_)[:, :, None]          # (n, n_features, 1)
    if not np.allclose(F[first], model.network_inputs(probe), rtol=1e-9, atol=1e-9):  # the two computations agree
        raise AssertionError("causal_context differs from the model's features on the same windows")
    if prior not in ("stream", "balanced"):
        raise PhriInputError("prior", prior, "'stream' or 'balanced'")
    if prior == "stream" and "class_prior" not in params:
        seen = recording.labels[T - 1:]     # the stream's frequencies (the retared labels drop each pass's start)
        counts = np.array([np.count_nonzero(seen == k) for k in classes], dtype=np.float64)
        params["class_prior"] = (counts / counts.sum()).tolist()
    model.set_params(model_params=params or None)
    model.classifier_ = model._classifier().fit(F, y)
    model.classes_ = model.classifier_.classes_
    model.training_instants_ = ends
    model.wrench_convention_ = wrench_convention_of(recording)  # the signs it learnt (phri.contract)
    if contact_detector:
        from phri.models.contact_calibration import detector_for_recording

        model.contact_detector_ = detector_for_recording(recording)
    if start_up_ms is not None and float(start_up_ms) < float(context_ms):
        # the start-up model: the same network and layout on a short context, from the same passes
        model.start_up_model_ = fit_context_model(recording, context_ms=float(start_up_ms), channels=channels,
                                                  features=features, n_per_class=n_per_class, model_params=model_params,
                                                  feature_params=feature_params, prior=prior, contact_detector=False,
                                                  start_up_ms=None, retare=START_UP_RETARE, seed=seed)
    return model
