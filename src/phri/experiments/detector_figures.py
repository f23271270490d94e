"""Two figures of the contact detector (docs/models.md, "the held false contact and a growth-matched onset").

``held``: a recording streamed online through a model (the detector's own input rows and gate, as the online
classifier pushes them), then one pass's window replayed through the detector alone from the stream's start, without
and with ``gate_snapshot``: the wrench, the whitened statistic and the contact of each against the labels.
``onset``: fresh simulated passes, the detector alone (the labels' gate) of two model files; the late onset (over
5 ms after the labels' 1 N) that the second moves most, with the simulator's ``|F_h|``::

    python -m phri.experiments.detector_figures held MODEL --recording REC.h5 --pass 8 --from 5 --to 8 -o held.png
    python -m phri.experiments.detector_figures onset MODEL OTHER --seed 3000 --episodes 20 -o onset.png
"""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np

__all__ = ["captured_stream", "plot_held_contact", "plot_onset"]


def captured_stream(model, recording):
    """``(x, gate, trace)``: the rows ``(n, 6)`` the online classifier pushed into its contact detector, the gate it
    gave with each, and the decision trace of the whole stream."""
    from phri.online import OnlineClassifier
    from phri.online.evaluate import stream_recording

    clf = OnlineClassifier(model)
    det = clf.contact_detector_
    rows, gates = [], []
    push = det.push

    def recording_push(samples, fast=False):
        rows.append(np.array(samples, dtype=np.float64))
        gates.append(np.broadcast_to(np.asarray(fast, bool), (len(samples),)).copy())
        push(samples, fast)

    det.push = recording_push
    trace = stream_recording(clf, recording)
    return np.concatenate(rows), np.concatenate(gates), trace


def plot_held_contact(model, recording, episode: int, t0_s: float, t1_s: float, path) -> dict:
    """The figure ``held`` (module docstring) into ``path``; returns each variant's contact share of the window."""
    import matplotlib.pyplot as plt

    from phri.experiments.contact_edges import _save
    from phri.models.contact_detector import ContactDetector

    x, gate, _ = captured_stream(model, recording)
    cfg = ContactDetector.from_dict(model.contact_detector_["config"]).config
    rate = float(recording.sample_rate_hz)
    first = int(np.flatnonzero(np.asarray(recording.episode) == episode)[0])
    a, b = first + int(t0_s * rate), first + int(t1_s * rate)
    out = {}
    for name, on in (("before (gate_snapshot off)", False), ("with the fix", True)):
        c, d2 = ContactDetector(dataclasses.replace(cfg, gate_snapshot=on)).run(x[:b], gate[:b], return_d2=True)
        out[name] = (c[a:], d2[a:])
    t = np.arange(b - a) / rate + t0_s
    names = list(recording.label_names)
    touch = np.asarray(recording.labels)[a:b] == names.index("collaborative")
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    ax[0].plot(t, x[a:b, 0], lw=0.6, label="fz (N)")
    ax[0].plot(t, 10 * x[a:b, 1], lw=0.6, label="fx x10 (N)")
    lo, hi = float(min(x[a:b, 0].min(), 10 * x[a:b, 1].min())), float(max(x[a:b, 0].max(), 10 * x[a:b, 1].max()))
    ax[0].fill_between(t, lo, hi, where=touch, color="C2", alpha=0.15, label="labelled push")
    ax[0].fill_between(t, lo, hi, where=gate[a:b], color="C3", alpha=0.25, label="gate on (state model: idle)")
    ax[0].set_ylabel("wrench")
    ax[0].legend(loc="lower left", fontsize=7, ncol=2)
    for k, (name, (c, d2)) in enumerate(out.items()):
        ax[1].semilogy(t, np.maximum(d2, 1e-1), lw=0.6, color=f"C{k}", label=f"d2, {name}")
        ax[2].plot(t, c + 1.5 * k, color=f"C{k}", label=f"contact, {name}")
    ax[1].axhline(cfg.release_level, color="k", ls=":", lw=0.8, label="release level")
    ax[1].set_ylabel("whitened statistic")
    ax[1].legend(fontsize=7)
    ax[2].plot(t, touch - 1.5, color="C2", label="labels: collaborative")
    ax[2].set_yticks([])
    ax[2].legend(fontsize=7, loc="center right")
    ax[2].set_xlabel("time in pass (s)")
    fig.suptitle(f"pass {episode}: the detector on the online stream's own rows and gate", fontsize=10)
    _save(fig, path, overwrite=True)
    return {name: float(c.mean()) for name, (c, _) in out.items()}


def plot_onset(models: dict, recording, force_n: np.ndarray, path) -> dict:
    """The figure ``onset`` (module docstring) of two detectors ``{name: model}`` into ``path``; returns the onset's
    sample and each detector's entry (ms from the labels' 1 N)."""
    import matplotlib.pyplot as plt

    from phri.experiments.contact_edges import _save
    from phri.models.contact_detector import DETECTOR_CHANNELS, ContactDetector

    x = recording.select(list(DETECTOR_CHANNELS)).samples
    names = list(recording.label_names)
    labels = np.asarray(recording.labels)
    fast = np.isin(labels, [names.index(s) for s in ("idle", "cutting_in")])
    touch = labels == names.index("collaborative")
    runs = {k: ContactDetector.from_dict(m.contact_detector_["config"]).run(x, fast, return_d2=True)
            for k, m in models.items()}
    per_ms = recording.sample_rate_hz / 1e3
    before, after = int(60 * per_ms), int(40 * per_ms)
    best, gain = None, -1
    for a in np.flatnonzero(touch[1:] & ~touch[:-1]) + 1:
        e = [int(np.argmax(c[a - before:a + 2 * after])) - before if c[a - before:a + 2 * after].any() else None
             for c, _ in runs.values()]
        if None not in e and e[0] > 5 * per_ms and e[0] - e[1] > gain:
            best, gain = a, e[0] - e[1]
    if best is None:
        raise SystemExit("no late onset (over 5 ms after the labels' 1 N) that both detectors enter")
    s = slice(best - before, best + after)
    t = (np.arange(s.start, s.stop) - best) / per_ms
    fig, ax = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    ax[0].plot(t, np.abs(force_n[s]), color="C2", label="|F_h| (N), simulator's truth")
    ax[0].axhline(1.0, color="k", ls=":", lw=0.8)
    ax[0].axvline(0, color="k", lw=0.6)
    ax[0].set_ylabel("N")
    ax[0].legend(fontsize=8)
    ax[1].semilogy(t, np.maximum(next(iter(runs.values()))[1][s], 0.1), color="C0", lw=0.7, label="whitened statistic d2")
    ax[1].set_ylabel("d2")
    ax[1].legend(fontsize=8)
    entered = {}
    for k, (name, (c, _)) in enumerate(runs.items()):
        on = np.flatnonzero(c[s])
        entered[name] = float(t[on[0]]) if on.size else None
        ax[2].plot(t, c[s] + 1.5 * k, color=f"C{k}", label=f"{name}: entered {entered[name]:+.1f} ms")
    ax[2].plot(t, touch[s] - 1.5, color="C2", label="labels (1 N onset)")
    ax[2].set_yticks([])
    ax[2].legend(fontsize=8)
    ax[2].set_xlabel("ms from the labels' onset")
    fig.suptitle(f"the late onset the second detector moves most ({gain / per_ms:.1f} ms), the detector alone", fontsize=10)
    _save(fig, path, overwrite=True)
    return {"onset_sample": int(best), "entered_ms": entered}


def main(argv: list[str] | None = None) -> dict:
    import argparse

    from phri.cli.grinding import load_grinding_config
    from phri.grinding.simulate import simulate
    from phri.io import read_recording
    from phri.models import load_state_model

    ap = argparse.ArgumentParser(prog="python -m phri.experiments.detector_figures", description=__doc__.splitlines()[0])
    ap.add_argument("figure", choices=("held", "onset"))
    ap.add_argument("models", nargs="+")
    ap.add_argument("--recording", default=None)
    ap.add_argument("--pass", dest="episode", type=int, default=0)
    ap.add_argument("--from", dest="t0", type=float, default=0.0)
    ap.add_argument("--to", dest="t1", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=3000)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--config", default="varied")
    ap.add_argument("-o", "--out", required=True)
    args = ap.parse_args(argv)
    if args.figure == "held":
        if args.recording is None:
            raise SystemExit("held: --recording is needed")
        result = plot_held_contact(load_state_model(args.models[0]), read_recording(args.recording), args.episode,
                                   args.t0, args.t1, args.out)
    else:
        if len(args.models) != 2:
            raise SystemExit("onset: two model files")
        rec = simulate(load_grinding_config(args.config), n_episodes=args.episodes, seed=args.seed, truth=True)
        models = {f"{m.split('/')[-1]}": load_state_model(m) for m in args.models}
        result = plot_onset(models, rec, rec.select(["f_human_n"]).samples[:, 0], args.out)
    print(json.dumps(result))
    return result


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
