"""The sensor interface: sample blocks, the source protocol, its statistics, and the registry of URL schemes.

A sample source hands out :class:`SampleBlock` s, a few consecutive samples each,
in the order they were measured. Samples follow the recording shape convention
(``(n_samples, n_channels)``, see ``docs/architecture.md``); the channels are
named, with units, and default to the six wrench axes
(:data:`phri.recording.WRENCH_CHANNELS`).

Sources are opened from a string ``SCHEME:REST`` through a registry: each
implementation registers its scheme in its own module (``netft://HOST[:PORT]`` in
:mod:`phri.sensors.netft`, ``replay:FILE`` in :mod:`phri.sensors.replay`), and
:func:`open_source` looks the scheme up. Installed packages add schemes through the
entry-point group ``phri.sensor_schemes`` (:data:`PLUGIN_GROUP`, loaded on first use).
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import types
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from phri.errors import PhriInputError
from phri.recording import UNLABELLED, WRENCH_CHANNELS, WRENCH_UNITS, Recording, unit_of

__all__ = [
    "PLUGIN_GROUP",
    "SampleBlock",
    "SampleSource",
    "SourceStats",
    "iter_blocks",
    "open_source",
    "record_blocks",
    "register_scheme",
    "registered_schemes",
    "sensor_range_of",
    "unregister_scheme",
]


#: The fields of a :class:`SampleBlock` with their dtype (each C-contiguous).
_BLOCK_DTYPES = (("time_s", np.float64), ("samples", np.float64), ("sequence", np.int64), ("status", np.uint32))


@dataclasses.dataclass(frozen=True, eq=False)
class SampleBlock:
    """Consecutive samples from a source.

    Attributes
    ----------
    Each array is made a writable, C-contiguous array of that dtype (a copy only where the source's was not).

    time_s : float64, shape (n,)
        Sample times on the source's clock, seconds (sensor: from the sequence number and the rate).
    samples : float64, shape (n, n_channels)
        The values, in the units of ``units`` (the recording shape convention).
    sequence : int64, shape (n,)
        Sample counter; consecutive samples differ by exactly 1, a larger step means samples were lost.
    status : uint32, shape (n,)
        Sensor status word per sample, 0 when healthy.
    receive_time_s : float
        Host clock (``time.perf_counter``) when the block's first datagram was read (the
        client then drains what else is queued, which may have arrived a little later).
    labels : int64, shape (n,), optional
        Ground-truth label per sample (replays of labelled recordings only).
    channels : tuple of str
        One name per column of ``samples``; default the wrench ``fx_n fy_n fz_n tx_nm ty_nm tz_nm``.
    units : tuple of str, optional
        One per channel; default derived from the names' suffixes (:func:`phri.recording.unit_of`).

    Examples
    --------
    >>> import numpy as np
    >>> b = SampleBlock(time_s=np.array([0.0, 0.001]), samples=np.zeros((2, 6)), sequence=np.array([0, 1]),
    ...                 status=np.zeros(2, np.uint32), receive_time_s=0.0)
    >>> b.n_samples, b.n_channels, b.units[2]
    (2, 6, 'N')
    >>> SampleBlock(np.array([0.0]), np.zeros((1, 2)), np.array([0]), np.zeros(1, np.uint32), 0.0,
    ...             channels=("x_m", "v_m_per_s")).units
    ('m', 'm/s')
    """

    time_s: np.ndarray
    samples: np.ndarray
    sequence: np.ndarray
    status: np.ndarray
    receive_time_s: float
    labels: np.ndarray | None = None
    channels: tuple[str, ...] = WRENCH_CHANNELS
    units: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        # cheap checks only: a block is made once per read on the live path
        shape = np.shape(self.samples)
        if len(shape) != 2 or shape[1] != len(self.channels):
            raise PhriInputError("samples", f"array of shape {shape}",
                                 f"(n, {len(self.channels)}): one column per channel of {list(self.channels)}")
        # one memory layout and dtype per field, whatever the source: the compiled decision path is specialised
        # once (and warmed up before the stream, OnlineClassifier.warm_up), never again at a live block
        for name, dtype in _BLOCK_DTYPES:
            a = getattr(self, name)
            if not (isinstance(a, np.ndarray) and a.dtype == dtype and a.flags.c_contiguous and a.flags.writeable):
                # (np.ascontiguousarray would hand a read-only array back as it is: a datagram parsed with
                # np.frombuffer is one, and a read-only array is another signature, compiled at the live block)
                object.__setattr__(self, name, np.require(a, dtype=dtype, requirements=("C", "W")))
        if self.units is None:
            units = WRENCH_UNITS if self.channels == WRENCH_CHANNELS else tuple(unit_of(ch) for ch in self.channels)
            object.__setattr__(self, "units", units)

    @property
    def n_samples(self) -> int:
        return self.samples.shape[0]

    @property
    def n_channels(self) -> int:
        return len(self.channels)


@dataclasses.dataclass(frozen=True)
class SourceStats:
    """Counters of a source's stream so far (:meth:`SampleSource.stats`).

    A packet is the source's unit of transport (a datagram for the Net F/T; a replay
    has none to lose). ``n_lost_packets`` counts packets missing from the source's
    sequence, ``n_malformed`` packets that could not be decoded, ``n_out_of_order``
    packets that came after a newer one (delivered), ``n_status_faults`` samples
    with a non-zero status word.

    >>> SourceStats(n_samples=10)
    SourceStats(n_samples=10, n_lost_packets=0, n_malformed=0, n_out_of_order=0, n_status_faults=0)
    """

    n_samples: int = 0
    n_lost_packets: int = 0
    n_malformed: int = 0
    n_out_of_order: int = 0
    n_status_faults: int = 0


@runtime_checkable
class SampleSource(Protocol):
    """What the online classifier and the fault monitor read from: a sensor client or a replay."""

    sample_rate_hz: float
    channels: tuple[str, ...]

    def read_block(self, timeout_s: float | None = None) -> SampleBlock | None:
        """The next block, or ``None`` if nothing arrived within ``timeout_s``."""

    @property
    def exhausted(self) -> bool:
        """True once the source will produce no more samples."""

    def stats(self) -> SourceStats:
        """Counters of the stream so far."""

    def close(self) -> None:
        """Release the source (socket, file)."""

    # optional: ``sensor_range`` (channel -> largest magnitude the sensor measures; the fault monitor's
    # range, see phri.online.faults.fault_config_for), ``realtime`` (False: faster than real time) and
    # ``wrench_convention`` (phri.contract: a model trained on another convention refuses the source)


def iter_blocks(source: SampleSource, *, timeout_s: float = 0.1, idle_stop_s: float | None = 1.0,
                n_samples: int | None = None, duration_s: float | None = None) -> Iterator[SampleBlock]:
    """Blocks of ``source`` until it is exhausted, ``n_samples`` were read, ``duration_s`` passed,
    or nothing arrived for ``idle_stop_s`` seconds (``None``: no such limit)."""
    received = 0
    t_end = None if duration_s is None else time.perf_counter() + duration_s
    idle_since = time.perf_counter()
    while not source.exhausted:
        wait = timeout_s if t_end is None else min(timeout_s, max(t_end - time.perf_counter(), 1e-4))
        block = source.read_block(wait)
        now = time.perf_counter()
        if block is not None:
            idle_since = now
            yield block
            received += block.n_samples
            if n_samples is not None and received >= n_samples:
                return
        elif idle_stop_s is not None and now - idle_since > idle_stop_s:
            return
        if t_end is not None and now >= t_end:
            return


def record_blocks(blocks: Iterable[SampleBlock], sample_rate_hz: float, *, metadata: Mapping[str, Any] | None = None,
                  label_names: Sequence[str] | None = None) -> Recording:
    """The samples of ``blocks`` as a :class:`~phri.recording.Recording`, with the status word as a channel.

    The channels are the blocks' plus ``status``; time starts at 0 at the first sample.
    A sample whose time is not after every earlier one (out of order) is left out, since a
    recording's time must increase; ``metadata["n_out_of_order_dropped"]`` counts them. With
    ``label_names``, the blocks' ``labels`` (indices into them; -1 where a block has none) are the labels.

    >>> import numpy as np
    >>> b = SampleBlock(np.array([1.0, 1.001, 1.0005]), np.ones((3, 6)), np.array([0, 2, 1]), np.zeros(3, np.uint32), 0.0)
    >>> rec = record_blocks([b], 1000.0, metadata={"source": "doc"})
    >>> rec.n_samples, rec.channels[-1], rec.time_s.tolist(), rec.metadata["n_out_of_order_dropped"]
    (2, 'status', [0.0, 0.001], 1)
    """
    blocks = list(blocks)
    if not blocks or not any(b.n_samples for b in blocks):
        raise PhriInputError("blocks", len(blocks), "at least one block with samples")
    first = blocks[0]
    if any(b.channels != first.channels for b in blocks):
        raise PhriInputError("blocks", "blocks with different channels", f"the channels {list(first.channels)} in every block")
    time_s = np.concatenate([b.time_s for b in blocks])
    keep = np.r_[True, time_s[1:] > np.maximum.accumulate(time_s)[:-1]]
    samples = np.concatenate([b.samples for b in blocks])[keep]
    status = np.concatenate([b.status for b in blocks])[keep].astype(np.float64)
    labels = None
    if label_names is not None:
        labels = np.concatenate([np.full(b.n_samples, UNLABELLED, np.int64) if b.labels is None
                                 else np.asarray(b.labels, np.int64) for b in blocks])[keep]
    return Recording(np.column_stack([samples, status]), sample_rate_hz, (*first.channels, "status"),
                     units=(*first.units, ""), time_s=time_s[keep] - time_s[0], labels=labels,
                     label_names=None if label_names is None else tuple(label_names),
                     metadata={**(metadata or {}), "n_out_of_order_dropped": int((~keep).sum())})


def sensor_range_of(metadata: Mapping[str, Any]) -> dict[str, float] | None:
    """The range of the sensor a recording came from, per channel, from its metadata; ``None`` if unknown.

    ``metadata["sensor_range"]`` (channel -> largest magnitude the sensor measures) where a source wrote
    it (``phri netft-read`` from a calibration's ``cfgmr``); for a recording of ``phri.grinding.simulate``
    the simulated sensor's saturation (``force_range_n`` on Fx, Fy, twice that on Fz, ``torque_range_nm``).

    >>> sensor_range_of({"simulator_config": {"force_range_n": 290.0, "torque_range_nm": 10.0}})["fz_n"]
    580.0
    >>> sensor_range_of({}) is None
    True
    """
    given = metadata.get("sensor_range")
    if isinstance(given, Mapping):
        return {str(k): float(v) for k, v in given.items()}
    sim = metadata.get("simulator_config")
    if isinstance(sim, Mapping) and "force_range_n" in sim and "torque_range_nm" in sim:
        f, t = float(sim["force_range_n"]), float(sim["torque_range_nm"])
        return dict(zip(WRENCH_CHANNELS, (f, f, 2.0 * f, t, t, t)))
    return None


# -- the registry of URL schemes ------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Scheme:
    opener: Callable[..., SampleSource]
    form: str
    options: frozenset[str] | None  # keyword options the opener takes; None: any


_SCHEMES: dict[str, _Scheme] = {}
_NAME = re.compile(r"^[a-z][a-z0-9+.-]*$")
#: The entry-point group of sensor-scheme plug-ins: an entry point names a module that calls
#: :func:`register_scheme` on import, or a function that does (or returns ``(name, opener, form)``).
PLUGIN_GROUP = "phri.sensor_schemes"


def _install(obj: Any) -> None:
    if callable(obj) and not isinstance(obj, types.ModuleType):
        obj = obj()
    if isinstance(obj, tuple) and len(obj) == 3:
        register_scheme(obj[0], obj[1], form=obj[2])


def _schemes() -> dict[str, _Scheme]:
    """The registered schemes, installed plug-ins' included (loaded on first use, once)."""
    from phri._registry import load_plugins

    load_plugins(PLUGIN_GROUP, _install)
    return _SCHEMES


def register_scheme(name: str, opener: Callable[..., SampleSource], *, form: str | None = None) -> None:
    """Make ``open_source("NAME:...")`` call ``opener(url, **options)``.

    ``opener`` gets the whole URL and the options it takes (its keyword parameters,
    read from its signature; a ``**kwargs`` opener takes every option) and returns an
    open :class:`SampleSource`. ``form`` shows the URL in messages (default ``NAME:...``).
    Registering a name again with another opener is refused; unregister it first.

    >>> register_scheme("netft", print)
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: name: got 'netft', expected a scheme not registered yet (netft is netft://HOST[:PORT])
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise PhriInputError("name", name, "a URL scheme: a lower-case letter, then letters, digits, '+', '-' or '.'")
    known = _SCHEMES.get(name)
    if known is not None and known.opener is not opener:
        raise PhriInputError("name", name, f"a scheme not registered yet ({name} is {known.form})")
    params = inspect.signature(opener).parameters.values()
    takes_any = any(p.kind is p.VAR_KEYWORD for p in params)
    options = None if takes_any else frozenset(p.name for p in params if p.kind is p.KEYWORD_ONLY)
    _SCHEMES[name] = _Scheme(opener, form or f"{name}:...", options)


def unregister_scheme(name: str) -> None:
    """Forget the scheme ``name`` (nothing happens if it is not registered)."""
    _SCHEMES.pop(name, None)


def registered_schemes() -> dict[str, str]:
    """Each registered scheme and the URL form it takes.

    >>> registered_schemes()["replay"]
    'replay:FILE'
    """
    return {name: s.form for name, s in sorted(_schemes().items())}


def open_source(url: str, **options) -> SampleSource:
    """Open the source that ``url``'s scheme names (``netft://HOST[:PORT]``, ``replay:FILE``, ...).

    The options are one namespace shared by every scheme: each scheme's opener gets
    the options it takes and the others are left out, so a command line can pass all
    of its source options to any URL (``realtime`` reaches a replay, ``calibration`` a
    Net F/T). An option that no registered scheme takes is refused.

    >>> open_source("serial:/dev/ttyUSB0")
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: source: got 'serial:/dev/ttyUSB0', expected a URL of a registered scheme: ...netft://HOST[:PORT]...replay:FILE...
    """
    name = url.split(":", 1)[0].lower() if isinstance(url, str) and ":" in url else None
    scheme = _schemes().get(name)
    if scheme is None:
        forms = ", ".join(f"{n} ({s.form})" for n, s in sorted(_SCHEMES.items()))
        raise PhriInputError("source", url, f"a URL of a registered scheme: {forms}")
    if scheme.options is None:
        source = scheme.opener(url, **options)
        _check_declared(source, name, options.get("wrench_convention"))
        return source
    taken = {k: v for k, v in options.items() if k in scheme.options}
    orphans = set(options) - set(taken)
    for other in _SCHEMES.values():
        orphans = set() if other.options is None else orphans - other.options
    if orphans:  # a typo, most likely: no scheme would ever read it
        raise PhriInputError("options", sorted(orphans), f"options a registered scheme takes ({name}: {sorted(scheme.options)})")
    source = scheme.opener(url, **taken)
    _check_declared(source, name, options.get("wrench_convention"))
    return source


def _check_declared(source, scheme: str, given) -> None:
    """A ``wrench_convention`` given for a source must be the one it then declares: a scheme that does not take
    the option would otherwise drop it, and the model's check with it."""
    if given is None:
        return
    from phri.contract import CONVENTION_KEY, declared_convention, wrench_convention_of

    wanted = declared_convention(None, given)
    declared = wrench_convention_of(source)
    if declared != wanted:
        source.close()
        raise PhriInputError(CONVENTION_KEY, given, f"a source that declares it (the {scheme} scheme "
                             f"{'declares ' + repr(declared) if declared else 'takes no wrench_convention'})")
