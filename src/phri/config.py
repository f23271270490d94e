"""Frozen config dataclasses: validation, and loading from TOML/JSON.

A field typed ``tuple[float, float]`` is a ``[low, high]`` range (each episode or
run draws from it); it must have two elements with ``low <= high``.

A config field declares its valid range in its metadata::

    stiffness_n_per_m: float = field(default=2e5, metadata=bounds(1e3, 1e8, "..."))

:func:`config_from_mapping` builds a config from a (nested) mapping, rejecting
unknown keys, wrong types and out-of-range values with a :class:`PhriInputError`
that names the field. :func:`config_to_dict` is its inverse, so every output
file can embed the config it was made with.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
import typing
from pathlib import Path
from typing import Any, TypeVar

from phri.errors import PhriInputError

__all__ = ["bounds", "config_from_mapping", "config_to_dict", "load_config", "validate_config"]

C = TypeVar("C")


def bounds(low: float | None = None, high: float | None = None, doc: str = "") -> dict[str, Any]:
    """Field metadata: inclusive numeric range and a one-line reason for the default."""
    return {"low": low, "high": high, "doc": doc}


def _check_value(name: str, value: Any, f: dataclasses.Field, where: str) -> Any:
    hint = f.type
    low, high = f.metadata.get("low"), f.metadata.get("high")
    if hint in (float, "float"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise PhriInputError(name, value, "a number", where=where)
        value = float(value)
        if not math.isfinite(value):
            raise PhriInputError(name, value, "a finite number", where=where)
    elif hint in (int, "int"):
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise PhriInputError(name, value, "a whole number", where=where)
    elif hint in (bool, "bool"):
        if not isinstance(value, bool):
            raise PhriInputError(name, value, "true or false", where=where)
    elif hint in (str, "str"):
        if not isinstance(value, str):
            raise PhriInputError(name, value, "a string", where=where)
        choices = f.metadata.get("choices")
        if choices and value not in choices:
            raise PhriInputError(name, value, f"one of {sorted(choices)}", where=where)
    elif isinstance(hint, str) and hint.startswith("tuple"):
        if not isinstance(value, (list, tuple)) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
            raise PhriInputError(name, value, "a list of finite numbers", where=where)
        value = tuple(float(v) for v in value)
        if hint.replace(" ", "") == "tuple[float,float]" and (len(value) != 2 or value[0] > value[1]):
            # Every (float, float) field in phri's configs is a [low, high] range.
            raise PhriInputError(name, list(value), "a [low, high] pair with low <= high", where=where)
    if low is not None or high is not None:
        items = value if isinstance(value, tuple) else (value,)
        for item in items:
            if (low is not None and item < low) or (high is not None and item > high):
                raise PhriInputError(name, value, f"a value in [{low}, {high}]", where=where)
    return value


def validate_config(config: Any, *, where: str = "config") -> None:
    """Check every field of a (possibly nested) config against its declared bounds."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            validate_config(value, where=f"{where}.{f.name}")
        else:
            _check_value(f.name, value, f, where)
    check = getattr(config, "check", None)
    if callable(check):
        check()


def config_from_mapping(cls: type[C], data: typing.Mapping[str, Any], *, where: str = "config") -> C:
    """Build ``cls`` from a mapping, validating keys, types and ranges.

    Examples
    --------
    >>> from dataclasses import dataclass, field
    >>> @dataclass(frozen=True)
    ... class Spring:
    ...     stiffness_n_per_m: float = field(default=100.0, metadata=bounds(0.0, None))
    >>> config_from_mapping(Spring, {"stiffness_n_per_m": 50})
    Spring(stiffness_n_per_m=50.0)
    >>> config_from_mapping(Spring, {"stifness_n_per_m": 50})
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: config: stifness_n_per_m: got 'stifness_n_per_m', expected one of the known keys ['stiffness_n_per_m']
    """
    if not isinstance(data, typing.Mapping):
        raise PhriInputError(where, data, "a table of settings")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key not in fields:
            raise PhriInputError(key, key, f"one of the known keys {sorted(fields)}", where=where)
        f = fields[key]
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if dataclasses.is_dataclass(default):
            kwargs[key] = config_from_mapping(type(default), value, where=f"{where}.{key}")
        else:
            kwargs[key] = _check_value(key, value, f, where)
    config = cls(**kwargs)
    validate_config(config, where=where)
    return config


def config_to_dict(config: Any) -> dict[str, Any]:
    """A plain, JSON-ready dict of a (nested) config; tuples become lists."""
    out = dataclasses.asdict(config)

    def _lists(obj: Any) -> Any:
        if isinstance(obj, dict):
            return {k: _lists(v) for k, v in obj.items()}
        if isinstance(obj, tuple):
            return [_lists(v) for v in obj]
        return obj

    return _lists(out)


def load_config(cls: type[C], path: str | Path) -> C:
    """Load ``cls`` from a ``.toml`` or ``.json`` file (the same keys as the dataclass)."""
    p = Path(path)
    if not p.is_file():
        raise PhriInputError("config", str(p), "an existing .toml or .json file")
    try:
        if p.suffix.lower() == ".toml":
            data = tomllib.loads(p.read_text())
        elif p.suffix.lower() == ".json":
            data = json.loads(p.read_text())
        else:
            raise PhriInputError("config", str(p), "a file ending in .toml or .json")
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PhriInputError("config", str(p), f"valid {p.suffix[1:].upper()} text ({type(exc).__name__}: {exc})"[:300]) from None
    except RecursionError:  # a JSON nested thousands deep
        raise PhriInputError("config", str(p), f"valid {p.suffix[1:].upper()} of a sensible depth") from None
    return config_from_mapping(cls, data, where=str(p))

