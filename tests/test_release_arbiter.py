"""The release/stable arbiter: a decay crosses the labels' boundary once, so the decided side must not flicker there.

In a pass the removal excess decays towards 0 and the labels call it release until it is below 0.10 (stable again
only above 0.12); a network's ``P(release)`` that jitters by +-0.2 from one decision to the next near the boundary
flickers between the two under an arg-max. The arbiter (``phri.models.release_arbiter``, fused in
``phri.online._update_kernel.choose``) keeps the previous side unless the other leads by its margin.
"""

from __future__ import annotations

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.models.release_arbiter import (DEFAULT_MARGIN, ReleaseArbiterConfig, arbitrate,
                                         release_arbiter_spec)
from phri.online import _update_kernel as uk

RELEASE, STABLE, HUMAN, IDLE = 2, 3, 4, 0
QUIET_STATES = np.array([True, True, False, False, False])
HOP_S = 0.001  # one decision per ms (hop 7 samples at 7 kHz)


def _decay(seed: int, tau_s: float = 0.7, seconds: float = 3.0):
    """Per 1 ms decision of a release after the plunge: the true label (release until the excess ``0.3 exp(-t/tau)``
    is below 0.10) and a network's probabilities: its read of the excess, as uncertain at the boundary as the v9
    network's (about +-0.02 of excess), plus the +-0.2 jitter
    the v9 network has there from one decision to the next."""
    t = np.arange(0.0, seconds, HOP_S)
    excess = 0.3 * np.exp(-t / tau_s)
    true = np.where(excess >= 0.10, RELEASE, STABLE)
    rng = np.random.default_rng(seed)
    pr = np.clip(1.0 / (1.0 + np.exp(-(excess - 0.10) / 0.02)) + rng.uniform(-0.2, 0.2, t.size), 0.0, 1.0)
    p = np.full((t.size, 5), 0.01)
    p[:, RELEASE], p[:, STABLE] = 0.96 * pr, 0.96 * (1.0 - pr)
    return true, p


def _decided(p: np.ndarray, margin: float) -> np.ndarray:
    """The online classifier's fusion per decision (no contact: the detector says none throughout)."""
    cst = np.zeros(uk.N_STATE, dtype=np.int64)
    arbiter = np.array([RELEASE, STABLE, margin])
    out = np.zeros(p.shape[0], np.int64)
    for k in range(p.shape[0]):
        uk.choose(p[k], True, True, False, HUMAN, QUIET_STATES, IDLE, cst, arbiter, uk.OBSERVER_OFF, uk.OBSERVED_OFF)
        out[k] = cst[uk.CHOSEN]
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_decay_through_the_boundary_changes_side_once(seed):
    true, p = _decay(seed)
    plain, held = _decided(p, 0.0), _decided(p, DEFAULT_MARGIN)
    changes = lambda d: int(np.count_nonzero(np.diff(d) != 0))
    assert changes(true) == 1
    assert changes(plain) > 3                       # the arg-max flickers while the excess is near the boundary
    assert changes(held) == 1                       # the arbiter: one change, as the truth
    assert set(np.unique(held)) == {RELEASE, STABLE}


def test_over_many_decays_fewer_decisions_are_wrong():
    """40 decays, decay times 0.3-1.5 s (the training ranges' and the process shift's): the flickers the arbiter
    removes outnumber the decisions its single change comes late or early by (about 60 % fewer wrong here)."""
    wrong = {0.0: 0, DEFAULT_MARGIN: 0}
    for seed in range(40):
        true, p = _decay(seed, tau_s=0.3 + 0.03 * seed)
        for margin in wrong:
            wrong[margin] += int(np.count_nonzero(_decided(p, margin) != true))
    assert wrong[DEFAULT_MARGIN] < 0.6 * wrong[0.0]


def test_a_clear_change_is_taken_at_once():
    """The arbiter holds only a narrow lead: stable leading by more than the margin is decided at once."""
    p = np.array([0.0, 0.0, 0.25, 0.75, 0.0])
    assert int(arbitrate(p, RELEASE, STABLE, RELEASE, STABLE, 0.4)) == STABLE
    assert int(arbitrate(p, RELEASE, STABLE, RELEASE, STABLE, 0.6)) == RELEASE
    # another class before (a push, idle, a fault) or now: the fused arg-max as before
    assert int(arbitrate(p, HUMAN, STABLE, RELEASE, STABLE, 0.6)) == STABLE
    assert int(arbitrate(p, -1, STABLE, RELEASE, STABLE, 0.6)) == STABLE
    assert int(arbitrate(p, RELEASE, IDLE, RELEASE, STABLE, 0.6)) == IDLE


def test_margin_zero_and_files_without_it_are_the_arg_max():
    true, p = _decay(5)
    expected = np.where(p[:, RELEASE] > p[:, STABLE], RELEASE, STABLE)
    assert np.array_equal(_decided(p, 0.0), expected)
    for spec in (None, {}, {"config": {}, "channels": []}):
        assert release_arbiter_spec(spec).margin == 0.0
    assert release_arbiter_spec({"release_arbiter": {"margin": 0.4}}).margin == 0.4


@pytest.mark.parametrize("bad", [{"margin": 1.5}, {"margin": -0.1}, {"margin": "x"}, {"margin": float("nan")},
                                 {"margin": 0.4, "lag_s": 1.0}, [0.4]])
def test_a_bad_setting_is_named(bad):
    with pytest.raises(PhriInputError, match="release_arbiter"):
        ReleaseArbiterConfig.from_dict(bad)


def test_the_classifier_takes_the_margin_from_the_model_file(tiny_context, tmp_path):
    """Through the real classifier: a margin of 1 (no lead is enough) never switches release <-> stable between two
    decisions, the file's margin 0 (a file saved before the arbiter) does; the other classes are untouched."""
    from phri.models import load_state_model
    from phri.online import OnlineClassifier
    from phri.online.evaluate import stream_recording

    m = load_state_model(tiny_context["path"])
    rec = tiny_context["rec"].episode_recording(0)    # one pass (10 s): its releases and stable cutting
    assert m.contact_detector_["release_arbiter"] == {"margin": DEFAULT_MARGIN}    # what a new file gets
    traces = {}
    for margin in (0.0, 1.0):
        spec = {k: v for k, v in m.contact_detector_.items() if k != "release_observer"}   # the arbiter alone
        m.contact_detector_ = {**spec, "release_arbiter": {"margin": margin}}
        path = tmp_path / f"m{margin:g}.pt"
        m.save(path)
        clf = OnlineClassifier(load_state_model(path))
        assert clf._arbiter[2] == margin
        traces[margin] = stream_recording(clf, rec).label
    direct = lambda lab: int(np.count_nonzero(((lab[:-1] == RELEASE) & (lab[1:] == STABLE))
                                              | ((lab[:-1] == STABLE) & (lab[1:] == RELEASE))))
    assert direct(traces[0.0]) > 0 and direct(traces[1.0]) == 0
    other = ~np.isin(traces[0.0], [RELEASE, STABLE])
    assert np.array_equal(traces[0.0][other], traces[1.0][other])
