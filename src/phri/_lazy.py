"""Names of a package imported on first use (PEP 562): what keeps ``import phri`` and ``--help`` light."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_names"]


def lazy_names(package: str, namespace: dict[str, Any], table: Mapping[str, str]
               ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of ``package`` whose names ``table`` maps to their modules.

    >>> ns = {}
    >>> getattr_, dir_ = lazy_names("demo", ns, {"sep": "os"})
    >>> getattr_("sep") == __import__("os").sep, "sep" in ns, dir_()
    (True, True, ['sep'])
    """
    def __getattr__(name: str) -> Any:
        if name in table:
            value = getattr(importlib.import_module(table[name]), name)
            namespace[name] = value          # the next use is a plain lookup
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(table))

    return __getattr__, __dir__
