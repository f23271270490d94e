"""The decision-sink interface and the registry of sink URL schemes (the mirror of the sensor scheme registry).

A *sink* takes each block of the stream and the decisions it produced, as they are made, and sends
them somewhere: a robot controller (``udp://HOST:PORT``), a live view (``foxglove://HOST:PORT``), a log
(``mcap:FILE``). It is opened from one string through :func:`open_sink`; each implementation registers
its scheme in its own module with :func:`register_sink`, and a package outside phri registers one
through the entry-point group ``phri.decision_sinks`` (``NAME = "package.module:opener"``), loaded the
first time a scheme is looked up.

``publish`` runs on the decision thread, between two blocks: it must never block and never raise
because a receiver is slow, absent or gone (a sink counts what it could not deliver instead).
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import inspect
import re
import warnings
from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from phri._registry import Registry
from phri.errors import PhriInputError
from phri.sensors.base import SampleBlock

__all__ = [
    "ENTRY_POINT_GROUP",
    "DecisionSink",
    "StreamCursor",
    "open_sink",
    "register_sink",
    "registered_sinks",
    "require",
    "sequence_row",
    "unregister_sink",
]

#: The entry-point group a plug-in package names its sink openers in (``scheme = "module:opener"``).
ENTRY_POINT_GROUP = "phri.decision_sinks"
#: What every opener gets, whatever its scheme.
COMMON_OPTIONS = frozenset({"labels", "channels", "sample_rate_hz"})
#: What the stream hands every opener that names it (a keyword-only parameter) and no other, not even one that
#: takes ``**options``: the shared decision ring (:mod:`~phri.online.sinks.decision_ring`).
STREAM_OPTIONS = frozenset({"decision_ring"})


@runtime_checkable
class DecisionSink(Protocol):
    """Where decisions go as they are made (the protocol :class:`phri.online.session.StreamSession` calls).

    Examples
    --------
    >>> class Count:
    ...     n = 0
    ...     def publish(self, block, decisions): self.n += len(decisions)
    ...     def close(self): pass
    >>> isinstance(Count(), DecisionSink)
    True
    """

    def publish(self, block: SampleBlock | None, decisions: Sequence) -> None:
        """Send ``decisions`` (those ``block`` produced; ``block`` is None for a decision made while the
        source was silent, a stale fault). Never blocks, never raises on a slow or absent receiver."""

    def close(self) -> None:
        """Finish (close the socket, the server, the file); publishing after it is an error."""


@dataclasses.dataclass(frozen=True)
class _SinkScheme:
    opener: Callable[..., DecisionSink]
    form: str
    options: frozenset[str] | None  # keyword options beyond COMMON_OPTIONS; None: any


_SINKS: Registry[_SinkScheme] = Registry("sink scheme", field="publish")
_NAME = re.compile(r"^[a-z][a-z0-9+.-]*$")
_plugins_loaded = False


def _options_of(opener: Callable) -> frozenset[str] | None:
    """The keyword-only options ``opener`` takes beyond the common ones (``None``: it takes ``**options``)."""
    params = inspect.signature(opener).parameters.values()
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return None
    return frozenset(p.name for p in params if p.kind is p.KEYWORD_ONLY) - COMMON_OPTIONS


def register_sink(name: str, opener: Callable[..., DecisionSink], *, form: str | None = None) -> None:
    """Make ``open_sink("NAME:...")`` call ``opener(url, labels=..., channels=..., sample_rate_hz=..., **options)``.

    ``opener`` gets the whole URL, the three common keywords and the options it takes (its other
    keyword-only parameters; a ``**kwargs`` opener takes every option), and returns an open
    :class:`DecisionSink`. ``form`` shows the URL in messages (default ``NAME:...``). Registering a
    name again with another opener is refused.

    >>> register_sink("udp", print)
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: name: got 'udp', expected a sink scheme name not registered yet (or replace=True)
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise PhriInputError("name", name, "a URL scheme: a lower-case letter, then letters, digits, '+', '-' or '.'")
    again = name in _SINKS.names() and _SINKS.get(name).opener is opener  # a module imported twice
    _SINKS.register(name, _SinkScheme(opener, form or f"{name}:...", _options_of(opener)), replace=again)


def unregister_sink(name: str) -> None:
    """Forget the sink scheme ``name`` (nothing happens if it is not registered)."""
    if name in _SINKS.names():
        _SINKS.unregister(name)


def _load_plugins() -> None:
    """Register the openers that installed packages name in the ``phri.decision_sinks`` entry-point group."""
    global _plugins_loaded
    _plugins_loaded = True
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in _SINKS.names():
            continue
        try:
            opener = ep.load()
            register_sink(ep.name, opener, form=getattr(opener, "form", None))
        except Exception as exc:  # a broken plug-in must not break phri's own sinks
            warnings.warn(f"decision sink plug-in {ep.name!r} ({ep.value}) not loaded: {exc}", stacklevel=3)


def registered_sinks() -> dict[str, str]:
    """Each registered sink scheme (plug-ins included) and the URL form it takes.

    >>> registered_sinks()["udp"], registered_sinks()["mcap"]
    ('udp://HOST:PORT', 'mcap:FILE')
    """
    if not _plugins_loaded:
        _load_plugins()
    return {name: _SINKS.get(name).form for name in sorted(_SINKS.names())}


def open_sink(url: str, *, labels: Sequence[str], channels: Sequence[str], sample_rate_hz: float,
              **options) -> DecisionSink:
    """Open the sink that ``url``'s scheme names (``udp://HOST:PORT``, ``foxglove://HOST:PORT``, ``mcap:FILE``, ...).

    ``labels`` are the model's state names in the order of ``Decision.probabilities``
    (``OnlineClassifier.state_names_``), ``channels`` the source's channel names (``SampleBlock.channels``),
    ``sample_rate_hz`` its rate. The other options are one namespace shared by every scheme, as for
    :func:`phri.sensors.open_source`: each opener gets those it takes; one that no scheme takes is refused.
    ``decision_ring`` (the stream's shared :class:`~phri.online.sinks.decision_ring.DecisionRing`) goes only to
    an opener that names it, and is never refused.

    >>> open_sink("serial:/dev/ttyUSB0", labels=["a"], channels=["fz_n"], sample_rate_hz=7000.0)
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: publish: got 'serial:/dev/ttyUSB0', expected a URL of a registered sink scheme: ...udp (udp://HOST:PORT)
    """
    name = url.split(":", 1)[0].lower() if isinstance(url, str) and ":" in url else None
    if name not in _SINKS.names() and not _plugins_loaded:
        _load_plugins()
    if name not in _SINKS.names():
        forms = ", ".join(f"{n} ({form})" for n, form in registered_sinks().items())
        raise PhriInputError("publish", url, f"a URL of a registered sink scheme: {forms}")
    scheme = _SINKS.get(name)
    labels = tuple(str(x) for x in labels)
    channels = tuple(str(x) for x in channels)
    if not labels or not channels:
        raise PhriInputError("labels" if not labels else "channels", [], "at least one name")
    if not np.isfinite(sample_rate_hz) or sample_rate_hz <= 0:
        raise PhriInputError("sample_rate_hz", sample_rate_hz, "a positive rate in Hz")
    common = {"labels": labels, "channels": channels, "sample_rate_hz": float(sample_rate_hz)}
    stream = {k: options.pop(k) for k in STREAM_OPTIONS & set(options)}
    if scheme.options is None:
        return scheme.opener(url, **common, **options)
    common.update({k: v for k, v in stream.items() if k in scheme.options})
    taken = {k: v for k, v in options.items() if k in scheme.options}
    orphans = set(options) - set(taken)
    for other in _SINKS.values():
        orphans = set() if other.options is None else orphans - other.options
    if orphans:
        raise PhriInputError("options", sorted(orphans), f"options a registered sink takes ({name}: {sorted(scheme.options)})")
    return scheme.opener(url, **common, **taken)


def require(module: str, extra: str = "live"):
    """Import an optional dependency of a sink, or say which extra installs it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise PhriInputError(module, "not installed", f"the optional extra '{extra}' (pip install 'phri[{extra}]')") from None


class StreamCursor:
    """Where each decision's sample lies in the block it came from (for the block's wrench and true label).

    A decision's ``index`` counts samples from the stream's start; the cursor counts the samples of the
    blocks it was shown. Where that disagrees (a block not shown to the sink) the sequence number finds it:
    first as an offset from the block's first sequence number, else by search.

    >>> import numpy as np
    >>> from types import SimpleNamespace as D
    >>> b = SampleBlock(np.arange(3.0), np.zeros((3, 6)), np.arange(10, 13), np.zeros(3, np.uint32), 0.0)
    >>> c = StreamCursor()
    >>> c.rows(b, [D(index=2, sequence=12)]), c.rows(b, [D(index=3, sequence=10)])
    ([2], [0])
    """

    def __init__(self) -> None:
        self.n_samples = 0

    def rows(self, block: SampleBlock, decisions: Sequence) -> list[int]:
        """The row of ``block`` that each decision was made at (-1: not in it); then move past the block."""
        first, n = self.n_samples, block.n_samples
        self.n_samples = first + n
        sequence = block.sequence.item  # a Python int: comparing numpy scalars costs more than the rest
        out = []
        for d in decisions:
            i = d.index - first
            out.append(i if 0 <= i < n and sequence(i) == d.sequence else self.find(block, d))
        return out

    @staticmethod
    def find(block: SampleBlock, d) -> int:
        """The row of ``block`` with decision ``d``'s sequence number (-1: none), where its index does not say."""
        return StreamCursor.find_sequence(block, d.sequence)

    @staticmethod
    def find_sequence(block: SampleBlock, number: int) -> int:
        """The row of ``block`` whose sample has sequence number ``number`` (-1: none): first as an offset from
        the block's first number (consecutive numbers), else by search."""
        return sequence_row(block.sequence, number)


def sequence_row(sequence: np.ndarray, number: int) -> int:
    """The row of ``sequence`` (a block's sample sequence numbers) that holds ``number`` (-1: none): first as an
    offset from the first number (consecutive numbers), else by search (the last one that matches).

    >>> sequence_row(np.array([10, 11, 12]), 12), sequence_row(np.array([10, 13, 13]), 13), sequence_row(np.array([1]), 5)
    (2, 2, -1)
    """
    n, item = sequence.shape[0], sequence.item
    i = number - item(0) if n else -1
    if not (0 <= i < n and item(i) == number):
        hit = np.flatnonzero(sequence == number)
        i = int(hit[-1]) if hit.size else -1
    return i
