"""The filter's innovations per stint (phri.intent.experiments.innovation_evidence) and the guard's misfit latch
(GuardConfig.misfit_nis, variant latch-misfit; docs/intent.md, "Thirteenth pass")."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from phri.intent.config import GuardConfig, IntentConfig
from phri.intent.control import guard as gd
from phri.intent.control.recommended import first_recommended_config, recommended_config, variant_config
from phri.intent.experiments.closed_loop import KALMAN, run_episode
from phri.intent.experiments.fallback_phases import PHASES, PhaseRecorder
from phri.intent.experiments.innovation_evidence import InnovationRecorder, SCENARIOS, record
from phri.intent.experiments.safety import with_scenario
from phri.intent.experiments.evaluation import family_motions
from phri.intent.experiments.tuning import SCREEN_SEED_BASE, episode_inputs

from test_intent_person import SpringHand, _motion_of

MISFIT = variant_config(first_recommended_config(IntentConfig()), "latch-misfit")


def _realistic(cfg, family, seed, scenario=None, test_s=4.0):
    """One screening episode of ``family`` on the realistic population, as the safety scenarios draw it."""
    cfg = dc.replace(cfg, population="realistic", collection=dc.replace(cfg.collection, test_s=test_s))
    if scenario:
        cfg = with_scenario(cfg, **SCENARIOS[scenario][0])
    return cfg, family_motions(family, cfg, np.random.default_rng([seed, 43]), 1)[0], [seed, 44, 0]


def test_the_hook_reads_a_drawn_persons_episode_and_leaves_it_as_it_was():
    cfg, m, r = _realistic(recommended_config(IntentConfig()), "random smooth", SCREEN_SEED_BASE, "actuator limits")
    plain = run_episode(cfg, m, np.random.default_rng(r), mode=KALMAN)
    rec = InnovationRecorder(m.n_steps, 1e-3, cfg.kalman.limb.mass_kg, gd.guard_args(cfg.guard))
    ticked = run_episode(cfg, m, np.random.default_rng(r), mode=KALMAN, on_tick=rec)
    assert np.array_equal(plain.f_n, ticked.f_n) and np.array_equal(plain.guard_mode, ticked.guard_mode)
    assert np.array_equal(rec.mode, plain.guard_mode.astype(np.int8))
    stints = rec.stints()
    assert sum(s["diverged"] for s in stints) == int(rec.divergences[-1])       # each divergence ends one stint
    assert abs(sum(s["duration_s"] for s in stints) - 1e-3 * np.sum(plain.guard_mode == gd.ENGAGED)) < 1e-9


def test_the_model_explains_a_retry_on_the_realistic_population_and_not_on_a_hand_written_outside_phri():
    """At half the mass, the filter's innovations on SpringHand stay far above what its model predicts (mean NIS
    above 5) from the restart to the next divergence; a realistic person whose loop the drive limits break diverges
    again at half the mass too, its innovations explained (mean NIS below 5)."""
    spring = record(recommended_config(IntentConfig()), _motion_of(SpringHand(), 4000), np.random.default_rng(0), SpringHand())
    cfg, m, r = _realistic(recommended_config(IntentConfig()), "random smooth", SCREEN_SEED_BASE + 1, "actuator limits")
    limits = record(cfg, m, np.random.default_rng(r))
    for stints, above in ((spring, True), (limits, False)):
        retry = stints[1]
        assert retry["diverged"] and retry["mass_kg"] == 0.5
        assert (retry["nis_mean"] > 5.0) is above


def test_a_hand_the_model_cannot_explain_is_in_the_light_admittance_a_retry_sooner():
    """SpringHand's retry at half the mass diverges with its innovations unexplained: the misfit latch gives up on
    the filter at the second divergence (the recommended method: at the third), the hand in the light admittance
    within 1.5 s, for less force."""
    motion = _motion_of(SpringHand(), 4000)
    recs, eps = [], []
    for cfg in (MISFIT, recommended_config(IntentConfig())):
        rec = PhaseRecorder(motion.n_steps, 1e-3, gd.guard_args(cfg.guard))
        eps.append(run_episode(cfg, motion, np.random.default_rng(0), mode=KALMAN, person=SpringHand(), on_tick=rec))
        recs.append(rec)
    (now, was), (rec_now, rec_was) = eps, recs
    assert len(rec_now.divergence_s) == 2 and len(rec_was.divergence_s) == 3
    assert rec_now.latch_s == rec_was.divergence_s[1]
    assert np.all(rec_now.phase[1500:] == PHASES.index("latched light"))
    assert np.mean(np.abs(now.f_n[1000:])) < 0.5 * np.mean(np.abs(was.f_n[1000:]))


def test_a_retry_the_model_explains_keeps_its_third_try():
    """Under the drive limits a realistic person's loop diverges at 1 kg and again at 0.5 kg, each time explained by
    the model: the misfit latch leaves the third try at a quarter of the mass, which holds (the repeat latch of the
    twelfth pass gives it up)."""
    runs = {}
    for name in ("latch-misfit", "latch-repeat"):
        cfg, m, r = _realistic(variant_config(first_recommended_config(IntentConfig()), name), "random smooth",
                               SCREEN_SEED_BASE + 1, "actuator limits")
        runs[name] = run_episode(cfg, m, np.random.default_rng(r), mode=KALMAN)
    mode = runs["latch-misfit"].guard_mode
    assert np.all(mode[-1000:] == gd.ENGAGED)                                       # the third try holds
    assert np.any(runs["latch-repeat"].guard_mode == gd.LATCHED)


def test_a_heavy_rigid_limb_still_gets_the_heavy_fallback():
    """The heavy rigid person of the safety scenarios (screening seed 10102, as tuning's "far person" draws it): its
    first divergence alternates (the mass steps up), its retry at twice the mass is unexplained too (mean NIS above
    5), but a heavy limb seen keeps the third try and the latched fallback heavy for good: the episode as without
    the misfit latch."""
    base = dc.replace(MISFIT, collection=dc.replace(MISFIT.collection, test_s=20.0))
    cfg, (m,), (r,) = episode_inputs(base, "far person", SCREEN_SEED_BASE + 2, 1)
    rec = PhaseRecorder(m.n_steps, 1e-3, gd.guard_args(cfg.guard))
    ep = run_episode(cfg, m, np.random.default_rng(r), mode=KALMAN, on_tick=rec)
    off = dc.replace(cfg, guard=dc.replace(cfg.guard, misfit_nis=0.0))
    assert np.array_equal(ep.f_n, run_episode(off, m, np.random.default_rng(r), mode=KALMAN).f_n)
    stints = record(cfg, m, np.random.default_rng(r))
    assert stints[1]["mass_kg"] == 2.0 and stints[1]["diverged"] and stints[1]["nis_mean"] > 5.0
    assert len(rec.divergence_s) == 3 and rec.phase[-1] == PHASES.index("latched heavy (for good)")


def _diverge(g, ga, d1_sq, d2_sq, stint_nis):
    g[gd.M_D1_SQ], g[gd.M_D2_SQ], g[gd.M_MODE] = d1_sq, d2_sq, gd.ENGAGED
    g[gd.M_STINT_NIS], g[gd.M_STINT_TICKS] = 100.0 * stint_nis, 100.0
    gd._diverged(g, 0.0, ga, True)
    return int(g[gd.M_MODE])


def test_the_misfit_latch_needs_a_retry_unexplained_and_no_heavy_limb_and_is_off_by_default():
    assert GuardConfig().misfit_nis == 0.0 and recommended_config(IntentConfig()).guard.misfit_nis == 0.0
    assert MISFIT.guard.misfit_nis == 5.0
    cfg = dc.replace(GuardConfig(), latch_divergences=3, divergence_mass_factor=0.5, divergence_step_up=2.0)
    slow, alternating = 150.0, 10.0                          # the squared two-tick change, the one-tick one 100
    for misfit, first, nis, second in ((5.0, slow, 8.0, gd.LATCHED), (5.0, slow, 2.0, gd.SAFE),
                                       (5.0, alternating, 8.0, gd.SAFE), (0.0, slow, 8.0, gd.SAFE)):
        ga = gd.guard_args(dc.replace(cfg, misfit_nis=misfit))
        g = np.zeros(gd.N_MEMORY)
        assert _diverge(g, ga, 100.0, first, 50.0) == gd.SAFE                       # never at the first divergence
        assert _diverge(g, ga, 100.0, slow, nis) == second
        assert _diverge(g, ga, 100.0, slow, nis) == gd.LATCHED                      # the third latches, as before
