"""Cutting a recording into fixed-length windows, and splitting windows by episode.

A batch of windows is ``(n_windows, n_channels, n_timesteps)`` (see the shape
convention in :mod:`phri.recording`). Windows never cross an episode boundary.

Labelling rules
---------------
``"pure"``
    A window takes a class only when every one of its samples has that class;
    windows that straddle a transition, or touch an unlabelled sample, are
    dropped (the paper's "invalid data are eliminated").
``"last"``
    A window takes the class of its newest sample (what an online classifier is
    asked to report); windows whose newest sample is unlabelled are dropped.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numba
import numpy as np

from phri.errors import PhriInputError
from phri.recording import UNLABELLED, Recording

__all__ = ["WindowSet", "make_windows", "sample_windows", "window_length", "episode_split", "shuffled_split",
           "split_indices", "PROTOCOLS"]

#: Train/test protocols: ``paper``: windows shuffled and split 3:1; ``episode``: train and test from disjoint episodes.
PROTOCOLS: tuple[str, ...] = ("paper", "episode")

LABELLINGS = ("pure", "last")


@dataclasses.dataclass(frozen=True, eq=False)
class WindowSet:
    """A batch of equal-length windows with their labels and provenance.

    Attributes
    ----------
    X : float32 array, shape (n_windows, n_channels, n_timesteps)
    y : int array, shape (n_windows,); -1 where the recording had no labels
    episode : int array, shape (n_windows,), the episode each window came from
    start : int array, shape (n_windows,), index of each window's first sample in the recording
    """

    X: np.ndarray
    y: np.ndarray
    episode: np.ndarray
    start: np.ndarray
    channels: tuple[str, ...]
    units: tuple[str, ...]
    label_names: tuple[str, ...] | None
    sample_rate_hz: float
    window_ms: float
    metadata: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def n_windows(self) -> int:
        return self.X.shape[0]

    @property
    def n_timesteps(self) -> int:
        return self.X.shape[2]

    def subset(self, index: np.ndarray) -> WindowSet:
        """The windows at ``index`` (an integer or boolean array)."""
        return dataclasses.replace(self, X=self.X[index], y=self.y[index], episode=self.episode[index], start=self.start[index])

    def class_counts(self) -> dict[str, int]:
        names = self.label_names or ()
        return {name: int(np.sum(self.y == i)) for i, name in enumerate(names)}

    def __repr__(self) -> str:
        return (f"WindowSet({self.n_windows} windows x {len(self.channels)} channels x {self.n_timesteps} steps "
                f"({self.window_ms:g} ms at {self.sample_rate_hz:g} Hz), {len(np.unique(self.episode))} episode(s))")


def window_length(window_ms: float, sample_rate_hz: float) -> int:
    """Samples in a window of ``window_ms`` (rounded to the nearest sample, at least 1).

    >>> window_length(5, 7000), window_length(100, 7000), window_length(1, 1000)
    (35, 700, 1)
    """
    if isinstance(window_ms, bool) or not isinstance(window_ms, (int, float, np.integer, np.floating)) or not np.isfinite(window_ms) or window_ms <= 0:
        raise PhriInputError("window_ms", window_ms, "a positive number of milliseconds")
    n = int(round(window_ms * sample_rate_hz / 1000.0))
    if n < 1:
        raise PhriInputError("window_ms", window_ms, f"at least one sample period ({1000.0 / sample_rate_hz:g} ms at {sample_rate_hz:g} Hz)")
    return n


def _window_starts(recording: Recording, n_timesteps: int, labelling: str) -> tuple[np.ndarray, np.ndarray]:
    """Every valid window start (hop of one sample) and its label, across all episodes."""
    if labelling not in LABELLINGS:
        raise PhriInputError("labelling", labelling, f"one of {list(LABELLINGS)}")
    longest = max((s.stop - s.start for _, s in recording.episode_slices()), default=0)
    if n_timesteps > longest:
        raise PhriInputError("window_ms", 1000.0 * n_timesteps / recording.sample_rate_hz,
                             f"a window no longer than the longest episode ({1000.0 * longest / recording.sample_rate_hz:g} ms)")
    labels = recording.labels
    starts, ys = [], []
    for _, sl in recording.episode_slices():
        length = sl.stop - sl.start
        if length < n_timesteps:
            continue
        s = np.arange(sl.start, sl.stop - n_timesteps + 1)
        if labels is None:
            starts.append(s)
            ys.append(np.full(s.shape, UNLABELLED))
            continue
        seg = labels[sl]
        if labelling == "last":
            y = labels[s + n_timesteps - 1]
            keep = y != UNLABELLED
        else:
            # A window [a, a+T) is pure when no label change lies inside it.
            changes = np.concatenate([[0], np.cumsum(seg[1:] != seg[:-1])])
            a = s - sl.start
            pure = changes[a + n_timesteps - 1] == changes[a]
            y = seg[a]
            keep = pure & (y != UNLABELLED)
        starts.append(s[keep])
        ys.append(y[keep])
    return np.concatenate(starts).astype(np.int64), np.concatenate(ys).astype(np.int64)


@numba.njit(cache=True)
def _copy_windows(samples, starts, n_timesteps, out):
    # (n_samples, n_channels) -> out (n_windows, n_channels, n_timesteps); contiguous writes.
    for i in range(starts.shape[0]):
        s = starts[i]
        for c in range(samples.shape[1]):
            for t in range(n_timesteps):
                out[i, c, t] = samples[s + t, c]


def _gather(recording: Recording, starts: np.ndarray, n_timesteps: int, channels: Sequence[str] | None, y: np.ndarray,
            window_ms: float, metadata: Mapping[str, Any] | None) -> WindowSet:
    rec = recording if channels is None else recording.select(channels)
    X = np.empty((starts.size, rec.n_channels, n_timesteps), dtype=np.float32)
    _copy_windows(np.ascontiguousarray(rec.samples), starts, n_timesteps, X)
    meta = {"recording": dict(recording.metadata), **(metadata or {})}
    return WindowSet(X=X, y=y, episode=recording.episode[starts], start=starts, channels=rec.channels, units=rec.units,
                     label_names=recording.label_names, sample_rate_hz=recording.sample_rate_hz,
                     window_ms=float(window_ms), metadata=meta)


def make_windows(recording: Recording, window_ms: float, *, hop_ms: float | None = None, channels: Sequence[str] | None = None,
                 labelling: str = "pure") -> WindowSet:
    """Cut ``recording`` into windows of ``window_ms`` every ``hop_ms`` (default: no overlap).

    Starts are laid on a grid of ``hop`` samples from each episode's first sample;
    windows dropped by the labelling rule leave gaps in the grid.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.recording import Recording
    >>> rec = Recording(np.arange(20.0)[:, None], 1000.0, ["fz_n"], labels=np.repeat([0, 1], 10), label_names=["a", "b"])
    >>> ws = make_windows(rec, 5)
    >>> ws.X.shape, ws.y.tolist()
    ((4, 1, 5), [0, 0, 1, 1])
    >>> make_windows(rec, 5, hop_ms=2).y.tolist()     # the windows starting at 6 and 8 straddle the change
    [0, 0, 0, 1, 1, 1]
    """
    n_timesteps = window_length(window_ms, recording.sample_rate_hz)
    hop = n_timesteps if hop_ms is None else window_length(hop_ms, recording.sample_rate_hz)
    starts, y = _window_starts(recording, n_timesteps, labelling)
    episode_first = np.zeros(recording.n_samples, dtype=np.int64)
    for _, sl in recording.episode_slices():
        episode_first[sl] = sl.start
    on_grid = (starts - episode_first[starts]) % hop == 0
    return _gather(recording, starts[on_grid], n_timesteps, channels, y[on_grid], window_ms, {"hop_ms": hop * 1000.0 / recording.sample_rate_hz, "labelling": labelling})


def sample_windows(recording: Recording, window_ms: float, n_windows: int, *, seed: int = 0, balance: bool = True,
                   channels: Sequence[str] | None = None, labelling: str = "pure") -> WindowSet:
    """Draw ``n_windows`` windows at random among all valid starts (hop of one sample).

    With ``balance`` (the paper's "homogenised" data) each class gets
    ``n_windows // n_classes`` windows (the remainder goes to the first classes),
    drawn without replacement; a class with too few valid windows is an error
    that says how many there are. Windows are returned sorted by start.
    """
    if isinstance(n_windows, bool) or not isinstance(n_windows, (int, np.integer)) or n_windows < 1:
        raise PhriInputError("n_windows", n_windows, "a positive whole number")
    n_timesteps = window_length(window_ms, recording.sample_rate_hz)
    starts, y = _window_starts(recording, n_timesteps, labelling)
    rng = np.random.default_rng(seed)
    if balance:
        if recording.labels is None:
            raise PhriInputError("balance", True, "a labelled recording (or balance=False)")
        n_classes = len(recording.label_names)
        per_class = np.full(n_classes, n_windows // n_classes)
        per_class[: n_windows % n_classes] += 1
        chosen = []
        for k, need in enumerate(per_class):
            pool = np.flatnonzero(y == k)
            if pool.size < need:
                raise PhriInputError(
                    "n_windows", int(n_windows),
                    f"at most {pool.size * n_classes} for balanced {window_ms:g} ms windows: class "
                    f"{recording.label_names[k]!r} has only {pool.size} valid windows (simulate more episodes)")
            chosen.append(rng.choice(pool, size=need, replace=False))
        pick = np.sort(np.concatenate(chosen))
    else:
        if starts.size < n_windows:
            raise PhriInputError("n_windows", int(n_windows), f"at most {starts.size} valid {window_ms:g} ms windows")
        pick = np.sort(rng.choice(starts.size, size=n_windows, replace=False))
    return _gather(recording, starts[pick], n_timesteps, channels, y[pick], window_ms,
                   {"n_windows": int(n_windows), "seed": int(seed), "balance": bool(balance), "labelling": labelling})


def shuffled_split(windows: WindowSet, *, test_size: float = 0.25, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Indices of a shuffled train/test split of windows (the paper's 3:1 protocol)."""
    _check_test_size(test_size)
    order = np.random.default_rng(seed).permutation(windows.n_windows)
    n_test = int(round(test_size * windows.n_windows))
    return np.sort(order[n_test:]), np.sort(order[:n_test])


def episode_split(windows: WindowSet, *, test_size: float = 0.25, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Indices of a train/test split in which no episode has windows on both sides.

    Whole episodes are moved to the test side, in random order, until it holds
    about ``test_size`` of the windows.
    """
    _check_test_size(test_size)
    ids, counts = np.unique(windows.episode, return_counts=True)
    if ids.size < 2:
        raise PhriInputError("episode", ids.tolist(), "windows from at least two episodes for an episode split")
    order = np.random.default_rng(seed).permutation(ids.size)
    target = test_size * windows.n_windows
    test_ids, total = [], 0
    for i in order:
        if total >= target or len(test_ids) == ids.size - 1:
            break
        test_ids.append(ids[i])
        total += counts[i]
    is_test = np.isin(windows.episode, test_ids)
    return np.flatnonzero(~is_test), np.flatnonzero(is_test)


def _check_test_size(test_size: float) -> None:
    if not (0.0 < test_size < 1.0):
        raise PhriInputError("test_size", test_size, "a fraction strictly between 0 and 1")


def split_indices(windows: WindowSet, protocol: str, *, seed: int = 0, test_size: float = 0.25
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Train and test indices of ``windows`` under ``protocol`` (see :data:`PROTOCOLS`)."""
    if protocol == "paper":
        return shuffled_split(windows, test_size=test_size, seed=seed)
    if protocol == "episode":
        return episode_split(windows, test_size=test_size, seed=seed)
    raise PhriInputError("protocol", protocol, f"one of {PROTOCOLS}")
