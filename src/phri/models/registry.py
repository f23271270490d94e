"""The registry of model kinds: each kind of classifier phri can train, save, export and run online, declared once.

A :class:`ModelKind` says everything the rest of phri needs to know about a kind
of model: its name (what ``--model`` takes), the estimator that implements it,
what it reads (``"features"``: the selected features of each window's frames;
``"raw"``: the window's samples), its one-window online inference paths, the
settings a table sweep leaves at the kind's own defaults, and whether the model
file can store it. The pipeline (:class:`~phri.models.StateModel`), the model file
(:mod:`phri.models.export`), the experiments, the online classifier and the CLI
all read this registry; adding a model kind is one :func:`register_model_kind`
call plus its estimator class (see ``docs/architecture.md``).

Examples
--------
>>> model_kind("lstm").reads, model_kind("raw-lstm").reads
('features', 'raw')
>>> {"lstm", "lstm-fcn", "raw-lstm", "context"} <= set(model_kinds(savable=True))   # and any installed plug-in's
True
>>> model_kind("gru")
Traceback (most recent call last):
...
phri.errors.PhriInputError: model: got 'gru', expected a registered model kind, one of [...'lstm'...]
"""

from __future__ import annotations

import dataclasses
import inspect
import types
from collections.abc import Callable, Mapping
from typing import Any

from phri._registry import Registry
from phri.errors import PhriInputError

__all__ = ["PLUGIN_GROUP", "ModelKind", "register_model_kind", "unregister_model_kind", "model_kind", "model_kinds",
           "registered_model_kind", "DEFAULT_MODEL_KIND", "FALLBACK_MODEL_KIND"]

#: phri's recommended kind: what ``phri grinding train`` and :func:`phri.models.workflow.train_state_model` use when
#: none is named and the data suit it (episodes at least as long as its context; otherwise
#: :data:`FALLBACK_MODEL_KIND`, said in the log: :func:`phri.models.workflow.choose_model_kind`). The paper's LSTM is
#: ``"lstm"``.
DEFAULT_MODEL_KIND = "context"
#: The kind used when none is named and the recording's episodes are shorter than the recommended kind's context
#: (short labelled instances, e.g. a classification data set of 300 ms segments): the paper's LSTM on one window.
FALLBACK_MODEL_KIND = "lstm"

#: A one-window predictor: ``predict_proba_one(x) -> (n_classes,)`` float64, for ``x`` the network's input of one
#: window (``(n_features, n_frames)`` or ``(channels, n_timesteps)``).
OnlineNetwork = Callable[[Any], Any]


@dataclasses.dataclass(frozen=True)
class ModelKind:
    """One kind of model, as the rest of phri sees it.

    Attributes
    ----------
    name : what ``--model`` and :class:`~phri.models.StateModel` ``model=`` take
    estimator : the scikit-learn classifier class (or a factory taking keyword parameters) on
        ``(n_windows, n_inputs, n_steps)``
    reads : the registered feature set it reads (:mod:`phri.models.feature_sets`): ``"features"``
        (the selected features of each frame) or ``"raw"`` (the window's samples), or one you registered
    online : one-window inference paths, fastest first: ``{name: build(fitted estimator) -> predictor}``;
        each predictor has ``predict_proba_one(x)``. The online classifier tries them in this
        order and keeps the first that agrees with the batch model; the batch model itself
        (``"reference"``) is always the last resort.
    keeps : settings a table sweep leaves at the estimator's own default (e.g. the LSTM-FCN keeps
        Karim et al.'s 8 LSTM cells when a table sets ``hidden_size``)
    savable : the model file can store it (False: never, e.g. a kind whose estimator comes from a factory)
    store : how the model file stores it (:mod:`phri.models.persistence`): ``"torch"`` (a
        :class:`~phri.models.NeuralClassifier`: its network rebuilt from its arguments and weights),
        ``"skops"`` (another scikit-learn estimator, through ``skops.io``), or ``None``: the default for
        the estimator (``"torch"``, ``"skops"``, or not storable for a factory function)
    trusted : the types (``"module.Class"``) a ``"skops"`` kind's files may hold beyond scikit-learn's and
        numpy's: its own estimator class and anything it keeps inside
    extra : the optional package it needs (``"aeon"``), or ``None``
    description : one line for ``--help`` and the docs
    fit_recording : ``fit_recording(recording, **options) -> fitted StateModel`` for a kind whose
        windows are too long to materialise as a training set (``"context"``: 2 s of history per
        instant); ``None``: train on windows (``StateModel.fit_windows``)
    """

    name: str
    estimator: Callable[..., Any]
    reads: str
    online: Mapping[str, OnlineNetwork] = dataclasses.field(default_factory=dict)
    keeps: tuple[str, ...] = ()
    savable: bool = True
    extra: str | None = None
    description: str = ""
    fit_recording: Callable[..., Any] | None = None
    store: str | None = None
    trusted: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        from phri.models.feature_sets import feature_set     # scikit-learn: not for listing the kind names
        from phri.models.persistence import STORES, store_for

        feature_set(self.reads)                                 # PhriInputError naming the registered sets
        object.__setattr__(self, "online", types.MappingProxyType(dict(self.online)))
        object.__setattr__(self, "trusted", tuple(self.trusted))
        store = self.store if self.store is not None else store_for(self.estimator)
        if store is not None and store not in STORES:
            raise PhriInputError("store", store, f"one of the model file's stores {sorted(STORES)}, or None")
        object.__setattr__(self, "store", store if self.savable else None)
        object.__setattr__(self, "savable", self.savable and store is not None)

    @property
    def available(self) -> bool:
        """True when the optional package it needs (:attr:`extra`) is importable."""
        import importlib.util

        return self.extra is None or importlib.util.find_spec(self.extra) is not None

    def own_parameter_names(self) -> frozenset[str]:
        """The keyword parameters the estimator's ``__init__`` (or factory) takes."""
        target = self.estimator.__init__ if inspect.isclass(self.estimator) else self.estimator
        params = inspect.signature(target).parameters.values()
        return frozenset(p.name for p in params if p.kind is inspect.Parameter.KEYWORD_ONLY or
                         (p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD and p.name != "self"))

    def parameter_names(self) -> frozenset[str]:
        """The settings :meth:`build` takes: the estimator's own keyword parameters and, for one that takes a
        ``training`` :class:`~phri.models.TrainingConfig`, each training setting by its own name."""
        own = self.own_parameter_names()
        if "training" not in own:
            return own
        from phri.models.training import TRAINING_ALIASES, TRAINING_FIELDS

        return own | TRAINING_FIELDS | frozenset(TRAINING_ALIASES)

    def estimator_params(self, settings: Mapping[str, Any]) -> dict[str, Any]:
        """The subset of generic ``settings`` (``n_iterations``, ``hidden_size``, ...) this kind takes,
        minus those it :attr:`keeps` at its own default."""
        accepted = self.parameter_names()
        return {k: v for k, v in settings.items() if k in accepted and k not in self.keeps}

    def build(self, **params: Any) -> Any:
        """A new, unfitted estimator of this kind; training settings given by name (``n_iterations=30``)
        are folded into its ``training`` config over the estimator's own defaults."""
        own = self.own_parameter_names()
        if "training" in own:
            from phri.models.training import fold_training

            params = fold_training(params, getattr(self.estimator, "default_training", None), own=own)
        target = self.estimator.__init__ if inspect.isclass(self.estimator) else self.estimator
        takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in inspect.signature(target).parameters.values())
        if not takes_any and (unknown := sorted(set(params) - own)):
            raise PhriInputError("model_params", unknown, f"parameters of model kind {self.name!r} "
                                 f"({sorted(self.parameter_names())})")
        return self.estimator(**params)


#: The entry-point group of model-kind plug-ins (:mod:`phri._registry`): an entry point names a module that
#: registers its kinds, a :class:`ModelKind`, or a function returning one or a sequence of them.
PLUGIN_GROUP = "phri.model_kinds"


def _install(obj: Any) -> None:
    if callable(obj) and not isinstance(obj, (ModelKind, types.ModuleType)):
        obj = obj()
    for kind in (obj,) if isinstance(obj, ModelKind) else obj if isinstance(obj, (list, tuple)) else ():
        if _KINDS._items.get(kind.name) is not kind:       # a module may have registered it on import already
            register_model_kind(kind)


_KINDS: Registry[ModelKind] = Registry("model kind", field="model", plugins=PLUGIN_GROUP, install=_install)

#: The built-in kinds, registered by name: where each is defined (``"module:attr"``, imported on its first
#: use, as an entry point names it) and whether the model file stores it (so that listing the kinds, e.g.
#: ``phri train --help``, imports neither their modules nor torch; a test checks these facts).
BUILT_IN_KINDS: dict[str, tuple[str, bool]] = {
    "lstm": ("phri.models.kinds:LSTM", True),
    "lstm-fcn": ("phri.models.kinds:LSTM_FCN", True),
    "raw-lstm": ("phri.models.kinds:RAW_LSTM", True),
    "minirocket": ("phri.models.kinds:MINIROCKET", True),
    "context": ("phri.models.kinds:CONTEXT", True),
}
for _name, (_target, _savable) in BUILT_IN_KINDS.items():
    _KINDS.register_lazy(_name, _target, savable=_savable)


def register_model_kind(kind: ModelKind, *, replace: bool = False) -> ModelKind:
    """Add ``kind`` to the registry (``replace=True`` to redefine a name); returns it."""
    if not isinstance(kind, ModelKind):
        raise PhriInputError("kind", type(kind).__name__, "a phri.models.ModelKind")
    return _KINDS.register(kind.name, kind, replace=replace)


def unregister_model_kind(name: str) -> None:
    """Remove a registered kind (tests and plug-ins that registered their own)."""
    _KINDS.unregister(name)


def registered_model_kind(kind: ModelKind):
    """Register ``kind`` for the duration of a ``with`` block (tests, notebooks)."""
    return _KINDS.registered(kind.name, kind)


def model_kind(name: str) -> ModelKind:
    """The registered kind called ``name``; a clear error naming the registered ones otherwise."""
    return _KINDS.get(name)


def model_kinds(*, savable: bool | None = None) -> tuple[str, ...]:
    """Names of the registered kinds in registration order (``savable=True``: those the model file stores)."""
    return tuple(name for name in _KINDS.names() if savable is None or _KINDS.fact(name, "savable") == savable)
