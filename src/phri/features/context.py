"""Causal multi-scale context: the level and spread of each channel over horizons from 5 ms to seconds.

Release and stable cutting differ by the force *relative to the pass's own steady
force*, which a 5 ms window cannot see (issue 11). The context features of the
instant ``t`` are computed from the samples up to and including ``t`` only. Per
channel and per horizon ``h`` (the newest ``N_h`` samples; horizons
:func:`context_horizons`: the ladder ``ladder_ms``, default 5, 20, 50, 100, 200, 500, 1,000 ms, and the
context length, default 2,000 ms):

Two layouts (``layout``):

``"trend"`` (default, phri's recommended model): scale-free, per channel

* ``level_vs_<h>ms = (mean_5 - mean_h) / (|mean_h| + std_h + 1e-9)`` for every horizon but the shortest
  (the newest level relative to each slower average) and ``spread_vs_<h>ms = std_5 / (std_h + 1e-9)``;
* ``level_<a>ms_vs_<b>ms``, the same for every pair of horizons ``a < b`` above 5 ms (the trend at
  several lags: a decaying force has them all positive, a flat one none);
* ``rmean_<h>ms``, ``rstd_<h>ms``: the mean and SD over each horizon divided by the channel group's
  magnitude over the longest horizon, ``sqrt(sum over the group's channels of mean_L^2 + std_L^2)``
  (group: channels of one unit, so forces share one scale and torques another);
* for each three consecutive horizons ``a < b < c`` above 5 ms, an exponential-decay extrapolation:
  if the channel approaches a steady value ``F*`` as ``F* + u exp(-t/tau)``, its trailing means are
  ``M_h = F* + u f_h(tau)`` with ``f_h(tau) = (exp(h/tau) - 1) / (h/tau)``, so the ratio
  ``R = (M_a - M_b) / (M_b - M_c)`` depends on ``tau`` alone (monotone; inverted by a table); then
  ``u = (M_a - M_b) / (f_a - f_b)`` and ``F* = M_a - u f_a``. Features ``decay_ratio`` (``R``, clipped
  to +-2), ``log_tau`` (s), ``excess = u / (|F*| + 0.01 s_g)`` (clipped to -2 ... 5: the removal excess
  ``F/F* - 1`` of a deformation release, estimated before the force has settled) and
  ``steady = F* / (|M_c| + 0.01 s_g)`` (clipped to +-5), ``s_g`` the group's scale (above). On a flat or rising signal they saturate, which
  says "not a decay".

``"levels"`` (the first layout; model files from before the trend layout load with it): per channel
``mean_<h>ms``, ``std_<h>ms`` (absolute, in the channel's unit), ``level_vs_<h>ms`` and ``spread_vs_<h>ms``.

Every feature is bounded on a quiet signal (the newest samples are a part of each longer horizon, so a
ratio of a shorter to a longer horizon is at most ``sqrt(N_long / N_short)``). Optionally the
16-feature set (:mod:`phri.features.matrix`) on the newest 5 ms, named ``channel:feature``.

Why the trend layout: the absolute levels let the network read "a high force" as "release" (a pass
with a high steady force was called release throughout, one with a low force stable), and release
ends at a threshold on the force relative to the pass's own ``F*``, which only the shape of the decay
tells before it has settled. Measured against the levels layout in docs/models.md.

Two implementations that agree to ~1e-12 (tested to 1e-9):

* batch, :class:`ContextFeatures`: windows ``(n, channels, T)`` holding at least the
  context length -> ``(n, n_features, 1)``, sums taken directly over each horizon;
  and :func:`causal_context`, the features of a whole recording at chosen
  instants (one pass, O(1) per sample) - how training instants get their history;
* streaming, :class:`ContextStream`: running sums per horizon updated in O(1)
  per sample (add the new sample, remove the one leaving the horizon), for the
  online classifier.

All sums are double-double (an error-free two-sum carries each addition's
rounding), so a running sum after millions of add/remove steps still equals the
direct sum to ~1e-30 relative and never needs recomputing.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.utils.validation import check_is_fitted

from phri.errors import PhriInputError
from phri.features._context_kernel import _features_at, _push, _values, _window_features
from phri.features.decay import LOG_TAU as _LOG_TAU
from phri.features.decay import decay_tables as _decay_tables
from phri.features.decay import triples as _triples
from phri.features.matrix import check_feature_names, extract_features, resolve_channels
from phri.features.streaming import StreamingFeatures
from phri.features.transformers import WindowsTransformer

__all__ = [
    "CONTEXT_LADDER_MS",
    "CONTEXT_LAYOUTS",
    "CONTEXT_MS",
    "FIRST_LADDER_MS",
    "SHORT_WINDOW_MS",
    "ContextFeatures",
    "ContextStream",
    "causal_context",
    "context_feature_names",
    "context_horizons",
]

#: The newest window, ms: the paper's shortest segment.
SHORT_WINDOW_MS = 5.0
#: Horizons below the context length, ms (each kept when shorter than the context): about two per decade, so
#: the decay extrapolation's triples cover decay times of 0.1-2 s (issue 21; measured in docs/models.md).
CONTEXT_LADDER_MS: tuple[float, ...] = (5.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0)
#: The ladder of model files from before ``ladder_ms`` was recorded (they load with it).
FIRST_LADDER_MS: tuple[float, ...] = (5.0, 20.0, 100.0, 500.0)
#: The default context length (the longest horizon), ms.
CONTEXT_MS = 2000.0
_TINY = 1e-9
#: The feature layouts (module docstring); the first is the default.
CONTEXT_LAYOUTS: tuple[str, ...] = ("trend", "levels")


def context_horizons(context_ms: float, sample_rate_hz: float,
                     ladder_ms: Sequence[float] = CONTEXT_LADDER_MS) -> np.ndarray:
    """Horizon lengths in samples, shortest first: the ladder below ``context_ms``, then ``context_ms``.

    At a low rate a horizon shorter than one sample becomes one sample, and equal ones merge:

    >>> context_horizons(2000.0, 7000.0).tolist(), context_horizons(2000.0, 47.6).tolist()
    ([35, 140, 350, 700, 1400, 3500, 7000, 14000], [1, 2, 5, 10, 24, 48, 95])
    >>> context_horizons(2000.0, 7000.0, ladder_ms=FIRST_LADDER_MS).tolist()
    [35, 140, 700, 3500, 14000]
    """
    if not isinstance(context_ms, (int, float, np.number)) or isinstance(context_ms, bool) or \
            not context_ms > 2 * SHORT_WINDOW_MS:
        raise PhriInputError("context_ms", context_ms, f"a context length in ms above {2 * SHORT_WINDOW_MS:g}")
    if not isinstance(sample_rate_hz, (int, float, np.number)) or isinstance(sample_rate_hz, bool) or \
            not sample_rate_hz > 0:
        raise PhriInputError("sample_rate_hz", sample_rate_hz, "the data's rate in samples per second")
    ladder = _check_ladder(ladder_ms)
    ms = [h for h in ladder if h < context_ms] + [float(context_ms)]
    n = sorted({max(1, round(h * 1e-3 * float(sample_rate_hz))) for h in ms})     # distinct, >= 1 sample
    if len(n) < 2:
        raise PhriInputError("context_ms", context_ms, f"a context of at least 2 samples at {sample_rate_hz:g} Hz")
    return np.array(n, dtype=np.int64)


def _check_ladder(ladder_ms) -> tuple[float, ...]:
    """The horizons below the context, ms: increasing, positive, starting at the short window."""
    try:
        ladder = tuple(float(h) for h in ladder_ms)
    except (TypeError, ValueError):
        raise PhriInputError("ladder_ms", ladder_ms, "a sequence of horizons in ms") from None
    if not ladder or ladder[0] != SHORT_WINDOW_MS or any(b <= a for a, b in zip(ladder, ladder[1:])):
        raise PhriInputError("ladder_ms", ladder_ms, f"increasing horizons in ms starting at {SHORT_WINDOW_MS:g}")
    return ladder


def _per_channel(ms: list[str], layout: str) -> list[str]:
    if layout == "levels":
        return ([f"mean_{h}" for h in ms] + [f"std_{h}" for h in ms] + [f"level_vs_{h}" for h in ms[1:]]
                + [f"spread_vs_{h}" for h in ms[1:]])
    n = len(ms)
    names = [f"level_vs_{h}" for h in ms[1:]] + [f"spread_vs_{h}" for h in ms[1:]]
    names += [f"level_{ms[a]}_vs_{ms[b]}" for a in range(1, n) for b in range(a + 1, n)]
    names += [f"rmean_{h}" for h in ms] + [f"rstd_{h}" for h in ms]
    for a, b, c in _triples(n):
        tag = f"{ms[a]}_{ms[b]}_{ms[c]}"
        names += [f"decay_ratio_{tag}", f"log_tau_{tag}", f"excess_{tag}", f"steady_{tag}"]
    return names


def context_feature_names(channel_names: Sequence[str], horizons: np.ndarray, sample_rate_hz: float,
                          features: Sequence[str] = (), layout: str = "trend") -> tuple[str, ...]:
    """Column names, channel by channel (the kernel's layout), then the short-window 16-set pairs.

    >>> context_feature_names(["fz_n"], np.array([35, 140, 700]), 7000.0, layout="levels")[:3]
    ('fz_n:mean_5ms', 'fz_n:mean_20ms', 'fz_n:mean_100ms')
    >>> len(context_feature_names(["fz_n"], context_horizons(2000.0, 7000.0), 7000.0))
    71
    """
    ms = [f"{1e3 * n / sample_rate_hz:.4g}ms" for n in horizons]
    per = _per_channel(ms, layout)
    return tuple(f"{c}:{p}" for c in channel_names for p in per) + tuple(
        f"{c}:{f}" for c in channel_names for f in features)


def _groups(names: Sequence[str]) -> np.ndarray:
    """A group id per channel: channels of one unit share a scale (a channel without a unit is its own)."""
    from phri.recording import unit_of

    ids: dict[str, int] = {}
    out = []
    for k, name in enumerate(names):
        unit = unit_of(name) or f"#{k}"
        out.append(ids.setdefault(unit, len(ids)))
    return np.array(out, dtype=np.int64)


# -- batch ---------------------------------------------------------------------------------------------
def _check_settings(channels, channel_names, sample_rate_hz, context_ms, n_channels: int, features, ladder_ms):
    if channel_names is None:
        raise PhriInputError("channel_names", None, f"the {n_channels} channel names of the data (no default)")
    horizons = context_horizons(context_ms, sample_rate_hz, ladder_ms)
    index, names = resolve_channels(channels, n_channels, channel_names)
    short = () if features is None or (not isinstance(features, str) and len(features) == 0) else \
        check_feature_names(features)
    return horizons, index, names, short


class ContextFeatures(WindowsTransformer):
    """Windows ``(n, channels, T)`` -> the context features of each window's newest sample, ``(n, n_features, 1)``.

    Stateless (``fit`` validates and records the shape), so a model file rebuilds it from its parameters.

    Parameters
    ----------
    channel_names : the windows' channel names (required: names come from the data)
    sample_rate_hz : the windows' rate (required)
    channels : the channels to compute on (names, indices or ``"all"``, the default)
    context_ms : the longest horizon; windows must hold at least that many samples (the newest are used)
    features : names of the 16-feature set computed on the newest 5 ms of each channel (default none)
    layout : ``"trend"`` (default) or ``"levels"`` (module docstring)
    ladder_ms : the horizons below the context, ms (default :data:`CONTEXT_LADDER_MS`)

    Examples
    --------
    >>> import numpy as np
    >>> X = np.random.default_rng(0).normal(10.0, 1.0, (2, 2, 1400))
    >>> cf = ContextFeatures(channel_names=["fz_n", "fy_n"], sample_rate_hz=7000.0, context_ms=200.0).fit(X)
    >>> cf.transform(X).shape, list(cf.get_feature_names_out()[:2])
    ((2, 64, 1), ['fz_n:level_vs_20ms', 'fz_n:level_vs_50ms'])
    >>> old = ContextFeatures(channel_names=["fz_n", "fy_n"], sample_rate_hz=7000.0, context_ms=200.0, layout="levels")
    >>> old.fit(X).transform(X).shape, list(old.get_feature_names_out()[:2])
    ((2, 36, 1), ['fz_n:mean_5ms', 'fz_n:mean_20ms'])
    """

    def __init__(self, *, channel_names: Sequence[str] | None = None, sample_rate_hz: float | None = None,
                 channels: str | Sequence[str | int] = "all", context_ms: float = CONTEXT_MS,
                 features: Sequence[str] = (), layout: str = "trend",
                 ladder_ms: Sequence[float] = CONTEXT_LADDER_MS):
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.channels = channels
        self.context_ms = context_ms
        self.features = features
        self.layout = layout
        self.ladder_ms = ladder_ms

    def fit(self, X, y=None) -> ContextFeatures:
        X = np.asarray(X)
        if X.ndim != 3:
            raise PhriInputError("X", f"array of shape {X.shape}", "windows (n_windows, n_channels, n_timesteps)")
        self.horizons_, index, names, self.short_features_ = _check_settings(
            self.channels, self.channel_names, self.sample_rate_hz, self.context_ms, X.shape[1], self.features,
            self.ladder_ms)
        if X.shape[2] < self.horizons_[-1]:
            raise PhriInputError("X", f"windows of {X.shape[2]} samples",
                                 f"at least the context length, {self.horizons_[-1]} samples ({self.context_ms:g} ms)")
        if self.layout not in CONTEXT_LAYOUTS:
            raise PhriInputError("layout", self.layout, f"one of {CONTEXT_LAYOUTS}")
        self.index_ = np.array(index, dtype=np.int64)
        self.chosen_names_ = names
        rate = float(self.sample_rate_hz)
        self.kernel_args_ = (self.horizons_, self.horizons_ / rate, self.layout == "trend", _groups(names),
                             _decay_tables(self.horizons_, rate), _LOG_TAU)
        self.n_channels_in_ = X.shape[1]
        self.n_timesteps_in_ = X.shape[2]
        self.feature_names_out_ = np.array(context_feature_names(names, self.horizons_, rate, self.short_features_,
                                                                 self.layout), dtype=object)
        self.n_context_features_ = len(self.feature_names_out_) - len(names) * len(self.short_features_)
        return self

    def transform(self, X) -> np.ndarray:
        check_is_fitted(self, "feature_names_out_")
        X = np.asarray(X)
        if X.ndim != 3 or X.shape[1] != self.n_channels_in_ or X.shape[2] < self.horizons_[-1]:
            raise PhriInputError("X", f"array of shape {X.shape}", f"windows of {self.n_channels_in_} channels and at "
                                 f"least {self.horizons_[-1]} samples, as in fit")
        out = np.empty((X.shape[0], len(self.feature_names_out_)))
        # float32 or float64 windows in any layout, one compile each (phri._kernel_types); the kernel reads every
        # value as float64, so another dtype is converted first
        _window_features(X if X.dtype in (np.float32, np.float64) else X.astype(np.float64), self.index_,
                         *self.kernel_args_, out)
        if self.short_features_:
            out[:, self.n_context_features_:] = _short_features(X[:, :, X.shape[2] - self.horizons_[0]:], self)
        return out[:, :, None]


def _short_features(short_windows: np.ndarray, cf: ContextFeatures) -> np.ndarray:
    return extract_features(short_windows, channels=list(cf.index_), features=list(cf.short_features_),
                            sample_rate_hz=float(cf.sample_rate_hz), channel_names=list(cf.channel_names)).X


def causal_context(samples: np.ndarray, ends: np.ndarray, cf: ContextFeatures) -> np.ndarray:
    """The features of ``cf`` (fitted) at the instants ``ends`` of one continuous stream ``samples`` ``(n, C)``.

    One pass in O(1) per sample, as the online classifier sees the stream: the
    values equal ``cf.transform`` on the window ending at each instant (to ~1e-12).
    ``ends`` are sample indices at least ``context length - 1`` (a full context);
    returns ``(len(ends), n_features)`` in ``ends`` order.
    """
    check_is_fitted(cf, "feature_names_out_")
    ends = np.asarray(ends, dtype=np.int64)
    # (C, n), float32 and laid out as the online classifier's window (the transpose of (n, C) rows, no copy):
    # _features_at and _push compile once for both
    x = np.asfortranarray(np.asarray(samples, dtype=np.float32).T)
    if x.shape[0] != cf.n_channels_in_ or ends.size and (ends.min() < cf.horizons_[-1] - 1 or ends.max() >= x.shape[1]):
        raise PhriInputError("ends", f"instants in [{ends.min() if ends.size else 0}, {ends.max() if ends.size else 0}]",
                             f"instants from {cf.horizons_[-1] - 1} (a full context) to {x.shape[1] - 1}")
    out = np.empty((ends.size, len(cf.feature_names_out_)))
    if np.all(ends[1:] >= ends[:-1]):          # in time order already (a training draw is): written in place
        _features_at(x, cf.index_, *cf.kernel_args_, ends, out)
    else:                                      # the pass runs forward: in time order, then back into ends' order
        order = np.argsort(ends, kind="stable")
        sorted_out = np.empty_like(out)
        _features_at(x, cf.index_, *cf.kernel_args_, ends[order], sorted_out)
        out[order] = sorted_out
    if cf.short_features_:
        n0 = int(cf.horizons_[0])
        short = np.stack([x[:, e - n0 + 1:e + 1] for e in ends]) if ends.size else np.zeros((0, x.shape[0], n0))
        out[:, cf.n_context_features_:] = _short_features(short, cf)
    return out


# -- streaming -----------------------------------------------------------------------------------------
class ContextStream:
    """The streaming twin of a fitted :class:`ContextFeatures`: ``push(samples_t)``, ``values()``, ``reset()``.

    Memory: the context length of samples of each chosen channel; per sample O(channels x horizons).

    Examples
    --------
    >>> import numpy as np
    >>> X = np.random.default_rng(0).normal(10.0, 1.0, (1, 2, 3000)).astype(np.float32)
    >>> cf = ContextFeatures(channel_names=["fz_n", "fy_n"], sample_rate_hz=7000.0, context_ms=200.0).fit(X)
    >>> cs = ContextStream(cf)
    >>> cs.push(X[0])
    >>> bool(np.allclose(cs.values(), cf.transform(X[:, :, -1400:])[0, :, 0], rtol=1e-9, atol=1e-12))
    True
    """

    def __init__(self, cf: ContextFeatures):
        check_is_fitted(cf, "feature_names_out_")
        self.cf = cf
        self.horizons = cf.horizons_
        self.index = cf.index_
        self._buf = np.zeros((int(self.horizons[-1]), self.index.size))
        self._sums = np.zeros((self.index.size, self.horizons.size, 4))
        self._ist = np.zeros(2, np.int64)
        self._n_ctx = cf.n_context_features_
        self._args = cf.kernel_args_[1:]
        self._out = np.empty(len(cf.feature_names_out_))
        self._short = [StreamingFeatures(int(self.horizons[0]), sample_rate_hz=float(cf.sample_rate_hz),
                                         features=list(cf.short_features_)) for _ in self.index] \
            if cf.short_features_ else []
        self.reset()

    def reset(self) -> None:
        self._buf[:] = 0.0
        self._sums[:] = 0.0
        self._ist[:] = 0
        for s in self._short:
            s.reset()

    @property
    def is_ready(self) -> bool:
        return self._ist[1] >= self.horizons[-1]

    def push(self, samples_t: np.ndarray) -> None:
        """``samples_t``: ``(n_channels, n)``, every channel of the stream, oldest sample first."""
        self.push_range(samples_t, 0, samples_t.shape[1])

    def push_range(self, samples_t: np.ndarray, start: int, stop: int) -> None:
        """:meth:`push` of ``samples_t[:, start:stop]``; allocates nothing without short features (the default)."""
        _push(samples_t, start, stop, self.index, self._buf, self._sums, self.horizons, self._ist)
        if self._short:
            for k, s in zip(self.index, self._short):
                s.update_many(samples_t[k, start:stop])

    def values(self) -> np.ndarray:
        """The features at the newest sample, ``(n_features,)`` (a new array)."""
        return self.values_into(self._out).copy()

    def values_into(self, out: np.ndarray) -> np.ndarray:
        """:meth:`values` into ``out`` ``(n_features,)`` float64; allocates nothing without short features."""
        _values(self._sums, self.horizons, *self._args, out)
        if self._short:
            out[self._n_ctx:] = np.concatenate([s.values() for s in self._short])
        return out
