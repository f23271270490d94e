"""One pass under the release observer: fz's mean, the observer's ``F*`` against the truth, and the decisions.

Simulates validation passes (seeds 3000-3999, never the test seed), streams them through the online classifier of
MODEL twice, with its file's release observer and with that setting removed (the network and the arbiter alone),
and draws pass ``--pass``: ``fz``'s trailing mean and the pass's true ``F*`` with the observer's estimate (its
+-2 sd band where it is confident), the true excess (the label rule's ``F/F* - 1``) with the observer's, and the
labels beside both decisions. The observer is re-run offline on the pass from ``fz`` and the fused decisions it read
(:func:`phri.models.release_observer.run_observer`), so the curves are what the online one saw. Prints each
classifier's release/stable accuracy on the pass.

    python benchmarks/release_observer_pass.py -m MODEL --seed 3000 -n 3 --pass 1 --figure PNG
"""

from __future__ import annotations

import argparse

import numpy as np


def main(argv: list[str] | None = None) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from phri.cli.grinding import load_grinding_config
    from phri.grinding.labels import _samples_per
    from phri.grinding.simulate import _taring_rng, recording_bias, simulate, simulate_episode
    from phri.models import load_state_model
    from phri.models.release_observer import release_observer_spec, run_observer
    from phri.online import OnlineClassifier
    from phri.online.evaluate import stream_recording

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-m", "--model", required=True, help="a model file with the release observer's setting")
    ap.add_argument("--config", default=None, help="scenario name or TOML (default varied)")
    ap.add_argument("--seed", type=int, default=3000, help="validation seeds: 3000-3999")
    ap.add_argument("-n", "--episodes", type=int, default=3)
    ap.add_argument("--pass", dest="k", type=int, default=0)
    ap.add_argument("--figure", required=True)
    args = ap.parse_args(argv)
    config = load_grinding_config(args.config)
    rec = simulate(config, n_episodes=args.episodes, seed=args.seed)
    model = load_state_model(args.model)
    obs = release_observer_spec(model.contact_detector_)
    if obs is None:
        raise SystemExit(f"{args.model} has no release observer setting")
    fused = stream_recording(OnlineClassifier(model), rec)
    model.contact_detector_ = {k: v for k, v in model.contact_detector_.items() if k != "release_observer"}
    plain = stream_recording(OnlineClassifier(model), rec)

    bias = recording_bias(config, _taring_rng(args.seed))
    offset = 0
    for j, child in enumerate(np.random.SeedSequence(args.seed).spawn(args.episodes)):
        ep = simulate_episode(config, np.random.default_rng(child), bias=bias)
        if j == args.k:
            break
        offset += ep.n_samples
    n, rate = ep.n_samples, rec.sample_rate_hz
    p = ep.plan.params
    w = max(_samples_per(config.label_window_revolutions, p.wheel_speed_rpm, rate), 1)
    cs = np.concatenate([[0.0], np.cumsum(ep.state[3])])
    k = np.arange(n)
    lo = np.maximum(0, k + 1 - w)
    excess = (cs[k + 1] - cs[lo]) / ((k + 1 - lo) * p.steady_force_n) - 1.0
    at = lambda tr: np.flatnonzero((tr.index >= offset) & (tr.index < offset + n))
    per_sample = lambda tr, i: np.repeat(tr.label[i], np.diff(np.r_[tr.index[i] - offset, n]))[:n]
    i_f, i_p = at(fused), at(plain)
    phases = np.r_[np.full(fused.index[i_f[0]] - offset, -1), per_sample(fused, i_f)][:n]
    fz = ep.wrench[:, 2]
    out = run_observer(obs, fz, np.r_[-1, phases[:-1]], sample_rate_hz=rate)
    t = k / rate
    scored = np.isin(ep.labels, [2, 3])
    acc = {}
    for name, tr, i in (("observer", fused, i_f), ("network", plain, i_p)):
        s = scored[tr.index[i] - offset]
        acc[name] = float(np.mean(tr.label[i][s] == ep.labels[tr.index[i][s] - offset]))
    print(f"pass {args.k}: F* {p.steady_force_n:.2f} N; release/stable accuracy: network + arbiter "
          f"{100 * acc['network']:.2f} %, with the observer {100 * acc['observer']:.2f} %")

    fig, ax = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True, gridspec_kw={"height_ratios": [2, 2, 1.3]})
    mean = np.convolve(fz, np.ones(w) / w)[:n]
    ax[0].plot(t, mean, lw=0.8, color="0.5", label="fz, one-revolution mean")
    ax[0].axhline(p.steady_force_n * np.cos(np.deg2rad(p.wheel_tilt_deg)), color="k", ls="--", lw=1,
                  label="true F* (x cos tilt)")
    f, sd = out["steady_force_n"], out["excess_sd"] * out["steady_force_n"]
    ax[0].plot(t, f, color="C3", lw=1.2, label="observer's F* (where confident)")
    ax[0].fill_between(t, f - 2 * sd, f + 2 * sd, color="C3", alpha=0.2, lw=0)
    ax[0].set_ylim(0, 2.5 * p.steady_force_n)
    ax[0].set_ylabel("N")
    ax[0].legend(fontsize=8, loc="upper right")
    ax[1].plot(t, excess, color="k", lw=1, label="true excess F_g/F* - 1 (label rule)")
    ax[1].plot(t, out["excess"], color="C3", lw=1, label="observer's excess")
    for y in (obs.enter_excess, obs.exit_excess):
        ax[1].axhline(y, color="0.6", lw=0.7, ls=":")
    ax[1].set_ylim(-0.2, 0.6)
    ax[1].legend(fontsize=8, loc="upper right")
    names = ["idle", "cut in", "release", "stable", "collab."]
    ax[2].plot(t, np.where(ep.labels >= 0, ep.labels, np.nan), color="k", lw=2, label="label")
    ax[2].plot(plain.index[i_p] / rate - offset / rate, plain.label[i_p] + 0.15, ".", ms=1, color="C0",
               label=f"network + arbiter ({100 * acc['network']:.1f} %)")
    ax[2].plot(fused.index[i_f] / rate - offset / rate, fused.label[i_f] - 0.15, ".", ms=1, color="C3",
               label=f"with the observer ({100 * acc['observer']:.1f} %)")
    ax[2].set_yticks(range(5), names)
    ax[2].set_xlabel("s")
    ax[2].legend(fontsize=8, loc="upper right", markerscale=8)
    fig.suptitle(f"Release observer, validation seed {args.seed} pass {args.k} (F* {p.steady_force_n:.1f} N)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(args.figure, dpi=110)
    plt.close(fig)
    return acc


if __name__ == "__main__":
    main()
