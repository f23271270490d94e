"""Where the force goes under the guard (phri.intent.experiments.fallback_phases) and the guard's repeat latch
(GuardConfig.latch_repeat_divergences, variant latch-repeat; docs/intent.md, "Twelfth pass")."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from phri.intent.config import GuardConfig, IntentConfig
from phri.intent.control import guard as gd
from phri.intent.control.recommended import first_recommended_config, recommended_config, variant_config
from phri.intent.experiments.closed_loop import KALMAN, run_episode
from phri.intent.experiments.fallback_phases import PHASES, PhaseRecorder

from test_intent_person import SpringHand, _motion_of


def _spring_episode(cfg, recorder=True):
    motion = _motion_of(SpringHand(), 4000)
    rec = PhaseRecorder(motion.n_steps, 1e-3, gd.guard_args(cfg.guard)) if recorder else None
    ep = run_episode(cfg, motion, np.random.default_rng(0), mode=KALMAN, person=SpringHand(), on_tick=rec)
    return ep, rec


def test_the_phase_recorder_reads_the_guard_and_leaves_the_loop_as_it_was():
    cfg = recommended_config(IntentConfig())
    ep, rec = _spring_episode(cfg)
    plain, _ = _spring_episode(cfg, recorder=False)
    assert np.array_equal(ep.f_n, plain.f_n)                    # reading the memory changes nothing
    ph = rec.phase
    assert np.array_equal(ph == PHASES.index("filter"), ep.guard_mode == gd.ENGAGED)
    assert np.array_equal(ph == PHASES.index("safe mode"), ep.guard_mode == gd.SAFE)
    latched = ph[ep.guard_mode == gd.LATCHED]
    assert latched.size and np.all(np.diff(latched) >= 0)      # heavy window, then the ramp, then the light admittance
    assert np.sum(ph == PHASES.index("ramp")) == round(cfg.guard.light_ramp_s / 1e-3)
    s = rec.summary(ep.f_n, ep.passivity_active)
    assert len(s["divergence_s"]) == cfg.guard.latch_divergences and s["retries"] == cfg.guard.latch_divergences - 1
    assert abs(sum(r["force_fraction"] for r in s["phases"].values()) - 1.0) < 1e-9
    assert abs(s["mean_abs_force_n"] - float(np.mean(np.abs(ep.f_n)))) < 1e-9


def test_a_person_the_filter_cannot_hold_twice_is_in_the_light_admittance_a_retry_sooner():
    """SpringHand diverges at once and again after the retry with half the mass, neither time alternating from tick
    to tick: the repeat latch gives up on the filter at the second divergence, so the hand is in the light
    admittance within 1.5 s (the recommended method: only from its third divergence on), for less force."""
    base = first_recommended_config(IntentConfig())
    now, rec_now = _spring_episode(variant_config(base, "latch-repeat"))
    was, rec_was = _spring_episode(recommended_config(IntentConfig()))
    light = PHASES.index("latched light")
    assert len(rec_now.divergence_s) == 2 and len(rec_was.divergence_s) == 3
    assert rec_now.latch_s == rec_was.divergence_s[1]           # the same loop until the second divergence
    assert np.all(rec_now.phase[1500:] == light) and not np.all(rec_was.phase[1500:] == light)
    assert np.mean(np.abs(now.f_n[1000:])) < 0.5 * np.mean(np.abs(was.f_n[1000:]))


def _diverge(g, ga, d1_sq, d2_sq):
    g[gd.M_D1_SQ], g[gd.M_D2_SQ] = d1_sq, d2_sq
    g[gd.M_MODE] = gd.ENGAGED
    gd._diverged(g, 0.0, ga, True)
    return int(g[gd.M_MODE])


def test_the_repeat_latch_spares_a_heavy_limb_and_is_off_by_default():
    """An alternating divergence (a heavy rigid limb: the mass steps up) keeps its retries; a slower one latches at
    the second divergence only with the repeat latch on."""
    cfg = dc.replace(GuardConfig(), latch_divergences=3, divergence_mass_factor=0.5, divergence_step_up=2.0)
    for repeat, d2_sq, second in ((2, 150.0, gd.LATCHED), (2, 1.0, gd.SAFE), (0, 150.0, gd.SAFE)):
        ga = gd.guard_args(dc.replace(cfg, latch_repeat_divergences=repeat))
        g = np.zeros(gd.N_MEMORY)
        assert _diverge(g, ga, 100.0, d2_sq) == gd.SAFE                        # the first divergence: a retry
        assert _diverge(g, ga, 100.0, d2_sq) == second
        assert _diverge(g, ga, 100.0, d2_sq) == gd.LATCHED                     # the third latches, as before
