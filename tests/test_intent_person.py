"""The person protocol, the realistic population and the passivity layer of phri.intent."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.intent.config import IntentConfig
from phri.intent.control.passivity import passivity_args, passivity_state, passivity_step
from phri.intent.control.recommended import recommended_config
from phri.intent.experiments.closed_loop import ADMITTANCE, KALMAN, REALISTIC, draw_episode, run_episode
from phri.intent.experiments.motions import random_smooth, reaching
from phri.intent.plant.person import Person, RealisticDraw, RealisticPerson, free_space_stable, realistic_people


class SpringHand:
    """A person written here, independently of phri.human: a hand on a spring and damper towards a point moving
    sinusoidally, with a first-order muscle activation lag (none of it is Eq. 5)."""

    def __init__(self, *, stiffness=600.0, damping=25.0, lag_s=0.04):
        self.k, self.c, self.lag, self.f = stiffness, damping, lag_s, 0.0

    def target(self, t):
        return 0.1 * np.sin(2 * np.pi * 0.3 * t), 0.1 * 2 * np.pi * 0.3 * np.cos(2 * np.pi * 0.3 * t)

    def force_n(self, time_s, x_m, v_m_per_s, a_m_per_s2):
        xt, vt = self.target(time_s)
        want = self.k * (xt - x_m) + self.c * (vt - v_m_per_s)
        self.f += 1e-3 / self.lag * (want - self.f)
        return self.f


def _motion_of(person, n):
    from phri.intent.experiments.motions import IntendedMotion
    t = np.arange(n) * 1e-3
    x, v = person.target(t)
    return IntendedMotion(x, v, np.gradient(v, 1e-3), 1000.0, "spring hand")


def test_a_person_defined_here_drives_every_outer_loop():
    person = SpringHand()
    assert isinstance(person, Person)
    motion = _motion_of(person, 4000)
    cfg = IntentConfig()
    light = dc.replace(cfg, admittance=dc.replace(cfg.admittance, mass_kg=0.5, damping_ns_per_m=2.0, update_rate=0.0))
    eps = {name: run_episode(c, motion, np.random.default_rng(0), mode=mode, person=SpringHand())
           for name, mode, c in (("adaptive impedance", ADMITTANCE, cfg), ("light admittance", ADMITTANCE, light),
                                 ("recommended filter", KALMAN, recommended_config(cfg)))}
    for ep in eps.values():
        assert np.all(np.isfinite(ep.x_m)) and np.all(np.abs(ep.x_m) < 0.4)
    force = {k: float(np.mean(np.abs(ep.f_n[1000:]))) for k, ep in eps.items()}
    assert force["light admittance"] < 0.1 * force["adaptive impedance"]    # a light admittance follows this hand
    # this massless hand with a 40 ms activation lag is outside what the filter's limb model can hold: the
    # guard's fallback carries it (docs/intent.md reports it); the test pins that the guard catches it, latches,
    # and that what it latches into is the light admittance: once latched the robot follows the hand as well
    rec = eps["recommended filter"]
    assert np.mean(rec.guard_mode >= 2) > 0.5 and np.all(rec.guard_mode[-2000:] == 3)
    late = {k: float(np.mean(np.abs(ep.f_n[-2000:]))) for k, ep in eps.items()}
    assert late["recommended filter"] < 2.0 * late["light admittance"] < 0.2 * late["adaptive impedance"]


def test_a_person_defined_here_runs_on_the_realistic_sensor_of_choice():
    from phri.intent.plant.sensor import SensorDraw, draw_sensor

    motion = _motion_of(SpringHand(), 3000)
    cfg = IntentConfig()
    draw = dc.replace(cfg.realistic_sensor, handle_mass_kg=(0.4, 0.4))
    sensor = draw_sensor(draw, motion.n_steps, 1e-3, np.random.default_rng(7))
    light = dc.replace(cfg, admittance=dc.replace(cfg.admittance, mass_kg=0.5, damping_ns_per_m=2.0, update_rate=0.0))
    ideal = run_episode(light, motion, np.random.default_rng(0), mode=ADMITTANCE, person=SpringHand())
    real = run_episode(light, motion, np.random.default_rng(0), mode=ADMITTANCE, person=SpringHand(), sensor=sensor)
    # the handle beyond the sensor: what it reads lags the hand's force by the handle's inertia
    a = np.gradient(real.v_m_per_s, 1e-3)
    residual = real.f_n - real.f_measured_n
    assert np.corrcoef(residual[100:], a[100:])[0, 1] > 0.5 and not np.allclose(ideal.f_measured_n, real.f_measured_n)
    with pytest.raises(PhriInputError, match="sensor"):          # too short for the motion
        run_episode(light, motion, np.random.default_rng(0), mode=ADMITTANCE, person=SpringHand(),
                    sensor=draw_sensor(SensorDraw(), 100, 1e-3, np.random.default_rng(7)))
    with pytest.raises(PhriInputError, match="sensor"):          # a drawn person draws its own
        run_episode(light, motion, np.random.default_rng(0), mode=ADMITTANCE, sensor=sensor)


def test_a_bad_person_is_one_error_naming_person():
    with pytest.raises(PhriInputError, match="person"):
        run_episode(IntentConfig(), random_smooth(1.0, np.random.default_rng(0)), np.random.default_rng(0), person=object())


def test_the_compiled_realistic_person_and_its_python_twin_give_the_same_episode():
    cfg = dc.replace(IntentConfig(), population="realistic")
    motion = random_smooth(2.0, np.random.default_rng(1), rms_speed_m_per_s=0.2, peak_speed_m_per_s=0.4)
    kind, _, real, sensor, _ = draw_episode(cfg, motion, np.random.default_rng(2), "realistic")
    assert kind == REALISTIC
    compiled = run_episode(cfg, motion, np.random.default_rng(2), mode=KALMAN)
    # the same person through the protocol, tick by tick in Python; the ideal sensor differs, so compare the
    # person's own response with the sensor noise removed on both sides
    quiet = dc.replace(cfg, realistic_sensor=dc.replace(cfg.realistic_sensor, white_noise_n=(0.0, 0.0),
                                                        coloured_noise_n=(0.0, 0.0), bias_drift_n=(0.0, 0.0),
                                                        quantum_m=(0.0, 0.0), handle_mass_kg=(0.0, 0.0)))
    quiet = dc.replace(quiet, sensor=dc.replace(quiet.sensor, force_noise_n=0.0))
    a = run_episode(quiet, motion, np.random.default_rng(2), mode=KALMAN)
    b = run_episode(quiet, motion, np.random.default_rng(2), mode=KALMAN, person=RealisticPerson(real))
    np.testing.assert_allclose(a.f_n, b.f_n, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.x_m, b.x_m, rtol=0, atol=1e-12)
    assert np.all(np.isfinite(compiled.f_n))


def test_the_realistic_person_is_not_eq5_a_soft_contact_filters_the_limb():
    # at rest, the handle shaken at 40 Hz: a rigid Eq. 5 limb would push back with its full mass times the
    # acceleration (M_H a, tens of N); through the soft contact the hand's mass barely follows
    n = 2000
    z = np.zeros(n)
    from phri.intent.plant.person import RealisticTrace
    tr = RealisticTrace(z, z, z, np.full(n, 500.0), np.full(n, 20.0), np.full(n, 2000.0), np.full(n, 20.0), z, 2.0, 0.05,
                        0.0, 1, 1e-3)
    p = RealisticPerson(tr)
    t = np.arange(n) * 1e-3
    x, v, a = 1e-3 * np.sin(2 * np.pi * 40 * t), 1e-3 * 2 * np.pi * 40 * np.cos(2 * np.pi * 40 * t), -(2 * np.pi * 40) ** 2 * 1e-3 * np.sin(2 * np.pi * 40 * t)
    f = np.array([p.force_n(ti, xi, vi, ai) for ti, xi, vi, ai in zip(t, x, v, a)])
    rigid_peak = 2.0 * np.max(np.abs(a))                    # M_H |a| of a rigid 2 kg limb
    assert np.max(np.abs(f[500:])) < 0.1 * rigid_peak * 1.5 + 2000.0 * 1e-3 * 1.5


def test_every_drawn_person_is_stable_alone_and_some_draws_are_rejected():
    draw = RealisticDraw()
    rng = np.random.default_rng(3)
    report = realistic_people(draw, 40, rng)
    assert report["rejected"] > 0                            # the delayed reflex does destabilise some draws
    assert report["neural_delay_ms_max"] <= 100.0 + 1e-9
    from phri.intent.plant.person import draw_realistic
    for _ in range(5):
        z = np.zeros(3000)
        tr, _ = draw_realistic(draw, z, z, z, 1e-3, rng)
        assert free_space_stable(tr)
    # a reflex of 3 x the intrinsic force behind 100 ms cannot be stable: the draw gives up with a clear error
    hopeless = dc.replace(draw, reflex_gain=(3.0, 3.0), neural_delay_s=(0.1, 0.1), max_redraws=5)
    with pytest.raises(PhriInputError, match="realistic"):
        draw_realistic(hopeless, z, z, z, 1e-3, rng)


def test_reaching_is_minimum_jerk_with_pauses_inside_the_workspace():
    m = reaching(20.0, np.random.default_rng(4), amplitude_m=0.25)
    assert np.abs(m.x_m).max() <= 0.25 + 1e-12
    assert m.v_m_per_s[0] == pytest.approx(0.0, abs=1e-9)
    still = np.mean(np.abs(m.v_m_per_s) < 1e-4)
    assert 0.05 < still < 0.8                                # pauses, but mostly reaching


def test_the_passivity_tank_never_lets_the_reference_inject_more_than_it_holds():
    pa = passivity_args(dc.replace(IntentConfig().passivity, enabled=True))
    t = passivity_state(pa)
    # the estimator keeps commanding 0.2 m/s against a hand pulling back with 5 N: power flows to the person
    v = 0.2
    for _ in range(5000):
        x_d, v_d, a_d = passivity_step(t, -5.0, v, 0.0, 0.0, 0.2, 0.0, 1e-3, pa)
        v = v_d                                              # a perfect inner loop
    assert t[0] > 0.0 and v < 0.0                          # the tank held; the robot now yields to the pull
    assert t[2] > 0                                         # and the layer reports that it acted


@pytest.mark.parametrize("lag_s", [0.0, 0.01])
def test_the_passivity_layer_runs_no_debt_on_an_active_loop(lag_s):
    """An estimator that drives the robot at 2 m/s against the hand (the hand pulls with 5 N, then pushes, each
    2 s): the observed energy ``sum f v dt`` must never fall below zero with a perfect inner loop, and below no
    more than the energy the lagging robot (first order, ``lag_s``) moves against the force in one time constant.
    The layer without its passivity controller (the first to sixth passes') runs a debt here: its passive
    admittance inherits the robot's momentum against the force."""
    f_n, v_m_per_s, dt = 5.0, 2.0, 1e-3
    bound = 1e-9 if lag_s == 0.0 else f_n * v_m_per_s * lag_s
    for controller in (True, False):
        pa = passivity_args(dc.replace(IntentConfig().passivity, enabled=True, controller=controller))
        t = passivity_state(pa)
        v, x, lowest = v_m_per_s, 0.0, np.inf
        for k in range(10000):
            f = -f_n if (k // 2000) % 2 == 0 else f_n
            v_cmd = -np.sign(f) * v_m_per_s                   # always against the hand: power flows to the person
            _, v_d, _ = passivity_step(t, f, v, x, x + dt * v_cmd, v_cmd, 0.0, dt, pa)
            v = v_d if lag_s == 0.0 else v + dt / lag_s * (v_d - v)
            x += dt * v
            lowest = min(lowest, t[0])
        assert t[2] > 0
        if controller:
            assert lowest >= -bound
        else:
            assert lowest < -bound                           # the debt the controller removes


def test_the_passivity_layer_holds_the_unguarded_filter_on_the_realistic_population():
    cfg = dc.replace(IntentConfig(), population="realistic")
    cfg = dc.replace(cfg, guard=dc.replace(cfg.guard, nis_limit=1e300, divergence_force_n=1e300),
                     scenario=dc.replace(cfg.scenario, actuator_time_constant_s=0.01, force_delay_s=0.005))
    m = random_smooth(6.0, np.random.default_rng(5), rms_speed_m_per_s=0.2, peak_speed_m_per_s=0.4)
    rec = recommended_config(cfg)
    with pytest.raises(PhriInputError, match="diverged"):
        run_episode(dc.replace(rec, passivity=cfg.passivity), m, np.random.default_rng(6), mode=KALMAN)
    ep = run_episode(rec, m, np.random.default_rng(6), mode=KALMAN)
    assert np.all(np.isfinite(ep.f_n)) and ep.passivity_active.any()


def test_a_stiff_grip_on_a_light_handle_does_not_oscillate_in_the_light_admittance():
    """The recommended method's fallbacks render the light admittance (0.5 kg, 2 N*s/m): a stiff grip (13 kN/m) on a
    light handle (0.2 kg), where the 1 kg filter's loop oscillates, must not oscillate in it, alone or as the
    guard's fallback (the RMS of the force's tick-to-tick change stays below the guard's oscillation level)."""
    from phri.intent.control.recommended import TUNED_FALLBACK
    cfg = dc.replace(IntentConfig(), population="realistic")
    stiff = dc.replace(cfg.realistic, contact_k_low_n_per_m=(13000.0, 13000.0), contact_k_high_n_per_m=(13000.0, 13000.0),
                       contact_c_low_ns_per_m=(30.0, 30.0), contact_c_high_ns_per_m=(30.0, 30.0), limb_mass_kg=(1.2, 1.2))
    cfg = dc.replace(cfg, realistic=stiff, realistic_sensor=dc.replace(cfg.realistic_sensor, handle_mass_kg=(0.2, 0.2)))
    m_d, c_d = TUNED_FALLBACK
    light = dc.replace(cfg, admittance=dc.replace(cfg.admittance, mass_kg=m_d, damping_ns_per_m=c_d, update_rate=0.0,
                                                  update_damping_ns_per_m=c_d), passivity=dc.replace(cfg.passivity, enabled=True))
    rec = recommended_config(cfg)
    m = random_smooth(6.0, np.random.default_rng([0, 3]), rms_speed_m_per_s=0.2, peak_speed_m_per_s=0.4)
    for mode, c in ((ADMITTANCE, light), (KALMAN, rec)):
        ep = run_episode(c, m, np.random.default_rng([0, 4]), mode=mode)
        ripple = float(np.sqrt(np.mean(np.diff(ep.f_n[-3000:]) ** 2)))
        assert np.all(np.isfinite(ep.f_n)) and ripple < rec.guard.light_oscillation_rms_n
    assert np.any(ep.guard_mode >= 2)                    # the filter's loop did oscillate: the guard fell back


def test_the_passivity_controller_through_a_heavy_handle_is_capped_and_the_loop_stays_bounded(monkeypatch):
    """SpringHand on a realistic sensor with a 0.445 kg handle (screening seed 10102's draw): uncapped, the
    controller's dissipation closes a loop of gain 2.2 through the handle's inertia at the tick rate, and the safe
    mode's velocity alternates to 1e141 m/s within 0.15 s; capped at half of dt / m_h the loop stays bounded."""
    import phri.intent.experiments.closed_loop as cl
    from phri.intent.control.passivity import HANDLE_LOOP_GAIN, passivity_args, with_handle
    from phri.intent.plant.sensor import draw_sensor
    from phri.intent.experiments.tuning import SCREEN_SEED_BASE

    pa = passivity_args(IntentConfig().passivity)
    assert with_handle(pa, 0.0, 1e-3) is pa
    capped_g = with_handle(pa, 0.445, 1e-3)[6]
    assert capped_g == pytest.approx(HANDLE_LOOP_GAIN * 1e-3 / 0.445) and capped_g < pa[6]
    assert with_handle(pa, 1e-6, 1e-3)[6] == pa[6]                  # never above the configured conductance

    cfg = IntentConfig()
    motion = _motion_of(SpringHand(), 4000)
    sensor = draw_sensor(cfg.realistic_sensor, motion.n_steps, 1e-3, np.random.default_rng([SCREEN_SEED_BASE + 2, 7]))
    assert sensor.handle_mass_kg == pytest.approx(0.445, abs=0.001)
    run = lambda: run_episode(recommended_config(cfg), motion, np.random.default_rng(0), mode=KALMAN, person=SpringHand(),
                              sensor=sensor)
    capped = run()
    assert np.all(np.isfinite(capped.x_m)) and np.max(np.abs(capped.x_m)) < cfg.slide.stroke_m
    monkeypatch.setattr(cl, "with_handle", lambda pa, m, dt: pa)
    uncapped = run()
    assert not np.max(np.abs(uncapped.x_m)) < cfg.slide.stroke_m     # the former controller: out of the stroke
