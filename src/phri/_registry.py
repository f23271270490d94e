"""A named registry: what phri's model kinds and feature sets are kept in (one implementation for both).

>>> r = Registry("colour", field="colour")
>>> _ = r.register("red", 1)
>>> r.get("red"), r.names()
(1, ('red',))
>>> r.get("blue")
Traceback (most recent call last):
...
phri.errors.PhriInputError: colour: got 'blue', expected a registered colour, one of ['red']
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Generic, TypeVar

from phri.errors import PhriInputError

__all__ = ["Registry"]

T = TypeVar("T")


class Registry(Generic[T]):
    """Items by name, in registration order; errors name ``field`` and the registered names."""

    def __init__(self, what: str, *, field: str):
        self.what = what
        self.field = field
        self._items: dict[str, T] = {}

    def register(self, name: str, item: T, *, replace: bool = False) -> T:
        if name in self._items and not replace:
            raise PhriInputError("name", name, f"a {self.what} name not registered yet (or replace=True)")
        self._items[name] = item
        return item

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

    def get(self, name: str) -> T:
        try:
            return self._items[name]
        except (KeyError, TypeError):
            raise PhriInputError(self.field, name, f"a registered {self.what}, one of {sorted(self._items)}") from None

    def names(self) -> tuple[str, ...]:
        return tuple(self._items)

    def values(self) -> tuple[T, ...]:
        return tuple(self._items.values())
