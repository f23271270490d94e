"""Safety scenarios (phri.intent.experiments.safety): release, untared offset, far person, sensor delay, actuator limits,
the fragile item and a loop the filter cannot hold. Small sizes; the full runs are in docs/intent.md."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from phri.intent.experiments import safety
from phri.intent.experiments.closed_loop import ADMITTANCE, KALMAN, run_episode
from phri.intent.config import IntentConfig
from phri.intent.experiments.evaluation import episode_row, family_motions
from phri.intent.control.guard import HOLD, LATCHED, SAFE

CFG = dc.replace(IntentConfig(), collection=dc.replace(IntentConfig().collection, test_s=4.0))
SEEDS = (0, 1)


def _row(rows, prefix):
    return next(r for r in rows if r["method"].startswith(prefix))


@pytest.mark.parametrize("offset_n", [0.0, 0.5])
def test_grip_switch_release_stops_within_10_mm(offset_n):
    rows = safety.release(CFG, SEEDS, offset_n=offset_n, after_s=3.0)
    grip = _row(rows, "Kalman filter + grip switch")
    assert grip["travel_mm_worst"] <= 10.0 and grip["end_stop_hits"] == 0
    assert grip["speed_at_release_m_per_s_mean"] > 0.15          # released while moving, not at rest


def test_release_holds_the_robot_and_tares_the_offset():
    motion, k = safety.release_motion(0, 6.0)
    cfg = dc.replace(CFG, scenario=dc.replace(CFG.scenario, release_s=k / 1000, grip_switch=True, force_offset_n=0.5))
    ep = run_episode(cfg, motion, np.random.default_rng(1), mode=KALMAN)
    assert np.all(ep.guard_mode[k + 2:] == HOLD)
    assert abs(ep.v_m_per_s[-1]) < 1e-3
    assert np.ptp(ep.x_m[-2000:]) < 1e-3                             # holds still over the last 2 s


def test_far_person_and_sensor_delay_stay_stable_and_low_force():
    for rows in (safety.far_person(CFG, SEEDS), safety.sensor_delay(CFG, SEEDS)):
        kal = _row(rows, "Kalman filter")
        assert kal["n_diverged"] == 0
        assert kal["change_vs_baseline"] <= -0.9


def test_actuator_limits_do_not_destabilise_the_filter():
    for family in ("random smooth", "fast operation"):
        kal = _row(safety.actuator_limits(CFG, SEEDS, family=family), "Kalman filter")
        assert kal["n_diverged"] == 0 and kal["change_vs_baseline"] < 0


def test_divergence_is_detected_and_the_loop_falls_back():
    rows = safety.divergence(CFG, (0,))
    guarded, bare = rows[0], rows[-1]
    assert bare["n_diverged"] == 1                                   # without the fallback it runs away
    assert guarded["n_diverged"] == 0 and guarded["peak_force_n"] < 200.0
    cfg = dc.replace(CFG, scenario=dc.replace(CFG.scenario, actuator_time_constant_s=0.01, force_delay_s=0.005))
    m = family_motions("random smooth", CFG, np.random.default_rng(0), 1)[0]
    assert np.any(run_episode(cfg, m, np.random.default_rng(0), mode=KALMAN).guard_mode == SAFE)


def test_fragile_item_does_not_break():
    motions = family_motions("fast operation", CFG, np.random.default_rng([9, 9]), 4)
    peaks = [episode_row(run_episode(CFG, m, np.random.default_rng([9, i]), mode=KALMAN))["peak_force_n"]
             for i, m in enumerate(motions)]
    assert max(peaks) < CFG.collection.break_force_n


def test_the_grip_switch_brakes_the_robot_also_from_the_safe_mode():
    import dataclasses as dc
    import numpy as np
    from phri.intent.config import IntentConfig
    from phri.intent.control.guard import HOLD, SAFE
    from phri.intent.experiments.closed_loop import KALMAN, run_episode
    from phri.intent.experiments.motions import random_smooth
    # a loop the filter cannot hold (10 ms actuator lag, 5 ms delay) is in its safe mode when the hand lets go
    cfg = IntentConfig()
    cfg = dc.replace(cfg, scenario=dc.replace(cfg.scenario, actuator_time_constant_s=0.01, force_delay_s=0.005,
                                                grip_switch=True, release_s=4.0))
    m = random_smooth(6.0, np.random.default_rng(0), rms_speed_m_per_s=0.2, peak_speed_m_per_s=0.4)
    ep = run_episode(cfg, m, np.random.default_rng(1), mode=KALMAN)
    k = 4000
    assert ep.guard_mode[k - 1] >= SAFE                     # the safe mode or the latched fallback
    assert np.all(ep.guard_mode[k + 1:] == HOLD)
    assert abs(ep.v_m_per_s[-1]) < 1e-3                     # at rest where it stopped


def test_a_divergence_restarts_the_filter_with_half_the_mass_and_it_holds():
    """A screening-seed person with a stiff grip (5.6-8.3 kN/m) on a 0.21 kg handle: the 1 kg filter's mass term
    feeds the contact resonance back and the guard trips; the first recommended method latches its safe mode on
    the immediate second trip, the recommended one restarts with 0.5 kg once the force is calm, and stays engaged."""
    from phri.intent.control.recommended import first_recommended_config, recommended_config
    from phri.intent.experiments.evaluation import FAMILIES
    from phri.intent.experiments.tuning import SCREEN_SEED_BASE

    base = dc.replace(CFG, population="realistic", collection=dc.replace(CFG.collection, test_s=6.0))
    fam, seed = "back-and-forth", SCREEN_SEED_BASE + 6
    m = family_motions(fam, base, np.random.default_rng([seed, 11, FAMILIES.index(fam)]), 1)[0]
    run = lambda cfg: run_episode(cfg, m, np.random.default_rng([seed, FAMILIES.index(fam), 7000]), mode=KALMAN)  # noqa: E731
    first, rec = run(first_recommended_config(base)), run(recommended_config(base))
    assert np.any(first.guard_mode == SAFE) and np.all(first.guard_mode[-2000:] == LATCHED)   # latched
    assert np.any(rec.guard_mode == SAFE) and np.all(rec.guard_mode[-2000:] == 0)          # recovered, engaged
    assert np.mean(np.abs(rec.f_n[-2000:])) < 0.2 * np.mean(np.abs(first.f_n[-2000:]))
    assert np.mean(rec.guard_mode == SAFE) < 0.6 * np.mean(first.guard_mode == SAFE)       # 42 % against 82 % of 6 s


def test_a_heavy_rigid_person_steps_the_filter_mass_up_not_down():
    """5-8 kg rigidly on the handle: the 1 kg filter's loop alternates from tick to tick; the guard reads that
    as a mass term too small, doubles it and holds the person, where halving it (the second pass) cannot."""
    from phri.intent.control.recommended import recommended_config, second_recommended_config
    from phri.intent.experiments.safety import FAR_PERSON

    base = IntentConfig()
    far = dc.replace(base, human=dc.replace(base.human, **FAR_PERSON), population="nominal",
                     collection=dc.replace(base.collection, test_s=8.0))
    out = {}
    for name, cfg in (("second pass", second_recommended_config(far)), ("recommended", recommended_config(far))):
        eps = [run_episode(cfg, m, np.random.default_rng([seed, 44]), mode=KALMAN)
               for seed in range(2) for m in family_motions("random smooth", far, np.random.default_rng([seed, 43]), 1)]
        out[name] = (np.mean([np.mean(np.abs(e.f_n)) for e in eps]), np.mean([np.mean(e.guard_mode >= SAFE) for e in eps]))
    assert out["second pass"][1] > 0.8                       # halving the mass: the safe mode latches
    assert out["recommended"][1] < 0.1 and out["recommended"][0] < 0.2 * out["second pass"][0]


def test_a_sustained_contact_oscillation_below_the_force_trigger_is_a_divergence():
    """``GuardConfig.oscillation_rms_n`` (measured, not the default): a 60 Hz, 7 N force oscillation's 20 Hz low-pass
    stays below the 8 N trigger, its tick-to-tick change (1.9 N RMS) passes a 1.5 N oscillation trigger; white noise
    of 0.3 N (0.42 N RMS change) does not."""
    from phri.intent.control.guard import guard_args, guarded_estimate
    from phri.intent.control.kalman import kalman_args
    from phri.intent.control.multiple_model import bank_state, kalman_bank
    from phri.intent.control.recommended import recommended_config

    cfg = recommended_config(IntentConfig())
    kf = kalman_bank(cfg.kalman)[0]
    assert kf.shape == kalman_args(cfg.kalman).shape

    def modes(force, oscillation_rms_n):
        ga = guard_args(dc.replace(cfg.guard, oscillation_rms_n=oscillation_rms_n))
        _, _, g, _ = bank_state(kalman_bank(cfg.kalman), 0.0)
        s, P = np.zeros(3), np.diag([1e-4, 1e-2, 1.0])
        out = []
        for f in force:          # the robot held still: only the guard's reading of the force matters here
            guarded_estimate(s, P, g, f, 0.0, 0.0, 0.0, 1.0, 1e-3, kf, ga)
            out.append(g[0])
        return np.array(out)

    t = np.arange(1000) * 1e-3
    oscillating = 7.0 * np.sin(2 * np.pi * 60.0 * t)
    assert np.any(modes(oscillating, 1.5) == SAFE)
    assert not np.any(modes(oscillating, 0.0) == SAFE)                    # the force and NIS triggers miss it
    assert not np.any(modes(np.random.default_rng(0).normal(0.0, 0.3, 1000), 1.5) == SAFE)


def test_the_arm_gives_each_axis_the_handle_back_only_where_there_is_a_handle():
    """``KalmanConfig.arm_handle`` (measured, not the default): the arm's commissioning finds the handle of the
    realistic people and none on the nominal ones, so only the former's episode changes."""
    from phri.intent.control.recommended import recommended_config
    from phri.intent.experiments.arm_experiment import run_arm_episode
    from phri.intent.experiments.motions import random_smooth_2d

    base = dc.replace(CFG, collection=dc.replace(CFG.collection, test_s=3.0))
    m = random_smooth_2d(3.0, np.random.default_rng(1), centre_m=base.arm.centre_m, rms_speed_m_per_s=0.12,
                         amplitude_m=base.arm.amplitude_m, peak_speed_m_per_s=0.28)
    for population, differs in (("nominal", False), ("realistic", True)):
        off = recommended_config(dc.replace(base, population=population))
        on = dc.replace(off, kalman=dc.replace(off.kalman, arm_handle=True))
        a, b = (run_arm_episode(c, m, np.random.default_rng(2), kalman=True) for c in (on, off))
        assert (not np.allclose(a.f_n, b.f_n)) == differs


def test_a_dither_probe_separates_held_from_released_only_with_a_felt_amplitude():
    """The release probe's bound (issue 19, (c)): the held handle's response grows with the dither, the released
    sensor's noise does not, so the fraction told apart within one 25 ms window rises with the amplitude."""
    from phri.intent.experiments.release_probe import lock_in_n, probe

    t = np.arange(200) * 1e-3
    assert lock_in_n(0.3 * np.sin(2 * np.pi * 40.0 * t) + 1.0, 40.0, 1e-3) == pytest.approx(0.3, rel=1e-6)
    rows = probe(n_people=12, windows_ms=(25.0,), amplitudes_um=(10.0, 50.0))["rows"]
    small, large = rows
    assert large["held_response_n_median"] == pytest.approx(5.0 * small["held_response_n_median"], rel=0.3)
    assert large["released_noise_n_p99"] == small["released_noise_n_p99"]
    assert large["detected_fraction"] > small["detected_fraction"]


def test_the_light_fallback_gives_way_to_the_heavy_one_where_it_cannot_hold():
    """The recommended method's fallbacks render the light admittance (0.5 kg, 2 N*s/m), which diverges against a
    heavy limb rigidly on the handle (5-8 kg): the guard must render the heavy one there, and the episode holds;
    with the light fallback alone (variant ``fallback-tuned``, measured) it diverges."""
    from phri.errors import PhriInputError
    from phri.intent.control.recommended import TUNED_FALLBACK, first_recommended_config, recommended_config, variant_config
    from phri.intent.experiments.safety import FAR_PERSON

    base = IntentConfig()
    far = dc.replace(base, human=dc.replace(base.human, **FAR_PERSON), population="nominal",
                     collection=dc.replace(base.collection, test_s=4.0))
    m = family_motions("random smooth", far, np.random.default_rng([10102, 43]), 1)[0]
    light = dc.replace(far, admittance=dc.replace(far.admittance, mass_kg=TUNED_FALLBACK[0], damping_ns_per_m=TUNED_FALLBACK[1],
                                                  update_rate=0.0, update_damping_ns_per_m=TUNED_FALLBACK[1]))
    with pytest.raises(PhriInputError, match="diverged"):           # the light admittance cannot hold this person
        run_episode(light, m, np.random.default_rng([10102, 44, 0]), mode=ADMITTANCE)
    with pytest.raises(PhriInputError, match="diverged"):
        run_episode(variant_config(first_recommended_config(far), "fallback-tuned"), m, np.random.default_rng([10102, 44, 0]),
                    mode=KALMAN)
    ep = run_episode(recommended_config(far), m, np.random.default_rng([10102, 44, 0]), mode=KALMAN)
    assert np.all(np.isfinite(ep.f_n)) and np.any(ep.guard_mode >= SAFE)


def test_the_latched_fallback_peaks_no_higher_than_the_heavy_one_on_a_loop_the_filter_cannot_hold():
    """The loop beyond the filter (10 ms actuator lag + 5 ms force delay) on the nominal people: the filter diverges
    until the guard latches. The fifth pass's latched fallback renders the light admittance at once, and the light
    loop, which this delay cannot hold either, rings up to hundreds of newtons before its oscillation check hands
    over. The recommended method renders the heavy admittance first and relaxes to the light one only once the heavy
    loop is calm, ramping, its oscillation check watching: after the latch its peak stays at the heavy fallback's
    own (the fourth pass's; a quarter allowed for an oscillation caught at the ramp's margin), and its mean force is
    no higher."""
    from phri.intent.control.recommended import fifth_recommended_config, fourth_recommended_config, recommended_config

    base = dc.replace(CFG, population="nominal",
                      scenario=dc.replace(CFG.scenario, actuator_time_constant_s=0.01, force_delay_s=0.005))
    for seed in SEEDS:
        m = family_motions("random smooth", base, np.random.default_rng([seed, 43]), 1)[0]
        out = {}
        for name, fn in (("heavy", fourth_recommended_config), ("light at once", fifth_recommended_config),
                         ("recommended", recommended_config)):
            ep = run_episode(fn(base), m, np.random.default_rng([seed, 44, 0]), mode=KALMAN)
            latched = np.flatnonzero(ep.guard_mode == LATCHED)
            assert latched.size > 0 and np.all(np.isfinite(ep.f_n))          # the guard gave up on the filter
            out[name] = (float(np.max(np.abs(ep.f_n[latched[0]:]))), float(np.mean(np.abs(ep.f_n))))
        assert out["light at once"][0] > 5.0 * out["heavy"][0]                 # the mechanism: the light loop rings
        assert out["recommended"][0] <= 1.25 * out["heavy"][0]
        assert out["recommended"][1] <= out["heavy"][1]
