"""A detector claims no contact before it has seen a pass's start (``ContactDetectorConfig.prime_on_gate``).

The detector tells a person from the grinding by the wrench the grinding cannot explain, and it learns what the grinding
explains under the state model's gate (idle or cutting in: the pass's start). A stream whose model ranked a person
first through its first idle never gated it: the detector learnt the idle tool as robot-only grinding, read the plunge
as a push and, comparing the pass with an idle tool, never saw that push end (docs/models.md, "the stream's first
pass"). Primed, it waits for the gate; until then the model's own most probable class decides.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from phri.models.contact_detector import ContactDetector, ContactDetectorConfig
from phri.online import _update_kernel as uk

FS = 7000.0
HOP = 7
IDLE, CUT, STABLE, HUMAN = 0, 1, 3, 4
QUIET_STATES = np.array([True, True, False, False, False])
CFG = ContactDetectorConfig(threshold=1000.0)


def _pass(n_idle: int, n_plunge: int, n: int, seed: int = 0) -> np.ndarray:
    """The idle tool (the wrench at its bias), a plunge (the wheel's force rising to 20 N over ``n_plunge`` samples)
    and stable grinding with its blade ripple, the person-sensitive components at fixed ratios of ``fz`` (the class
    doctest's signals), in DETECTOR_CHANNELS order; no person anywhere."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    level = 20 * np.clip((k - n_idle) / n_plunge, 0.0, 1.0)
    fz = level * (1 + 0.1 * np.sin(2 * np.pi * 250 * k / FS))
    w = np.stack([0.4 * fz, 0.05 * fz, -0.006 * fz, 0.05 * fz, 0 * fz], 1)
    bias = np.array([0.2, -0.1, 0.3, 2e-3, -1e-3, 1e-3])
    return np.column_stack([fz, w]) + bias + rng.normal(0, [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3], (n, 6))


def _loop(x: np.ndarray, p: np.ndarray, config: ContactDetectorConfig) -> tuple[np.ndarray, np.ndarray]:
    """The online classifier's loop one 1 ms block at a time (the detector pushed with the gate of the decision
    before, then ``choose``): ``(the detector's contact, the chosen class)`` per decision."""
    det = ContactDetector(config)
    cst = np.zeros(uk.N_STATE, dtype=np.int64)
    contact, chosen = np.zeros(p.shape[0], bool), np.zeros(p.shape[0], np.int64)
    for k in range(p.shape[0]):
        det.push(x[k * HOP:(k + 1) * HOP], cst[uk.QUIET] == 1)
        uk.choose(p[k], True, det.primed or not config.prime_on_gate, det.contact, HUMAN, QUIET_STATES, IDLE, cst,
                  np.zeros(3), uk.OBSERVER_OFF, uk.OBSERVED_OFF)
        contact[k], chosen[k] = det.contact, cst[uk.CHOSEN]
    return contact, chosen


def _person_first_through_idle(n: int, n_idle: int, n_plunge: int, late_ms: int) -> np.ndarray:
    """A model that ranks a person first (idle its runner-up) through the idle and ``late_ms`` into the plunge, then
    says cutting in, then stable: the paper-setup start-up model trained on one taring, at a stream's start."""
    p = np.full((n // HOP, 5), 0.02)
    a, b = n_idle // HOP + late_ms, (n_idle + n_plunge) // HOP
    p[:a, HUMAN], p[:a, IDLE] = 0.9, 0.05
    p[a:b, CUT] = 0.92
    p[b:, STABLE] = 0.92
    return p


def _pushed(n: int, start: int) -> np.ndarray:
    """Stable grinding from the first sample (no plunge: a stream begun mid-pass) and a 5 N push at a handle 5 cm off
    the axis from ``start`` on."""
    x = _pass(-1, 1, n)
    x[start:, 0] += 5
    x[start:, 3] += 0.25
    return x


def test_without_the_slow_band_a_detector_waits_for_a_pass_start_gated():
    n = 14000
    x = _pushed(n, 5000)
    cfg = dataclasses.replace(CFG, ratio_lowpass_hz=0.0)
    primed = dataclasses.replace(cfg, prime_on_gate=True)
    assert ContactDetector(cfg).run(x)[5100:].all()                  # off: the rule before
    det = ContactDetector(primed)
    assert not det.run(x).any() and not det.primed                  # never gated: nothing claimed
    start = np.zeros(n, bool)
    start[:int(cfg.ratio_reset_s * FS)] = True                      # a pass's start, gated for ratio_reset_s
    det = ContactDetector(primed)
    got = det.run(x, start)
    assert det.primed and got[5100:].all() and not got[:5000].any()
    start[int(cfg.ratio_reset_s * FS) - 1] = False                  # one sample short of it
    assert not ContactDetector(primed).run(x, start).any()


def test_a_detector_primes_on_the_ratios_a_plunge_gives():
    """With the slow band, primed once the pass's ratios are measured (``fz`` spread by a plunge), gated or not, or
    ``prime_s`` (3 s) after the reset. A stream begun mid-pass is no pass start: nothing is claimed before either, and
    a push in its first 3 s, its force in ``fz``, is learnt as the grinding it primes on (off, the rule before, it is
    entered): the model decides there (the trade documented in docs/models.md). A push after 3 s is entered."""
    n = 21000
    primed = dataclasses.replace(CFG, prime_on_gate=True)
    x = _pass(1400, 700, n)
    x[14000:, 0] += 5
    x[14000:, 3] += 0.25
    det = ContactDetector(primed)
    got = det.run(x)
    assert det.primed and got[14100:].all() and not got[:14000].any()
    det = ContactDetector(primed)
    assert not det.run(_pushed(n, 14000)[:13000]).any() and not det.primed      # stable grinding only: never primed
    det = ContactDetector(primed)
    assert not det.run(_pushed(n, 14000)).any() and det.primed                  # primed by the push itself
    assert ContactDetector(CFG).run(_pushed(n, 14000))[14100:].all()
    det = ContactDetector(primed)
    got = det.run(_pushed(35000, 28000))                                        # a push 4 s in: primed at 3 s
    assert det.primed and got[28100:].all() and not got[:28000].any()


def test_a_model_that_ranks_a_person_first_through_the_idle_no_longer_holds_the_first_pass():
    """Off, the detector is never gated through the idle (the model ranks the person first), learns the idle tool as
    robot-only, enters at the plunge and holds the contact through the pass; primed, the idle's runner-up gates it,
    it learns the plunge, and no contact is claimed. Until primed the model decides (the person, where it ranks them
    first: a wrong model's own error, for the first ``ratio_reset_s`` of gate only)."""
    n_idle, n_plunge, n = 7000, 2100, 42000
    x = _pass(n_idle, n_plunge, n)
    p = _person_first_through_idle(n, n_idle, n_plunge, late_ms=20)
    contact, chosen = _loop(x, p, CFG)
    k0 = n_idle // HOP
    assert contact[k0:].mean() > 0.9                                 # off: the plunge held as a push to the end
    contact, chosen = _loop(x, p, dataclasses.replace(CFG, prime_on_gate=True))
    assert not contact.any()
    assert (chosen[:k0] == HUMAN).all()                  # unprimed through the idle: the model's own (wrong) class
    assert not (chosen[k0 + 150:] == HUMAN).any()        # primed within 150 ms of the plunge: no person claimed
