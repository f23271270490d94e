"""Benchmarks of the intention scenario: one estimator step (Kalman filter beside the RBF network), and the
simulated 1 kHz loop's real-time factor.

Run: ``python benchmarks/bench_intent.py`` (one core: numba is single-threaded here; BLAS pinned to 1 thread).
Targets: one Kalman step <= 5 us, one RBF prediction <= 10 us, the recommended estimator's step (filter, guard
and passivity layer) <= 5 us beside the RBF network's step; closed loop >= 1,000x real time. Each figure
is printed with a peer measured in the same run: the RBF network's step beside the filter's, sklearn-style
batch ``predict`` of one sample and a naive numpy evaluation for the prediction; the same loop run by the
Python interpreter (``py_func``) for the closed loop.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import time  # noqa: E402
import timeit  # noqa: E402

import numpy as np  # noqa: E402

import numba  # noqa: E402

from phri.intent.config import IntentConfig  # noqa: E402
from phri.intent.control.guard import guard_args  # noqa: E402
from phri.intent.control.commissioning import commission  # noqa: E402
from phri.intent.control.kalman import IntentionKalmanFilter, kalman_args, kalman_step  # noqa: E402
from phri.intent.control.multiple_model import bank_estimate, bank_state, kalman_bank  # noqa: E402
from phri.intent.control.passivity import passivity_args, passivity_state, passivity_step  # noqa: E402
from phri.intent.control.rbf_network import rbf_predict_one  # noqa: E402
from phri.intent.control.recommended import (first_recommended_config, recommended_config,  # noqa: E402
                                             sixth_recommended_config, variant_config)
from phri.intent.control import release_detector as rd  # noqa: E402
from phri.intent.control.release_detector import with_handle_mass  # noqa: E402
from phri.intent.experiments.closed_loop import (KALMAN, Network, draw_episode, initial_state, loop_args,  # noqa: E402
                                                 network_args, run_episode, scenario_args, simulate_kernel)
from phri.intent.experiments.experiment import collect_round, train_network  # noqa: E402
from phri.intent.experiments.motions import IntendedMotion, random_smooth  # noqa: E402


def per_call_us(fn, number: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def main() -> None:
    cfg = IntentConfig()
    rec, _ = collect_round(cfg, seed=0)
    net, _ = train_network(cfg, [rec], seed=0)
    x = np.array([5.0, 0.1, 0.05])
    args = net.kernel_args()
    out = np.empty(1)
    rbf_predict_one(x, *args, out)                      # compile

    def naive():
        z = (x - net.mean_) / net.scale_
        zc = np.clip(z, net.input_low_, net.input_high_) if net.clip_inputs else z
        return (np.exp(-((zc - net.centers_) ** 2).sum(axis=1) / (2 * net.sigma_**2)) @ net.coef_ + net.intercept_
                + z @ net.tail_)

    assert np.allclose(naive(), net.predict(x[None]))
    t_kernel = per_call_us(lambda: rbf_predict_one(x, *args, out), 20000)
    t_one = per_call_us(lambda: net.predict_one(x), 20000)
    t_batch = per_call_us(lambda: net.predict(x[None]), 2000)
    t_naive = per_call_us(naive, 20000)
    print(f"RBF network, K = {net.n_centers_} centres, 3 inputs")
    print(f"  compiled kernel (as in the 1 kHz loop) : {t_kernel:8.2f} us/prediction")
    print(f"  predict_one (Python method + kernel)   : {t_one:8.2f} us/prediction   (target <= 10 us)")
    print(f"  sklearn-style predict(X[:1])           : {t_batch:8.2f} us   ratio {t_batch / t_one:6.1f}x slower than predict_one")
    print(f"  naive numpy evaluation                 : {t_naive:8.2f} us   ratio {t_naive / t_one:6.1f}x slower than predict_one")
    kf = IntentionKalmanFilter()
    kf.update(1.0, 0.0, 0.0)
    s_, P_ = np.zeros(3), np.diag([1e-4, 1e-2, 1.0])
    ka = tuple(kalman_args(cfg.kalman))[:7]
    kalman_step(s_, P_, 1.0, 0.0, 0.0, 0.0, 1e-3, *ka)            # compile
    t_kstep = per_call_us(lambda: kalman_step(s_, P_, 1.0, 0.0, 0.0, 0.0, 1e-3, *ka), 20000)
    t_kupd = per_call_us(lambda: kf.update(1.0, 0.0, 0.1), 20000)
    print("Kalman filter on the limb model (3 states, 1 measurement)")
    print(f"  compiled kernel (as in the 1 kHz loop) : {t_kstep:8.2f} us/step   ratio {t_kernel / t_kstep:5.1f}x faster than the RBF kernel")
    print(f"  update(f, x, x') (Python method)       : {t_kupd:8.2f} us/step   (target <= 5 us)   "
          f"ratio {t_one / t_kupd:5.1f}x faster than RBF predict_one")

    sim_s = 60.0
    motion = random_smooth(sim_s, np.random.default_rng(1), rms_speed_m_per_s=0.2, peak_speed_m_per_s=0.4)
    for name, nw, mode in (("adaptive impedance", None, None), ("RBF network", net, None), ("Kalman filter", None, KALMAN)):
        run_episode(cfg, motion, np.random.default_rng(0), nw, mode=mode)        # warm (compiled, cached)
        t0 = time.perf_counter()
        run_episode(cfg, motion, np.random.default_rng(0), nw, mode=mode)
        wall = time.perf_counter() - t0
        print(f"closed loop, {name:18s}: {sim_s:.0f} s simulated in {wall * 1e3:7.1f} ms -> "
              f"{sim_s / wall:8.0f}x real time (target >= 1,000x; includes drawing the person's impedance)")
    # the recommended estimator's step: the guarded filter (a bank of one) and the passivity layer, one compiled
    # call per tick as the 1 kHz loop makes it, beside the RBF network's compiled step measured above
    rcfg = recommended_config(cfg)
    bank, ga, pa = kalman_bank(rcfg.kalman), guard_args(rcfg.guard), passivity_args(rcfg.passivity)
    S, PP, g, mm = bank_state(bank, 0.0)
    tank = passivity_state(pa)
    nis_alpha = float(1.0 - np.exp(-1e-3 / rcfg.kalman.model_nis_time_s))
    lp = np.zeros(1)
    h_alpha = float(1.0 - np.exp(-2 * np.pi * rcfg.kalman.handle_cutoff_hz * 1e-3))
    step = lambda: recommended_step(S, PP, g, mm, tank, lp, 0.3, 0.0, 0.01, 0.0, 1e-3, bank, ga, pa, nis_alpha, 0.5,  # noqa: E731
                                    0.4, h_alpha)
    step()
    t_rec = per_call_us(step, 20000)
    print("recommended estimator step (handle inertia added back, guarded filter, passivity layer), one compiled call")
    print(f"  handle + filter + guard + passivity    : {t_rec:8.2f} us/step   (target <= 5 us)   "
          f"ratio {t_rec / t_kernel:5.2f}x the RBF network's compiled step")
    # the same with the layer acting every tick: its tank held empty, the hand pulling against the robot's motion
    # (the blend to the passive admittance and the passivity controller's clip and dissipation run)
    def acting(layer):
        def call():
            tank[0] = 0.0
            return recommended_step(S, PP, g, mm, tank, lp, -0.3, 0.0, 0.01, 0.0, 1e-3, bank, ga, layer, nis_alpha, 0.5,
                                    0.4, h_alpha)
        call()
        return per_call_us(call, 20000)
    t_act = acting(pa)
    print(f"  the same, the passivity layer acting   : {t_act:8.2f} us/step   (target <= 5 us)   "
          f"ratio {t_act / t_kernel:5.2f}x the RBF network's compiled step")
    # the peer: the sixth pass's layer (no passivity controller), acting as well, in the same run
    t_six = acting(passivity_args(sixth_recommended_config(cfg).passivity))
    print(f"  the same, the sixth pass's layer (no controller): {t_six:8.2f} us/step   "
          f"ratio seventh / sixth {t_act / t_six:5.2f}")
    # the release probe on (variant release-probe), the robot moving at 0.2 m/s under a quiet force that answers
    # each probe after 5 ticks, as a held hand does: the filter's ticks, the quiet test, the probe's braking and its
    # answer in turn (a fresh state, so the run above is unchanged; the answer's test in Python is counted too)
    pcfg = variant_config(first_recommended_config(cfg), "release-probe")
    gp = with_handle_mass(guard_args(pcfg.guard), 0.4, h_alpha)
    Sp, PPp, g_p, mmp = bank_state(bank, 0.0)
    tank_p = passivity_state(pa)

    def probe_step():
        f = 0.9 if g_p[rd.M_PHASE] == rd.PROBING and g_p[rd.M_TICKS] >= 5 else 0.3
        return recommended_step(Sp, PPp, g_p, mmp, tank_p, lp, f, 0.0, 0.2, 0.0, 1e-3, bank, gp, pa, nis_alpha, 0.5,
                                0.4, h_alpha)
    probe_step()
    t_probe = per_call_us(probe_step, 20000)
    print(f"  the same with the release probe on     : {t_probe:8.2f} us/step   (target <= 5 us)   "
          f"ratio {t_probe / t_kernel:5.2f}x the RBF network's compiled step, {t_probe / t_rec:5.2f}x the step without it")

    # the interpreter peer: the same kernel body run by Python, on 2 s
    n = 2000
    short = IntendedMotion(motion.x_m[:n].copy(), motion.v_m_per_s[:n].copy(), motion.a_m_per_s2[:n].copy(), 1000.0, "short")
    call = kernel_call(cfg, short, 1, net)
    t0 = time.perf_counter()
    call(simulate_kernel)
    t_c = time.perf_counter() - t0
    t0 = time.perf_counter()
    call(simulate_kernel.py_func)
    t_py = time.perf_counter() - t0
    print(f"kernel only, RBF network, 2 s: compiled {n / 1000 / t_c:8.0f}x real time; Python interpreter "
          f"{n / 1000 / t_py:6.1f}x; ratio {t_py / t_c:6.0f}x")
    # each outer loop inside the kernel, 60 s, person drawn beforehand
    n = motion.n_steps
    walls = {}
    for name, c, mode, nw in (("adaptive impedance", cfg, 0, None), ("Kalman filter", cfg, KALMAN, None),
                              ("recommended", rcfg, KALMAN, None), ("RBF network", cfg, 1, net)):
        call = kernel_call(c, motion, mode, nw)
        call(simulate_kernel)
        walls[name] = min(timeit.repeat(lambda: call(simulate_kernel), number=1, repeat=3))
        print(f"kernel only, {name:18s}, 60 s: {sim_s / walls[name]:8.0f}x real time, {walls[name] / n * 1e6:6.3f} us per tick")
    base = walls["adaptive impedance"]
    extra = {k: (w - base) / n * 1e6 for k, w in walls.items()}
    print(f"in-loop cost beyond adaptive impedance: Kalman filter + guard {extra['Kalman filter']:6.3f} us/tick, "
          f"recommended (+ passivity) {extra['recommended']:6.3f} us/tick, RBF network {extra['RBF network']:6.3f} us/tick; "
          f"ratio recommended / RBF {extra['recommended'] / extra['RBF network']:5.2f}")


def kernel_call(cfg: IntentConfig, motion, mode: int, network):
    """A callable running the whole episode in the given kernel (compiled, or its ``py_func``), the person drawn once."""
    dt = 1e-3
    kind, rigid, real, sensor, _ = draw_episode(cfg, motion, np.random.default_rng(0), cfg.population)
    plant, loop, ctl = loop_args(cfg, dt)
    loop = loop._replace(handle_mass=commission(cfg.kalman, sensor, dt).handle_mass_kg)    # as run_episode
    scen = scenario_args(cfg.scenario, motion.n_steps, dt)
    net = Network(*network_args(network))
    f_ext = np.zeros(motion.n_steps)

    def call(kernel):
        state = initial_state(motion.n_steps, float(motion.x_m[0]), scen, ctl, cfg, real)
        kernel(0, motion.n_steps, mode, kind, dt, rigid, real, sensor, plant, loop, ctl, net, scen, state, f_ext)
    return call


@numba.njit(cache=True)
def recommended_step(S, PP, g, mm, tank, lp, f, x, v, a, dt, bank, ga, pa, nis_alpha, ratio, handle_mass, handle_alpha):
    lp[0] += handle_alpha * (a - lp[0])               # as the 1 kHz loop: the hand's force, the handle added back
    f_hand = f + handle_mass * lp[0]
    x_d, v_d, a_d = bank_estimate(S, PP, g, mm, f_hand, x, v, a, 1.0, dt, bank, ga, nis_alpha, ratio)
    return passivity_step(tank, f_hand, v, x, x_d, v_d, a_d, dt, pa)


if __name__ == "__main__":
    main()
