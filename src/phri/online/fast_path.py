"""Inference paths of the online classifier: the fastest one that gives the batch model's answers.

An :class:`InferencePath` takes the stream's samples (``push``) and gives the class
probabilities of the window that ends at the newest one (``proba``). Its pieces:

features
    ``"streaming"``: the kind's feature set's O(1)-per-sample twin, where it has one for
    this model (:mod:`phri.models.feature_sets`; the ``"features"`` set with
    ``n_frames=1``: one :class:`~phri.features.StreamingFeatures` per channel); ``"batch"``:
    the model's fitted input transformer on the ring buffer's window; ``"raw"``: the
    same, for kinds that read the raw window.
network
    one of the model kind's one-window predictors (:attr:`phri.models.ModelKind.online`;
    for the LSTMs ``"numba"``: the numpy arithmetic compiled for one window,
    ``"numpy"``: :class:`~phri.models.numpy_inference.NumpyLSTM`, ``"torch"``: the fitted
    network, eager), or ``"reference"``: ``StateModel.predict_proba`` on the window
    (batch features, scikit-learn validation, torch): the batch model itself.

:func:`make_path` with ``backend="auto"`` tries the kind's predictors fastest first,
then the reference, and keeps the first whose probabilities agree with the
reference's on a probe stream to ``PROBE_TOLERANCE``.
"""

from __future__ import annotations

import numpy as np

from phri.errors import PhriInputError
from phri.models.feature_sets import feature_set
from phri.online.ring_buffer import RingBuffer

__all__ = ["InferencePath", "make_path", "BACKENDS", "PROBE_TOLERANCE"]

#: What ``backend`` may name: ``"auto"``, ``"reference"``, or a predictor of the model's kind (built-ins below).
BACKENDS = ("auto", "numba", "numpy", "torch", "reference")
#: Largest difference in any class probability, path vs reference, that counts as "the same answers".
PROBE_TOLERANCE = 1e-5


class InferencePath:
    """Samples in, probabilities of the newest window out, by one choice of features and network.

    Parameters
    ----------
    model : a fitted :class:`~phri.models.StateModel`
    features : ``"streaming"``, ``"batch"`` or ``"raw"`` (see the module docstring)
    network : one of the model kind's :attr:`~phri.models.ModelKind.online` predictors, or ``"reference"``

    Examples
    --------
    >>> from phri.grinding import simulate, window_dataset
    >>> from phri.models import StateModel
    >>> ws = window_dataset(simulate(n_episodes=3, seed=0), 5, n_windows=300)
    >>> m = StateModel(model="lstm", model_params={"n_iterations": 20, "hidden_size": 8, "dense_size": 8}).fit_windows(ws)
    >>> fast, ref = InferencePath(m, "streaming", "numpy"), InferencePath(m, "raw", "reference")
    >>> x = ws.X[0].T                                    # (35 samples, 6 channels)
    >>> fast.push(x); ref.push(x)
    >>> bool(abs(fast.proba() - ref.proba()).max() < 1e-5), fast.name
    (True, 'streaming+numpy')
    """

    def __init__(self, model, features: str, network: str):
        self.model = model
        self.name = f"{features}+{network}"
        self.n_timesteps = int(model.n_timesteps_in_)
        self.ring = RingBuffer(self.n_timesteps, len(model.channel_names_))
        raw = model.reads_raw
        stream = _streaming_twin(model) if features == "streaming" and network != "reference" else None
        if network == "reference":
            features = "raw"
        elif features == "streaming" and stream is None:
            raise PhriInputError("features", features, "'batch' or 'raw' for this model (its feature set has no "
                                 "streaming twin for these settings; the 'features' set needs n_frames = 1)")
        elif features == "raw" and not raw:
            raise PhriInputError("features", features, "'streaming' or 'batch' for a feature model")
        self.features = features
        self.network = network
        self._stream = stream
        self._predictor = None
        if network != "reference":
            builders = model.kind.online
            if network not in builders:
                raise PhriInputError("network", network, f"one of {[*builders, 'reference']} for model {model.model!r}")
            self._predictor = builders[network](model.classifier_)
        # the allocation-free decision (proba_into): streaming features and a predictor that write into buffers
        self._into = (stream is not None and hasattr(stream, "values_into")
                      and hasattr(self._predictor, "predict_proba_into"))
        if self._into:
            self._x = np.empty((stream.n_features, 1))  # the network's input (n_features, 1 frame)
            self._x_flat = self._x.reshape(-1)           # the same memory, flat (a view made once)

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self._into:  # pickle copies each array on its own: the flat view is made again
            self._x_flat = self._x.reshape(-1)

    @property
    def allocation_free(self) -> bool:
        """Whether :meth:`push_range` and :meth:`proba_into` allocate nothing (streaming features and a compiled
        network; other paths copy the window or call the batch model)."""
        return self._into

    def reset(self) -> None:
        self.ring.reset()
        if self._stream is not None:
            self._stream.reset()

    @property
    def is_ready(self) -> bool:
        return self.ring.is_full

    def push(self, samples: np.ndarray) -> None:
        """Append finite float32 samples ``(n, n_channels)``, oldest first."""
        self.push_range(samples, 0, samples.shape[0], samples.T)

    def push_range(self, samples: np.ndarray, start: int, stop: int, samples_t: np.ndarray) -> None:
        """:meth:`push` of rows ``start:stop`` of ``samples``; ``samples_t`` is ``samples.T`` (a view the caller
        keeps, so that nothing is allocated here)."""
        self.ring.extend_range(samples, start, stop)
        if self._stream is not None:
            if hasattr(self._stream, "push_range"):
                self._stream.push_range(samples_t, start, stop)
            else:
                self._stream.push(np.ascontiguousarray(samples_t[:, start:stop]))

    def window(self) -> np.ndarray:
        """The ring buffer's window ``(n_channels, n_timesteps)``."""
        return self.ring.window()

    def inputs(self) -> np.ndarray:
        """The network's input for the newest window: ``(n_features, n_frames)`` or ``(channels, n_timesteps)``."""
        if self._stream is not None:
            return self._stream.values()
        return self.model.network_inputs(self.ring.window()[None])[0]

    def proba(self) -> np.ndarray:
        """Class probabilities of the newest window, in ``model.classes_`` order (float64)."""
        if self._predictor is None:
            return self.model.predict_proba(self.ring.window()[None])[0]
        return self._predictor.predict_proba_one(self.inputs())

    def proba_into(self, out: np.ndarray) -> np.ndarray:
        """:meth:`proba` into ``out`` ``(n_classes,)``; allocates nothing where :attr:`allocation_free`."""
        if self._into:
            self._stream.values_into(self._x_flat)
            return self._predictor.predict_proba_into(self._x, out)
        out[:] = self.proba()
        return out


def _streaming_twin(model):
    build = feature_set(model.kind.reads).streaming
    return None if build is None else build(model)


def _candidates(model, backend: str) -> list[tuple[str, str]]:
    if model.reads_raw:
        features = "raw"
    else:
        features = "streaming" if _streaming_twin(model) is not None else "batch"
    if backend == "auto":
        return [(features, network) for network in model.kind.online] + [("raw", "reference")]
    return [(features, backend) if backend != "reference" else ("raw", "reference")]


def _probe(model, n_samples: int) -> np.ndarray:
    """A deterministic force-like stream (n_samples, n_channels) for checking a path against the reference."""
    rng = np.random.default_rng(12345)
    n_channels = len(model.channel_names_)
    t = np.arange(n_samples) / float(model.sample_rate_hz)
    base = np.array([2.0, 1.0, 20.0, 0.1, 0.1, 0.05] + [1.0] * max(0, n_channels - 6))[:n_channels]
    x = base * (1.0 + 0.3 * np.sin(2 * np.pi * 40.0 * t))[:, None] + rng.normal(0.0, 0.5, (n_samples, n_channels))
    return x.astype(np.float32)


def make_path(model, backend: str = "auto") -> tuple[InferencePath, float]:
    """The inference path for ``model`` and its largest probability difference from the reference on a probe.

    ``backend``: one of :data:`BACKENDS`. An explicit backend is used as is (its
    difference still measured); ``"auto"`` keeps the first candidate within
    :data:`PROBE_TOLERANCE`.
    """
    if backend not in BACKENDS and backend not in model.kind.online:
        raise PhriInputError("backend", backend, f"one of {list(dict.fromkeys([*BACKENDS, *model.kind.online]))}")
    T = int(model.n_timesteps_in_)
    probe = _probe(model, 3 * T + 7)
    ref = InferencePath(model, "raw", "reference")
    ends = [T, 2 * T + 3, 3 * T + 7]  # a few windows, including one after many streaming updates
    expected = []
    start = 0
    for end in ends:
        ref.push(probe[start:end])
        expected.append(ref.proba())
        start = end
    last_error: Exception | None = None
    for features, network in _candidates(model, backend):
        try:
            path = InferencePath(model, features, network)
        except PhriInputError as exc:
            last_error = exc
            continue
        start, diff = 0, 0.0
        for end, want in zip(ends, expected):
            path.push(probe[start:end])
            diff = float(np.maximum(diff, np.abs(path.proba() - want).max()))  # NaN stays NaN (max() would drop it)
            start = end
        path.reset()
        if backend != "auto" or diff <= PROBE_TOLERANCE or network == "reference":
            return path, diff
    raise PhriInputError("backend", backend, f"a backend this model supports ({last_error})")
