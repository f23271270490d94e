"""The recording: the one data type every part of phri produces or consumes.

Signal-shape convention (used throughout phri, see ``docs/architecture.md``):

* a recording's samples are ``(n_samples, n_channels)``;
* a batch of windows is ``(n_windows, n_channels, n_timesteps)``;
* a feature matrix is ``(n_windows, n_features)``.

Channel names carry their unit as a suffix (``fz_n`` in newtons, ``tx_nm`` in
newton-metres, ``x_m``, ``v_m_per_s``); the units are also stored explicitly.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from phri.errors import PhriInputError

__all__ = ["MAX_ABS_VALUE", "UNLABELLED", "WRENCH_CHANNELS", "WRENCH_UNITS", "Recording", "first_bad_value", "unit_of"]

#: The largest magnitude a sample may have: float32's, since windows, features and networks compute in float32
#: (a larger value would become ``inf`` there).
MAX_ABS_VALUE = float(np.finfo(np.float32).max)

WRENCH_CHANNELS: tuple[str, ...] = ("fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm")
WRENCH_UNITS: tuple[str, ...] = ("N", "N", "N", "N*m", "N*m", "N*m")

#: Label value of a sample that belongs to no class (e.g. a retract phase); windows touching it are dropped.
UNLABELLED = -1

_SUFFIX_UNITS = {
    "_n": "N", "_nm": "N*m", "_m": "m", "_m_per_s": "m/s", "_m_per_s2": "m/s^2",
    "_rad": "rad", "_rad_per_s": "rad/s", "_s": "s", "_v": "V", "_a": "A",
}


def first_bad_value(values: np.ndarray) -> tuple[int, ...] | None:
    """Index of the first value that is NaN, infinite or beyond ``MAX_ABS_VALUE`` (``None`` when all are fine).

    >>> first_bad_value(np.array([[1.0, 2.0], [1e300, 0.0]])), first_bad_value(np.zeros(3))
    ((1, 0), None)
    """
    if values.size == 0:
        return None
    hi, lo = values.max(), values.min()          # two passes, no temporaries; a NaN anywhere makes both NaN
    if np.isfinite(hi) and np.isfinite(lo) and max(hi, -lo) <= MAX_ABS_VALUE:
        return None
    ok = np.isfinite(values) & (np.abs(values) <= MAX_ABS_VALUE)
    return tuple(int(i) for i in np.argwhere(~ok)[0])


def unit_of(channel: str) -> str:
    """The unit implied by a channel name's suffix (``""`` when none is recognised).

    >>> unit_of("fz_n"), unit_of("tx_nm"), unit_of("v_m_per_s"), unit_of("status")
    ('N', 'N*m', 'm/s', '')
    """
    for suffix in sorted(_SUFFIX_UNITS, key=len, reverse=True):
        if channel.endswith(suffix):
            return _SUFFIX_UNITS[suffix]
    return ""


@dataclasses.dataclass(frozen=True, eq=False)
class Recording:
    """Time-stamped multichannel samples at a fixed rate, with optional labels.

    Parameters
    ----------
    samples : array, shape (n_samples, n_channels)
        The signal values, float64, in the units of ``units``.
    sample_rate_hz : float
        The nominal fixed sample rate.
    channels : sequence of str
        Channel names, unit as suffix (``fx_n fy_n fz_n tx_nm ty_nm tz_nm`` for a wrench).
    units : sequence of str, optional
        One unit per channel; derived from the names when omitted.
    time_s : array, shape (n_samples,), optional
        Time stamps in seconds, strictly increasing within an episode; defaults to
        ``arange(n_samples) / sample_rate_hz``.
    labels : int array, shape (n_samples,), optional
        Per-sample class index into ``label_names``, or ``UNLABELLED`` (-1).
    label_names : sequence of str, optional
        Names of the label values 0..n_classes-1 (required with ``labels``).
    episode : int array, shape (n_samples,), optional
        Episode id of each sample (defaults to all 0). Windows never cross episodes.
    metadata : mapping, optional
        Source, sensor, simulator config, seed, phri version: anything JSON-serialisable.

    Examples
    --------
    >>> import numpy as np
    >>> rec = Recording(np.zeros((7, 1)), 7000.0, ["fz_n"])
    >>> rec.n_samples, rec.n_channels, rec.units, rec.duration_s
    (7, 1, ('N',), 0.001)
    >>> rec.channel("fz_n").shape
    (7,)
    """

    samples: np.ndarray
    sample_rate_hz: float
    channels: tuple[str, ...]
    units: tuple[str, ...] | None = None
    time_s: np.ndarray | None = None
    labels: np.ndarray | None = None
    label_names: tuple[str, ...] | None = None
    episode: np.ndarray | None = None
    metadata: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = lambda name, value: object.__setattr__(self, name, value)
        samples = np.asarray(self.samples, dtype=np.float64)
        if samples.ndim != 2:
            raise PhriInputError("samples", f"array of shape {samples.shape}", "a 2-D array (n_samples, n_channels)")
        n, c = samples.shape
        if (bad := first_bad_value(samples)) is not None:
            raise PhriInputError(
                f"samples[{bad[0]}, {bad[1]}] (channel {self.channels[bad[1]] if len(self.channels) > bad[1] else bad[1]!r})",
                float(samples[bad[0], bad[1]]), f"finite values within +-{MAX_ABS_VALUE:.4g} (no NaN, inf or overflow)")
        set_("samples", samples)
        rate = self.sample_rate_hz
        if isinstance(rate, bool) or not isinstance(rate, (int, float, np.floating, np.integer)) or not np.isfinite(rate) or rate <= 0:
            raise PhriInputError("sample_rate_hz", rate, "a positive finite number of hertz")
        set_("sample_rate_hz", float(rate))
        channels = tuple(str(ch) for ch in self.channels)
        if len(channels) != c:
            raise PhriInputError("channels", channels, f"{c} names, one per column of samples")
        if len(set(channels)) != c:
            raise PhriInputError("channels", channels, "unique channel names")
        set_("channels", channels)
        units = tuple(unit_of(ch) for ch in channels) if self.units is None else tuple(str(u) for u in self.units)
        if len(units) != c:
            raise PhriInputError("units", units, f"{c} units, one per channel")
        set_("units", units)
        episode = np.zeros(n, dtype=np.int64) if self.episode is None else np.asarray(self.episode)
        if episode.shape != (n,) or not np.issubdtype(episode.dtype, np.integer):
            raise PhriInputError("episode", f"array of shape {episode.shape}, dtype {episode.dtype}", f"{n} integer episode ids")
        set_("episode", episode.astype(np.int64))
        if self.time_s is None:
            time_s = np.arange(n, dtype=np.float64) / self.sample_rate_hz
        else:
            time_s = np.asarray(self.time_s, dtype=np.float64)
            if time_s.shape != (n,):
                raise PhriInputError("time_s", f"array of shape {time_s.shape}", f"{n} time stamps")
            if not np.all(np.isfinite(time_s)):
                raise PhriInputError("time_s", "non-finite values", "finite time stamps in seconds")
            same_episode = episode[1:] == episode[:-1]
            steps = np.diff(time_s)
            if np.any(same_episode & (steps <= 0)):
                i = int(np.argmax(same_episode & (steps <= 0))) + 1
                raise PhriInputError(f"time_s[{i}]", float(time_s[i]), f"a time after time_s[{i - 1}] = {time_s[i - 1]!r} (strictly increasing within an episode)")
        set_("time_s", time_s)
        if self.labels is None:
            if self.label_names is not None:
                set_("label_names", tuple(str(s) for s in self.label_names))
        else:
            labels = np.asarray(self.labels)
            if labels.shape != (n,) or not np.issubdtype(labels.dtype, np.integer):
                raise PhriInputError("labels", f"array of shape {labels.shape}, dtype {labels.dtype}", f"{n} integer labels")
            if self.label_names is None:
                raise PhriInputError("label_names", None, "the names of the label values when labels are given")
            names = tuple(str(s) for s in self.label_names)
            if n and (labels.min() < UNLABELLED or labels.max() >= len(names)):
                bad = labels[(labels < UNLABELLED) | (labels >= len(names))][0]
                raise PhriInputError("labels", int(bad), f"a value in -1..{len(names) - 1} (indices into label_names {list(names)}, -1 for unlabelled)")
            set_("labels", labels.astype(np.int64))
            set_("label_names", names)
        set_("metadata", dict(self.metadata))

    # -- shape ------------------------------------------------------------------------
    @property
    def n_samples(self) -> int:
        return self.samples.shape[0]

    @property
    def n_channels(self) -> int:
        return self.samples.shape[1]

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.sample_rate_hz

    @property
    def episodes(self) -> np.ndarray:
        """The distinct episode ids, in order of first appearance."""
        _, first = np.unique(self.episode, return_index=True)
        return self.episode[np.sort(first)]

    # -- access -----------------------------------------------------------------------
    def channel_index(self, name: str) -> int:
        try:
            return self.channels.index(name)
        except ValueError:
            raise PhriInputError("channel", name, f"one of the recording's channels {list(self.channels)}") from None

    def channel(self, name: str) -> np.ndarray:
        """One channel's samples, shape (n_samples,)."""
        return self.samples[:, self.channel_index(name)]

    def select(self, channels: Sequence[str]) -> Recording:
        """A recording with only ``channels``, in that order."""
        idx = [self.channel_index(ch) for ch in channels]
        return dataclasses.replace(self, samples=self.samples[:, idx], channels=tuple(channels),
                                   units=tuple(self.units[i] for i in idx))

    def resampled(self, sample_rate_hz: float) -> Recording:
        """The recording on a grid of ``sample_rate_hz``, each episode from its first time stamp on.

        Samples are interpolated linearly between the two nearest samples; a label is the
        label of the newest original sample at or before the new time (no label from the future).

        >>> rec = Recording(np.array([[0.0], [1.0], [2.0]]), 1.0, ["x_m"], labels=[0, 1, 1], label_names=["a", "b"])
        >>> r = rec.resampled(2.0)
        >>> r.samples[:, 0].tolist(), r.labels.tolist(), r.metadata["resampled_from_hz"]
        ([0.0, 0.5, 1.0, 1.5, 2.0], [0, 0, 1, 1, 1], 1.0)
        """
        if isinstance(sample_rate_hz, bool) or not np.isfinite(sample_rate_hz) or sample_rate_hz <= 0:
            raise PhriInputError("sample_rate_hz", sample_rate_hz, "a positive finite number of hertz")
        parts: list[tuple[np.ndarray, ...]] = []
        for episode_id, sl in self.episode_slices():
            t = self.time_s[sl]
            new_t = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * sample_rate_hz + 1e-9)) + 1) / sample_rate_hz
            samples = np.column_stack([np.interp(new_t, t, self.samples[sl, c]) for c in range(self.n_channels)]) \
                if self.n_channels else np.zeros((new_t.size, 0))
            last = np.clip(np.searchsorted(t, new_t + 1e-12, side="right") - 1, 0, t.size - 1)
            labels = None if self.labels is None else self.labels[sl][last]
            parts.append((new_t, samples, np.full(new_t.size, episode_id, dtype=np.int64), labels))
        if not parts:
            return dataclasses.replace(self, sample_rate_hz=float(sample_rate_hz))
        return dataclasses.replace(
            self, sample_rate_hz=float(sample_rate_hz), time_s=np.concatenate([p[0] for p in parts]),
            samples=np.concatenate([p[1] for p in parts]), episode=np.concatenate([p[2] for p in parts]),
            labels=None if self.labels is None else np.concatenate([p[3] for p in parts]),
            metadata={**self.metadata, "resampled_from_hz": self.sample_rate_hz})

    def episode_slices(self) -> list[tuple[int, slice]]:
        """``(episode_id, slice)`` for each contiguous run of one episode id."""
        if self.n_samples == 0:
            return []
        breaks = np.flatnonzero(np.diff(self.episode)) + 1
        starts = np.concatenate([[0], breaks])
        stops = np.concatenate([breaks, [self.n_samples]])
        return [(int(self.episode[a]), slice(int(a), int(b))) for a, b in zip(starts, stops)]

    def episode_recording(self, episode_id: int) -> Recording:
        """The samples of one episode (its contiguous runs concatenated)."""
        mask = self.episode == episode_id
        if not mask.any():
            raise PhriInputError("episode", episode_id, f"one of the recording's episodes {self.episodes.tolist()}")
        return self._masked(mask)

    def _masked(self, mask: np.ndarray) -> Recording:
        return dataclasses.replace(
            self, samples=self.samples[mask], time_s=self.time_s[mask], episode=self.episode[mask],
            labels=None if self.labels is None else self.labels[mask])

    @staticmethod
    def concatenate(recordings: Sequence[Recording]) -> Recording:
        """Join recordings with the same channels, rate and label names, one after another. A recording whose episode
        numbers are already taken by those before it (two files, each numbered from 0) has them moved past the
        largest so far: its episodes stay its own, not a continuation of another file's."""
        if not recordings:
            raise PhriInputError("recordings", [], "at least one recording")
        first = recordings[0]
        for i, rec in enumerate(recordings[1:], start=1):
            for attr in ("channels", "units", "sample_rate_hz", "label_names"):
                if getattr(rec, attr) != getattr(first, attr):
                    raise PhriInputError(f"recordings[{i}].{attr}", getattr(rec, attr), f"{getattr(first, attr)!r}, as recordings[0]")
        from phri.contract import wrench_convention_of

        conventions = [wrench_convention_of(rec) for rec in recordings]
        for i, convention in enumerate(conventions):
            if convention != conventions[0]:  # one sign convention per data set (undeclared is one too)
                raise PhriInputError(f"recordings[{i}].metadata.wrench_convention", convention,
                                     f"{conventions[0]!r}, as recordings[0] (convert one: phri convert)")
        labelled = [rec.labels is not None for rec in recordings]
        if any(labelled) and not all(labelled):
            raise PhriInputError("recordings", "a mix of labelled and unlabelled recordings", "all labelled or none")
        return dataclasses.replace(
            first,
            samples=np.concatenate([r.samples for r in recordings]),
            time_s=np.concatenate([r.time_s for r in recordings]),
            episode=np.concatenate(_own_episodes([r.episode for r in recordings])),
            labels=np.concatenate([r.labels for r in recordings]) if all(labelled) else None,
        )

    def equals(self, other: Recording) -> bool:
        """Exact equality of every array, name and the metadata."""
        def same(a, b):
            if a is None or b is None:
                return a is None and b is None
            return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b)
        return (
            same(self.samples, other.samples) and same(self.time_s, other.time_s)
            and same(self.episode, other.episode) and same(self.labels, other.labels)
            and self.sample_rate_hz == other.sample_rate_hz and self.channels == other.channels
            and self.units == other.units and self.label_names == other.label_names
            and dict(self.metadata) == dict(other.metadata)
        )

    def __repr__(self) -> str:
        labels = f", labels={list(self.label_names)}" if self.labels is not None else ""
        return (f"Recording({self.n_samples} samples x {self.n_channels} channels {list(self.channels)}, "
                f"{self.sample_rate_hz:g} Hz, {len(self.episodes)} episode(s){labels})")


def _own_episodes(episodes: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Each array of episode numbers as it is, or moved past the largest before it where it shares a number with
    those (:meth:`Recording.concatenate`).

    >>> [e.tolist() for e in _own_episodes([np.array([0, 0, 1]), np.array([0, 1]), np.array([5])])]
    [[0, 0, 1], [2, 3], [5]]
    """
    out, seen, top = [], set(), None
    for ep in episodes:
        ep = np.asarray(ep, dtype=np.int64)
        mine = set(np.unique(ep).tolist())
        if top is not None and mine & seen:
            ep = ep - int(ep.min()) + top + 1
            mine = set(np.unique(ep).tolist())
        out.append(ep)
        seen |= mine
        if ep.size:
            top = int(ep.max()) if top is None else max(top, int(ep.max()))
    return out
