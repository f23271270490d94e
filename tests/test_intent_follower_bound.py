"""The exact follower of phri.intent.experiments.follower_bound measures what it says (issue 19, eleventh pass)."""

import dataclasses as dc

import numpy as np
import pytest

from phri.intent.config import IntentConfig
from phri.intent.control.recommended import RECOMMENDED, recommended_config
from phri.intent.experiments.closed_loop import ADMITTANCE, KALMAN, draw_episode, run_episode
from phri.intent.experiments.evaluation import (TUNED, Method, _episode_rng, evaluate_methods, family_summary,
                                                plain_admittance, seed_motions)
from phri.intent.experiments.follower_bound import (FOLLOWERS, change_vs, compliant_on_intention, condition_config,
                                                    episode_followers, follower_bound, position_offset_s)
from phri.intent.plant.person import contact_on_path

SHORT = dc.replace(IntentConfig(), population="realistic")
SHORT = dc.replace(SHORT, collection=dc.replace(SHORT.collection, test_s=3.0))


def _person(config: IntentConfig, seed: int = 0, family: str = "random smooth"):
    motion = seed_motions(family, config, seed, 1)[0]
    _, _, real, sensor, _ = draw_episode(config, motion, _episode_rng(seed, family, 0), "realistic")
    return motion, real, sensor


def test_no_tremor_keeps_every_other_draw_of_the_person_and_the_sensor():
    _, real, sensor = _person(SHORT)
    _, still, sensor0 = _person(condition_config(SHORT, "no tremor"))
    assert np.max(np.abs(real.tremor)) > 0.02 and np.all(still.tremor == 0.0)
    for a, b in zip(real._replace(tremor=None), still._replace(tremor=None)):
        assert a is None or np.array_equal(a, b)
    assert np.array_equal(sensor.noise_n, sensor0.noise_n) and sensor.handle_mass_kg == sensor0.handle_mass_kg
    assert condition_config(SHORT, "as drawn") == SHORT


def test_the_exact_follower_leaves_the_hand_only_its_tremor():
    """On its intention the limb's muscle carries its own inertia and impedance: the contact carries the tremor, in
    proportion to it (the person is linear near zero error), and nothing without it."""
    _, real, _ = _person(SHORT)
    f = lambda tr: contact_on_path(tr, tr.x_hd, tr.v_hd)            # noqa: E731
    with_tremor, half = f(real), f(real._replace(tremor=0.5 * real.tremor))
    without = f(real._replace(tremor=np.zeros_like(real.tremor)))
    assert np.mean(np.abs(with_tremor)) > 0.02
    assert np.mean(np.abs(without)) < 0.05 * np.mean(np.abs(with_tremor))
    assert np.mean(np.abs(half - without)) == pytest.approx(0.5 * np.mean(np.abs(with_tremor - without)), rel=0.02)


def test_a_follower_off_the_intention_needs_more_force_the_further_off_and_the_hand_carries_the_handle_inertia():
    motion, real, sensor = _person(condition_config(SHORT, "no tremor"), family="reaching")
    off = lambda tau: np.mean(np.abs(episode_followers(real, sensor.handle_mass_kg, tau)[FOLLOWERS[2]]))  # noqa: E731
    behind = [off(-tau) for tau in (0.0, 0.5e-3, 1e-3, 2e-3)]
    assert behind[0] < 0.01 and all(a < b for a, b in zip(behind, behind[1:]))
    assert off(1e-3) == pytest.approx(behind[2], rel=0.1)          # ahead or behind: about the same force
    f = episode_followers(real, sensor.handle_mass_kg)
    assert np.allclose(f[FOLLOWERS[1]] - f[FOLLOWERS[0]], sensor.handle_mass_kg * motion.a_m_per_s2)


def test_a_compliant_robot_on_the_intention_yields_to_the_tremor_and_a_rigid_one_is_the_exact_follower():
    _, real, sensor = _person(SHORT)
    mean = lambda f: float(np.mean(np.abs(f)))                      # noqa: E731
    exact = mean(contact_on_path(real, real.x_hd, real.v_hd))
    assert mean(compliant_on_intention(real, 1e7, 0.0)) == pytest.approx(exact, rel=1e-3)
    light, lighter = (mean(compliant_on_intention(real, m + sensor.handle_mass_kg, 0.0625)) for m in (0.5, 0.1))
    assert lighter < light < 0.7 * exact                             # the lighter it renders, the less tremor it holds
    still = condition_config(SHORT, "no tremor")
    _, calm, _ = _person(still)
    assert mean(compliant_on_intention(calm, 0.5 + sensor.handle_mass_kg, 0.0625)) < 0.01 * exact


def test_position_offset_reads_a_lead_and_a_lag():
    t = np.arange(5000) * 1e-3
    x, v = 0.05 * np.sin(2 * t), 0.1 * np.cos(2 * t)
    assert position_offset_s(0.05 * np.sin(2 * (t - 3e-3)), x, v) == pytest.approx(-3e-3, rel=1e-3)
    assert position_offset_s(x + 2e-3 * v, x, v) == pytest.approx(2e-3, rel=1e-9)


def test_without_tremor_the_exact_follower_needs_less_force_than_any_fixed_admittance():
    cfg = condition_config(SHORT, "no tremor, drift 0, coloured noise white")
    motion, real, sensor = _person(cfg)
    exact = np.mean(np.abs(episode_followers(real, sensor.handle_mass_kg)[FOLLOWERS[0]]))
    for m_d, c_d in ((0.5, 0.0625), (0.5, 2.0), (2.0, 5.0)):
        ep = run_episode(plain_admittance(cfg, m_d, c_d), motion, _episode_rng(0, "random smooth", 0), mode=ADMITTANCE)
        assert exact < 0.1 * np.mean(np.abs(ep.f_n))


def test_as_drawn_the_bound_gives_the_evaluations_figures():
    peer = plain_admittance(SHORT, 0.5, 0.0625)
    res = follower_bound(SHORT, [0], 1, families=("random smooth",), arm=False, conditions=("as drawn",),
                         peer=(0.5, 0.0625))
    rows, _ = evaluate_methods(SHORT, [Method(TUNED, ADMITTANCE, peer), Method(RECOMMENDED, KALMAN, recommended_config(SHORT))],
                               [0], 1, families=("random smooth",), keep=0)
    scored = family_summary(rows["random smooth"], baseline=TUNED)
    got = res["conditions"]["as drawn"]["random smooth"]
    for name in (TUNED, RECOMMENDED):
        assert got[name]["mean_abs_force_n"] == scored[name]["mean_abs_force_n"]
        assert got[name]["change_vs_tuned_admittance"] == pytest.approx(scored[name]["change_vs_tuned_admittance"], abs=1e-12)
    assert set(FOLLOWERS) <= set(got) and got[FOLLOWERS[0]]["mean_abs_force_n"] > 0.0


def test_change_vs_is_the_mean_over_seeds_and_the_worst_seed():
    assert change_vs({0: 1.0, 1: 2.0}, {0: 2.0, 1: 4.0}) == (-0.5, -0.5)
    mean, worst = change_vs({0: 1.0, 1: 5.0}, {0: 4.0, 1: 4.0})
    assert mean == pytest.approx(-0.25) and worst == pytest.approx(0.25)
