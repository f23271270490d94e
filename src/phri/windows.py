"""Cutting a recording into fixed-length windows, and splitting windows by episode.

A batch of windows is ``(n_windows, n_channels, n_timesteps)`` (see the shape
convention in :mod:`phri.recording`). Windows never cross an episode boundary.

Window lengths are given in ms and cut as a whole number of samples: the nearest
one (:func:`window_length`). When a length is not a whole number of samples at
the recording's rate (300 ms at 47.6 Hz is 14.28 samples) the rounding is stated
in a :class:`WindowRoundingWarning` (300 ms -> 14 samples = 294.1 ms), and every
message about a window says its samples and their true duration.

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
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numba
import numpy as np

from phri.errors import PhriInputError
from phri.recording import UNLABELLED, Recording

__all__ = [
    "PROTOCOLS",
    "WindowRoundingWarning",
    "WindowSet",
    "episode_split",
    "make_windows",
    "max_windows",
    "sample_windows",
    "shuffled_split",
    "split_indices",
    "window_length",
]

#: Train/test protocols: ``paper``: windows shuffled and split 3:1; ``episode``: train and test from disjoint episodes.
PROTOCOLS: tuple[str, ...] = ("paper", "episode")

LABELLINGS = ("pure", "last")


class WindowRoundingWarning(UserWarning):
    """A length in ms that is not a whole number of samples was rounded to the nearest sample."""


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
                f"({_length_text(self.window_ms, self.n_timesteps, self.sample_rate_hz)}), "
                f"{len(np.unique(self.episode))} episode(s))")


def _samples_text(n: int, sample_rate_hz: float) -> str:
    """``"16 samples (336.1 ms at 47.6 Hz)"``: a length in samples with its true duration."""
    return f"{n} sample{'s' if n != 1 else ''} ({1000.0 * n / sample_rate_hz:.4g} ms at {sample_rate_hz:.4g} Hz)"


def _length_text(window_ms: float, n: int, sample_rate_hz: float) -> str:
    """``"5 ms at 7000 Hz"`` when ``window_ms`` is ``n`` whole samples, else ``"300 ms -> 14 samples (294.1 ms at 47.6 Hz)"``."""
    if _is_whole(window_ms, n, sample_rate_hz):
        return f"{window_ms:g} ms at {sample_rate_hz:.4g} Hz"
    return f"{window_ms:g} ms -> {_samples_text(n, sample_rate_hz)}"


def _is_whole(window_ms: float, n: int, sample_rate_hz: float) -> bool:
    return abs(window_ms * sample_rate_hz / 1000.0 - n) <= 1e-6 * max(1, n)


def window_length(window_ms: float, sample_rate_hz: float, *, field: str = "window_ms") -> int:
    """Samples in a window of ``window_ms`` at ``sample_rate_hz``: the nearest whole number, at least 1.

    A length that is not a whole number of samples is rounded, and the rounding is
    stated in a :class:`WindowRoundingWarning` (shown once per length and rate).
    ``field`` names the length in messages (``"hop_ms"`` for a hop).

    >>> window_length(5, 7000), window_length(100, 7000), window_length(1, 1000)
    (35, 700, 1)
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     n = window_length(300, 47.6)
    >>> n, str(caught[0].message)
    (14, 'window_ms=300 is 14.28 samples at 47.6 Hz: rounded to 14 samples (294.1 ms at 47.6 Hz)')
    """
    if isinstance(window_ms, bool) or not isinstance(window_ms, (int, float, np.integer, np.floating)) or not np.isfinite(window_ms) or window_ms <= 0:
        raise PhriInputError(field, window_ms, "a positive number of milliseconds")
    exact = window_ms * sample_rate_hz / 1000.0
    n = round(exact)
    if n < 1:
        raise PhriInputError(field, window_ms, f"at least one sample period ({1000.0 / sample_rate_hz:.4g} ms at {sample_rate_hz:.4g} Hz)")
    if not _is_whole(window_ms, n, sample_rate_hz):
        warnings.warn(f"{field}={window_ms:g} is {exact:.4g} samples at {sample_rate_hz:.4g} Hz: rounded to "
                      f"{_samples_text(n, sample_rate_hz)}", WindowRoundingWarning, stacklevel=2)
    return n


def _window_starts(recording: Recording, n_timesteps: int, labelling: str, *, window_ms: float | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Every valid window start (hop of one sample) and its label, across all episodes."""
    if labelling not in LABELLINGS:
        raise PhriInputError("labelling", labelling, f"one of {list(LABELLINGS)}")
    longest = max((s.stop - s.start for _, s in recording.episode_slices()), default=0)
    if n_timesteps > longest:
        rate = recording.sample_rate_hz
        shown = 1000.0 * n_timesteps / rate if window_ms is None else window_ms
        raise PhriInputError("window_ms", shown, f"a window no longer than the longest episode: {shown:g} ms is "
                             f"{_samples_text(n_timesteps, rate)}, the longest episode {_samples_text(longest, rate)}")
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
    hop = n_timesteps if hop_ms is None else window_length(hop_ms, recording.sample_rate_hz, field="hop_ms")
    starts, y = _window_starts(recording, n_timesteps, labelling, window_ms=window_ms)
    episode_first = np.zeros(recording.n_samples, dtype=np.int64)
    for _, sl in recording.episode_slices():
        episode_first[sl] = sl.start
    on_grid = (starts - episode_first[starts]) % hop == 0
    return _gather(recording, starts[on_grid], n_timesteps, channels, y[on_grid], window_ms, {"hop_ms": hop * 1000.0 / recording.sample_rate_hz, "labelling": labelling})


def _balanced_limit(y: np.ndarray, n_classes: int) -> tuple[int, int]:
    """The most balanced windows the valid labels ``y`` allow, and the class that sets that limit.

    Class ``k`` gets ``n // n_classes`` windows, one more for the first ``n % n_classes``
    classes, so the limit is ``K * smallest`` plus the leading classes that have more.
    """
    sizes = np.bincount(y[y >= 0], minlength=n_classes)[:n_classes]
    smallest = int(np.argmin(sizes))
    m = int(sizes[smallest])
    extra = int(np.argmax(sizes <= m))                     # leading classes with more than m valid windows
    return m * n_classes + extra, smallest


def max_windows(recording: Recording, window_ms: float, *, balance: bool = True, labelling: str = "pure") -> int:
    """The most windows :func:`sample_windows` can draw from ``recording`` with these settings.

    Balanced, the smallest class sets the limit (each class gets the same number,
    within one); otherwise it is every valid window (hop of one sample).

    >>> import numpy as np
    >>> from phri.recording import Recording
    >>> rec = Recording(np.zeros((40, 1)), 1000.0, ["fz_n"], labels=np.repeat([0, 1], [30, 10]), label_names=["a", "b"])
    >>> max_windows(rec, 5), max_windows(rec, 5, balance=False)     # 26 + 6 valid: 7 of 'a' and 6 of 'b'
    (13, 32)
    """
    starts, y = _window_starts(recording, window_length(window_ms, recording.sample_rate_hz), labelling, window_ms=window_ms)
    if not balance:
        return int(starts.size)
    if recording.labels is None:
        raise PhriInputError("balance", True, "a labelled recording (or balance=False)")
    return _balanced_limit(y, len(recording.label_names))[0]


def sample_windows(recording: Recording, window_ms: float, n_windows: int, *, seed: int = 0, balance: bool = True,
                   channels: Sequence[str] | None = None, labelling: str = "pure") -> WindowSet:
    """Draw ``n_windows`` windows at random among all valid starts (hop of one sample).

    With ``balance`` (the paper's "homogenised" data) each class gets
    ``n_windows // n_classes`` windows (the remainder goes to the first classes),
    drawn without replacement. Asking for more than the data hold is an error
    that names the real limit (:func:`max_windows`: with ``balance``, the one the
    smallest class sets). Windows are returned sorted by start.
    """
    if isinstance(n_windows, bool) or not isinstance(n_windows, (int, np.integer)) or n_windows < 1:
        raise PhriInputError("n_windows", n_windows, "a positive whole number")
    rate = recording.sample_rate_hz
    n_timesteps = window_length(window_ms, rate)
    starts, y = _window_starts(recording, n_timesteps, labelling, window_ms=window_ms)
    length = _length_text(window_ms, n_timesteps, rate)
    rng = np.random.default_rng(seed)
    if balance:
        if recording.labels is None:
            raise PhriInputError("balance", True, "a labelled recording (or balance=False)")
        n_classes = len(recording.label_names)
        limit, smallest = _balanced_limit(y, n_classes)
        if n_windows > limit:
            n_small = int(np.sum(y == smallest))
            raise PhriInputError(
                "n_windows", int(n_windows),
                f"at most {limit} balanced {labelling} windows of {length}: the smallest class "
                f"{recording.label_names[smallest]!r} has {n_small} valid windows, {n_classes} classes "
                f"(fewer windows, more data, or balance off)")
        per_class = np.full(n_classes, n_windows // n_classes)
        per_class[: n_windows % n_classes] += 1
        pick = np.sort(np.concatenate([rng.choice(np.flatnonzero(y == k), size=need, replace=False)
                                       for k, need in enumerate(per_class)]))
    else:
        if starts.size < n_windows:
            raise PhriInputError("n_windows", int(n_windows), f"at most {starts.size} valid {labelling} windows of {length}")
        pick = np.sort(rng.choice(starts.size, size=n_windows, replace=False))
    return _gather(recording, starts[pick], n_timesteps, channels, y[pick], window_ms,
                   {"n_windows": int(n_windows), "seed": int(seed), "balance": bool(balance), "labelling": labelling})


def _shuffled_indices(windows: WindowSet, test_size: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    _check_test_size(test_size)
    order = np.random.default_rng(seed).permutation(windows.n_windows)
    n_test = round(test_size * windows.n_windows)
    return np.sort(order[n_test:]), np.sort(order[:n_test])


def _episode_indices(windows: WindowSet, test_size: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    _check_test_size(test_size)
    ids, counts = np.unique(windows.episode, return_counts=True)
    if ids.size < 2:
        raise PhriInputError("episode", ids.tolist(), "windows from at least two episodes for an episode split (a "
                             "recording without episode ids is one episode: give each instance its own id)")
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


def shuffled_split(windows: WindowSet, *, test_size: float = 0.25, seed: int = 0) -> tuple[WindowSet, WindowSet]:
    """Train and test window sets of a shuffled split (the paper's 3:1 protocol).

    Indices instead: :func:`split_indices` with ``"paper"``.
    """
    train, test = _shuffled_indices(windows, test_size, seed)
    return windows.subset(train), windows.subset(test)


def episode_split(windows: WindowSet, *, test_size: float = 0.25, seed: int = 0) -> tuple[WindowSet, WindowSet]:
    """Train and test window sets in which no episode has windows on both sides.

    Whole episodes are moved to the test side, in random order, until it holds
    about ``test_size`` of the windows. Indices instead: :func:`split_indices`
    with ``"episode"``.

    >>> import numpy as np
    >>> from phri.recording import Recording
    >>> rec = Recording(np.zeros((80, 1)), 1000.0, ["fz_n"], labels=np.tile(np.repeat([0, 1], 5), 8),
    ...                 label_names=["a", "b"], episode=np.repeat(np.arange(8), 10))
    >>> train, test = episode_split(make_windows(rec, 5), seed=0)
    >>> train.n_windows, test.n_windows, set(train.episode) & set(test.episode)
    (12, 4, set())
    """
    train, test = _episode_indices(windows, test_size, seed)
    return windows.subset(train), windows.subset(test)


def _check_test_size(test_size: float) -> None:
    if not (0.0 < test_size < 1.0):
        raise PhriInputError("test_size", test_size, "a fraction strictly between 0 and 1")


def split_indices(windows: WindowSet, protocol: str, *, seed: int = 0, test_size: float = 0.25
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Train and test indices of ``windows`` under ``protocol`` (see :data:`PROTOCOLS`): the windows that
    :func:`shuffled_split` (``"paper"``) or :func:`episode_split` (``"episode"``) return."""
    if protocol == "paper":
        return _shuffled_indices(windows, test_size, seed)
    if protocol == "episode":
        return _episode_indices(windows, test_size, seed)
    raise PhriInputError("protocol", protocol, f"one of {PROTOCOLS}")
