"""The model file (one file: config, label names, weights, versions) and ONNX export of the network.

Model file
----------
:func:`save_model` writes one ``torch.save`` archive holding only plain data
(strings, numbers, bytes, lists, dicts, tensors) so :func:`load_model` reads it with
``torch.load(weights_only=True)``: loading never runs code from the file.
Inside: ``format``/``format_version``, ``kind`` (the registered model kind) and
``store`` (how that kind's estimator is stored, :mod:`phri.models.persistence`),
the estimator class name, the store's part, a training summary, the versions of
phri/torch/numpy/scikit-learn/python, ``extra``: any JSON-ready mapping the
caller adds (the windowing, feature and selection config that the online
classifier needs), and ``sha256``: a hash of all of the above
(:func:`content_hash`). The ``"torch"`` store's part is the estimator's
``get_params()``, ``classes`` (label values with their numpy dtype), the
network's architecture arguments and ``state_dict`` (CPU tensors, the fitted
standardisation included as buffers) and the window shape; the ``"skops"``
store's is the estimator as :mod:`skops.io` bytes, rebuilt only from the types
its kind trusts.

Loading checks, in this order, and refuses with a :class:`~phri.errors.PhriInputError`
(phri's own message, never torch's): a file that holds anything but plain data
(a pickle with code in it), a missing format tag or key, a hash that does not
match (a bit flip anywhere in the weights or settings), a non-finite weight, a
kind that is not registered, a parameter the estimator does not have, a tensor
whose shape the architecture does not take, and (skops) a type its kind does
not trust. Files of format version 1 (no hash) still load, with a warning;
version 2 files (torch kinds, no ``kind`` entry) load as before.

ONNX
----
:func:`export_onnx` exports preprocessing + network + softmax: raw windows
``(batch, channels, timesteps)`` float32 in, class probabilities out, batch
axis dynamic. The class labels and the estimator name go into the model's
metadata. Needs the optional ``onnx`` extra; :func:`onnx_max_abs_diff` runs the
file with onnxruntime and compares it with ``predict_proba``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import json
import os
import pickle
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from phri._atomic import atomic_path
from phri._versions import versions
from phri.errors import DivergenceError, MissingExtraError, PhriInputError
from phri.models.persistence import STORES, TorchStore
from phri.models.registry import ModelKind, model_kind, model_kinds
from phri.models.validate import check_model_file

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "ModelFile",
    "content_hash",
    "export_onnx",
    "export_state_model_onnx",
    "load_model",
    "onnx_max_abs_diff",
    "save_model",
]

FORMAT = "phri.models"
FORMAT_VERSION = 3          # 3: ``kind`` and ``store`` (any model kind); 2: ``sha256`` (1: no hash, a warning)
_EXPECTED = "a phri model file written by phri.models.save_model / phri train"
_COMMON = ("estimator", "training", "versions", "extra")
_KEYS = _COMMON + TorchStore.keys            # every key of a version 1 or 2 file (all torch)


def _estimators() -> dict[str, Any]:
    """The savable registered torch kinds by estimator class name (what version 1 and 2 files record)."""
    return {kind.estimator.__name__: kind for kind in map(model_kind, model_kinds(savable=True))
            if kind.store == "torch"}


@dataclasses.dataclass(frozen=True, eq=False)
class ModelFile:
    """What :func:`load_model` read: the fitted estimator and the file's other contents."""

    estimator: Any
    extra: dict[str, Any]
    versions: dict[str, str]
    training: dict[str, Any]
    format_version: int
    kind: str | None = None
    companions: dict[str, ModelFile] = dataclasses.field(default_factory=dict)  # e.g. a start-up model


def content_hash(payload: dict[str, Any]) -> str:
    """SHA-256 of a model file's contents (every entry but ``sha256``; tensors by name, dtype, shape and bytes)."""
    h = hashlib.sha256()
    for key in sorted(k for k in payload if k != "sha256"):
        value = payload[key]
        h.update(key.encode() + b"\0")
        if key == "companions":      # models saved beside the main one: each by its own hash
            h.update(json.dumps({name: content_hash(value[name]) for name in value}, sort_keys=True).encode())
        elif key in ("state_dict", "arrays"):      # tensors: the torch store's weights, the arrays store's arrays
            for name in sorted(value):
                t = value[name].detach().cpu().contiguous().reshape(-1)  # 0-d tensors too
                h.update(f"{name}|{t.dtype}|{tuple(value[name].shape)}|".encode())
                h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
        elif isinstance(value, bytes):
            h.update(b"bytes|" + value)
        else:
            h.update(json.dumps(value, sort_keys=True).encode())
        h.update(b"\0")
    return h.hexdigest()


def _kind_of(estimator: Any, kind: str | None) -> ModelKind:
    """The savable registered kind ``estimator`` is of: ``kind`` by name, else the one whose class it is."""
    if kind is not None:
        found = model_kind(kind)
        if not (inspect.isclass(found.estimator) and isinstance(estimator, found.estimator)):
            raise PhriInputError("estimator", type(estimator).__name__, f"an estimator of model kind {kind!r}")
    else:
        matches = [k for k in map(model_kind, model_kinds(savable=True)) if type(estimator) is k.estimator]
        if not matches:
            raise PhriInputError("estimator", type(estimator).__name__, "an estimator of a savable registered "
                                 f"model kind ({list(model_kinds(savable=True))})")
        found = matches[0]
    if not found.savable:
        raise PhriInputError("model", found.name, f"a kind the model file stores ({list(model_kinds(savable=True))})")
    return found


def save_model(estimator: Any, path: str | os.PathLike, *, extra: dict[str, Any] | None = None,
               overwrite: bool = False, kind: str | None = None,
               companions: dict[str, tuple[Any, dict[str, Any]]] | None = None) -> Path:
    """Write a fitted estimator and ``extra`` (JSON-ready) to one file; returns the path.

    ``kind``: the registered model kind it is (default: the one whose estimator class it is); the kind's
    store (:mod:`phri.models.persistence`) says how its estimator becomes plain data.
    ``companions``: more fitted estimators saved in the same file, ``name -> (estimator, extra)`` (a
    start-up model beside the main one), each of the kind its class is; :func:`load_model` gives them as
    ``ModelFile.companions``.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from phri.models import LSTMClassifier, TrainingConfig
    >>> X = np.random.default_rng(0).normal(size=(20, 3, 1)); y = np.where(X[:, 0, 0] > 0, "cut", "touch")
    >>> clf = LSTMClassifier(hidden_size=4, dense_size=4, training=TrainingConfig(n_iterations=20)).fit(X, y)
    >>> path = os.path.join(tempfile.mkdtemp(), "model.pt")
    >>> _ = save_model(clf, path, extra={"window_ms": 5})
    >>> loaded = load_model(path)
    >>> loaded.extra, loaded.kind, loaded.estimator.classes_.tolist()
    ({'window_ms': 5}, 'lstm', ['cut', 'touch'])
    >>> bool(np.array_equal(loaded.estimator.predict_proba(X), clf.predict_proba(X)))
    True
    """
    payload = _payload(estimator, extra, kind)
    if companions:
        payload["companions"] = {str(name): _payload(est, ex, None) for name, (est, ex) in companions.items()}
        payload["sha256"] = content_hash(payload)
    with atomic_path(path, overwrite=overwrite) as tmp:
        torch.save(payload, tmp)
    return Path(path)


def _payload(estimator: Any, extra: dict[str, Any] | None, kind: str | None) -> dict[str, Any]:
    """One estimator's entries of the model file, hashed (``sha256``)."""
    found = _kind_of(estimator, kind)
    store = STORES[found.store]
    store.check(estimator)
    try:
        extra_json = json.dumps(extra or {})
    except TypeError as exc:
        raise PhriInputError("extra", extra, f"a JSON-ready mapping ({exc})") from exc
    payload = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "kind": found.name, "store": store.name,
        "estimator": type(estimator).__name__,
        **store.dump(estimator),
        "training": json.dumps(store.training_summary(estimator)),
        "versions": versions(),
        "extra": extra_json,
    }
    if bad := store.non_finite(payload):
        raise DivergenceError("training", detail=f"non-finite weights: {bad}", hint="lower the learning rate")
    payload["sha256"] = content_hash(payload)
    return payload


def _read_payload(p: Path) -> dict[str, Any]:
    """The file's contents, read with torch's weights-only unpickler; phri's own message when refused."""
    try:
        with warnings.catch_warnings():   # torch's notes on a foreign file's pickle protocol: phri gives its own error
            warnings.simplefilter("ignore")
            payload = torch.load(p, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        # torch's own message here suggests turning safe loading off: phri never gives that advice
        raise PhriInputError("model file", str(p), f"{_EXPECTED}; this file holds objects other than plain data, "
                             "so phri refuses to read it (reading it could run code from the file)") from None
    except Exception as exc:  # noqa: BLE001 - any unreadable file is the same user error
        raise PhriInputError("model file", str(p), f"{_EXPECTED} (it is not a torch archive phri can read: "
                             f"{type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise PhriInputError("model file", str(p), f"{_EXPECTED} (no {FORMAT!r} format tag)")
    version = payload.get("format_version")
    if not isinstance(version, int) or version < 1:
        raise PhriInputError("format_version", version, f"a whole number in 1..{FORMAT_VERSION} in {p}")
    if version > FORMAT_VERSION:
        raise PhriInputError("format_version", version, f"<= {FORMAT_VERSION} (written by a newer phri: upgrade phri)")
    _check_entry(payload, p, version)
    companions = payload.get("companions") or {}
    if not isinstance(companions, dict) or not all(isinstance(c, dict) for c in companions.values()):
        raise PhriInputError("companions", type(companions).__name__, f"a mapping of names to model entries in {p}")
    for entry in companions.values():
        _check_entry(entry, p, version)
    check_model_file(payload, p)  # internal consistency, and a trusted signature where one is required
    return payload


def _check_entry(payload: dict[str, Any], p: Path, version: int) -> None:
    """One estimator's entries (the file's, or a companion's): every key, its store's checks, its hash, finite."""
    store = STORES.get(payload.get("store", "torch"))          # files before version 3 are all torch
    if store is None:
        raise PhriInputError("store", payload.get("store"), f"one of the model file's stores {sorted(STORES)} in {p}")
    keys = (*_COMMON, *store.keys, *(("kind",) if version >= 3 else ()))
    if missing := [k for k in keys if k not in payload]:
        raise PhriInputError("model file", f"{p} (missing {missing})", f"{_EXPECTED}, with every key {list(keys)}")
    store.check_payload(payload, p)
    if version >= 2:
        if payload.get("sha256") != content_hash(payload):
            raise PhriInputError("model file", str(p), f"{_EXPECTED}, unchanged: its content hash does not match "
                                 "(the file was damaged or edited after phri wrote it)")
    else:
        warnings.warn(f"{p}: a model file of format version 1 (no content hash): its integrity is not verified; "
                      "save it again with this phri to add one", stacklevel=4)
    if bad := store.non_finite(payload):
        raise PhriInputError("weights", bad, f"finite weights in {p} (NaN or infinite weights decide nothing)")


def _file_kind(payload: dict[str, Any], p: Path) -> ModelKind:
    """The registered kind that reads this file: by name (version 3), by estimator class name before."""
    if "kind" in payload:
        try:
            kind = model_kind(payload["kind"])
        except PhriInputError:
            raise PhriInputError("model", payload["kind"], f"a registered model kind ({list(model_kinds())}) to read "
                                 f"{p}: install or import the package that registers it first") from None
        if kind.store != payload["store"] or not inspect.isclass(kind.estimator) \
                or kind.estimator.__name__ != payload["estimator"]:
            raise PhriInputError("estimator", payload["estimator"], f"the estimator of model kind {kind.name!r} "
                                 f"({getattr(kind.estimator, '__name__', kind.estimator)}, store {kind.store}) in {p}")
        return kind
    known = _estimators()
    if payload["estimator"] not in known:
        raise PhriInputError("estimator", payload["estimator"],
                             f"the estimator of a registered model kind ({sorted(known)}; register yours first)")
    return known[payload["estimator"]]


def load_model(path: str | os.PathLike) -> ModelFile:
    """Read a file written by :func:`save_model`: safely (torch's weights-only reader; a skops kind with its
    trusted types only), checking its hash, that every weight is finite and that the weights fit the
    architecture (see the module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise PhriInputError("model file", str(p), f"an existing file: {_EXPECTED}")
    payload = _read_payload(p)
    try:
        companions = {name: _model_file(entry, p, {}) for name, entry in (payload.get("companions") or {}).items()}
        return _model_file(payload, p, companions)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        if isinstance(exc, PhriInputError):
            raise
        raise PhriInputError("model file", str(p), f"{_EXPECTED} ({type(exc).__name__}: {exc})"[:300]) from None


def _model_file(payload: dict[str, Any], p: Path, companions: dict[str, ModelFile]) -> ModelFile:
    kind = _file_kind(payload, p)
    est = STORES[kind.store].load(payload, kind, p)
    return ModelFile(estimator=est, extra=json.loads(payload["extra"]), versions=dict(payload["versions"]),
                     training=est._training_summary_, format_version=payload["format_version"], kind=kind.name,
                     companions=companions)


def _check_torch(estimator: Any) -> None:
    """ONNX export takes a fitted torch network."""
    STORES["torch"].check(estimator)


class _WithSoftmax(nn.Module):
    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.model(x), dim=1)               # (batch, n_classes)


def export_onnx(estimator: Any, path: str | os.PathLike, *, opset: int = 17, overwrite: bool = False) -> Path:
    """Export preprocessing + network + softmax of a fitted estimator to an ONNX file; returns the path."""
    _check_torch(estimator)
    try:
        import onnx
    except ImportError:
        raise MissingExtraError("onnx", "ONNX export") from None
    import copy

    model = _WithSoftmax(copy.deepcopy(estimator.network_).cpu().eval())
    dummy = torch.zeros(1, estimator.n_channels_in_, estimator.n_timesteps_in_)
    with atomic_path(path, overwrite=overwrite) as tmp, warnings.catch_warnings():
        # the tracer's notes on LSTM shape checks and batch size: the batch axis is dynamic and checked in tests
        warnings.simplefilter("ignore", category=torch.jit.TracerWarning)
        warnings.filterwarnings("ignore", message=".*batch_size other than 1.*")
        warnings.filterwarnings("ignore", message=".*Constant folding.*")
        # the TorchScript exporter (dynamo=False) still works in torch 2.13 and needs no onnxscript
        warnings.simplefilter("ignore", category=DeprecationWarning)
        torch.onnx.export(model, (dummy,), str(tmp), dynamo=False, opset_version=opset, input_names=["windows"],
                          output_names=["probabilities"],
                          dynamic_axes={"windows": {0: "batch"}, "probabilities": {0: "batch"}})
        proto = onnx.load(str(tmp))
        for key, value in {"phri_estimator": type(estimator).__name__,
                           "phri_classes": json.dumps(np.asarray(estimator.classes_).tolist()),
                           "phri_version": versions()["phri"]}.items():
            entry = proto.metadata_props.add()
            entry.key, entry.value = key, value
        onnx.checker.check_model(proto)
        onnx.save(proto, str(tmp))
    return Path(path)


def onnx_max_abs_diff(estimator: Any, path: str | os.PathLike, X: np.ndarray) -> float:
    """Largest |p_onnxruntime - p_torch| over windows ``X``; needs onnxruntime."""
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    X = np.asarray(X, dtype=np.float32)
    if X.ndim == 2:
        X = X[:, :, None]
    onnx_p = session.run(None, {"windows": X})[0]
    return float(np.max(np.abs(onnx_p - estimator.predict_proba(X))))


def export_state_model_onnx(model: Any, path: str | os.PathLike, X: np.ndarray, *, overwrite: bool = False,
                            tolerance: float = 1e-4) -> float | None:
    """Export a fitted :class:`~phri.models.StateModel`'s network to ONNX and check it on windows ``X``.

    Returns the largest probability difference from PyTorch on ``X`` (``None`` when
    onnxruntime is not installed, so nothing could be checked); a difference of
    ``tolerance`` or more is an error (the file is then removed).
    """
    import importlib.util

    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists (use --overwrite)")
    if importlib.util.find_spec("onnx") is None:
        raise MissingExtraError("onnx", f"ONNX export ({path})")
    export_onnx(model.classifier_, path, overwrite=True)
    if importlib.util.find_spec("onnxruntime") is None:
        return None
    diff = onnx_max_abs_diff(model.classifier_, path, model.network_inputs(X))
    if not diff < tolerance:
        path.unlink()
        raise PhriInputError("onnx", f"difference {diff:.2e}", f"ONNX probabilities within {tolerance:g} of PyTorch's")
    return diff
