"""A causal observer of the pass's steady force ``F*`` from the decay of ``fz``, and so of the label's removal excess.

Physics (:mod:`phri.grinding.dynamics`, docs/models.md "a release observer from the decay"). Along the normal,
``F_g = K_e sigma^alpha`` and ``sigma' = x' - k_p v_s F_g``; with the tool fed at ``v_f`` (the position loop's
deflection ``F_g / K`` in series) ``F_g' = k (v_f - k_p v_s F_g) = (F* - F_g) / tau``: after the plunge the force
approaches ``F* = v_f / (k_p v_s)`` as a first-order lag, ``tau = 1 / (k k_p v_s)`` with ``k`` the series stiffness
of contact (``alpha F / sigma``) and robot (linearised: about ``sigma* / (alpha v_f)``, 0.2-1.4 s). ``F*`` and
``tau`` are the pass's own (feed, wheel speed, Preston coefficient, workpiece stiffness), so neither is known in
advance; both are constant through a pass, across a push as well (the push moves the state, not the law).

The observer takes ``fz``'s trailing mean over ``window_s`` (60 ms: about two wheel revolutions at 2,000 rpm; the blade ripple
and the unbalance average out), samples it every ``step_s`` and fits the discrete first-order model
``y[k+1] = a y[k] + b`` by recursive least squares, so ``F* = b / (1 - a)`` and ``tau = -step_s / ln a``; its
variance is the fit's residual variance times the parameters' covariance, carried to ``F*`` and to the excess
``e = y / F* - 1`` (the label's ``F_g / F* - 1``; the sensor's gain on ``F_n`` cancels in the ratio). The fit
restarts at every cut-in (a new pass) and pauses while the person pushes, for ``hold_s`` after a push and after the
cut-in (the mean still holds the plunge or the push); it reads only ``fz`` and the classifier's own previous
decision. Its side (release or stable) follows the label rule's hysteresis on its ``e`` (enter above
``enter_excess``, leave below ``exit_excess``).

Fused after the network (:func:`phri.online._update_kernel.choose`): where the network's phase is release or
stable and the observer is confident (its fit has ``min_steps`` steps, a decay time within ``tau_range_s`` and a
standard deviation of ``e`` at most ``max_excess_sd``), the observer's side is the decision; everywhere else the
network's (and the arbiter's). The setting is plain JSON in the model file beside the detector's
(``contact_detector["release_observer"]``, :func:`release_observer_spec`); a file without it decides as before.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numba import njit

from phri.config import config_from_mapping
from phri.errors import PhriInputError

__all__ = ["OBSERVED_STATES", "ReleaseObserverConfig", "fault", "judge", "kernel_settings", "observe", "observer_settings",
           "release_observer_spec", "run_observer"]

# st (float64): ring index, samples in the ring, running sum, samples to the next step, samples still held,
# previous step's mean, have a previous step?, steps fitted, a, b, P (2x2), residual sum, observer's side,
# confident?, excess, its sd, F*
(S_IDX, S_COUNT, S_SUM, S_TO_STEP, S_HOLD, S_PREV, S_HAVE_PREV, S_N, S_A, S_B, S_P00, S_P01, S_P11, S_SSE, S_SIDE,
 S_CONFIDENT, S_EXCESS, S_SD, S_STEADY, S_NEFF) = range(20)
N_STATE = 20
# cfg (float64): the ring's samples, samples per step, samples held, the classes (idle, cutting in, release, stable,
# collaborative; -1 absent), enter, exit, max sd, min steps, min / max a
(C_WINDOW, C_STEP, C_HOLD, C_IDLE, C_CUT_IN, C_RELEASE, C_STABLE, C_HUMAN, C_ENTER, C_EXIT, C_MAX_SD, C_MIN_STEPS,
 C_A_MIN, C_A_MAX, C_FORGET) = range(15)
N_CFG = 15
#: The longest window, step or hold a model file may ask for (seconds): a pass lasts a few.
MAX_SPAN_S = 10.0
_P0 = 1e6          # the fit's initial covariance (in units of the residual variance): no prior on a or b


def _is_number(v) -> bool:
    """A finite int or float (not a bool, not text): what a model file's numeric setting must be."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


@dataclasses.dataclass(frozen=True)
class ReleaseObserverConfig:
    """The observer's constants (seconds; excess as a fraction of ``F*``).

    ``window_s``: the trailing mean (60 ms: two revolutions at 2,000 rpm); ``step_s``: the fit's step; ``memory_s``:
    the fit's forgetting time (0: none, a pass's whole decay); ``hold_s``: how long
    the fit pauses after a push or the cut-in; ``enter_excess`` / ``exit_excess``: the label rule's hysteresis
    (:mod:`phri.grinding.labels`); ``max_excess_sd``: the largest standard deviation of ``e`` the observer decides
    at; ``min_steps``: the fewest fitted steps it decides after; ``tau_range_s``: the decay times it believes.

    Examples
    --------
    >>> cfg = ReleaseObserverConfig()
    >>> cfg.check(); ReleaseObserverConfig.from_dict(cfg.to_dict()) == cfg
    True
    >>> cfg.arrays(sample_rate_hz=7000.0, classes=(0, 1, 2, 3, 4))[:3]
    array([420.,  70., 700.])
    """

    window_s: float = 0.06
    step_s: float = 0.01
    memory_s: float = 0.0
    hold_s: float = 0.1
    enter_excess: float = 0.12
    exit_excess: float = 0.10
    max_excess_sd: float = 0.03
    min_steps: int = 10
    tau_range_s: tuple[float, float] = (0.05, 5.0)

    def check(self) -> None:
        """Raises :class:`~phri.errors.PhriInputError` naming the first setting out of its range (a model file's
        settings come from its user: a huge window would allocate without bound, a memory below one step divide by
        zero, a fit of fewer than 4 steps look exact)."""
        for name in ("window_s", "step_s", "hold_s"):
            v = getattr(self, name)
            if not (_is_number(v) and 0 < v <= MAX_SPAN_S):
                raise PhriInputError(f"release_observer.{name}", v, f"seconds in (0, {MAX_SPAN_S:g}]")
        if not (_is_number(self.max_excess_sd) and self.max_excess_sd > 0):
            raise PhriInputError("release_observer.max_excess_sd", self.max_excess_sd, "a positive number")
        if not (_is_number(self.memory_s) and (self.memory_s == 0 or self.step_s <= self.memory_s <= 1e6)):
            raise PhriInputError("release_observer.memory_s", self.memory_s,
                                 f"0 (no forgetting) or seconds from step_s ({self.step_s:g}) to 1e6")
        if not (_is_number(self.exit_excess) and _is_number(self.enter_excess) and 0.0 <= self.exit_excess <= self.enter_excess):
            raise PhriInputError("release_observer.exit_excess", self.exit_excess,
                                 f"in [0, enter_excess = {self.enter_excess}]")
        if not (isinstance(self.min_steps, int) and not isinstance(self.min_steps, bool) and 4 <= self.min_steps <= 10**6):
            raise PhriInputError("release_observer.min_steps", self.min_steps, "a whole number from 4 to 1e6")
        span = self.tau_range_s
        if not (isinstance(span, tuple) and len(span) == 2 and all(_is_number(v) for v in span) and 0.0 < span[0] < span[1]):
            raise PhriInputError("release_observer.tau_range_s", span, "(low, high) seconds, 0 < low < high")

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["tau_range_s"] = list(self.tau_range_s)
        return d

    @classmethod
    def from_dict(cls, data: Any) -> ReleaseObserverConfig:
        """A model file's ``release_observer`` mapping, each setting refused by name (:func:`~phri.config.config_from_mapping`)."""
        return config_from_mapping(cls, data, where="release_observer")

    def arrays(self, *, sample_rate_hz: float, classes) -> np.ndarray:
        """The compiled kernel's ``cfg`` at ``sample_rate_hz``; ``classes`` the class indices of (idle, cutting in,
        release, stable, collaborative), -1 for one the model lacks."""
        step = max(round(self.step_s * sample_rate_hz), 1)
        lo, hi = self.tau_range_s
        cfg = np.zeros(N_CFG)
        cfg[C_WINDOW] = max(round(self.window_s * sample_rate_hz), 1)
        cfg[C_STEP] = step
        cfg[C_HOLD] = round(self.hold_s * sample_rate_hz)
        cfg[C_IDLE:C_HUMAN + 1] = classes
        cfg[C_ENTER], cfg[C_EXIT], cfg[C_MAX_SD] = self.enter_excess, self.exit_excess, self.max_excess_sd
        cfg[C_MIN_STEPS] = self.min_steps
        cfg[C_A_MIN], cfg[C_A_MAX] = np.exp(-step / sample_rate_hz / lo), np.exp(-step / sample_rate_hz / hi)
        cfg[C_FORGET] = np.exp(-step / sample_rate_hz / self.memory_s) if self.memory_s > 0 else 1.0
        return cfg


def release_observer_spec(spec: dict[str, Any] | None) -> ReleaseObserverConfig | None:
    """The observer of a model file's fusion spec (its ``contact_detector`` mapping); ``None`` (off) where it has
    none (a file saved before the observer, or without a detector)."""
    if not spec or "release_observer" not in spec:
        return None
    return ReleaseObserverConfig.from_dict(spec["release_observer"])


def new_state(cfg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A fresh (``st``, ``ring``) pair for :func:`observe`."""
    st = np.zeros(N_STATE)
    restart(st)
    return st, np.zeros(max(int(cfg[C_WINDOW]), 1))


#: The classes the observer reads, in the order of ``ReleaseObserverConfig.arrays``' ``classes``.
OBSERVED_STATES = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")


def kernel_settings(spec: dict[str, Any] | None, state_names, channels, sample_rate_hz: float) -> tuple[np.ndarray, int]:
    """(``cfg``, the ``fz`` column) of a model file's fusion ``spec`` for the online classifier: ``cfg`` all zero
    and column -1 (off) without the setting, without ``fz_n`` or without release and stable cutting."""
    config = release_observer_spec(spec)
    names = list(state_names)
    if config is None or "fz_n" not in channels or not {"deformation_release", "stable_cutting"} <= set(names):
        return np.zeros(N_CFG), -1
    classes = [names.index(n) if n in names else -1 for n in OBSERVED_STATES]
    return config.arrays(sample_rate_hz=sample_rate_hz, classes=classes), list(channels).index("fz_n")


@njit(cache=True, nogil=True)
def restart(st):  # pragma: no cover - compiled
    """Forget the fit (a new pass); the trailing mean is kept."""
    st[S_HAVE_PREV] = 0.0
    st[S_N] = 0.0
    st[S_A] = 0.0
    st[S_B] = 0.0
    st[S_P00] = _P0
    st[S_P01] = 0.0
    st[S_P11] = _P0
    st[S_SSE] = 0.0
    st[S_NEFF] = 0.0
    st[S_CONFIDENT] = 0.0
    st[S_SIDE] = -1.0


@njit(cache=True, nogil=True)
def fault(st, cfg):  # pragma: no cover - compiled
    """A fault decision: the fit is forgotten and paused for the hold (held or repeated samples are no decay)."""
    restart(st)
    st[S_HOLD] = cfg[C_HOLD]


@njit(cache=True, nogil=True)
def _fit_step(st, y0, y1, forget):  # pragma: no cover - compiled
    """One recursive least-squares step of ``y1 = a y0 + b``, older steps weighted down by ``forget``."""
    p00, p01, p11 = st[S_P00] / forget, st[S_P01] / forget, st[S_P11] / forget
    q0 = p00 * y0 + p01          # P phi, phi = (y0, 1)
    q1 = p01 * y0 + p11
    den = 1.0 + y0 * q0 + q1
    k0, k1 = q0 / den, q1 / den
    err = y1 - (st[S_A] * y0 + st[S_B])
    st[S_A] += k0 * err
    st[S_B] += k1 * err
    st[S_P00] = p00 - k0 * q0
    st[S_P01] = p01 - k0 * q1
    st[S_P11] = p11 - k1 * q1
    st[S_SSE] = forget * st[S_SSE] + err * (y1 - (st[S_A] * y0 + st[S_B]))
    st[S_N] += 1.0
    st[S_NEFF] = forget * st[S_NEFF] + 1.0


@njit(cache=True, nogil=True)
def observe(x, col, start, stop, phase, st, ring, cfg):  # pragma: no cover - compiled
    """Rows ``start:stop`` of column ``col`` of ``x`` (the sensor's ``fz``) into the observer, the classifier's
    newest decision ``phase`` (a class index; -1 none) telling it where the pass is."""
    w = ring.size
    for i in range(start, stop):
        v = np.float64(x[i, col])
        j = int(st[S_IDX])
        st[S_SUM] += v - ring[j]
        ring[j] = v
        st[S_IDX] = (j + 1) % w
        if st[S_COUNT] < w:
            st[S_COUNT] += 1.0
        if phase == cfg[C_CUT_IN] or phase == cfg[C_IDLE] or phase < 0:
            if phase != cfg[C_IDLE] or st[S_N] > 0.0 or st[S_HAVE_PREV] > 0.0:
                restart(st)
            st[S_HOLD] = cfg[C_HOLD]
            st[S_TO_STEP] = cfg[C_STEP]
            continue
        if phase != cfg[C_RELEASE] and phase != cfg[C_STABLE]:     # a push (or another class): the law is paused
            st[S_HAVE_PREV] = 0.0
            st[S_HOLD] = cfg[C_HOLD]
            st[S_TO_STEP] = cfg[C_STEP]
            continue
        if st[S_HOLD] > 0.0:
            st[S_HOLD] -= 1.0
            continue
        st[S_TO_STEP] -= 1.0
        if st[S_TO_STEP] > 0.0 or st[S_COUNT] < w:
            continue
        st[S_TO_STEP] = cfg[C_STEP]
        y = st[S_SUM] / w
        if st[S_HAVE_PREV] > 0.0:
            _fit_step(st, st[S_PREV], y, cfg[C_FORGET])
        st[S_PREV] = y
        st[S_HAVE_PREV] = 1.0


@njit(cache=True, nogil=True)
def judge(st, cfg, network_side):  # pragma: no cover - compiled
    """The observer's side (release or stable class) for a decision whose network side is ``network_side``, or -1
    where it is not confident; updates its hysteresis, excess, sd and ``F*`` in ``st``."""
    st[S_CONFIDENT] = 0.0
    n = st[S_N]
    a, b = st[S_A], st[S_B]
    if n < cfg[C_MIN_STEPS] or st[S_COUNT] < cfg[C_WINDOW] or not (cfg[C_A_MIN] <= a <= cfg[C_A_MAX]):
        st[S_SIDE] = network_side
        return -1
    c = 1.0 - a
    steady = b / c
    y = st[S_SUM] / cfg[C_WINDOW]
    if steady <= 0.0 or y <= 0.0:
        st[S_SIDE] = network_side
        return -1
    s2 = st[S_SSE] / (st[S_NEFF] - 2.0) if st[S_NEFF] > 2.5 else st[S_SSE] / 0.5
    g0, g1 = b / (c * c), 1.0 / c                           # dF*/da, dF*/db
    var = s2 * (g0 * g0 * st[S_P00] + 2.0 * g0 * g1 * st[S_P01] + g1 * g1 * st[S_P11])
    excess = y / steady - 1.0
    sd = np.sqrt(max(var, 0.0)) * y / (steady * steady)     # d e / d F* = -y / F*^2
    st[S_EXCESS], st[S_SD], st[S_STEADY] = excess, sd, steady
    side = st[S_SIDE]
    if side != cfg[C_RELEASE] and side != cfg[C_STABLE]:
        side = network_side
    if side == cfg[C_RELEASE] and excess < cfg[C_EXIT]:
        side = cfg[C_STABLE]
    elif side == cfg[C_STABLE] and excess > cfg[C_ENTER]:
        side = cfg[C_RELEASE]
    if sd > cfg[C_MAX_SD]:
        st[S_SIDE] = network_side
        return -1
    st[S_SIDE] = side
    st[S_CONFIDENT] = 1.0
    return int(side)


@njit(cache=True)
def _run(fz, phases, st, ring, cfg, side, excess, sd, steady):  # pragma: no cover - compiled
    for i in range(fz.shape[0]):
        observe(fz, np.int64(0), i, i + 1, phases[i], st, ring, cfg)     # not the literal 0: one compile less
        p = phases[i]
        s = judge(st, cfg, p) if (p == cfg[C_RELEASE] or p == cfg[C_STABLE]) else -1    # as choose() asks it
        side[i] = s
        excess[i], sd[i], steady[i] = (st[S_EXCESS], st[S_SD], st[S_STEADY]) if s >= 0 else (np.nan, np.nan, np.nan)


def run_observer(config: ReleaseObserverConfig, fz_n: np.ndarray, phases: np.ndarray, *, sample_rate_hz: float,
                 classes=(0, 1, 2, 3, 4)) -> dict[str, np.ndarray]:
    """The observer over a whole stream, sample by sample (offline: fitting, tests, figures). ``fz_n`` (n,) the
    sensor's ``fz``, ``phases`` (n,) the class each sample's decision read (here: given, e.g. the labels).
    Returns per sample its ``side`` (-1 where not confident), ``excess``, ``excess_sd`` and ``steady_force_n``
    (NaN where not confident).

    >>> t = np.arange(14000) / 7000.0
    >>> fz = 20.0 * (1.0 + 1.5 * np.exp(-t / 0.5)) + 0.1 * np.sin(2 * np.pi * 300 * t)
    >>> out = run_observer(ReleaseObserverConfig(), fz, np.full(t.size, 2), sample_rate_hz=7000.0)
    >>> round(float(out["steady_force_n"][-1]), 1)
    20.0
    """
    cfg = config.arrays(sample_rate_hz=sample_rate_hz, classes=classes)
    st, ring = new_state(cfg)
    n = fz_n.shape[0]
    out = {k: np.full(n, np.nan) for k in ("excess", "excess_sd", "steady_force_n")}
    side = np.full(n, -1, dtype=np.int64)
    _run(np.ascontiguousarray(fz_n, dtype=np.float64).reshape(-1, 1), np.ascontiguousarray(phases, dtype=np.int64),
         st, ring, cfg, side, out["excess"], out["excess_sd"], out["steady_force_n"])
    out["side"] = side
    return out


def observer_settings(config: ReleaseObserverConfig | None = None) -> dict[str, Any]:
    """The observer's setting as a new model file stores it beside the detector's (``phri grinding train``,
    ``phri model recalibrate-detector``). No constant is fitted per model: ``F*`` and ``tau`` are fitted per pass,
    online; the hysteresis is the label rule's; the rest are the defaults chosen from the physics (docs/models.md).

    >>> observer_settings()["release_observer"]["max_excess_sd"]
    0.03
    """
    return {"release_observer": (config or ReleaseObserverConfig()).to_dict()}
