"""Validation shared by every command: numeric options, output paths, one-line usage errors.

* :func:`install` wraps every registered command so that each numeric option and
  argument is checked before the command runs: finite, and in the range that
  :data:`RULES` gives its parameter name (positive unless listed), the error
  naming the option (``--hop-ms: got 0.0, expected a number > 0``).
* :func:`check_output` refuses an output that exists (unless ``--overwrite``), a
  folder where a file goes, and a suffix the command does not write, before any work.
* :func:`usage_line` turns a command-line parsing error (text where a number goes,
  a missing option) into one line that names the option.

A command added later is covered by :func:`install` with no edit here; a numeric
option whose valid range is not "positive" gets its row in :data:`RULES`.
"""

from __future__ import annotations

import functools
import inspect
import math
import os
import types
import typing
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from phri.errors import PhriInputError

__all__ = [
    "COMMAND_RULES",
    "RULES",
    "Rule",
    "check_output",
    "check_outputs",
    "install",
    "numeric_parameters",
    "rule_for",
    "usage_line",
]


class Rule(typing.NamedTuple):
    """A closed or open numeric interval; ``None``: unbounded on that side."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False          # True: low itself is not allowed
    high_open: bool = False
    note: str = ""
    also: tuple[float, ...] = ()    # values allowed outside the interval (``-1`` = one per core)

    def allows(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if value in self.also:
            return True
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            return False
        return not (self.high is not None and (value > self.high or (self.high_open and value == self.high)))

    def expected(self, integer: bool) -> str:
        what = "a whole number" if integer else "a finite number"
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {self.low:g}")
        if self.high is not None:
            parts.append(f"{'<' if self.high_open else '<='} {self.high:g}")
        also = "".join(f" or {v:g}" for v in self.also)
        return f"{what} {' and '.join(parts)}".strip() + also + (f" ({self.note})" if self.note else "")


POSITIVE = Rule(0, low_open=True)
NON_NEGATIVE = Rule(0)
ANY = Rule()
FRACTION = Rule(0, 1)

#: The valid range of a numeric parameter, by the command function's parameter name (every command).
#: A numeric parameter not listed must be positive (> 0; >= 1 for whole numbers).
RULES: dict[str, Rule] = {
    "seed": Rule(0, note="a random seed"),
    "alt_seed": Rule(0, note="a random seed"),
    "batch_size": Rule(0, note="0 = full batch"),
    "raw_step_ms": Rule(0, note="0 = one sample a step"),
    "minirocket_train": Rule(0, note="0 = all training windows"),
    "train_passes": Rule(0, note="0 = the split's training passes"),
    "drop_probability": FRACTION,
    "threshold": Rule(0, 1, low_open=True),
    "tol": NON_NEGATIVE,
    "port": Rule(1, 65535, note="a UDP port"),
    "episodes_plot": ANY,
    "episode": ANY,               # episode ids are the recording's own numbers
}

#: Overrides for one command: ``(command name, parameter name) -> Rule``.
COMMAND_RULES: dict[tuple[str, str], Rule] = {
    ("netft-sim", "rate_hz"): Rule(0, note="0 = as fast as possible"),
    ("plot", "episodes"): ANY,
    ("simulate", "jobs"): Rule(1, also=(-1,), note="-1 = one per core"),
    ("stream", "cpu"): Rule(0, note="a core number"),
}


def _numeric_kind(annotation: Any) -> type | None:
    """``int`` or ``float`` when the annotation is one of them, optional, or a list of them; else ``None``."""
    if annotation in (int, float) and annotation is not bool:
        return annotation
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType, list, tuple, Sequence):
        kinds = {_numeric_kind(a) for a in typing.get_args(annotation) if a is not type(None) and a is not Ellipsis}
        kinds.discard(None)
        return kinds.pop() if len(kinds) == 1 else None
    return None


def _option_name(parameter: inspect.Parameter) -> str:
    """``--hop-ms`` (the first long flag of a typer.Option), or ``HOP_MS`` for an argument."""
    info = parameter.default
    decls = [d for d in (getattr(info, "param_decls", None) or ()) if isinstance(d, str)]
    longs = [d.split("/")[0] for d in decls if d.startswith("--")]
    if longs:
        return longs[0]
    if type(info).__name__ == "ArgumentInfo":
        return parameter.name.upper()
    return "--" + parameter.name.replace("_", "-")


def rule_for(command: str, name: str, kind: type) -> Rule:
    """The rule of parameter ``name`` of ``command``: its override, its row in RULES, or positive."""
    rule = COMMAND_RULES.get((command, name)) or RULES.get(name)
    if rule is not None:
        return rule
    return Rule(1) if kind is int else POSITIVE


def numeric_parameters(callback: Callable) -> list[tuple[str, str, type]]:
    """``(parameter name, option name, int or float)`` of each numeric parameter of a command function."""
    hints = typing.get_type_hints(inspect.unwrap(callback))
    out = []
    for p in inspect.signature(inspect.unwrap(callback)).parameters.values():
        kind = _numeric_kind(hints.get(p.name))
        if kind is not None:
            out.append((p.name, _option_name(p), kind))
    return out


def _validated(callback: Callable, command: str) -> Callable:
    checks = [(name, option, kind, rule_for(command, name, kind)) for name, option, kind in numeric_parameters(callback)]

    @functools.wraps(callback)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        for name, option, kind, rule in checks:
            value = kwargs.get(name)
            for v in value if isinstance(value, (list, tuple)) else [value]:
                if v is not None and not rule.allows(float(v)):
                    raise PhriInputError(option, v, rule.expected(kind is int))
        return callback(*args, **kwargs)

    wrapper.__phri_validated__ = True
    return wrapper


def _commands(app: Any) -> Iterable[Any]:
    """Every registered command (typer ``CommandInfo``) of ``app`` and its sub-apps."""
    yield from app.registered_commands
    for group in app.registered_groups:
        yield from _commands(group.typer_instance)


def install(app: Any) -> Any:
    """Wrap every command of ``app`` (a typer app) with the numeric checks; idempotent; returns ``app``."""
    for info in _commands(app):
        if info.callback is not None and not getattr(info.callback, "__phri_validated__", False):
            name = info.name or info.callback.__name__.removesuffix("_cmd").replace("_", "-")
            info.callback = _validated(info.callback, name)
    return app


def check_output(path: str | os.PathLike | None, *, overwrite: bool, field: str,
                 suffixes: Sequence[str] | None = None) -> Path | None:
    """Refuse, before any work, an output ``path`` that exists (without ``overwrite``), is a folder, lies in
    no existing folder, or lacks one of ``suffixes`` (so ``plot -o x.py`` never turns a script into a PNG)."""
    if path is None:
        return None
    from phri._atomic import check_target

    p = Path(path)
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise PhriInputError(field, str(p), f"a file ending in {' or '.join(suffixes)}")
    return check_target(p, overwrite=overwrite, field=field)


def check_outputs(folder: str | os.PathLike, names: Iterable[str], *, overwrite: bool, field: str) -> Path:
    """:func:`check_output` for each file ``names`` a command writes into ``folder`` (which may not exist yet)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise PhriInputError(field, str(folder), "a folder (it is a file)")
    if folder.is_dir():
        for name in names:
            check_output(folder / name, overwrite=overwrite, field=field)
    return folder


def usage_line(exc: Exception) -> str:
    """A command-line parsing error as one line naming the option (no usage block, no box)."""
    message = " ".join(str(getattr(exc, "message", None) or exc).split())
    param = getattr(exc, "param", None)
    hint = getattr(exc, "param_hint", None)
    if hint is None and param is not None:
        opts = getattr(param, "opts", None) or [getattr(param, "name", "")]
        hint = " / ".join(o for o in opts if o)
    if isinstance(hint, (list, tuple)):
        hint = " / ".join(hint)
    return f"{hint}: {message}" if hint and str(hint) not in message else message
