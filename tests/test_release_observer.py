"""The release observer: a first-order decay's asymptote ``F*`` estimated online from ``fz``, so release vs stable
cutting read off the label's own excess ``F/F* - 1`` (``phri.models.release_observer``, fused in
``phri.online._update_kernel.choose``)."""

from __future__ import annotations

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.models.release_observer import (ReleaseObserverConfig, kernel_settings, new_state,
                                          release_observer_spec, run_observer)
from phri.online import _update_kernel as uk

IDLE, CUT_IN, RELEASE, STABLE, HUMAN = range(5)
RATE_HZ = 7000.0
QUIET_STATES = np.array([True, True, False, False, False])


def _pass(steady_n: float, tau_s: float, *, excess0: float = 1.0, seconds: float = 3.0, seed: int = 0,
          ripple_n: float = 0.5, noise_n: float = 0.05):
    """``fz`` of a pass after its plunge: ``F* (1 + e0 exp(-t / tau))`` with a blade ripple (300 Hz), an unbalance
    at the revolution (33 Hz, not a whole number of the observer's windows) and white noise; its true excess."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * RATE_HZ)) / RATE_HZ
    excess = excess0 * np.exp(-t / tau_s)
    fz = (steady_n * (1.0 + excess) + ripple_n * np.sin(2 * np.pi * 300 * t + rng.uniform(0, 6))
          + 0.3 * ripple_n * np.sin(2 * np.pi * 33 * t) + noise_n * rng.standard_normal(t.size))
    return fz, excess


@pytest.mark.parametrize(("steady_n", "tau_s"), [(10.0, 0.3), (25.0, 0.7), (50.0, 1.4)])
def test_the_steady_force_of_a_first_order_decay_converges_to_the_truth(steady_n, tau_s):
    fz, excess = _pass(steady_n, tau_s, seconds=4 * tau_s + 1.0)
    out = run_observer(ReleaseObserverConfig(), fz, np.full(fz.size, RELEASE), sample_rate_hz=RATE_HZ)
    est = out["steady_force_n"]
    assert np.isnan(est[: int(0.1 * RATE_HZ)]).all()            # not confident before it has seen the decay
    assert abs(est[-1] / steady_n - 1.0) < 0.005
    sd = out["excess_sd"]
    assert sd[-1] < 0.01 and sd[-1] < np.nanmax(sd)              # its confidence grows with the data
    # where confident, its side is the label rule's on the true excess (enter 0.12, exit 0.10) nearly always
    truth = np.where(excess > 0.10, RELEASE, STABLE)
    c = out["side"] >= 0
    assert c.mean() > 0.5 and np.mean(out["side"][c] == truth[c]) > 0.98


def test_a_cut_in_restarts_the_fit_and_a_push_pauses_it():
    """Two passes with different ``F*`` (a cut-in between): the second pass's estimate is its own. A push in the
    second pass (``fz`` loaded 15 N while the decisions say collaborative) changes nothing: ``F*`` is the pass's."""
    a, _ = _pass(20.0, 0.5, seconds=3.0, seed=1)
    b, _ = _pass(40.0, 0.5, seconds=4.0, seed=2)
    push = slice(int(2.5 * RATE_HZ), int(3.0 * RATE_HZ))
    b_pushed = b.copy()
    b_pushed[push] += 15.0
    cut = np.full(int(0.2 * RATE_HZ), 60.0)
    phases = np.r_[np.full(a.size, RELEASE), np.full(cut.size, CUT_IN), np.full(b.size, RELEASE)]
    pushed_phases = phases.copy()
    pushed_phases[a.size + cut.size + push.start:a.size + cut.size + push.stop] = HUMAN
    cfg = ReleaseObserverConfig()
    plain = run_observer(cfg, np.r_[a, cut, b], phases, sample_rate_hz=RATE_HZ)["steady_force_n"]
    pushed = run_observer(cfg, np.r_[a, cut, b_pushed], pushed_phases, sample_rate_hz=RATE_HZ)["steady_force_n"]
    assert abs(plain[a.size - 1] / 20.0 - 1) < 0.01
    assert np.isnan(plain[a.size + cut.size + 100])            # restarted at the cut-in
    assert abs(plain[-1] / 40.0 - 1) < 0.01
    assert abs(pushed[-1] / 40.0 - 1) < 0.01
    during = pushed[a.size + cut.size + push.start:a.size + cut.size + push.stop]
    assert np.isnan(during).all()                              # no decision of its own under a push


def test_a_decay_that_is_not_first_order_leaves_the_decision_to_the_network():
    """A force that falls linearly and then jumps (no exponential approach): the fit's decay time leaves its
    believed range or its variance its limit, so it is rarely confident there."""
    t = np.arange(int(3.0 * RATE_HZ)) / RATE_HZ
    rng = np.random.default_rng(3)
    fz = 30.0 - 4.0 * t + 3.0 * np.sign(np.sin(2 * np.pi * 1.3 * t)) + 0.05 * rng.standard_normal(t.size)
    out = run_observer(ReleaseObserverConfig(), fz, np.full(t.size, RELEASE), sample_rate_hz=RATE_HZ)
    assert np.mean(out["side"] >= 0) < 0.2


def _choose(p, observer, observed):
    cst = np.zeros(uk.N_STATE, dtype=np.int64)
    uk.choose(p, True, True, False, HUMAN, QUIET_STATES, IDLE, cst, np.array([RELEASE, STABLE, 0.0]), observer, observed)
    return int(cst[uk.CHOSEN])


def test_the_fused_choice_takes_the_observer_only_when_it_is_confident():
    cfg = ReleaseObserverConfig()
    observer = cfg.arrays(sample_rate_hz=RATE_HZ, classes=(IDLE, CUT_IN, RELEASE, STABLE, HUMAN))
    fz, _ = _pass(20.0, 0.5, excess0=1.0, seconds=4.0)         # at the end: excess 3e-4, stable
    observed, ring = new_state(observer)
    p_release = np.array([0.01, 0.01, 0.9, 0.07, 0.01])        # the network says release
    from phri.models.release_observer import observe

    x = fz.reshape(-1, 1)
    observe(x, 0, 0, 300, RELEASE, observed, ring, observer)  # 300 samples: not confident yet
    assert _choose(p_release, observer, observed) == RELEASE
    observe(x, 0, 300, x.shape[0], RELEASE, observed, ring, observer)
    assert _choose(p_release, observer, observed) == STABLE     # confident: its excess is far below 0.10
    # never another class: idle, cutting in or collaborative from the network stay as they are
    assert _choose(np.array([0.9, 0.05, 0.03, 0.01, 0.01]), observer, observed) == IDLE
    # off (a file without the setting): the network's side
    assert _choose(p_release, uk.OBSERVER_OFF, uk.OBSERVED_OFF) == RELEASE


def test_files_without_the_setting_are_off():
    names = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")
    channels = ("fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm")
    for spec in (None, {}, {"config": {}, "channels": [], "release_arbiter": {"margin": 0.4}}):
        assert release_observer_spec(spec) is None
        cfg, col = kernel_settings(spec, names, channels, RATE_HZ)
        assert col == -1 and not cfg.any()
    cfg, col = kernel_settings({"release_observer": {}}, names, channels, RATE_HZ)
    assert col == 2 and cfg[0] == round(ReleaseObserverConfig().window_s * RATE_HZ)
    assert kernel_settings({"release_observer": {}}, names[:2], channels, RATE_HZ)[1] == -1   # no release class


@pytest.mark.parametrize("bad", [{"window_s": 0.0}, {"max_excess_sd": -1}, {"exit_excess": 0.2},
                                 {"min_steps": 1}, {"tau_range_s": [2.0, 1.0]}, {"lag_s": 1.0}, {"window_s": "x"},
                                 [0.1], {"tau_range_s": [0.1]}, {"tau_range_s": "12"}, {"min_steps": float("inf")},
                                 {"min_steps": 2.9}, {"min_steps": 3}, {"memory_s": 1e-6}, {"window_s": 1e9},
                                 {"hold_s": True}])
def test_a_bad_setting_is_named(bad):
    with pytest.raises(PhriInputError, match="release_observer"):
        ReleaseObserverConfig.from_dict(bad)


def test_new_files_carry_it_and_it_changes_only_release_and_stable(tiny_context, tmp_path):
    """Through the real classifier: a new file gets the setting; the same file with it removed (a file saved before
    the observer) decides every decision but release/stable ones as the file with it, and those differ somewhere."""
    from phri.models import load_state_model
    from phri.online import OnlineClassifier
    from phri.online.evaluate import stream_recording

    m = load_state_model(tiny_context["path"])
    rec = tiny_context["rec"].episode_recording(0)    # one pass (10 s): its releases and stable cutting
    assert m.contact_detector_["release_observer"] == ReleaseObserverConfig().to_dict()
    traces = {}
    for on in (True, False):
        spec = dict(m.contact_detector_)
        if not on:
            del spec["release_observer"]
        m.contact_detector_ = spec
        path = tmp_path / f"m{on}.pt"
        m.save(path, overwrite=True)
        clf = OnlineClassifier(load_state_model(path))
        assert (clf._fz >= 0) == on
        traces[on] = stream_recording(clf, rec).label
        if on:   # a fault restarts the fit: held samples are no decay
            clf.reset()
            x, t = rec.samples.copy(), rec.time_s
            k = 0                               # blocks of 7 samples arriving at their own time (no old data)
            while clf._observed[7] < 20 and k < x.shape[0] - 14:   # S_N: the fit's steps
                clf.update(x[k:k + 7], t[k:k + 7], receive_time_s=float(t[k + 6]))
                k += 7
            assert clf._observed[7] >= 20
            x[k:k + 7] = np.nan
            clf.update(x[k:k + 14], t[k:k + 14], receive_time_s=float(t[k + 13]))
            assert clf._observed[7] == 0.0      # restarted at the fault
    changed = traces[True] != traces[False]
    assert changed.any()
    assert np.isin(traces[True][changed], [RELEASE, STABLE]).all()
    assert np.isin(traces[False][changed], [RELEASE, STABLE]).all()
