"""The context network's alternatives on cached features: the table "Alternatives, each measured once" (docs/models.md).

Two steps. ``features`` computes the context features once: at the training instants of a labelled recording
(``--per-class`` per class, seed 0, as :func:`~phri.models.context.fit_context_model` draws them) or at every 5 ms
decision of simulated validation passes (``--validation CONFIG:SEED:N``), for a ladder of horizons. ``fit`` trains
:class:`~phri.models.context.ContextMLPClassifier` on a cached training set (a subset of ``n`` instants per class)
with the settings of a JSON spec and scores it on cached validation sets: per decision and on the samples labelled
release or stable (the network alone: no contact detector, no start-up model). Use validation seeds only.

    python benchmarks/context_variants.py features train240.h5 -o f_train.npz --per-class 120000 [--ladder 5,20,50,...]
    python benchmarks/context_variants.py features --validation varied:3000:40 -o f_val.npz [--ladder ...]
    python benchmarks/context_variants.py fit f_train.npz f_val.npz[,more.npz] --spec '{"steps": 12000}'

Spec keys: ``n`` (instants per class, default 40,000), ``steps`` (4,000), ``seed``, ``draw_seed``, ``hidden``,
``boundary`` (release/stable instants within 0.5 s of their change repeated this many times more; needs ``near``,
written by ``features`` for a recording), ``drop_level`` (leave the ``level_*`` trend features out).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

RELEASE, STABLE = 2, 3


def _features(cf_ladder: str | None, channel_names, rate: float):
    from phri.features.context import CONTEXT_LADDER_MS, ContextFeatures

    ladder = CONTEXT_LADDER_MS if cf_ladder is None else tuple(float(v) for v in cf_ladder.split(","))
    cf = ContextFeatures(channel_names=list(channel_names), sample_rate_hz=rate, ladder_ms=ladder)
    return cf.fit(np.zeros((1, len(channel_names), int(round(2.0 * rate))), np.float32))


def features(args) -> None:
    from phri.features.context import causal_context
    from phri.models.context import draw_instants

    if args.validation:
        from phri.cli.grinding import load_grinding_config
        from phri.grinding.simulate import simulate

        name, seed, n = args.validation.rsplit(":", 2)
        rec = simulate(load_grinding_config(None if name == "varied" else name), n_episodes=int(n), seed=int(seed))
        cf = _features(args.ladder, rec.channels, rec.sample_rate_hz)
        ends = np.arange(int(cf.horizons_[-1]) - 1, rec.n_samples, int(round(5e-3 * rec.sample_rate_hz)))
        extra = {}
    else:
        from phri.models.workflow import read_labelled

        rec = read_labelled([args.recording])
        cf = _features(args.ladder, rec.channels, rec.sample_rate_hz)
        ends = draw_instants(rec.labels, int(cf.horizons_[-1]) - 1, args.per_class, seed=0)
        seen = rec.labels[int(cf.horizons_[-1]) - 1:]
        prior = np.array([np.count_nonzero(seen == k) for k in np.unique(rec.labels[ends])], float)
        L = rec.labels
        change = np.flatnonzero(((L[:-1] == RELEASE) & (L[1:] == STABLE)) | ((L[:-1] == STABLE) & (L[1:] == RELEASE))) + 1
        pos = np.searchsorted(change, ends)
        near = np.minimum(np.abs(ends - change[np.clip(pos - 1, 0, change.size - 1)]),
                          np.abs(change[np.clip(pos, 0, change.size - 1)] - ends)) / rec.sample_rate_hz
        extra = {"prior": prior / prior.sum(), "near": near.astype(np.float32)}
    F = causal_context(rec.samples, ends, cf).astype(np.float32)
    np.savez(args.out, F=F, y=rec.labels[ends], ends=ends, names=np.array([str(s) for s in cf.get_feature_names_out()]), **extra)
    print(args.out, F.shape)


def fit(args) -> dict:
    import torch

    from phri.models.context import ContextMLPClassifier
    from phri.models.training import TrainingConfig

    torch.set_num_threads(1)
    tr = np.load(args.train)
    spec = json.loads(args.spec)
    F, y = tr["F"], tr["y"]
    rng = np.random.default_rng(spec.get("draw_seed", 0))
    n = int(spec.get("n", 40_000))
    keep = np.concatenate([rng.choice(np.flatnonzero(y == k), size=min(n, int(np.sum(y == k))), replace=False)
                           for k in np.unique(y)])
    cols = np.arange(F.shape[1])
    if spec.get("drop_level"):
        cols = np.array([i for i, s in enumerate(tr["names"]) if ":level_" not in str(s)])
    if spec.get("boundary"):
        extra = np.flatnonzero(np.isin(y, [RELEASE, STABLE]) & (tr["near"] < 0.5))
        extra = extra[np.isin(extra, keep)]
        keep = np.concatenate([keep] + [extra] * int(spec["boundary"]))
    t0 = time.time()
    clf = ContextMLPClassifier(hidden_sizes=tuple(spec.get("hidden", (64, 32))), class_prior=tr["prior"].tolist(),
                               random_state=spec.get("seed", 0),
                               training=TrainingConfig(n_iterations=int(spec.get("steps", 4000)), learning_rate=3e-3,
                                                       lr_decay=1e-3, batch_size=512, n_threads=1))
    clf.fit(F[keep][:, cols].astype(np.float64)[:, :, None], y[keep])
    out: dict = {"spec": spec, "train_s": round(time.time() - t0, 1)}
    for path in args.validation.split(","):
        d = np.load(path)
        m = d["y"] >= 0
        pred = clf.classes_[np.argmax(clf.predict_proba(d["F"][m][:, cols].astype(np.float64)[:, :, None]), 1)]
        t = d["y"][m]
        rs = np.isin(t, [RELEASE, STABLE])
        out[path] = {"per_decision": round(float(np.mean(pred == t)), 4),
                     "release_stable": round(float(np.mean(pred[rs] == t[rs])), 4)}
    print(json.dumps(out))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="step", required=True)
    f = sub.add_parser("features")
    f.add_argument("recording", nargs="?")
    f.add_argument("--validation", help="CONFIG:SEED:N simulated validation passes (seeds 3000-3999)")
    f.add_argument("--per-class", type=int, default=120_000)
    f.add_argument("--ladder", help="horizons below the 2 s context, ms, comma-separated (default the kind's)")
    f.add_argument("-o", "--out", required=True)
    g = sub.add_parser("fit")
    g.add_argument("train")
    g.add_argument("validation", help="cached validation sets, comma-separated")
    g.add_argument("--spec", default="{}")
    args = ap.parse_args(argv)
    if args.step == "features":
        if not args.validation and not args.recording:
            ap.error("features: a RECORDING or --validation")
        features(args)
    else:
        fit(args)


if __name__ == "__main__":
    main()
