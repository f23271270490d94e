"""How each model kind's fitted estimator becomes plain data in the model file, and back, without pickle.

A registered :class:`~phri.models.ModelKind` names its store (``ModelKind.store``):

* ``"torch"`` (:class:`TorchStore`, any :class:`~phri.models.NeuralClassifier`): the estimator's parameters
  as JSON (its ``training`` config as a mapping), the class labels, the network's architecture arguments and
  ``state_dict`` (tensors), the window shape and a training summary;
* ``"arrays"`` (:class:`ArraysStore`, an estimator whose fitted state is named arrays: it has ``arrays_()``
  and ``set_arrays_(arrays)``, e.g. :class:`~phri.models.minirocket.MiniRocketClassifier`): its parameters as
  JSON, the class labels, and the arrays as tensors; a load builds the estimator from its parameters and
  hands it the arrays;
* ``"skops"`` (:class:`SkopsStore`, any other scikit-learn estimator): the estimator as :mod:`skops.io` bytes,
  read back with an explicit list of trusted types: skops' own defaults (scikit-learn, numpy, scipy) plus
  the kind's :attr:`~phri.models.ModelKind.trusted` (its own classes, e.g. ``("my_package.MyClassifier",)``).
  A file holding any other type is refused, naming the types, before anything in it is built. Needs the
  optional extra ``skops``.

:mod:`phri.models.export` writes and checks the file (format tag, content hash, versions) and asks the
kind's store for the estimator's part.

Examples
--------
>>> from phri.models import model_kind
>>> model_kind("lstm").store, model_kind("context").store, model_kind("minirocket").store
('torch', 'torch', 'arrays')
>>> sorted(STORES)
['arrays', 'skops', 'torch']
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from phri.errors import MissingExtraError, PhriInputError, check_fitted

__all__ = ["STORES", "ArraysStore", "SkopsStore", "TorchStore", "jsonable_params", "store_for"]


def jsonable_params(params: dict[str, Any]) -> dict[str, Any]:
    """``get_params()`` made JSON-ready: a :class:`~phri.models.TrainingConfig` becomes its mapping."""
    import dataclasses

    return {k: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v for k, v in params.items()}


def _classes_payload(classes: Any) -> dict[str, str]:
    classes = np.asarray(classes)
    return {"classes": json.dumps(classes.tolist()),
            "classes_dtype": classes.dtype.str if classes.dtype != object else "object"}


def _classes_of(payload: dict[str, Any]) -> np.ndarray:
    dtype = payload["classes_dtype"]
    return np.asarray(json.loads(payload["classes"]), dtype=object if dtype == "object" else np.dtype(dtype))


class _TensorStore:
    """What the stores that keep tensors under one key (:attr:`tensors`) share: the payload check and the
    non-finite report."""

    tensors = ""

    def check_payload(self, payload: dict[str, Any], p: Path) -> None:
        import torch

        value = payload[self.tensors]
        if not isinstance(value, dict) or not all(isinstance(v, torch.Tensor) for v in value.values()):
            raise PhriInputError(self.tensors, type(value).__name__, f"a mapping of names to tensors in {p}")

    def non_finite(self, payload: dict[str, Any]) -> list[str]:
        """Names of the floating tensors holding a NaN or an infinity, with how many."""
        import torch

        bad = []
        for name, t in payload[self.tensors].items():
            if t.is_floating_point() and not bool(torch.isfinite(t).all()):
                bad.append(f"{name} ({int((~torch.isfinite(t)).sum())} of {t.numel()})")
        return bad


def _params_of(payload: dict[str, Any], cls: Any, p: Path, *, fold: bool = False) -> dict[str, Any]:
    """The estimator parameters the file holds, checked against what ``cls`` takes."""
    params = {k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(payload["params"]).items()}
    accepted = set(cls().get_params(deep=False))
    if fold:  # files written before ``training=``: their flat training settings go into it
        from phri.models.training import fold_training

        params = fold_training(params, getattr(cls, "default_training", None), own=accepted)
    if unknown := sorted(set(params) - accepted):
        raise PhriInputError("params", unknown, f"parameters of {cls.__name__} ({sorted(accepted)}) in {p}")
    return params


class TorchStore(_TensorStore):
    """A :class:`~phri.models.NeuralClassifier`: parameters, labels, architecture and weights (tensors)."""

    name = "torch"
    tensors = "state_dict"
    keys = ("params", "classes", "classes_dtype", "network_kwargs", "state_dict", "n_channels_in", "n_timesteps_in")

    def check(self, estimator: Any) -> None:
        from phri.models.classifier import NeuralClassifier

        if not isinstance(estimator, NeuralClassifier):
            raise PhriInputError("estimator", type(estimator).__name__, "a phri.models.NeuralClassifier (torch store)")
        check_fitted(estimator, "network_")

    def dump(self, estimator: Any) -> dict[str, Any]:
        return {
            "params": json.dumps(jsonable_params(estimator.get_params(deep=False))),
            **_classes_payload(estimator.classes_),
            "network_kwargs": json.dumps(estimator._network_kwargs_),
            "state_dict": {k: v.detach().cpu().clone() for k, v in estimator.network_.state_dict().items()},
            "n_channels_in": int(estimator.n_channels_in_), "n_timesteps_in": int(estimator.n_timesteps_in_),
        }

    def load(self, payload: dict[str, Any], kind: Any, p: Path) -> Any:
        cls = kind.estimator
        est = cls(**_params_of(payload, cls, p, fold=True))
        est.classes_ = _classes_of(payload)
        est.n_channels_in_ = est.n_features_in_ = int(payload["n_channels_in"])
        est.n_timesteps_in_ = int(payload["n_timesteps_in"])
        est._network_kwargs_ = json.loads(payload["network_kwargs"])
        training = json.loads(payload["training"])
        est.n_iter_ = training["n_iter"]
        est.fit_time_s_ = training["fit_time_s"]
        est.device_ = "cpu"
        est._training_summary_ = training
        try:
            est.network_ = est._rebuild_network(payload["state_dict"])
        except (RuntimeError, KeyError, TypeError, ValueError) as exc:
            first = str(exc).strip().splitlines()
            raise PhriInputError("state_dict", f"{p}: {first[-1].strip() if first else type(exc).__name__}"[:200],
                                 f"the tensors (names and shapes) that {cls.__name__}'s architecture "
                                 f"{est._network_kwargs_} takes") from None
        return est

    def training_summary(self, estimator: Any) -> dict[str, Any]:
        result = getattr(estimator, "training_", None)
        if result is None:  # a loaded model saved again keeps the summary it was loaded with
            return dict(getattr(estimator, "_training_summary_", {}))
        return {"n_iter": int(result.n_iterations), "fit_time_s": float(result.duration_s), "device": result.device,
                "final_loss": float(result.loss_curve[-1]), "best_iteration": result.best_iteration,
                "stopped_early": bool(result.stopped_early)}


class ArraysStore(_TensorStore):
    """An estimator whose fitted state is named arrays (``arrays_()`` / ``set_arrays_(arrays)``): its
    parameters, labels and arrays (tensors)."""

    name = "arrays"
    tensors = "arrays"
    keys = ("params", "classes", "classes_dtype", "arrays")

    def check(self, estimator: Any) -> None:
        if not (hasattr(estimator, "arrays_") and hasattr(estimator, "set_arrays_")):
            raise PhriInputError("estimator", type(estimator).__name__, "an estimator with arrays_() and "
                                 "set_arrays_() (arrays store)")
        check_fitted(estimator, "classes_")

    def dump(self, estimator: Any) -> dict[str, Any]:
        import torch

        arrays = {str(k): torch.from_numpy(np.ascontiguousarray(v).copy()) for k, v in estimator.arrays_().items()}
        return {"params": json.dumps(jsonable_params(estimator.get_params(deep=False))),
                **_classes_payload(estimator.classes_), "arrays": arrays}

    def load(self, payload: dict[str, Any], kind: Any, p: Path) -> Any:
        cls = kind.estimator
        est = cls(**_params_of(payload, cls, p))
        est.set_arrays_({k: v.numpy() for k, v in payload["arrays"].items()})
        est.classes_ = _classes_of(payload)
        est._training_summary_ = json.loads(payload["training"])
        return est

    def training_summary(self, estimator: Any) -> dict[str, Any]:
        return dict(getattr(estimator, "_training_summary_", {}))


def _skops():
    try:
        import skops.io as sio
    except ImportError:
        raise MissingExtraError("skops", "storing a scikit-learn model kind in a model file") from None
    return sio


class SkopsStore:
    """Any scikit-learn estimator, as :mod:`skops.io` bytes read back with an explicit trusted-type list."""

    name = "skops"
    keys = ("skops",)

    def check(self, estimator: Any) -> None:
        check_fitted(estimator, "classes_")

    def dump(self, estimator: Any) -> dict[str, Any]:
        return {"skops": _skops().dumps(estimator)}

    def check_payload(self, payload: dict[str, Any], p: Path) -> None:
        if not isinstance(payload["skops"], bytes):
            raise PhriInputError("skops", type(payload["skops"]).__name__, f"the estimator as skops bytes in {p}")

    def non_finite(self, payload: dict[str, Any]) -> list[str]:
        return []                   # skops holds arrays inside its own archive; the content hash covers them

    def load(self, payload: dict[str, Any], kind: Any, p: Path) -> Any:
        sio = _skops()
        trusted = list(kind.trusted)
        try:
            untrusted = [t for t in sio.get_untrusted_types(data=payload["skops"]) if t not in trusted]
        except Exception as exc:  # noqa: BLE001 - a damaged archive is the same user error, whatever skops says
            raise PhriInputError("skops", f"{p} ({type(exc).__name__})", "a skops archive phri can read") from None
        if untrusted:
            raise PhriInputError("skops", untrusted, f"only the types model kind {kind.name!r} trusts "
                                 f"(scikit-learn's and numpy's, and its ModelKind.trusted {trusted}) in {p}; "
                                 "phri refuses to build the others")
        try:
            est = sio.loads(payload["skops"], trusted=trusted)
        except Exception as exc:  # noqa: BLE001
            raise PhriInputError("skops", f"{p} ({type(exc).__name__}: {exc})"[:200],
                                 f"a {kind.name!r} estimator skops can rebuild") from None
        if type(est).__name__ != payload["estimator"]:
            raise PhriInputError("estimator", type(est).__name__, f"{payload['estimator']} as the file says, in {p}")
        est._training_summary_ = json.loads(payload["training"])
        return est

    def training_summary(self, estimator: Any) -> dict[str, Any]:
        summary = dict(getattr(estimator, "_training_summary_", {}))
        if hasattr(estimator, "n_iter_"):
            summary.setdefault("n_iter", np.asarray(estimator.n_iter_).ravel().astype(int).tolist())
        return summary


#: The stores by name (what ``ModelKind.store`` and the file's ``store`` entry name).
STORES: dict[str, TorchStore | ArraysStore | SkopsStore] = {"torch": TorchStore(), "arrays": ArraysStore(),
                                                             "skops": SkopsStore()}


def store_for(estimator: Any) -> str | None:
    """The store an estimator class (or factory) gets by default: ``"torch"`` for a NeuralClassifier,
    ``"arrays"`` for a class with ``arrays_`` and ``set_arrays_``, ``"skops"`` for another scikit-learn
    estimator class, ``None`` (not storable) otherwise."""
    import inspect

    from phri.models.classifier import NeuralClassifier

    if not inspect.isclass(estimator):
        return None
    if issubclass(estimator, NeuralClassifier):
        return "torch"
    if hasattr(estimator, "arrays_") and hasattr(estimator, "set_arrays_"):
        return "arrays"
    return "skops" if hasattr(estimator, "get_params") and hasattr(estimator, "fit") else None
