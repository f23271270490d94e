"""The detector's gate under a held contact: the state model's idle under a push is a flicker, not the tool lifting off.

The online classifier gates the detector with the state model (``phri.online._update_kernel.choose``): idle or
cutting in without a contact; with one, the model's own confident idle. A person pushing the tool is a contact by
the labels' rule whatever the tool does underneath, so a few ms of ``p(idle) > 0.5`` under a push must not end it;
the tool off the part for good (a retract, a new pass) still must (``test_online_start_up``: a contact never
outlives the pass).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.grinding import simulate
from phri.models.contact_detector import DETECTOR_CHANNELS, ContactDetector, ContactDetectorConfig
from phri.online import _update_kernel as uk

FS = 7000.0
HOP = 7  # samples per 1 ms decision
IDLE, HUMAN = 0, 4
QUIET_STATES = np.array([True, True, False, False, False])  # idle, cutting in: no contact claimed there


@pytest.fixture(scope="module")
def pushes():
    return simulate(n_episodes=6, seed=11)


def _model_output(labels: np.ndarray, idle_under_push_ms: float) -> np.ndarray:
    """A state model's probabilities per 1 ms decision: the true state (collaborative under a push), but a confident
    idle for ``idle_under_push_ms`` in the middle of every push (what the v7 network did for 4 ms in a 1.6 s push)."""
    at = labels[HOP - 1::HOP]
    p = np.full((at.size, 5), 0.02)
    p[np.arange(at.size), np.clip(at, 0, 4)] = 0.92
    touch = at == HUMAN
    p[touch, 3] = 0.3                       # under a push the runner-up is the stable cutting underneath
    edges = np.flatnonzero(np.diff(np.r_[0, touch.astype(int), 0]))
    n_idle = int(round(idle_under_push_ms))
    for a, b in zip(edges[::2], edges[1::2]):
        mid = (a + b) // 2
        p[mid:mid + n_idle] = 0.02
        p[mid:mid + n_idle, IDLE] = 0.92
    return p


def _fused_contact(rec, p: np.ndarray, config: ContactDetectorConfig) -> np.ndarray:
    """:func:`_gate_loop` on a recording, the gate on at its start."""
    return _gate_loop(np.ascontiguousarray(rec.select(list(DETECTOR_CHANNELS)).samples), p, config, quiet=True)


def _gate_loop(x: np.ndarray, p: np.ndarray, config: ContactDetectorConfig, *, quiet: bool = False) -> np.ndarray:
    """The classifier's loop, one 1 ms block at a time: the detector pushed with the gate of the decision before,
    then ``choose`` fuses and sets the next gate. ``x``: the wrench in DETECTOR_CHANNELS order, ``p``: the model's
    output per decision, ``quiet``: the gate before the first. Returns the detector's contact per decision."""
    det = ContactDetector(config)
    cst = np.zeros(uk.N_STATE, dtype=np.int64)
    cst[uk.QUIET] = int(quiet)
    out = np.zeros(p.shape[0], bool)
    for k in range(p.shape[0]):
        det.push(x[k * HOP:(k + 1) * HOP], cst[uk.QUIET] == 1)
        uk.choose(p[k], True, True, det.contact, HUMAN, QUIET_STATES, IDLE, cst, np.zeros(3), uk.OBSERVER_OFF, uk.OBSERVED_OFF)
        out[k] = det.contact
    return out


def _push_from(start: int, n: int) -> np.ndarray:
    """``n`` samples of stable grinding (20 N with blade ripple, fixed ratios) and a 5 N push at a handle 5 cm off
    the axis from sample ``start`` on, never let go (the class doctest's signals)."""
    rng = np.random.default_rng(start)
    fz = 20 + 2 * np.sin(2 * np.pi * 250 * np.arange(n) / FS)
    w = np.stack([0.4 * fz, 0.05 * fz, -0.006 * fz, 0.05 * fz, 0 * fz], 1)
    x = np.column_stack([fz, w]) + rng.normal(0, [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3], (n, 6))
    x[start:, 0] += 5
    x[start:, 3] += 0.25
    return x


def test_a_push_the_state_model_calls_idle_stays_a_contact(pushes):
    """4 ms of a confident idle mid-push: with the rule before (one gated sample ends a held contact) the push is
    dropped for the hold-off's 250 ms; with the lift-off time the contact is held through it."""
    labels = pushes.labels
    p = _model_output(labels, idle_under_push_ms=4)
    touch = labels[HOP - 1::HOP] == HUMAN
    assert touch.sum() > 2000 and (touch & (p[:, IDLE] > 0.5)).sum() >= 4 * 4
    cfg = ContactDetectorConfig()
    held = _fused_contact(pushes, p, cfg)[touch].mean()
    before = _fused_contact(pushes, p, ContactDetectorConfig(lift_s=1 / FS))[touch].mean()
    assert held > 0.97 and held > before + 0.1


def test_the_tool_lifted_off_still_ends_a_contact():
    """A contact held for ever (a 5 N push that never ends) on a stable pass: a gate on for longer than ``lift_s``
    (the tool off the part) ends it; a shorter one does not."""
    n = 14000
    x = _push_from(5000, n)
    cfg = ContactDetectorConfig(threshold=60.0, ratio_lowpass_hz=0.0)
    lift = int(cfg.lift_s * FS)
    short = np.zeros(n, bool)
    short[8000:8000 + lift // 2] = True                     # half of lift_s
    got = ContactDetector(cfg).run(x, short)
    assert got[5100:].all()
    lasting = np.zeros(n, bool)
    lasting[8000:8000 + 2 * lift] = True                    # twice lift_s: the tool off the part
    got = ContactDetector(cfg).run(x, lasting)
    assert got[5100:8000].all() and not got[8000 + lift + 1:8000 + 2 * lift].any()
    with pytest.raises(PhriInputError, match="lift_s"):
        ContactDetector(ContactDetectorConfig(lift_s=0.0))


def _flickering_gate(n: int, start: int, on_ms: float, off_ms: float, span_s: float) -> np.ndarray:
    """The gate on for ``on_ms``, off for ``off_ms``, repeated from ``start`` for ``span_s``: a state model whose idle
    flickers (never an unbroken ``lift_s``)."""
    t_ms = (np.arange(n) - start) / FS * 1e3
    return (t_ms >= 0) & (t_ms < span_s * 1e3) & (np.mod(t_ms, on_ms + off_ms) < on_ms)


@pytest.mark.parametrize("share", [0.0, 0.25])
def test_a_contact_under_a_flickering_idle_ends(share):
    """A gate on 2 ms of every 5 for a second (40 % of the time, never 100 ms unbroken): counted as an unbroken spell
    (``lift_share`` 1, the rule before) the contact is held through it; counted by its share it ends there, once the
    count reaches ``lift_s`` (here 0.1 s: 0.25 s in at share 0, 100 ms of gate in total; 0.5 s in at 0.25)."""
    n = 16000
    x = _push_from(5000, n)
    fast = _flickering_gate(n, 8000, 2.0, 3.0, 1.0)
    base = {"threshold": 60.0, "ratio_lowpass_hz": 0.0, "lift_s": 0.1}
    held = ContactDetector(ContactDetectorConfig(lift_share=1.0, **base)).run(x, fast)
    assert held[5100:].all()
    got = ContactDetector(ContactDetectorConfig(lift_share=share, **base)).run(x, fast)
    ends = 8000 + int(np.argmin(got[8000:]))
    assert got[5100:8000].all() and not got[ends] and ends < 8000 + int((0.25 if share == 0 else 0.5) * FS) + 40
    with pytest.raises(PhriInputError, match="lift_share"):
        ContactDetector(ContactDetectorConfig(lift_share=1.5))
    saved_before = {k: v for k, v in ContactDetector(ContactDetectorConfig(lift_share=1.0)).to_dict().items()
                    if k != "lift_share"}
    assert ContactDetector.from_dict(saved_before).config.lift_share == 1.0     # the rule it was saved with
    assert ContactDetectorConfig().lift_share == 0.0


@pytest.mark.parametrize("share", [0.0, 0.25, 1.0])
def test_a_few_ms_of_idle_under_a_push_stays_a_contact_at_any_share(pushes, share):
    """The 4 ms idle mid-push holds whatever the count (it adds 4 ms; lift_s is 200 ms)."""
    labels = pushes.labels
    touch = labels[HOP - 1::HOP] == HUMAN
    p = _model_output(labels, idle_under_push_ms=4)
    assert _fused_contact(pushes, p, ContactDetectorConfig(lift_share=share))[touch].mean() > 0.97


def test_without_a_contact_the_gate_holds_off_at_once():
    """The lift-off time applies to a held contact only: without one, a single gated sample arms the hold-off as
    before (a new pass's ratios are being learnt; no contact is claimed there)."""
    n = 9000
    x = _push_from(5010, n)
    cfg = ContactDetectorConfig(threshold=60.0, ratio_lowpass_hz=0.0)
    assert ContactDetector(cfg).run(x)[5010 + int(0.02 * FS):].all()     # ungated: found within 20 ms
    fast = np.zeros(n, bool)
    fast[5000] = True                                        # one gated sample just before the push
    got = ContactDetector(cfg).run(x, fast)
    assert not got[5000:5000 + int(0.25 * FS)].any()


def _push_read_high(**config) -> tuple[np.ndarray, np.ndarray]:
    """Stable grinding and a 10 N push (100 ms up, 0.5 s held, 0.2 s down) that loads ``fz`` with 0.9 of its force,
    while the force map reads it twice too high (this push's geometry); returns the push's force and the contact."""
    rng = np.random.default_rng(4)
    n = int(4 * FS)
    t = np.arange(n) / FS
    force = 10.0 * np.clip(np.minimum((t - 2.0) / 0.1, (2.8 - t) / 0.2), 0.0, 1.0)
    fz = 20 + 2 * np.sin(2 * np.pi * 250 * t)
    w = np.stack([0.4 * fz, 0.05 * fz, -0.006 * fz, 0.05 * fz, 0 * fz], 1)
    x = np.column_stack([fz, w]) + rng.normal(0, [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3], (n, 6))
    x[:, 0] += 0.9 * force
    x[:, 3] += 0.05 * force                      # the lever arm's torque: 0.0554 N m per N past the grinding ratio
    per_newton = 0.05 + 0.006 * 0.9
    cfg = ContactDetectorConfig(threshold=60.0, release_ratio=0.0, force_weights=(0, 0, 4 / per_newton ** 2, 0, 0),
                                onset_force_n=0.7, release_force_n=0.6, **config)
    return force, ContactDetector(cfg).run(x)


def test_the_release_reads_the_push_in_its_own_newtons_from_its_share_of_fz():
    """A push the map reads x2: released where the estimate reads 0.6 N, 0.3 N of true force, by the map alone; at
    the gate's 0.6 N of true force with its scale from fz (the median push's scale here: 1 / 0.9, a push read right)."""
    force, plain = _push_read_high()
    _, scaled = _push_read_high(fz_share=1 / 0.9)
    assert plain[int(2.2 * FS):int(2.7 * FS)].all() and scaled[int(2.2 * FS):int(2.7 * FS)].all()
    at = {name: force[int(2.2 * FS) + np.argmin(got[int(2.2 * FS):])] for name, got in (("plain", plain), ("scaled", scaled))}
    # (the 3 ms release dwell and 1 ms smoothing on a 50 N/s fall: 0.2 N below each gate's force)
    assert at["plain"] < 0.2 and 0.3 < at["scaled"] < 0.6
    with pytest.raises(PhriInputError, match="fz_share"):
        ContactDetector(ContactDetectorConfig(fz_share=-1.0))


def test_the_calibration_measures_the_median_push_scale(pushes):
    """With the force gate, the calibration stores the training pushes' median scale; each push's own scale spreads
    around it (the map's per-push error), and a file without it releases by the map alone."""
    from phri.models.contact_calibration import calibrate_detector

    x = pushes.select(list(DETECTOR_CHANNELS)).samples
    kw = {"thresholds": (10000.0,), "release_levels": (40.0,)}
    cfg, report = calibrate_detector(x, pushes.labels, pushes.label_names, FS, **kw)
    p10, p50, p90 = report["chosen"]["push_scale_p10_p50_p90"]
    assert cfg.fz_share == report["chosen"]["fz_share"] > 0 and p10 < cfg.fz_share < p90 and p90 / p10 > 1.2
    plain, _ = calibrate_detector(x, pushes.labels, pushes.label_names, FS, fz_scale=False, **kw)
    assert plain.fz_share == 0.0 and plain == dataclasses.replace(cfg, fz_share=0.0)


def _unloading_push(n: int, start: int) -> np.ndarray:
    """``_push_from``'s stable grinding, but the 5 N push unloads the sensor (``fz`` falls by it: a hand on the tool
    side of the sensor under position control, phri.experiments.independent_grinding) while its lever arm's torque
    about ``x`` rises; it rises over 100 ms, so the first decision's block alone does not enter it."""
    x = _push_from(n, n)
    ramp = np.clip((np.arange(n) - start) / (0.1 * FS), 0.0, 1.0)
    x[:, 0] -= 5 * ramp
    x[:, 3] += 0.25 * ramp
    return x


def test_a_push_the_model_ranks_first_is_not_gated_by_its_runner_up():
    """A push that unloads the sensor makes the runner-up phase read idle (``fz`` falls towards the idle tool's). While
    the model ranks the person first that runner-up is no gate: the detector enters the push within 20 ms (the rule
    before gated it by the runner-up and held it off through the push). Where the
    model ranks idle first (no person seen), the gate holds the detector off as before."""
    n, start = 14000, 7000
    x = _unloading_push(n, start)
    cfg = ContactDetectorConfig(threshold=60.0, ratio_lowpass_hz=0.0)
    k0 = start // HOP
    p = np.full((n // HOP, 5), 0.02)
    p[:k0, 3] = 0.92                                    # stable cutting before the push
    p[k0:, HUMAN], p[k0:, IDLE] = 0.6, 0.3              # the person first, idle the runner-up
    got = _gate_loop(x, p, cfg)
    assert not got[:k0].any() and got[k0 + 20:].all()
    idle_first = p.copy()                               # (from the decision before the push: its gate is that one's)
    idle_first[k0 - 1:, 3], idle_first[k0 - 1:, HUMAN], idle_first[k0 - 1:, IDLE] = 0.02, 0.3, 0.6
    assert not _gate_loop(x, idle_first, cfg).any()
