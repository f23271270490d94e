"""The push's onset force from ``fz``'s shift against the wheel's last revolution (a per-revolution comb).

Physics (``phri.grinding.process``). The person's push loads ``fz`` with a steady share of its force (0.79-0.93 of
``|F_h|`` at its peak; at the labels' 1 N onset the shift is about 0.75 of it, the wheel's own force giving way a
little), while the residual's force map reads a push through its geometry (the handle's lever arm, the push's
angle), which no map of the residual resolves: at the labels' 1 N it reads 0.4-1.5 N (p10-p90). What hides the push
in ``fz`` at its onset is periodic: the wheel's unbalance (one per revolution, 26-43 Hz) and the blades' ripple
(``b``, ``2b``, ``3b`` per revolution, with once- and twice-per-revolution content from the blades' irregularity),
all harmonics of the wheel's revolution. So ``fz`` one revolution earlier, at the same angle, holds all of them and
none of the push: ``fz[k] - fz[k - q N]`` (``N`` the revolution in samples, fractional, linearly interpolated) is the
push's share of ``fz`` plus the non-periodic part (the arm's structural vibration, the sensor's noise, the
grinding's own drift over ``q`` revolutions), smoothed over ``smooth_ms`` like the residual.

* The reference is frozen at the CUSUM's change-point estimate (Page 1954: the last sample at which its statistic
  ``S`` was zero): every ``fz[k - q N]`` read lies before it (``q`` the fewest whole revolutions that reach back past
  it), so the push's first fraction, which the statistic was already summing, is not in the reference.
* ``N`` is measured in the background (:func:`background`) while the CUSUM is at zero (the wrench robot-only, no
  alarm pending), from ``fz`` over ``SPAN_S`` before the sample a measure begins at (:func:`period`: the normalised
  squared difference's least value in the wheel's band ``COMB_HZ``, which spans under an octave, so it is the
  revolution, not two of them; refined at ``MULT`` revolutions, a few hundredths of a sample), one lag per
  ``BACKGROUND_MS`` of such samples (about 3,500 multiply-adds: a measure's million, 1.3 ms at once, is spread over
  0.31 s and paid at no alarm). The wheel's speed is constant within a pass, so the pass's period is its measure with
  the deepest dip, until a new pass (:func:`new_pass`); until the pass has one (``fz`` periodic enough: ``MAX_DIP``)
  there is no reading and the force map's gate decides.

The state ``comb`` (:func:`new_comb`): a ring of the last ``RING`` samples of ``fz`` and, after it, the samples
written, the change point, ``N`` (0 before it is measured, -1 where it could not be), the reading and the last sample
it holds, and whether a contact has been released since the wrench was last robot-only.

* A reading is of a fresh push only: after a release the person may still push (the release read the push low, or
  the hand eases and presses again), the CUSUM's next change point then lies inside the push, and its ``fz`` is no
  reference; until the statistic is back at robot-only grinding (``d2`` below the drift, or the gate: a new pass)
  the entry is the force map's (:func:`released`, :func:`calm`, :func:`fresh`).
* A push entered on the comb's reading is released in the same newtons: the map's estimate over the comb's reading at
  the entry is this push's scale (:func:`entered`), and until the slow band measures its own (``fz_share``) the
  release reads the map's estimate over it (:func:`scale`); without it the release read the map alone, and a push the
  map reads low was let go at once after the comb had entered it.
* With the carry (``ContactDetectorConfig.comb_carry_scale``; off: the rule before), a release keeps that scale
  (:func:`released`) until :func:`calm` (robot-only again, or a new pass) clears it: the person who eased and presses
  again is the same push through the same handle, so a re-entry that is not fresh is gated on the map's estimate over
  the carried scale (:func:`carried`), in the same newtons as the first entry, and released in them
  (:func:`carry_over`), where the map's raw gate reads such a push low (0.32-0.67 N while the person pushes 1.15 N).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["BACKGROUND_MS", "COMB_GATE_QUANTILE", "COMB_HZ", "MAX_DIP", "MULT", "RING", "SPAN_S", "background", "calm", "carried",
           "carry_over", "comb_lags", "entered", "fresh", "mark", "new_comb", "new_pass", "period", "reading", "released",
           "scale", "write"]

#: The comb's entry gate as a quantile (per cent) of the calibration pushes' readings at their labelled onsets: 25,
#: three pushes in four let through by their labelled onset (10 before 21 Dec 2026, 22 UTC: nine in ten, which entered
#: 35 of 58 validation pushes before the labels' 1 N). Chosen on validation by a rule written before its runs
#: (docs/models.md, "the comb's gate at the p25"): the near-push false contact fell on every varied set, every other
#: figure within its bounds.
COMB_GATE_QUANTILE = 25.0

RING = 16384        # samples of fz kept (2.3 s at 7 kHz: the period's window, MULT revolutions and the push's run-up)
COMB_HZ = (24.0, 47.0)  # the wheel's revolution: 30-43 Hz in the scenarios (1,800-2,600 rpm), under an octave
SPAN_S = 0.5        # fz before the change point that the period is measured on
MULT = 8            # revolutions the period is refined over
MAX_DIP = 0.2       # the normalised squared difference at the period above which fz is not periodic enough to read
BACKGROUND_MS = 1.0  # of robot-only grinding per lag of the background's measure of the period
_K, _TAU, _PERIOD, _READ, _LAST, _STALE, _SCALE = RING, RING + 1, RING + 2, RING + 3, RING + 4, RING + 5, RING + 6
_CARRY = RING + 7   # the released push's scale, kept until calm (the carry; 0: none)
_PASS, _DIP, _AGE = RING + 8, RING + 9, RING + 10   # the pass's period (0: none yet), its dip, samples since a step
_PS, _PS_N = RING + 11, 8           # the background's measure in progress (phase 0: none; see _advance)


def new_comb() -> np.ndarray:
    """An empty comb state (no sample written, no change point, no period)."""
    c = np.zeros(_PS + _PS_N)
    c[_TAU] = -1.0
    c[_DIP] = np.inf
    return c


def comb_lags(sample_rate_hz: float) -> tuple[float, float, float, float]:
    """``(lo, hi, span, every)`` in samples: the revolution's lag band, the period's window and the background's
    interval at ``sample_rate_hz``.

    >>> comb_lags(7000.0)
    (148.0, 292.0, 3500.0, 7.0)
    """
    return (float(np.floor(sample_rate_hz / COMB_HZ[1])), float(np.ceil(sample_rate_hz / COMB_HZ[0])),
            float(round(SPAN_S * sample_rate_hz)), float(max(1, round(BACKGROUND_MS * 1e-3 * sample_rate_hz))))


@njit(cache=True, nogil=True, inline="always")
def write(comb, u):  # pragma: no cover - compiled
    """One sample of ``fz`` (N) into the ring."""
    k = int(comb[_K])
    comb[k & (RING - 1)] = u
    comb[_K] = k + 1.0


@njit(cache=True, nogil=True, inline="always")
def mark(comb, S):  # pragma: no cover - compiled
    """The CUSUM's statistic ``S`` after this sample: at zero, this sample is the change point and the reading
    (and its period) are of no push."""
    if S <= 0.0:
        comb[_TAU] = comb[_K] - 1.0
        comb[_PERIOD] = 0.0
        comb[_READ] = 0.0
        comb[_LAST] = comb[_K] - 2.0     # the reading starts at the change point itself


@njit(cache=True, nogil=True, inline="always")
def released(comb, carry):  # pragma: no cover - compiled
    """A contact has been released: until :func:`calm`, no reading is of a fresh push; its scale is spent, or with
    ``carry`` kept for the re-entry (:func:`carried`)."""
    comb[_STALE] = 1.0
    if carry:
        comb[_CARRY] = comb[_SCALE]
    comb[_SCALE] = 0.0


@njit(cache=True, nogil=True, inline="always")
def entered(comb, f_map_n, f_comb_n):  # pragma: no cover - compiled
    """A contact entered on the comb's reading ``f_comb_n`` (N of push) with the map's estimate ``f_map_n``: the push's
    scale, the map's newtons per newton of push."""
    comb[_SCALE] = f_map_n / f_comb_n if f_comb_n > 0.0 and f_map_n > 0.0 else 0.0


@njit(cache=True, nogil=True, inline="always")
def scale(comb):  # pragma: no cover - compiled
    """The held push's scale from its entry (0: none)."""
    return comb[_SCALE]


@njit(cache=True, nogil=True, inline="always")
def calm(comb):  # pragma: no cover - compiled
    """The wrench is robot-only again (or a new pass): the next change point is a fresh push's; no scale is carried."""
    comb[_STALE] = 0.0
    comb[_CARRY] = 0.0


@njit(cache=True, nogil=True, inline="always")
def carried(comb):  # pragma: no cover - compiled
    """The scale carried across the last release (the map's newtons per newton of push; 0: none)."""
    return comb[_CARRY]


@njit(cache=True, nogil=True, inline="always")
def carry_over(comb):  # pragma: no cover - compiled
    """A contact re-entered on the carried scale: the held push's scale is that one (the release reads in it)."""
    comb[_SCALE] = comb[_CARRY]


@njit(cache=True, nogil=True, inline="always")
def fresh(comb):  # pragma: no cover - compiled
    """Whether no contact has been released since the wrench was last robot-only."""
    return comb[_STALE] < 0.5


@njit(cache=True, nogil=True, inline="always")
def _at(comb, t):  # pragma: no cover - compiled
    i = int(np.floor(t))
    f = t - i
    return comb[i & (RING - 1)] * (1.0 - f) + comb[(i + 1) & (RING - 1)] * f


@njit(cache=True, nogil=True)
def _sd(comb, end, span, lag):  # pragma: no cover - compiled
    """The squared difference of ``fz`` and itself ``lag`` samples earlier over the ``span`` samples before ``end``."""
    acc = 0.0
    for i in range(end - span, end):
        e = comb[i & (RING - 1)] - comb[(i - lag) & (RING - 1)]
        acc += e * e
    return acc


@njit(cache=True, nogil=True)
def _holds(comb, end, hi, span):  # pragma: no cover - compiled
    """Whether the ring holds the period's window before ``end`` (``span`` samples and ``MULT`` revolutions before)."""
    return end - int(span) - MULT * int(hi) - MULT - 2 >= max(int(comb[_K]) - RING, 0)


@njit(cache=True, nogil=True, inline="always")
def _begin(ps, end, lo):  # pragma: no cover - compiled
    """A measure of the period on the window before ``end`` into ``ps``: lag 1 next, no total, no dip yet."""
    ps[0], ps[1], ps[2], ps[3], ps[4] = 1.0, float(end), 0.0, np.inf, lo


@njit(cache=True, nogil=True)
def _advance(comb, ps, lo, hi, span):  # pragma: no cover - compiled
    """One lag of the measure in ``ps`` (phase, end, running total, least normalised difference and its lag, least
    difference at ``MULT`` revolutions and its lag, the one below it): the period once done, -1 refused, 0 not yet."""
    p, end, s, hi_n = int(ps[0]), int(ps[1]), int(span), int(hi)
    ps[0] = p + 1.0
    if p <= hi_n:                       # the band's search: d(L) over its running mean
        r = _sd(comb, end, s, p)
        ps[2] += r
        if p >= int(lo) and ps[2] > 0.0 and r * p / ps[2] < ps[3]:
            ps[3], ps[4] = r * p / ps[2], p
        if p == hi_n:
            if not ps[3] <= MAX_DIP:
                return -1.0
            ps[5], ps[6] = np.inf, MULT * ps[4]
        return 0.0
    q = p - hi_n - 1
    if q <= 2 * MULT:                   # refined at MULT revolutions
        lag = MULT * int(ps[4]) - MULT + q
        r = _sd(comb, end, s, lag)
        if r < ps[5]:
            ps[5], ps[6] = r, lag
        return 0.0
    top = int(ps[6])
    if q == 2 * MULT + 1:
        ps[7] = _sd(comb, end, s, top - 1)
        return 0.0
    r0, r1, r2 = ps[7], ps[5], _sd(comb, end, s, top + 1)      # the parabola through the least and its neighbours
    den = r0 - 2.0 * r1 + r2
    off = 0.5 * (r0 - r2) / den if den > 0.0 else 0.0
    return (top + max(-0.5, min(0.5, off))) / MULT


@njit(cache=True, nogil=True)
def period(comb, end, lo, hi, span):  # pragma: no cover - compiled
    """The revolution in samples (fractional) from ``fz`` before sample ``end`` (exclusive); -1 where the ring does not
    hold the window (``span`` samples and ``MULT`` revolutions before them) or ``fz`` is not periodic enough there.

    The squared difference ``d(L)`` normalised by its mean over the lags up to ``L`` (de Cheveigne & Kawahara 2002,
    YIN: a slow non-periodic part, the grinding's decay or a person's earlier push, makes ``d`` grow with the lag and
    would otherwise pick the band's shortest lag), its least value in the band, refined at ``MULT`` revolutions by a
    parabola; refused above ``MAX_DIP`` (the periodic part cancels to less than that share). All at once here; the
    detector takes the same steps one lag at a time (:func:`background`)."""
    if not _holds(comb, end, hi, span):
        return -1.0
    ps = np.zeros(_PS_N)
    _begin(ps, end, lo)
    n = 0.0
    while n == 0.0:
        n = _advance(comb, ps, lo, hi, span)
    return n


@njit(cache=True, nogil=True)
def background(comb, lo, hi, span, every):  # pragma: no cover - compiled
    """A sample at which the wrench is robot-only and no alarm waits: every ``every`` such samples one lag of the
    period's measure (:func:`period`'s steps, about 3,500 multiply-adds each), on the window up to the sample the
    measure began at; a measure done is this pass's period if its dip is the deepest of the pass's."""
    comb[_AGE] += 1.0
    if comb[_AGE] < every:
        return
    comb[_AGE] = 0.0
    ps = comb[_PS:_PS + _PS_N]
    if ps[0] > 0.0 and not _holds(comb, int(ps[1]), hi, span):
        ps[0] = 0.0                     # paused past the ring (a long push): begin again
    if ps[0] == 0.0:
        if not _holds(comb, int(comb[_K]), hi, span):
            return
        _begin(ps, comb[_K], lo)
    n = _advance(comb, ps, lo, hi, span)
    if n != 0.0:
        ps[0] = 0.0
        if n > 0.0 and ps[3] < comb[_DIP]:
            comb[_PASS], comb[_DIP] = n, ps[3]


@njit(cache=True, nogil=True, inline="always")
def new_pass(comb):  # pragma: no cover - compiled
    """A new pass (the wheel's speed may differ): no period until the background has measured this one's."""
    comb[_PASS], comb[_DIP], comb[_PS] = 0.0, np.inf, 0.0


@njit(cache=True, nogil=True)
def reading(comb, a_z):  # pragma: no cover - compiled
    """``fz``'s shift (N) since the change point against the revolutions before it, smoothed with weight ``a_z``
    per sample, up to the newest sample; NaN where it cannot be read (no change point, no period of this pass yet,
    the reference further back than the ring)."""
    tau = int(comb[_TAU])
    k = int(comb[_K]) - 1
    if tau < 0 or comb[_PERIOD] < 0.0:
        return np.nan
    if comb[_PERIOD] == 0.0:        # this change point's period: the pass's from the background, or none
        comb[_PERIOD] = comb[_PASS] if comb[_PASS] > 0.0 else -1.0
        if comb[_PERIOD] < 0.0:
            return np.nan
    n = comb[_PERIOD]
    if k - tau + n + 2.0 >= RING:
        comb[_PERIOD] = -1.0        # the reference lies further back than the ring: no reading of this push
        return np.nan
    d = comb[_READ]
    for j in range(int(comb[_LAST]) + 1, k + 1):
        q = np.floor((j - tau) / n) + 1.0
        d += a_z * (comb[j & (RING - 1)] - _at(comb, j - q * n) - d)
    comb[_READ], comb[_LAST] = d, float(k)
    return d


def fit_comb(readings: np.ndarray, labels: np.ndarray, human: int, *, onset_n: float = 1.0,
             quantile: float = COMB_GATE_QUANTILE) -> tuple[float, float, int]:
    """``(comb_share, comb_onset_n, pushes)`` from :func:`~phri.models.contact_calibration.comb_readings` on a labelled stream, no force truth needed
    (the labels' onset is the force rule's ``onset_n``): ``comb_share`` the median of ``|reading| / onset_n`` at the
    labelled onsets where the comb reads, ``comb_onset_n`` the ``quantile`` (per cent, :data:`COMB_GATE_QUANTILE`) of
    those readings in newtons (at 25, three pushes in four are let through by their labelled onset); ``(0, 0, 0)``
    where no onset is read.

    >>> lab = np.tile(np.r_[np.zeros(10), np.full(10, 4)], 10).astype(int)
    >>> r = np.full(lab.size, np.nan); r[10::20] = 0.7 + 0.01 * np.arange(10)
    >>> share, gate, n = fit_comb(r, lab, 4, quantile=10); round(share, 3), round(gate, 3), n
    (0.745, 0.952, 10)
    >>> round(fit_comb(r, lab, 4)[1], 3)
    0.970
    """
    touch = np.asarray(labels) == human
    on = np.flatnonzero(np.diff(np.r_[0, touch.astype(np.int8)]) == 1)
    at = np.abs(np.asarray(readings, dtype=np.float64)[on])
    at = at[np.isfinite(at)] / onset_n
    if at.size == 0:
        return 0.0, 0.0, 0
    share = float(np.median(at))
    return share, float(np.percentile(at / share, quantile) * onset_n), int(at.size)
