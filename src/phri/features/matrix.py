"""Feature matrices: the 16 features of a window batch, with their names and provenance.

A batch of windows is ``(n_windows, n_channels, n_timesteps)`` and a feature
matrix ``(n_windows, n_features)`` (phri's shape convention, :mod:`phri.recording`).
The 16 features are the 13 time-domain ones (:mod:`phri.features.time_domain`,
numbered 1-13 as in the paper) followed by the 3 contact-dynamics ones
(:mod:`phri.features.contact_dynamics`), computed on one channel or on several
(default: every channel of the data; names and rate come from the data, never a
silent ``fz_n`` or 7 kHz).

Column names are the bare feature names (``"mean"``, ``"slope"``) for one
channel and ``"<channel>:<feature>"`` (``"fx_n:mean"``) for several.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from phri.errors import PhriInputError
from phri.features.contact_dynamics import CONTACT_FEATURES, N_SUBWINDOWS, contact_features
from phri.features.names import is_pair, parse_feature_names, split_feature_name
from phri.features.time_domain import TIME_DOMAIN_FEATURES, time_domain_features
from phri.windows import WindowSet

__all__ = ["FEATURE_NAMES", "PAPER_SELECTION", "DEFAULT_SAMPLE_RATE_HZ", "FeatureMatrix", "extract_features",
           "resolve_channels"]

#: All 16 features in the paper's order: features 1-13, then ΔF_h, ΔḞ_h, ΔF̄_h.
FEATURE_NAMES: tuple[str, ...] = TIME_DOMAIN_FEATURES + CONTACT_FEATURES

#: The paper's final selection (Group 3): mean, variance, average amplitude, SD and the 3 contact features.
PAPER_SELECTION: tuple[str, ...] = ("mean", "variance", "average_amplitude", "std") + CONTACT_FEATURES

#: The simulated sensor's rate (7 kHz). Never a default: a rate comes from the data (or is named).
DEFAULT_SAMPLE_RATE_HZ = 7000.0


@dataclasses.dataclass(frozen=True, eq=False)
class FeatureMatrix:
    """A feature matrix with its column names and, when known, the windows' labels and provenance.

    Attributes
    ----------
    X : float64 array, shape (n_windows, n_features)
    names : tuple of str, one per column
    y, episode, start : int arrays, shape (n_windows,), or None (as in :class:`~phri.windows.WindowSet`)
    label_names : names of the label values, or None
    sample_rate_hz, window_ms : of the windows the features came from, or None
    channels : the channels the features were computed on
    metadata : the windows' metadata and the feature settings (JSON-ready)

    Examples
    --------
    >>> import numpy as np
    >>> fm = extract_features(np.ones((2, 1, 35)), channels="fz_n", sample_rate_hz=7000.0)
    >>> fm
    FeatureMatrix(2 windows x 16 features on fz_n)
    >>> fm.column("rms").tolist(), fm.select(["mean", "slope"]).names
    ([1.0, 1.0], ('mean', 'slope'))
    """

    X: np.ndarray
    names: tuple[str, ...]
    y: np.ndarray | None = None
    episode: np.ndarray | None = None
    start: np.ndarray | None = None
    label_names: tuple[str, ...] | None = None
    sample_rate_hz: float | None = None
    window_ms: float | None = None
    channels: tuple[str, ...] = ()
    metadata: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.X.ndim != 2 or self.X.shape[1] != len(self.names):
            raise PhriInputError("names", list(self.names), f"one name per column of X (shape {self.X.shape})")

    @property
    def n_windows(self) -> int:
        return self.X.shape[0]

    @property
    def n_features(self) -> int:
        return self.X.shape[1]

    def column(self, name: str) -> np.ndarray:
        """The column called ``name``."""
        return self.X[:, self._index([name])[0]]

    def select(self, names: Sequence[str]) -> FeatureMatrix:
        """The columns ``names``, in that order."""
        idx = self._index(names)
        return dataclasses.replace(self, X=self.X[:, idx], names=tuple(self.names[i] for i in idx))

    def subset(self, index: np.ndarray) -> FeatureMatrix:
        """The rows (windows) at ``index``."""
        pick = {k: (None if getattr(self, k) is None else getattr(self, k)[index]) for k in ("y", "episode", "start")}
        return dataclasses.replace(self, X=self.X[index], **pick)

    def _index(self, names: Sequence[str]) -> list[int]:
        where = {n: i for i, n in enumerate(self.names)}
        missing = [n for n in names if n not in where]
        if missing:
            raise PhriInputError("features", missing, f"names among {list(self.names)}")
        return [where[n] for n in names]

    def __repr__(self) -> str:
        return f"FeatureMatrix({self.n_windows} windows x {self.n_features} features on {','.join(self.channels) or '?'})"


def resolve_channels(channels: str | int | Sequence[str | int] | None, n_channels: int,
                     channel_names: Sequence[str] | None = None) -> tuple[list[int], tuple[str, ...]]:
    """Indices and names of the requested channels of a ``n_channels`` batch.

    ``channels`` is a name, an index, a sequence of them, or ``"all"`` (or ``None``: all).
    Names come from the data: ``channel_names`` are required, except for a
    1-channel batch asked for by its name (it is taken to be that channel). An
    unnamed multi-channel batch is an error, never a silent wrench.

    >>> resolve_channels("fz_n", 6, ["fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm"])
    ([2], ('fz_n',))
    >>> resolve_channels("all", 2, ["fz_n", "x_m"])
    ([0, 1], ('fz_n', 'x_m'))
    >>> resolve_channels("fz_n", 6)
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: channel_names: got None, expected the names of the 6 channels of X (e.g. phri.recording.WRENCH_CHANNELS), or a WindowSet / Recording that carries them
    """
    if channel_names is None:
        if n_channels == 1 and isinstance(channels, str) and channels != "all":
            channel_names = (channels,)
        else:
            raise PhriInputError("channel_names", None, f"the names of the {n_channels} channels of X (e.g. "
                                 "phri.recording.WRENCH_CHANNELS), or a WindowSet / Recording that carries them")
    names = tuple(channel_names)
    if len(names) != n_channels:
        raise PhriInputError("channel_names", list(names), f"{n_channels} names, one per channel of X")
    if channels is None or (isinstance(channels, str) and channels == "all"):
        return list(range(n_channels)), names
    requested = [channels] if isinstance(channels, (str, int, np.integer)) else list(channels)
    if not requested:
        raise PhriInputError("channels", channels, "at least one channel")
    index = []
    for c in requested:
        if isinstance(c, (int, np.integer)) and not isinstance(c, bool) and -n_channels <= c < n_channels:
            index.append(int(c) % n_channels)
        elif isinstance(c, str) and c in names:
            index.append(names.index(c))
        else:
            raise PhriInputError("channels", c, f"a channel name among {list(names)}, an index below {n_channels}, or 'all'")
    return index, tuple(names[i] for i in index)


def _column_names(features: Sequence[str], channel_names: Sequence[str]) -> tuple[str, ...]:
    if len(channel_names) == 1:
        return tuple(features)
    return tuple(f"{c}:{f}" for c in channel_names for f in features)


def check_feature_names(features: Sequence[str] | None) -> tuple[str, ...]:
    """The requested feature names (all 16 when None), validated."""
    if features is None:
        return FEATURE_NAMES
    chosen = (features,) if isinstance(features, str) else tuple(features)
    bad = [f for f in chosen if f not in FEATURE_NAMES]
    if bad or not chosen or len(set(chosen)) != len(chosen):
        raise PhriInputError("features", list(chosen), f"distinct names among {list(FEATURE_NAMES)}")
    return chosen


def feature_block(X2: np.ndarray, features: tuple[str, ...], sample_rate_hz: float, n_subwindows: int) -> np.ndarray:
    """The ``features`` of a single-channel batch ``(n_windows, n_timesteps)`` -> ``(n_windows, len(features))``."""
    parts, where = [], {}
    if any(f in TIME_DOMAIN_FEATURES for f in features):
        parts.append(time_domain_features(X2))
        where.update({f: i for i, f in enumerate(TIME_DOMAIN_FEATURES)})
    if any(f in CONTACT_FEATURES for f in features):
        offset = sum(p.shape[1] for p in parts)
        parts.append(contact_features(X2, sample_rate_hz, n_subwindows))
        where.update({f: offset + i for i, f in enumerate(CONTACT_FEATURES)})
    full = parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)
    return full if len(features) == full.shape[1] and all(where[f] == i for i, f in enumerate(features)) \
        else full[:, [where[f] for f in features]]


def _pair_block(X: np.ndarray, pairs: tuple[str, ...], index: list[int], names: tuple[str, ...], rate: float,
                n_subwindows: int) -> tuple[np.ndarray, tuple[str, ...]]:
    """The columns named by ``"channel:feature"`` pairs, each channel's features computed once."""
    split = [split_feature_name(p) for p in pairs]
    wanted: dict[str, list[str]] = {}
    for channel, feature in split:
        wanted.setdefault(channel, []).append(feature)
    blocks = {c: feature_block(X[:, index[names.index(c)], :], tuple(fs), rate, n_subwindows)
              for c, fs in wanted.items()}
    F = np.stack([blocks[c][:, wanted[c].index(f)] for c, f in split], axis=1)   # (n_windows, n_pairs)
    return F, tuple(pairs)


def check_finite(F: np.ndarray, X: np.ndarray, channels: Sequence[int]) -> None:
    """Raise a :class:`PhriInputError` naming the first bad window when any feature is NaN or inf."""
    if np.isfinite(F).all():
        return
    bad_windows = np.flatnonzero(~np.isfinite(F).all(axis=1))
    samples = np.asarray(X[bad_windows][:, list(channels), :], dtype=np.float64).reshape(bad_windows.size, -1)
    bad_input = np.flatnonzero(~np.isfinite(samples).all(axis=1))
    if bad_input.size:
        raise PhriInputError("X", f"{bad_input.size} window(s) with NaN/inf samples, the first at index {bad_windows[bad_input[0]]}",
                             "finite samples in every window")
    raise PhriInputError("X", f"window {bad_windows[0]} whose features overflow float64", "samples below ~1e75 in magnitude")


def extract_features(X: np.ndarray | WindowSet, *, channels: str | int | Sequence[str | int] | None = None,
                     features: Sequence[str] | None = None, sample_rate_hz: float | None = None,
                     channel_names: Sequence[str] | None = None, n_subwindows: int = N_SUBWINDOWS) -> FeatureMatrix:
    """The features of a window batch, as a :class:`FeatureMatrix`.

    Parameters
    ----------
    X : WindowSet, or array of shape (n_windows, n_channels, n_timesteps)
        A window set carries its channel names, sample rate and labels into the result.
    channels : channel name(s), index(es) or ``"all"``; default every channel of the data (the
        six wrench axes of a grinding window set). The paper's pipeline asks for ``"fz_n"``.
    features : names among :data:`FEATURE_NAMES` (default all 16, in the paper's order), or
        ``"channel:feature"`` pairs (:func:`~phri.features.parse_feature_names`; then exactly those
        columns, in that order, named as given; each pair's channel among ``channels``).
    sample_rate_hz : the windows' rate (taken from a WindowSet; required for an array).
    channel_names : names of an array's channels (required for an array of several channels).
    n_subwindows : sub-windows of the ``slope_range`` feature.
    """
    ws = X if isinstance(X, WindowSet) else None
    if ws is not None:
        X, channel_names = ws.X, ws.channels
        sample_rate_hz = ws.sample_rate_hz if sample_rate_hz is None else sample_rate_hz
    X = np.asarray(X)
    if X.ndim != 3 or X.shape[2] < 1 or not np.issubdtype(X.dtype, np.number):
        raise PhriInputError("X", f"array of shape {X.shape} and dtype {X.dtype}", "numbers of shape (n_windows, n_channels, n_timesteps >= 1)")
    rate = sample_rate_hz
    if rate is None:
        raise PhriInputError("sample_rate_hz", None, "the windows' rate in samples per second (a WindowSet carries it)")
    if isinstance(rate, bool) or not isinstance(rate, (int, float, np.number)) or not np.isfinite(rate) or rate <= 0:
        raise PhriInputError("sample_rate_hz", sample_rate_hz, "a positive number of samples per second")
    if isinstance(n_subwindows, bool) or not isinstance(n_subwindows, (int, np.integer)) or n_subwindows < 1:
        raise PhriInputError("n_subwindows", n_subwindows, "a positive whole number")
    index, names = resolve_channels(channels, X.shape[1], channel_names)
    if features is not None and not isinstance(features, str) and any(is_pair(f) for f in features):
        chosen = parse_feature_names(list(features), names)           # (channel, feature) pairs, in their order
        F, columns = _pair_block(X, chosen, index, names, float(rate), int(n_subwindows))
    else:
        chosen = check_feature_names(features)
        F = np.concatenate([feature_block(X[:, c, :], chosen, float(rate), int(n_subwindows)) for c in index], axis=1)
        columns = _column_names(chosen, names)
    check_finite(F, X, index)
    settings = {"features": list(chosen), "channels": list(names), "n_subwindows": int(n_subwindows), "sample_rate_hz": float(rate)}
    if ws is None:
        return FeatureMatrix(F, columns, sample_rate_hz=float(rate), channels=names, metadata={"features": settings})
    return FeatureMatrix(F, columns, y=ws.y, episode=ws.episode, start=ws.start,
                         label_names=ws.label_names, sample_rate_hz=float(rate), window_ms=ws.window_ms, channels=names,
                         metadata={"windows": dict(ws.metadata), "features": settings})
