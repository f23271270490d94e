"""A named registry: what phri's model kinds and feature sets are kept in (one implementation for both),
and the plug-in hook that fills a registry from installed packages' entry points.

Plug-ins: an installed package declares entry points in a group (``phri.model_kinds``,
``phri.sensor_schemes``); each names a module (importing it registers what it holds), a registered
object (a :class:`~phri.models.ModelKind`), or a function that registers (or returns what to register).
:func:`load_plugins` loads a group's entry points once, on first use of its registry; a plug-in that fails
to load is a :class:`PluginError` naming its entry point, package and cause, raised on every use after
(uninstall or fix the package).

>>> r = Registry("colour", field="colour")
>>> _ = r.register("red", 1)
>>> r.get("red"), r.names()
(1, ('red',))
>>> r.get("blue")
Traceback (most recent call last):
...
phri.errors.PhriInputError: colour: got 'blue', expected a registered colour, one of ['red']

An item can be registered by name only, ``"module:attr"`` (as an entry point names it), with the few
facts a listing needs: its module is imported on the first :meth:`Registry.get` (or :meth:`Registry.values`),
so listing names (``--help``) never imports it.

>>> _ = r.register_lazy("sep", "os:sep", length=1)
>>> r.names(), r.fact("sep", "length"), "sep" in r._items and isinstance(r._items["sep"], _Lazy)
(('red', 'sep'), 1, True)
>>> r.get("sep") == __import__("os").sep
True
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, Generic, TypeVar

from phri.errors import PhriInputError, PluginError

__all__ = ["PluginError", "Registry", "load_plugins", "reset_plugins"]

T = TypeVar("T")


_LOADED: dict[str, PluginError | None] = {}     # group -> None (loaded) or the error it raised


def load_plugins(group: str, install: Callable[[Any], None]) -> None:
    """Load every entry point of ``group`` once, handing each loaded object to ``install`` (which registers
    it, or nothing for a module that registered itself on import); a failure is a :class:`PluginError`,
    raised now and on every later call."""
    if group in _LOADED:
        if _LOADED[group] is not None:
            raise _LOADED[group]
        return
    _LOADED[group] = None               # set first: a plug-in that uses its registry while loading sees it
    from importlib.metadata import entry_points

    for ep in sorted(entry_points(group=group), key=lambda e: e.name):
        try:
            install(ep.load())
        except Exception as exc:  # noqa: BLE001 - whatever the plug-in raised, say which plug-in it was
            dist = getattr(ep, "dist", None)
            _LOADED[group] = PluginError(group, ep.name, ep.value, getattr(dist, "name", None), exc)
            raise _LOADED[group] from exc


def reset_plugins(group: str) -> None:
    """Forget that ``group`` was loaded, so the next use loads its entry points again (tests)."""
    _LOADED.pop(group, None)


class _Lazy:
    """An item registered by ``"module:attr"``, built on first use; ``facts`` answer :meth:`Registry.fact` till then."""

    __slots__ = ("target", "facts")

    def __init__(self, target: str, facts: dict[str, Any]):
        self.target = target
        self.facts = facts

    def resolve(self) -> Any:
        import importlib

        module, _, attr = self.target.partition(":")
        obj: Any = importlib.import_module(module)
        for part in attr.split(".") if attr else ():
            obj = getattr(obj, part)
        return obj


class Registry(Generic[T]):
    """Items by name, in registration order; errors name ``field`` and the registered names."""

    def __init__(self, what: str, *, field: str, plugins: str | None = None,
                 install: Callable[[Any], None] | None = None):
        self.what = what
        self.field = field
        self.plugins = plugins          # the entry-point group its plug-ins come from, if any
        self._install = install
        self._items: dict[str, T] = {}

    def _load(self) -> None:
        if self.plugins is not None:
            load_plugins(self.plugins, self._install or (lambda obj: None))

    def register(self, name: str, item: T, *, replace: bool = False) -> T:
        if name in self._items and not replace:
            raise PhriInputError("name", name, f"a {self.what} name not registered yet (or replace=True)")
        self._items[name] = item
        return item

    def register_lazy(self, name: str, target: str, **facts: Any) -> None:
        """Register ``name`` as ``"module:attr"``, imported on first use; ``facts`` (e.g. ``savable=True``)
        answer :meth:`fact` without importing it (a test should check they match the item)."""
        if name in self._items:
            raise PhriInputError("name", name, f"a {self.what} name not registered yet")
        if not isinstance(target, str) or ":" not in target:
            raise PhriInputError("target", target, "'module:attr', as an entry point names an object")
        self._items[name] = _Lazy(target, dict(facts))  # type: ignore[assignment]

    def _resolved(self, name: str) -> T:
        item = self._items[name]
        if isinstance(item, _Lazy):
            item = self._items[name] = item.resolve()
        return item

    def fact(self, name: str, key: str) -> Any:
        """``key`` of the item ``name``: a lazy item's declared fact (not imported), else the item's attribute."""
        if name not in self._items:
            return getattr(self.get(name), key)
        item = self._items[name]
        if isinstance(item, _Lazy) and key in item.facts:
            return item.facts[key]
        return getattr(self._resolved(name), key)

    def unregister(self, name: str) -> None:
        self.get(name)
        del self._items[name]

    @contextmanager
    def registered(self, name: str, item: T) -> Iterator[T]:
        """``item`` registered for the duration of a ``with`` block (tests, notebooks)."""
        self.register(name, item)
        try:
            yield item
        finally:
            self._items.pop(name, None)

    def _has(self, name: Any) -> bool:
        try:
            return name in self._items
        except TypeError:                               # an unhashable name is no registered one
            return False

    def get(self, name: str) -> T:
        if not self._has(name):
            self._load()
            if not self._has(name):
                raise PhriInputError(self.field, name, f"a registered {self.what}, one of {sorted(self._items)}")
        return self._resolved(name)

    def names(self) -> tuple[str, ...]:
        self._load()
        return tuple(self._items)

    def values(self) -> tuple[T, ...]:
        self._load()
        return tuple(self._resolved(name) for name in list(self._items))
