"""Grinding state recognition on a live wrench stream, with a fail-safe fault output.

:class:`OnlineClassifier` is fed :class:`~phri.sensors.base.SampleBlock` s (or single
samples with their time) and emits a :class:`Decision` every ``hop`` samples
(default 1 ms: 7 samples at 7 kHz): the state of the window of the model's length
that ends at the newest sample, its class probabilities and that sample's time.

Fail-safe. Every block first goes through a :class:`~phri.online.faults.FaultMonitor`.
A decision at a sample where the monitor is not healthy is a *fault* decision:
``state == "fault"``, ``stop`` is True, no probabilities - never a state guess.
The monitor turns healthy only after ``recovery_samples`` clean samples in a row,
and the classifier requires ``recovery_samples >= window length``, so no
window holding a corrupted sample, or spanning lost samples, is ever classified.
A fault decision is also emitted at once at the first faulty sample, not only on
the hop grid, so a stop never waits for the next hop.

River's contract: :meth:`OnlineClassifier.update` changes state (and returns the
decisions the new samples produced); :meth:`OnlineClassifier.predict` has no side
effects. Memory is O(window).
"""

from __future__ import annotations

import dataclasses
import os
import time

import numpy as np

from phri.contract import check_wrench_convention
from phri.errors import PhriInputError
from phri.models import release_observer as _ro
from phri.online import _update_kernel as _uk
from phri.online.block_input import RATE_RTOL, ChannelBinding, as_block, check_rate  # noqa: F401 (RATE_RTOL: its old home)
from phri.online.decision import FAULT_STATE, START_UP_SOURCE, Decision
from phri.online.decision_buffer import REASONS, DecisionBuffer, write_decision
from phri.online.fast_path import make_path
from phri.online.faults import FaultConfig, FaultMonitor, FaultReason
from phri.online.stream_counters import StreamCounters
from phri.online.warm_up import warm_up as _warm_up
from phri.sensors.base import SampleBlock

__all__ = ["FAULT_STATE", "START_UP_SOURCE", "Decision", "OnlineClassifier"]

_START_UP, _CONTACT = 2, 3  # source codes (OnlineClassifier.sources_)


class OnlineClassifier(StreamCounters):
    """The state of the newest window of a wrench stream, every ``hop_samples``; a fault, never a guess, on bad data.

    Parameters
    ----------
    model : a fitted :class:`~phri.models.StateModel` (any registered model kind), or the path of its model file
    hop_samples : samples between decisions (default: 1 ms at the model's rate)
    fault_config : :class:`~phri.online.faults.FaultConfig`; default: its defaults with
        ``recovery_samples`` raised to the window length. A config with
        ``recovery_samples`` below the window length is refused.
    backend : inference path, ``"auto"`` (fastest that agrees with the batch model),
        ``"numpy"``, ``"torch"`` or ``"reference"`` (see :mod:`phri.online.fast_path`)
    start_up_model : where the model file has a start-up model (a short-context model trained beside the
        main one), it decides while the main window is not yet clean: at start-up and for a window's length
        after any unhealthy sample; the monitor then needs only its window clean (default True)
    contact_detector : fuse the model file's human-contact detector (:mod:`phri.models.contact_detector`),
        where it has one: ``collaborative`` exactly while the detector says contact, otherwise the model's
        most probable other state, with the file's release/stable arbiter beside it
        (:mod:`phri.models.release_arbiter`; off with the detector) (default True)
    warm_up : compile the decision path now (:meth:`warm_up`, on a copy), so that a live sensor's first
        blocks do not wait for numba (default True)

    Incoming samples are rounded to float32, as :class:`~phri.windows.WindowSet`
    stores training windows, so an online decision sees exactly the batch window.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.grinding import simulate, window_dataset
    >>> from phri.models import StateModel
    >>> rec = simulate(n_episodes=3, seed=0)
    >>> m = StateModel(model="lstm", model_params={"n_iterations": 20, "hidden_size": 8, "dense_size": 8})
    >>> m = m.fit_windows(window_dataset(rec, 5, n_windows=300))
    >>> clf = OnlineClassifier(m)
    >>> clf.hop_samples, clf.n_timesteps, clf.path_.name
    (7, 35, 'streaming+numba')
    >>> for i in range(0, 70, 7):                       # 10 ms of the recording, 1 ms per block
    ...     t = rec.time_s[i:i + 7]                     # (arriving on a simulated host clock)
    ...     out = clf.update(rec.samples[i:i + 7], time_s=t, receive_time_s=t[-1])
    >>> d = clf.predict()
    >>> d.state in m.label_names_, d.index, d.probabilities.shape
    (True, 69, (5,))
    >>> clf.update(np.full(6, np.nan), time_s=rec.time_s[70], receive_time_s=rec.time_s[70])[0].state  # NaN: fault
    'fault'
    """

    def __init__(self, model, *, hop_samples: int | None = None, fault_config: FaultConfig | None = None,
                 backend: str = "auto", contact_detector: bool = True, start_up_model: bool = True,
                 warm_up: bool = True):
        if isinstance(model, (str, os.PathLike)):
            from phri.models import load_state_model
            model = load_state_model(model)
        if not hasattr(model, "classifier_"):
            raise PhriInputError("model", type(model).__name__, "a fitted StateModel or the path of its model file")
        self.model = model
        self.n_timesteps = int(model.n_timesteps_in_)
        self.sample_rate_hz = float(model.sample_rate_hz)
        if hop_samples is None:
            hop_samples = max(1, round(1e-3 * self.sample_rate_hz))
        if isinstance(hop_samples, bool) or not isinstance(hop_samples, (int, np.integer)) or hop_samples < 1:
            raise PhriInputError("hop_samples", hop_samples, "a positive whole number of samples")
        self.hop_samples = int(hop_samples)
        start_up = getattr(model, "start_up_model_", None) if start_up_model else None
        # the window that must be clean before a decision: the start-up model's where the file has one
        clean = self.n_timesteps if start_up is None else min(self.n_timesteps, int(start_up.n_timesteps_in_))
        if fault_config is None:
            fault_config = FaultConfig(recovery_samples=max(FaultConfig().recovery_samples, clean))
        if fault_config.recovery_samples < clean:
            raise PhriInputError("fault_config.recovery_samples", fault_config.recovery_samples,
                                 f"at least the window length ({clean} samples)")
        self.fault_config = fault_config
        self.monitor = FaultMonitor(fault_config)
        self.path_, self.probe_max_abs_diff_ = make_path(model, backend)
        self.start_up_path_ = None if start_up is None else make_path(start_up, backend)[0]
        self.channels_ = tuple(model.channel_names_)
        self._binding = ChannelBinding(self.channels_)  # a block's columns by its channels' names
        self.classes_ = np.asarray(model.classes_)
        self.label_names_ = tuple(model.label_names_)
        self.state_names_ = [self.label_names_[int(c)] if isinstance(c, (int, np.integer)) and 0 <= c < len(self.label_names_)
                       else str(c) for c in self.classes_]
        self.contact_detector_ = None
        spec = getattr(model, "contact_detector_", None) if contact_detector else None
        if spec and "collaborative" in self.state_names_ and all(c in self.channels_ for c in spec["channels"]):
            from phri.models.contact_detector import ContactDetector

            self.contact_detector_ = ContactDetector.from_dict(spec["config"])
            self._detector_columns = np.array([self.channels_.index(c) for c in spec["channels"]])
        self._human = self.state_names_.index("collaborative") if "collaborative" in self.state_names_ else -1
        self._quiet = np.array([n in ("idle", "cutting_in") for n in self.state_names_])  # no contact claimed there
        self._idle = self.state_names_.index("idle") if "idle" in self.state_names_ else -2
        from phri.models.release_arbiter import release_arbiter_spec   # fused after the network, beside the detector

        sides = [self.state_names_.index(n) if n in self.state_names_ else -1 for n in ("deformation_release", "stable_cutting")]
        margin = release_arbiter_spec(spec).margin if self.contact_detector_ is not None and min(sides) >= 0 else 0.0
        self._arbiter = np.array([*sides, margin], dtype=np.float64)   # (release, stable, margin): see _update_kernel
        self._observer, self._fz = _ro.kernel_settings(spec if self.contact_detector_ is not None else None,
                                                      self.state_names_, self.channels_, self.sample_rate_hz)
        if self.contact_detector_ is None:
            self._detector_columns = np.zeros(0, dtype=np.int64)
        # a detector that waits for a pass's start before it claims contact; until then the model decides
        self._prime = self.contact_detector_ is not None and bool(self.contact_detector_.config.prime_on_gate)
        # the codes of DecisionBuffer: each class's label, each source, each fault reason
        self._labels = np.array([int(c) if isinstance(c, (int, np.integer)) else k for k, c in enumerate(self.classes_)],
                                dtype=np.int64)
        self.sources_ = ("", str(self.model.model), START_UP_SOURCE, "contact_detector")
        self._source_main = 1
        self._reason_code = {r: k for k, r in enumerate(REASONS)}
        self._identity = np.arange(len(self.channels_), dtype=np.int64)
        self._p = np.zeros(len(self.classes_))  # the newest probabilities
        self.reset()
        if warm_up:  # compiled now, not inside a live sensor's first blocks
            self.warm_up()

    # -- state ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the stream (the monitor starts again in ``no_data``)."""
        self.monitor.reset()
        self.path_.reset()
        if self.start_up_path_ is not None:
            self.start_up_path_.reset()
        if self.contact_detector_ is not None:
            self.contact_detector_.reset()
        n_channels = self.path_.ring.n_channels
        self._last = np.zeros(n_channels, dtype=np.float32)  # newest finite value per channel
        # the stream's counters and flags, advanced in place (phri.online._update_kernel's layout)
        self._cst = np.zeros(_uk.N_STATE, dtype=np.int64)
        self._cst[_uk.SEQUENCE] = -1
        self._cst[_uk.QUIET] = 1  # the newest decision's state is idle or cutting in (or none yet)
        self._observed, self._observed_ring = _ro.new_state(self._observer)   # the release observer's fit
        self._time = np.full(1, np.nan)  # newest finite sample time
        self._decision: Decision | None = None  # the newest Decision object, where one was made
        self._newest = DecisionBuffer(1, len(self.classes_), state_names=self.state_names_, sources=self.sources_)
        self._own = DecisionBuffer(64, len(self.classes_), state_names=self.state_names_, sources=self.sources_)
        self._grow(0)

    def _grow(self, n: int) -> None:
        """Room for a block of ``n`` samples (grown, never shrunk: once grown, nothing is allocated)."""
        size = getattr(self, "_capacity", 0)
        if n <= size and size:
            return
        size = max(n, 2 * size, 64)
        n_channels = self.path_.ring.n_channels
        self._capacity = size
        self._w_monitor = np.zeros((size, n_channels))                   # (samples, channels) as they came
        self._w32 = np.zeros((size, n_channels), dtype=np.float32)      # rounded, non-finite values held
        self._w32_t = self._w32.T                                       # (channels, samples): the features' view
        self._w_det = np.zeros((size, self._detector_columns.size))     # the contact detector's channels
        self._det_views: dict[tuple[int, int], np.ndarray] = {}         # (start, stop) -> rows of _w_det
        self._points = np.zeros(size + 2, dtype=np.int64)
        self._since = np.zeros(size + 2, dtype=np.int64)

    def __setstate__(self, state: dict) -> None:
        # pickle copies each array on its own: the views of the block buffers are made again
        self.__dict__.update(state)
        self._w32_t = self._w32.T
        self._det_views = {}

    def decision_buffer(self, capacity: int = 4096) -> DecisionBuffer:
        """A :class:`~phri.online.decision_buffer.DecisionBuffer` for :meth:`update_into` with this model's
        states and sources."""
        return DecisionBuffer(capacity, len(self.classes_), state_names=self.state_names_, sources=self.sources_)

    @property
    def hop_s(self) -> float:
        return self.hop_samples / self.sample_rate_hz

    def check_source(self, source) -> None:
        """Refuse a source whose rate is not the model's (within ``RATE_RTOL``, 1 %; why:
        :func:`~phri.online.block_input.check_rate`), that lacks a channel the model reads, or that declares
        another wrench convention than the model's training data (:func:`phri.contract.check_wrench_convention`)."""
        check_wrench_convention(source, getattr(self.model, "wrench_convention_", None), where="source")
        check_rate(source.sample_rate_hz, self.sample_rate_hz)
        self._binding.columns(tuple(source.channels))

    def update(self, X, time_s=None, *, sequence=None, status=0, receive_time_s=None) -> list[Decision]:
        """Take a :class:`~phri.sensors.base.SampleBlock`, or samples ``(n, 6)`` / one ``(6,)`` with ``time_s``.

        A block's channels are bound to the model's by name (any order; extra channels are ignored).
        For samples, ``sequence`` defaults to the sample times at the model's rate (a time jump of ``k``
        periods is a gap of ``k - 1`` samples, a ``sequence_gap`` fault), ``status`` to 0 and
        ``receive_time_s`` (host arrival time, for the stale rule) to ``time.perf_counter()`` now.

        Returns the decisions the new samples produced (one per hop boundary, plus
        one at the first faulty sample); :meth:`predict` gives the newest. The convenience form of
        :meth:`update_into` (the same decisions, as new objects).
        """
        block = as_block(X, time_s, sequence, status, receive_time_s, binding=self._binding,
                         n_channels=self.path_.ring.n_channels, sample_rate_hz=self.sample_rate_hz,
                         last_time_s=float(self._time[0]), last_sequence=int(self._cst[_uk.SEQUENCE]))
        own = self._own
        if own.capacity < self.max_decisions(block.n_samples):
            own = self._own = self.decision_buffer(2 * self.max_decisions(block.n_samples))
        own.clear()
        self.update_into(block, own)
        out = own.decisions()
        if out:
            self._decision = out[-1]
        return out

    def warm_up(self, *, n_hops: int = 16) -> None:
        """Compile the decision path before a live stream: a copy decides on a synthetic stream; this one is untouched.

        numba compiles a kernel at its first call (or loads it from its cache); on a fresh install that is
        seconds inside the first blocks, where a live sensor's data would pile up. A copy of this classifier
        takes a window and ``n_hops`` hops of small random forces on an even clock, then one non-finite
        sample and its recovery, so every compiled step it would run (faults, features, network, detector)
        is ready before the first real sample (:func:`phri.online.warm_up.warm_up`).
        """
        _warm_up(self, n_hops=n_hops)

    def max_decisions(self, n_samples: int) -> int:
        """The most decisions a block of ``n_samples`` can produce (its hop boundaries and one fault onset)."""
        return n_samples // self.hop_samples + 2

    def update_into(self, block: SampleBlock, out: DecisionBuffer, true_labels=None) -> int:
        """:meth:`update` writing the decisions into ``out`` (from row ``out.n`` on); returns how many.

        The real-time form: once a block of this length has been seen (warm-up), a
        :class:`~phri.sensors.base.SampleBlock` goes through the fault rules, the features, the network and
        into ``out`` without allocating (its arrays as they are: other dtypes than the sources' compile their
        own kernel version once), on the streaming paths (:attr:`~phri.online.fast_path.InferencePath.allocation_free`; see
        docs/online.md, "What allocation-free covers"). ``true_labels`` (``(n,)``, optional): each decision's
        sample's label goes into ``out``'s true-label column (-1 without). ``out`` needs room for
        :meth:`max_decisions` of the block (``PhriInputError`` otherwise, before anything changed).
        """
        if not isinstance(block, SampleBlock):
            raise PhriInputError("block", type(block).__name__, "a SampleBlock (update() takes bare samples)")
        n = block.n_samples
        if out.free < n // self.hop_samples + 2:
            raise PhriInputError("out", f"a DecisionBuffer with {out.free} free rows",
                                 f"room for {self.max_decisions(n)} decisions (a block of {n} samples)")
        if n == 0:
            return 0
        cols = self._binding.columns(block.channels)
        if cols is None:
            cols = self._identity
        if n > self._capacity:
            self._grow(n)
        _uk.prepare(block.samples, cols, n, self._last, self._w_monitor, self._w32, self._detector_columns,
                    self._w_det)
        monitor = self.monitor
        reason = monitor.reason_
        monitor.update_arrays(block.time_s, self._w_monitor, block.sequence, block.status, block.receive_time_s,
                              self.channels_)
        healthy = monitor._healthy
        counts = monitor._block_counts
        if counts[0] != n:  # faults in this block: the newest, or (recovered within it) the gravest
            reason = monitor.reason_ or monitor.newest_block_reason()
        cst = self._cst
        start = cst[_uk.N_SEEN]
        n_points = _uk.decision_points(healthy, n, self.hop_samples, cst, self._points, self._since)
        stop_latched = self.fault_config.latch_stop and monitor.stop_  # a latched stop outlives the fault
        detector, short = self.contact_detector_, self.start_up_path_
        receive = block.receive_time_s
        p_buf = self._p
        done = 0
        q = 0
        while q < n_points:  # (not a for loop over range(): a range object per block)
            i = self._points[q]
            self._push(done, i + 1)
            done = i + 1
            source = self._source_main
            path = self.path_
            if short is not None and self._since[q] < self.n_timesteps:
                path, source = short, _START_UP
            if healthy[i]:
                path.proba_into(p_buf)
                _uk.choose(p_buf, detector is not None, not self._prime or detector.primed,
                           detector is not None and detector.contact, self._human,
                           self._quiet, self._idle, cst, self._arbiter, self._observer, self._observed)
                k = cst[_uk.CHOSEN]
            else:
                k = -1
            if k >= 0:
                if detector is not None and k == self._human and detector.contact:
                    source = _CONTACT
                write_decision(out.values, out.codes, out.probabilities, out.count, block.time_s[i], start + i,
                               block.sequence[i], k, self._labels[k], p_buf, stop_latched, -1, source,
                               time.perf_counter() - receive, -1 if true_labels is None else true_labels[i])
            else:  # bad data, or a model whose output is not finite (NaN weights, overflow): never a guess
                why = reason or FaultReason.NO_DATA
                if healthy[i]:
                    why = FaultReason.MODEL_OUTPUT
                    cst[_uk.N_MODEL_FAULTS] += 1
                write_decision(out.values, out.codes, out.probabilities, out.count, block.time_s[i], start + i,
                               block.sequence[i], -1, -1, p_buf, True, self._reason_code[why], 0,
                               time.perf_counter() - receive, -1 if true_labels is None else true_labels[i])
                cst[_uk.N_FAULT_DECISIONS] += 1
                cst[_uk.QUIET] = 1  # after a fault the detector relearns the pass before it claims contact
                if self._fz >= 0:   # the release observer too: held samples are no decay to fit
                    _ro.fault(self._observed, self._observer)
            q += 1
        if done < n:
            self._push(done, n)
        cst[_uk.SEQUENCE] = block.sequence[n - 1]
        _uk.newest_finite(block.time_s, self._time)
        cst[_uk.N_DECISIONS] += n_points
        if n_points:
            self._decision = None
            _uk.copy_row(out.values, out.codes, out.probabilities, out.count, self._newest.values, self._newest.codes,
                      self._newest.probabilities)
            self._newest.n = 1
        return n_points

    def _push(self, start: int, stop: int) -> None:
        """Rows ``start:stop`` of the block into every consumer of the stream: the main path, the start-up path,
        the contact detector."""
        self.path_.push_range(self._w32, start, stop, self._w32_t)
        if self.start_up_path_ is not None:
            self.start_up_path_.push_range(self._w32, start, stop, self._w32_t)
        if self.contact_detector_ is not None:
            key = (start, stop)
            rows = self._det_views.get(key)
            if rows is None:
                rows = self._det_views[key] = self._w_det[start:stop]
            self.contact_detector_.push(rows, self._cst[_uk.QUIET] == 1)
        if self._fz >= 0:
            _ro.observe(self._w32, self._fz, start, stop, self._cst[_uk.CHOSEN], self._observed, self._observed_ring,
                        self._observer)

    # -- prediction (pure) ----------------------------------------------------------------
    def predict(self, now_s: float | None = None) -> Decision | None:
        """The newest decision (``None`` before the first); with ``now_s`` (host clock,
        ``time.perf_counter``) a stream silent for longer than ``stale_after_s`` gives a stale fault."""
        if self._decision is None and self._newest.n:
            self._decision = self._newest.decision(0)
        d = self._decision
        if now_s is None or d is None:
            return d
        state = self.monitor.state(now_s)
        if state.reason is FaultReason.STALE and (d is None or d.reason is not FaultReason.STALE):
            return dataclasses.replace(d, state=FAULT_STATE, label=-1, probabilities=None, fault=True, stop=True,
                                       reason=FaultReason.STALE, latency_s=0.0)
        return d

    def __repr__(self) -> str:
        return (f"OnlineClassifier({self.n_timesteps}-sample window, decision every {self.hop_samples} samples, "
                f"path {self.path_.name}, {self.n_samples_} samples seen)")
