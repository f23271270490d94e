"""Fail-safe fault monitoring of a sensor stream: a fault and a stop request, never a guess.

:class:`FaultMonitor` is fed the same :class:`~phri.sensors.base.SampleBlock` s as the
online classifier (``update(block)`` changes its state; ``state()`` and
``predict()`` do not). A sample is *faulty* when

==================  ==============================================================================
``non_finite``      a wrench value or its time stamp is NaN or inf
``sensor_status``   the sensor's status word is not 0
``saturated``       ``|value| >= (1 - saturation_margin) * wrench_range`` on a wrench axis: at (or within
                    the margin, 0.5 % by default, of) the sensor's rated range, where a clipping sensor or
                    simulator holds it; channels other than ``fx_n fy_n fz_n tx_nm ty_nm tz_nm`` have no range
``frozen``          every channel bit-identical to the sample before for longer than ``frozen_after_ms``
                    (20 ms) of sample time: a live sensor's noise moves its last bit far more often
``out_of_order``    its time is not after the previous sample's, or its sequence number not greater (an old
                    or replayed sample: it never counts as clean)
``sequence_gap``    its sequence number is more than 1 after the previous one (samples were lost)
``stale``           more than ``stale_after_s`` passed since the previous sample, by sample time or
                    (with ``host_stale``, the default) by the host time the blocks arrived
``old_data``        (with ``host_stale``) older than ``max_data_age_ms`` (20 ms) when its block arrived; see below
==================  ==============================================================================

The online classifier adds ``model_output``: the model gave a non-finite probability.

and at a given host time ``now_s`` the stream is ``stale`` when no block has
arrived for more than ``stale_after_s``.

Data age. The sensor's clock (a sample's ``time_s``) and the host's (a block's
``receive_time_s``) differ by an unknown constant, so the monitor tracks their
offset ``receive_time_s - time_s`` of each block's newest sample: its *minimum* so far is
the offset of fresh data. The minimum may rise by ``clock_drift_ppm`` of the host time
that passed (two clocks drift apart), never faster. A sample's age is its offset minus
that minimum; one older than ``max_data_age_ms`` is ``old_data``. So a sensor that
pauses and then sends its backlog at once, or a reader that falls behind, gives
``old_data`` faults on the backlog, and decisions resume on fresh data. A constant
offset from the first block on is a clock offset, not age, and is never seen.

Recovery rule: the monitor reports healthy at a sample only when that sample and
the ``recovery_samples - 1`` before it are all clean (a full clean window after
the last fault; at start-up, after the first ``recovery_samples`` samples). With
``recovery_samples`` at least the classifier's window length, no window holding
a faulty sample, or spanning a gap, is ever classified. One exception: data that
arrived *late* (host-clock staleness or ``old_data`` only: every sample present, in order, in
time, within range) damaged no window, so after it the monitor is healthy again
once ``late_recovery_samples`` clean samples (10 ms at 7 kHz by default) have
passed, not a whole window; a model with a 2 s context is not blind for 2 s after
every host hiccup. A stall is still a fault while it lasts. ``stop`` is requested
whenever the monitor is not healthy; with ``latch_stop`` it stays requested after
recovery until :meth:`FaultMonitor.acknowledge` is called.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping

import numpy as np
from numba import njit

from phri.config import bounds, validate_config
from phri.errors import PhriInputError
from phri.online import _fault_kernel as _k
from phri.recording import WRENCH_CHANNELS

__all__ = ["FaultConfig", "FaultMonitor", "FaultReason", "FaultState", "fault_config_for"]


class FaultReason(str, enum.Enum):
    """Why the monitor is in fault; a sample with several faults reports the first of
    non_finite, sensor_status, saturated, frozen, out_of_order, sequence_gap, stale, old_data. ``model_output``
    is the classifier's: the model's probabilities were not finite (a broken model never gives a state)."""

    NO_DATA = "no_data"
    STALE = "stale"
    NON_FINITE = "non_finite"
    SATURATED = "saturated"
    SENSOR_STATUS = "sensor_status"
    OUT_OF_ORDER = "out_of_order"
    SEQUENCE_GAP = "sequence_gap"
    FROZEN = "frozen"
    OLD_DATA = "old_data"
    MODEL_OUTPUT = "model_output"


# per-sample fault code: 0 = clean, k = _CODES[k]; a sample with several faults gets the lowest code
_CODES = (None, FaultReason.NON_FINITE, FaultReason.SENSOR_STATUS, FaultReason.SATURATED, FaultReason.FROZEN,
          FaultReason.OUT_OF_ORDER, FaultReason.SEQUENCE_GAP, FaultReason.STALE, FaultReason.OLD_DATA, FaultReason.STALE)
# 8 (old_data: too old on arrival) and 9 (stale by host arrival time only) damage no window: the short late
# recovery applies after them (phri.online._fault_kernel)


@dataclasses.dataclass(frozen=True)
class FaultConfig:
    """Thresholds of a :class:`FaultMonitor`.

    The default range is an ATI Delta SI-660-60 (660 N in x, y; 1980 N in z; 60 N*m); set it to your sensor's
    (:func:`fault_config_for` takes it from the source: a recording's ``sensor_range`` metadata, a Net F/T
    calibration's ``cfgmr``). ``host_stale=False`` judges staleness on the sample clock only: for a replay
    that runs faster than real time, where the host's arrival times say nothing about the stream.

    Examples
    --------
    >>> import dataclasses
    >>> cfg = dataclasses.replace(FaultConfig(), recovery_samples=140)
    >>> cfg.stale_after_s, cfg.recovery_samples
    (0.01, 140)
    >>> FaultConfig(stale_after_s=-1.0)
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: config: stale_after_s: got -1.0, expected a value in [1e-05, 60.0]
    """

    stale_after_s: float = dataclasses.field(default=0.01, metadata=bounds(1e-5, 60.0, "10 ms: 70 samples at 7 kHz"))
    wrench_range: tuple[float, ...] = dataclasses.field(
        default=(660.0, 660.0, 1980.0, 60.0, 60.0, 60.0),
        metadata=bounds(0.0, None, "rated range per axis, N for Fx Fy Fz and N*m for Tx Ty Tz"))
    recovery_samples: int = dataclasses.field(default=70, metadata=bounds(1, 10**7, "at least the classifier window"))
    late_recovery_samples: int = dataclasses.field(
        default=70, metadata=bounds(1, 10**7, "after late (host-stale) but intact data: 10 ms at 7 kHz; "
                                              "capped at recovery_samples"))
    max_data_age_ms: float = dataclasses.field(
        default=20.0, metadata=bounds(0.0, 60_000.0, "a decision's newest sample at most this old on arrival "
                                                     "(with host_stale); 0: no age limit"))
    clock_drift_ppm: float = dataclasses.field(
        default=200.0, metadata=bounds(0.0, 10_000.0, "how fast the sensor and host clocks may drift apart"))
    saturation_margin: float = dataclasses.field(
        default=0.005, metadata=bounds(0.0, 0.5, "a value within this fraction of the rated range is saturated"))
    frozen_after_ms: float = dataclasses.field(
        default=20.0, metadata=bounds(0.0, 60_000.0, "all channels bit-identical for longer than this (sample "
                                                     "time) is a frozen sensor; 0: never"))
    latch_stop: bool = False
    host_stale: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "wrench_range", tuple(float(v) for v in self.wrench_range))
        validate_config(self)

    def range_of(self, channels: tuple[str, ...]) -> np.ndarray:
        """The range of each of ``channels`` ``(n_channels,)``.

        Six values are the wrench axes' ranges, matched by name (a channel that is not a wrench axis has
        none: inf); any other number is one range per channel of the stream, by position.
        """
        if len(self.wrench_range) == len(WRENCH_CHANNELS):
            full = dict(zip(WRENCH_CHANNELS, self.wrench_range))
            return np.array([full.get(ch, np.inf) for ch in channels])
        if len(self.wrench_range) != len(channels):
            raise PhriInputError("wrench_range", self.wrench_range, f"six wrench ranges, or one per channel of {list(channels)}")
        return np.asarray(self.wrench_range)


def fault_config_for(source, config: FaultConfig | None = None, **overrides) -> FaultConfig:
    """``config`` (default :class:`FaultConfig`) with the range of ``source``'s sensor, then ``overrides``.

    The range is the source's ``sensor_range`` (a mapping channel -> largest magnitude it can measure,
    e.g. the simulated sensor's saturation or a Net F/T calibration's rated range), where it has one;
    ``source`` may also be that mapping itself (:func:`phri.sensors.sensor_range_of` of a recording's
    metadata). Axes it does not name keep ``config``'s range.

    >>> class Source:
    ...     sensor_range = {"fx_n": 290.0, "fy_n": 290.0, "fz_n": 580.0}
    >>> fault_config_for(Source()).wrench_range
    (290.0, 290.0, 580.0, 60.0, 60.0, 60.0)
    """
    config = config or FaultConfig()
    sensor = (source if isinstance(source, Mapping) else getattr(source, "sensor_range", None)) or {}
    if sensor and len(config.wrench_range) == len(WRENCH_CHANNELS):
        wrench = tuple(float(sensor.get(ch, r)) for ch, r in zip(WRENCH_CHANNELS, config.wrench_range))
        overrides = {"wrench_range": wrench, **overrides}
    return dataclasses.replace(config, **overrides)


@dataclasses.dataclass(frozen=True)
class FaultState:
    """The monitor's verdict after its newest sample.

    Attributes
    ----------
    fault : True unless the newest ``recovery_samples`` samples are all clean (and the stream is not stale)
    stop : the stop request: ``fault``, or a latched stop not yet acknowledged
    reason : the newest fault's reason (``None`` once healthy)
    clean_samples : clean samples in a row up to the newest one
    time_s : time of the newest sample (``None`` before any)
    """

    fault: bool
    stop: bool
    reason: FaultReason | None
    clean_samples: int
    time_s: float | None


class FaultMonitor:
    """Flags stale, old, non-finite, saturated, frozen, out-of-order, gapped and sensor-faulted samples.

    Memory is O(1); ``update`` is vectorised over a block.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.sensors import SampleBlock
    >>> def block(seq, wrench):
    ...     seq = np.asarray(seq)
    ...     return SampleBlock(time_s=seq / 1000.0, samples=np.asarray(wrench, float), sequence=seq,
    ...                        status=np.zeros(len(seq), np.uint32), receive_time_s=seq[-1] / 1000.0)
    >>> monitor = FaultMonitor(FaultConfig(recovery_samples=3))
    >>> monitor.state().reason
    <FaultReason.NO_DATA: 'no_data'>
    >>> monitor.update(block([0, 1, 2], np.zeros((3, 6))))
    >>> monitor.state().fault
    False
    >>> monitor.update(block([3, 5], [[0.0] * 6, [np.nan] + [0.0] * 5]))  # a lost sample, then a NaN
    >>> monitor.state().reason, monitor.state().stop
    (<FaultReason.NON_FINITE: 'non_finite'>, True)
    >>> monitor.update(block([6, 7, 8], np.zeros((3, 6))))  # a full clean window: healthy again
    >>> monitor.predict() is None
    True
    >>> monitor.state(now_s=0.5).reason  # nothing arrived for 492 ms
    <FaultReason.STALE: 'stale'>
    """

    def __init__(self, config: FaultConfig | None = None):
        self.config = config or FaultConfig()
        self.reset()

    def reset(self) -> None:
        """Forget everything: the monitor starts again in ``no_data``."""
        # the stream's state, advanced in place by the compiled rules (phri.online._fault_kernel's layout)
        self._fstate = np.full(_k.N_FLOAT_STATE, np.nan)
        self._istate = np.zeros(_k.N_INT_STATE, dtype=np.int64)
        self._istate[_k.I_CLEAN_LATE] = 10**9  # clean samples since the last late arrival: none yet
        self._last_values = np.full(0, np.nan)  # the newest sample's values (frozen check); sized on first use
        self._reason: FaultReason | None = FaultReason.NO_DATA
        self._latched = False
        self.n_samples_ = 0
        self._counts = np.zeros(len(_CODES), dtype=np.int64)  # per code, since the start
        self._block_counts = np.zeros(len(_CODES), dtype=np.int64)  # per code, in the newest block
        self._code = np.zeros(0, dtype=np.int8)  # per sample of the newest block (a buffer: its first _n_last)
        self._healthy = np.zeros(0, dtype=bool)
        self._n_last = 0
        self.age_s_ = np.nan  # age of the last block's newest sample on arrival (NaN: not judged)
        self._ranges: dict[tuple[str, ...], np.ndarray] = {}
        cfg = self.config
        self._cfg = np.array([cfg.stale_after_s, float(cfg.host_stale), 1e-3 * cfg.max_data_age_ms,
                              1e-6 * cfg.clock_drift_ppm, 1e-3 * cfg.frozen_after_ms, cfg.recovery_samples,
                              min(cfg.late_recovery_samples, cfg.recovery_samples)], dtype=np.float64)

    @property
    def counts_(self) -> dict[FaultReason, int]:
        """Faulty samples per reason since the start (a new dict)."""
        out = {reason: 0 for reason in dict.fromkeys(_CODES[1:])}
        for k in range(1, len(_CODES)):
            out[_CODES[k]] += int(self._counts[k])
        return out

    @property
    def healthy_(self) -> np.ndarray:
        """Per sample of the newest block: healthy at that sample? (a read-only view)."""
        view = self._healthy[:self._n_last]
        view.flags.writeable = False
        return view

    def _range(self, channels: tuple[str, ...]) -> np.ndarray:
        r = self._ranges.get(channels)
        if r is None:
            r = self._ranges[channels] = self.config.range_of(channels) * (1.0 - self.config.saturation_margin)
        return r

    def acknowledge(self) -> None:
        """Clear a latched stop (``latch_stop``); a current fault still requests a stop."""
        self._latched = False

    # -- learning ---------------------------------------------------------------------------
    def _buffers(self, n: int, n_channels: int) -> None:
        """Room for a block of ``n`` samples (grown, never shrunk: the steady state allocates nothing)."""
        if self._code.size < n:
            size = max(n, 2 * self._code.size, 64)
            self._code = np.zeros(size, dtype=np.int8)
            self._healthy = np.zeros(size, dtype=bool)
        if self._last_values.size != n_channels:
            self._last_values = np.full(n_channels, np.nan)

    def sample_faults(self, block) -> np.ndarray:
        """Fault code of each sample of ``block`` given the stream so far (0 = clean); pure.

        Codes index ``_CODES``; use :meth:`update` to also advance the monitor.
        """
        n = block.n_samples
        if n == 0:
            return np.zeros(0, dtype=np.int8)
        n_channels = block.samples.shape[1]
        last = self._last_values.copy() if self._last_values.size == n_channels else np.full(n_channels, np.nan)
        code = np.zeros(n, dtype=np.int8)
        _k.block_verdict(*_block_arrays(block), float(block.receive_time_s), self._range(tuple(block.channels)), last,
                         self._fstate.copy(), self._istate.copy(), self._cfg, code, np.zeros(n, dtype=bool),
                         np.zeros(len(_CODES), dtype=np.int64))
        return code

    def update(self, block) -> None:
        """Take the samples of ``block`` (a :class:`~phri.sensors.base.SampleBlock`); in place."""
        n = block.n_samples
        if n == 0:
            return
        t, w, seq, status = _block_arrays(block)
        self.update_arrays(t, w, seq, status, block.receive_time_s, block.channels)

    def update_arrays(self, time_s, samples, sequence, status, receive_time_s: float, channels) -> None:
        """:meth:`update` of a block given as its arrays (``time_s`` ``(n,)`` float64, ``samples`` float64 with
        at least ``n`` rows, ``sequence`` and ``status`` integer; ``n >= 1``). Allocates nothing once the
        monitor has seen a block this long with these channels (the online classifier's 1 ms path)."""
        n = time_s.shape[0]
        self._buffers(n, samples.shape[1])
        counts = self._block_counts
        _k.block_verdict(time_s, samples, sequence, status, receive_time_s, self._range(channels), self._last_values,
                         self._fstate, self._istate, self._cfg, self._code, self._healthy, counts)
        self._n_last = n
        if counts[0] != n:
            _accumulate(self._counts, counts)
            self._reason = _CODES[_last_fault(self._code, n)]
            self._latched = self._latched or self.config.latch_stop
        if self._healthy[n - 1]:
            self._reason = None
        offset, last_time = self._fstate[_k.F_OFFSET], self._fstate[_k.F_LAST_TIME]
        if offset == offset and last_time == last_time:  # neither is NaN (a comparison: np.isnan's ufunc allocates)
            self.age_s_ = receive_time_s - last_time - offset
        self.n_samples_ += n

    def newest_block_reason(self) -> FaultReason | None:
        """The gravest reason among the newest block's faulty samples (``None``: none faulty), in the order of
        :class:`FaultReason`'s docstring."""
        return _CODES[_gravest(self._block_counts)]

    @property
    def reason_(self) -> FaultReason | None:
        """The newest fault's reason after the newest sample (``None`` once healthy); :meth:`state` without
        ``now_s``, without building a :class:`FaultState`."""
        return self._reason

    @property
    def stop_(self) -> bool:
        """The stop request after the newest sample (a fault, or a latched stop)."""
        return self._reason is not None or self._latched

    # -- prediction (pure) --------------------------------------------------------------------
    def state(self, now_s: float | None = None) -> FaultState:
        """The verdict after the newest sample; with ``now_s`` (host clock) also checks for staleness."""
        reason = self._reason
        last_receive = self._fstate[_k.F_LAST_RECEIVE]
        if (now_s is not None and self.config.host_stale and not np.isnan(last_receive)
                and now_s - last_receive > self.config.stale_after_s):
            reason = FaultReason.STALE
        fault = reason is not None
        last_time = self._fstate[_k.F_LAST_TIME]
        return FaultState(fault=fault, stop=fault or self._latched, reason=reason,
                          clean_samples=int(self._istate[_k.I_CLEAN]),
                          time_s=None if np.isnan(last_time) else float(last_time))

    def predict(self, now_s: float | None = None) -> FaultReason | None:
        """The current fault reason, ``None`` when healthy."""
        return self.state(now_s).reason


def _block_arrays(block) -> tuple:
    """A block's arrays as the compiled rules take them (no copy where they already are)."""
    return (np.ascontiguousarray(block.time_s, dtype=np.float64), np.ascontiguousarray(block.samples, dtype=np.float64),
            np.ascontiguousarray(block.sequence, dtype=np.int64), np.ascontiguousarray(block.status))


@njit(cache=True, nogil=True)
def _accumulate(total, counts):  # pragma: no cover - compiled
    for k in range(total.shape[0]):
        total[k] += counts[k]


@njit(cache=True, nogil=True)
def _last_fault(code, n):  # pragma: no cover - compiled
    """The code of the newest faulty sample among ``code[:n]`` (0: none)."""
    for i in range(n - 1, -1, -1):
        if code[i] != 0:
            return code[i]
    return 0


# the gravest code present in a block: _CODES's reasons in their first-listed order (7 and 9 are both stale)
_RANK = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 7], dtype=np.int64)


@njit(cache=True, nogil=True)
def _gravest(counts):  # pragma: no cover - compiled
    best, rank = 0, 100
    for k in range(1, counts.shape[0]):
        if counts[k] > 0 and _RANK[k] < rank:
            best, rank = k, _RANK[k]
    return best
