"""How samples reach the online classifier: a block's channels bound to the model's by name, the source's rate
checked against the model's, and bare samples made a :class:`~phri.sensors.base.SampleBlock` (sequence numbers
from their times where none are given). See :class:`~phri.online.classifier.OnlineClassifier`.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from phri.errors import PhriInputError
from phri.sensors.base import SampleBlock

__all__ = ["RATE_RTOL", "ChannelBinding", "as_block", "check_rate", "sequence_from_time"]

#: A source's rate within this fraction of the model's is taken as the model's (see :func:`check_rate`).
RATE_RTOL = 0.01


class ChannelBinding:
    """The columns of a block that give a model's channels in the model's order, found by name once per channel tuple.

    Examples
    --------
    >>> binding = ChannelBinding(("fx_n", "fz_n"))
    >>> binding.columns(("fx_n", "fz_n")) is None        # the model's own order: the block as is
    True
    >>> binding.columns(("fz_n", "fy_n", "fx_n")).tolist()  # any order; extra channels are ignored
    [2, 0]
    >>> binding.columns(("fx_n", "fy_n"))
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: channels: got ['fx_n', 'fy_n'], expected the model's channels ['fx_n', 'fz_n'] (missing ['fz_n'])
    """

    def __init__(self, channels: tuple[str, ...]):
        self.channels = tuple(channels)
        self._columns: dict[tuple[str, ...], np.ndarray | None] = {self.channels: None}

    def columns(self, channels: tuple[str, ...]) -> np.ndarray | None:
        """Columns of a block with ``channels`` that give the model's channels in its order (``None``: as is)."""
        if channels not in self._columns:
            missing = [ch for ch in self.channels if ch not in channels]
            if missing:
                raise PhriInputError("channels", list(channels), f"the model's channels {list(self.channels)} "
                                     f"(missing {missing})")
            self._columns[channels] = np.array([channels.index(ch) for ch in self.channels])
        return self._columns[channels]


def check_rate(rate_hz: float, model_rate_hz: float) -> None:
    """Refuse a source rate ``rate_hz`` that is not the model's ``model_rate_hz`` (within :data:`RATE_RTOL`).

    A model sees time through its sample count: a 5 kHz stream in a 7 kHz model's window is a
    window 1.4 times too long, and its decisions would be wrong without any sign of it. Rates within
    ``RATE_RTOL`` (1 %) pass: a rate estimated from time stamps (an imported bag) is rarely exact.

    >>> check_rate(7010.0, 7000.0)
    >>> check_rate(5000.0, 7000.0)
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: source.sample_rate_hz: got 5000.0, expected the model's sample rate, 7000 Hz (...)
    """
    rate = float(rate_hz)
    if not np.isclose(rate, model_rate_hz, rtol=RATE_RTOL, atol=0.0):
        raise PhriInputError("source.sample_rate_hz", rate,
                             f"the model's sample rate, {model_rate_hz:g} Hz (train a model at the source's "
                             "rate, or resample the recording)")


def sequence_from_time(t: np.ndarray, *, last_time_s: float, last_sequence: int, sample_rate_hz: float) -> np.ndarray:
    """Sequence numbers from the sample times ``t`` at the nominal rate: a time jump of k periods is a step of k.

    So a jump without sequence numbers is a ``sequence_gap`` fault, not a window spanning the gap.
    A time that is not finite or not after the previous one counts one step (the monitor flags it).
    ``last_time_s`` and ``last_sequence``: the stream's newest finite time and sequence number before ``t``.

    >>> sequence_from_time(np.array([0.002, 0.003, 0.006]), last_time_s=0.001, last_sequence=0,
    ...                    sample_rate_hz=1000.0).tolist()
    [1, 2, 5]
    """
    with np.errstate(invalid="ignore"):
        steps = np.rint(np.diff(np.concatenate([[last_time_s], t])) * sample_rate_hz)
        steps = np.where(np.isfinite(steps) & (steps >= 1), steps, 1).astype(np.int64)
    return last_sequence + np.cumsum(steps)


def as_block(X, time_s, sequence, status, receive_time_s, *, binding: ChannelBinding, n_channels: int,
             sample_rate_hz: float, last_time_s: float, last_sequence: int) -> SampleBlock:
    """``X`` as a :class:`~phri.sensors.base.SampleBlock` in the model's channels.

    A block's channels are bound by name (``binding``); samples ``(n, n_channels)`` or one ``(n_channels,)`` need
    ``time_s``, and get ``sequence`` from their times (:func:`sequence_from_time`) where it is ``None``, and
    ``receive_time_s`` from ``time.perf_counter()`` now where it is ``None``.
    """
    if isinstance(X, SampleBlock):
        index = binding.columns(tuple(X.channels))
        if index is None:
            return X
        return dataclasses.replace(X, samples=X.samples[:, index], channels=binding.channels, units=None)
    w = np.asarray(X, dtype=np.float64)
    if w.ndim == 1:
        w = w[None]
    if w.ndim != 2 or w.shape[1] != n_channels:
        raise PhriInputError("X", f"array of shape {np.shape(X)}", f"a SampleBlock, or samples (n, {n_channels})")
    if time_s is None:
        raise PhriInputError("time_s", None, "the samples' times in s (or pass a SampleBlock)")
    n = w.shape[0]
    t = np.broadcast_to(np.asarray(time_s, dtype=np.float64), (n,))
    seq = sequence_from_time(t, last_time_s=last_time_s, last_sequence=last_sequence, sample_rate_hz=sample_rate_hz) \
        if sequence is None else np.broadcast_to(np.asarray(sequence, np.int64), (n,))
    st = np.broadcast_to(np.asarray(status, dtype=np.uint32), (n,))
    arrived = time.perf_counter() if receive_time_s is None else float(receive_time_s)
    return SampleBlock(time_s=t, samples=w, sequence=seq, status=st, receive_time_s=arrived, channels=binding.channels)
