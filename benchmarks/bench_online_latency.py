"""Online state recognition: decision latency, sustained 7 kHz over loopback RDT, reaction time.

1. Decision latency, one core (this process pinned to one CPU, torch on one thread):
   a new sample in -> its decision out (features + model), on a simulated grinding
   stream, p50 and p99, for the fast path (streaming features + compiled LSTM) beside
   the PyTorch-eager path (the batch features of the ring buffer's window, then
   ``StateModel.predict_proba``), streaming features + eager torch, and streaming
   features + ONNX Runtime (one thread), all in this run.
   Also the whole ``OnlineClassifier.update`` of a 1 ms block (fault monitor, features, model, the Decision),
   with the garbage collector on and paused (as ``run_stream`` runs it), in the same run.
   Targets: fast path p99 <= 50 us (features + model); whole update p99 <= 150 us on an idle core, <= 1 ms at
   load 8 (the load average is printed: state it with the numbers).
2. Sustained input: a NetFTSimulator in another process serves a looped simulated
   recording at 7 kHz over loopback UDP; a NetFTClient reads it into the classifier
   (1 kHz decisions) for --seconds (default 60). Reports input and decision rate, lag
   behind the sample clock (and its growth, i.e. a backlog), lost packets.
3. Reaction time on continuous simulated episodes (not used in training): human
   contact (any state -> collaborative) recognised within 10 ms, p95; per-decision
   accuracy.

Each of 1-3 runs for every model of ``--kinds`` in the same process: ``lstm``, the
StateModel defaults (the paper's LSTM on the paper's features of fz_n, 5 ms windows;
fast path: streaming features + compiled LSTM), and ``context``, phri's recommended
model (:func:`phri.models.context.fit_context_model`: causal context of the six axes
over 5 ms ... 2 s + MLP; fast path: the O(1) context stream + compiled MLP), each
trained here on the same episodes unless ``--model`` / ``--context-model`` is given.
The latency does not depend on how well a model is trained.

    python benchmarks/bench_online_latency.py                 # full (60 s loopback per model)
    python benchmarks/bench_online_latency.py --seconds 10    # shorter loopback
    python benchmarks/bench_online_latency.py --kinds context --seconds 10
    python benchmarks/bench_online_latency.py --publish udp://127.0.0.1:9870 --publish foxglove://127.0.0.1:8766
    python benchmarks/bench_online_latency.py --kinds lstm --latency-only --train-episodes 3   # section 1, quick
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def pin_one_core() -> int | None:
    try:
        cpu = sorted(os.sched_getaffinity(0))[0]
        os.sched_setaffinity(0, {cpu})
        return cpu
    except (AttributeError, OSError):
        return None


def default_model(path: str | None, episodes: int, seed: int):
    from phri.grinding import simulate, window_dataset
    from phri.models import StateModel, load_state_model

    if path:
        return load_state_model(path), {"model": path}
    t = time.perf_counter()
    rec = simulate(n_episodes=episodes, seed=seed)
    ws = window_dataset(rec, 5, seed=seed)
    model = StateModel(model="lstm", channels="fz_n").fit_windows(ws)
    return model, {"model": f"StateModel(model='lstm', channels='fz_n') (the paper's LSTM), trained here on {episodes} episodes (seed {seed}), "
                   f"{ws.n_windows} windows of 5 ms", "train_s": time.perf_counter() - t}


def context_model(path: str | None, episodes: int, seed: int):
    from phri.grinding import simulate
    from phri.models import load_state_model
    from phri.models.context import fit_context_model

    if path:
        return load_state_model(path), {"model": path}
    t = time.perf_counter()
    model = fit_context_model(simulate(n_episodes=episodes, seed=seed), n_per_class=4000, seed=seed,
                              model_params={"n_iterations": 2000, "n_threads": 1})
    return model, {"model": f"fit_context_model defaults (2,000 iterations), trained here on {episodes} episodes "
                   f"(seed {seed}), {model.n_features_} features", "train_s": time.perf_counter() - t}


def _decision_latency(path, decide, stream: np.ndarray, n_decisions: int) -> np.ndarray:
    """Seconds from pushing a decision's newest sample into ``path`` to ``decide()`` returning, per decision."""
    T, hop = path.model.n_timesteps_in_, 7
    x = stream.astype(np.float32)
    path.push(x[:T])
    out = np.empty(n_decisions)
    i = T
    for k in range(n_decisions):
        path.push(x[i:i + hop - 1])           # the hop's earlier samples, before the clock starts
        t0 = time.perf_counter()
        path.push(x[i + hop - 1:i + hop])     # the new sample in ...
        decide()                              # ... its decision out
        out[k] = time.perf_counter() - t0
        i += hop
    return out


def core_latency(model, stream: np.ndarray, backend: str, n_decisions: int) -> np.ndarray:
    """Seconds from pushing a decision's newest sample to its probabilities, per decision."""
    from phri.online.fast_path import make_path

    path, _ = make_path(model, backend)
    return _decision_latency(path, path.proba, stream, n_decisions)


def onnx_latency(model, stream: np.ndarray, n_decisions: int, folder: str) -> np.ndarray | None:
    """As :func:`core_latency`, the network run by ONNX Runtime (one thread) on the streaming features."""
    try:
        import onnxruntime as ort

        from phri.models import export_onnx
    except ImportError:
        return None
    from phri.online.fast_path import InferencePath

    path = InferencePath(model, "streaming", "numpy")  # its features; the network call is replaced below
    onnx_file = export_onnx(model.classifier_, os.path.join(folder, "state.onnx"))
    options = ort.SessionOptions()
    options.intra_op_num_threads = options.inter_op_num_threads = 1
    session = ort.InferenceSession(str(onnx_file), options, providers=["CPUExecutionProvider"])
    return _decision_latency(path, lambda: session.run(None, {"windows": path.inputs()[None].astype(np.float32)}),
                             stream, n_decisions)


def one_ms_blocks(rec, n_blocks: int) -> list:
    from phri.sensors import SampleBlock

    w, t = rec.samples, rec.time_s
    return [SampleBlock(t[7 * k:7 * k + 7], w[7 * k:7 * k + 7], np.arange(7 * k, 7 * k + 7), np.zeros(7, np.uint32),
                        float(t[7 * k + 6])) for k in range(n_blocks)]


def update_latency(model, rec, n_blocks: int, *, gc_paused: bool = False, into: bool = False,
                   **options) -> np.ndarray:
    """Seconds of each whole ``OnlineClassifier.update`` of a 7-sample (1 ms) block: fault monitor, features,
    model, the Decision objects; with ``into``, ``update_into`` (the same, into a preallocated DecisionBuffer:
    what ``run_stream`` runs); with ``gc_paused`` inside :func:`phri.online.realtime.gc_paused`, as
    ``run_stream`` runs. ``options`` go to the ``OnlineClassifier`` (e.g. ``contact_detector=False``)."""
    return update_latencies(model, rec, n_blocks, {"": (into, options)}, gc_paused=gc_paused)[""]


def update_latencies(model, rec, n_blocks: int, variants: dict, *, gc_paused: bool = False) -> dict:
    """:func:`update_latency` of several ``variants`` (name -> (into, classifier options)), interleaved: each block
    goes to every variant's classifier in turn (the order rotating), so that they share the machine's load."""
    import contextlib

    from phri.online import OnlineClassifier
    from phri.online.realtime import collect_when_idle
    from phri.online.realtime import gc_paused as paused

    runs = [(name, into, OnlineClassifier(model, **options)) for name, (into, options) in variants.items()]
    bufs = [clf.decision_buffer(16) for _, _, clf in runs]
    out = {name: np.empty(n_blocks) for name in variants}
    blocks = one_ms_blocks(rec, n_blocks)
    with paused() if gc_paused else contextlib.nullcontext():
        for k, block in enumerate(blocks):
            for j in range(len(runs)):
                v = (j + k) % len(runs)
                name, into, clf = runs[v]
                t0 = time.perf_counter()
                if into:
                    bufs[v].clear()
                    clf.update_into(block, bufs[v])
                else:
                    clf.update(block)
                out[name][k] = time.perf_counter() - t0
            if gc_paused:
                collect_when_idle()  # between decisions, as the stream loop does while it waits
    skip = runs[0][2].fault_config.recovery_samples // 7 + 1
    return {name: x[skip:] for name, x in out.items()}


def update_allocations(model, rec, n_blocks: int, *, into: bool, **options) -> dict:
    """What ``n_blocks`` updates of 1 ms blocks allocate after a warm-up of as many (:mod:`phri.online.alloc_probe`),
    per decision."""
    from phri.online import OnlineClassifier
    from phri.online.alloc_probe import allocations

    clf = OnlineClassifier(model, **options)
    blocks = one_ms_blocks(rec, 2 * n_blocks + 60)
    buf = clf.decision_buffer(16)

    def step(block):
        if into:
            buf.clear()
            clf.update_into(block, buf)
        else:
            clf.update(block)

    for block in blocks[:n_blocks]:
        step(block)
    it = iter(blocks[n_blocks:])
    before = clf.n_decisions_
    got = allocations(lambda: step(next(it)), n_blocks)
    n_decisions = max(1, clf.n_decisions_ - before)
    return {**got, "n_decisions": n_decisions, "net_blocks_per_decision": got["net_blocks"] / n_decisions,
            "net_bytes_per_decision": got["net_bytes"] / n_decisions}


def run_kind(kind: str, args, test, cpus, cpu) -> dict:
    """Sections 1-3 for one model kind."""
    import tempfile

    from phri.io import write_recording
    from phri.online import OnlineClassifier
    from phri.online.evaluate import evaluate_online

    if kind == "lstm":
        model, info = default_model(args.model, args.train_episodes, seed=0)
    else:
        model, info = context_model(args.context_model, args.train_episodes, seed=0)
    print(info)
    if args.save_model and not (args.model if kind == "lstm" else args.context_model):
        model.save(f"{args.save_model}.{kind}.pt", overwrite=True)
    results = {"model": info}

    # 1. latency
    stream = test.samples
    n = min(args.decisions, (stream.shape[0] - 100) // 7 - 10)
    rows = {}
    net = "LSTM" if kind == "lstm" else "MLP"
    for name, backend in ((f"fast (streaming + numba {net})", "numba"), (f"streaming + Numpy{net}", "numpy"),
                          ("streaming + torch eager", "torch"), ("PyTorch eager (batch features + predict_proba)", "reference")):
        lat = core_latency(model, stream, backend, n if backend != "reference" else min(n, 5000)) * 1e6
        if backend == "numba":
            fast_samples = lat
        rows[name] = {"p50_us": float(np.percentile(lat, 50)), "p99_us": float(np.percentile(lat, 99))}
    with tempfile.TemporaryDirectory() as d:
        lat = onnx_latency(model, stream, n, d)
    if lat is not None:
        lat *= 1e6
        rows["streaming + ONNX Runtime"] = {"p50_us": float(np.percentile(lat, 50)), "p99_us": float(np.percentile(lat, 99))}
    whole_rows = {"update(), gc on": update_latency(model, test, min(n, 20000))}
    whole_rows.update(update_latencies(model, test, min(n, 20000), {  # the old API and the allocation-free one
        "update() (Decision objects), gc paused": (False, {}),
        "update_into(), gc paused, as run_stream": (True, {})}, gc_paused=True))
    results["samples_us"] = {"fast path (features + model)": fast_samples,
                             **{label: x * 1e6 for label, x in whole_rows.items()}}  # for --figure (not in --json)
    for label, upd in whole_rows.items():
        upd = upd * 1e6
        rows[f"whole update of a 1 ms block (monitor + features + model), {label}"] = {
            "p50_us": float(np.percentile(upd, 50)), "p99_us": float(np.percentile(upd, 99)),
            "max_us": float(upd.max())}
    if getattr(model, "contact_detector_", None) or getattr(model, "start_up_model_", None):  # their cost, same run
        bare = update_latency(model, test, min(n, 20000), gc_paused=True, into=True, contact_detector=False,
                              start_up_model=False) * 1e6
        rows["  the same without the contact detector and the start-up model"] = {
            "p50_us": float(np.percentile(bare, 50)), "p99_us": float(np.percentile(bare, 99)),
            "max_us": float(bare.max())}
    fast = rows[f"fast (streaming + numba {net})"]
    eager = rows["PyTorch eager (batch features + predict_proba)"]
    print("\n1. decision latency, new sample in -> decision out, one core")
    for name, r in rows.items():
        print(f"   {name:<82s} p50 {r['p50_us']:8.1f} us   p99 {r['p99_us']:8.1f} us")
    print(f"   fast path p99 {fast['p99_us']:.1f} us vs target 50 us: {'met' if fast['p99_us'] <= 50 else 'NOT met'}; "
          f"PyTorch-eager / fast: p50 x{eager['p50_us'] / fast['p50_us']:.1f}, p99 x{eager['p99_us'] / fast['p99_us']:.1f}; "
          f"torch-eager-on-streaming-features / fast: p50 x{rows['streaming + torch eager']['p50_us'] / fast['p50_us']:.1f}")
    whole = rows["whole update of a 1 ms block (monitor + features + model), update_into(), gc paused, as run_stream"]
    old = rows["whole update of a 1 ms block (monitor + features + model), update() (Decision objects), gc paused"]
    print(f"   whole update (update_into) p99 {whole['p99_us']:.1f} us (load average {os.getloadavg()[0]:.1f}) vs targets "
          f"150 us idle, 1000 us at load 8; whole / fast path p99 x{whole['p99_us'] / fast['p99_us']:.1f}; "
          f"update() / update_into(): p50 x{old['p50_us'] / whole['p50_us']:.2f}, p99 x{old['p99_us'] / whole['p99_us']:.2f}")
    results["latency"] = rows
    n_alloc = min(n, 2000)
    allocs = {name: update_allocations(model, test, n_alloc, into=into, contact_detector=det)
              for name, into, det in (("update()", False, True), ("update_into()", True, True),
                                      ("update_into(), no contact detector", True, False))}
    print(f"   allocations over {n_alloc} updates of 1 ms blocks after as many warm-up ones (tracemalloc, "
          f"sys.getallocatedblocks; load average {os.getloadavg()[0]:.1f}):")
    for name, a in allocs.items():
        print(f"   {name:<40s} blocks kept {a['net_blocks']:+d} ({a['net_blocks_per_decision']:+.4f} per decision), "
              f"bytes kept {a['net_bytes']:+d}, transient peak {a['peak_bytes']} B, {a['n_decisions']} decisions")
    results["allocations"] = allocs
    if args.publish:  # the same whole update with decision sinks publishing, against it without, in this run
        from bench_sinks import publish_latency
        results["publish"] = publish_latency(model, test, args.publish, n_blocks=min(n, 20000),
                                             protocol=args.publish_protocol)
        results["publish"].pop("samples_us")
    if args.latency_only:
        return results

    # 2. sustained loopback
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "episodes.h5")
        write_recording(test, path)
        other = next((c for c in cpus if c != cpu), None)
        print(f"\n2. sustained 7 kHz over loopback RDT for {args.seconds:g} s (simulator in another process, cpu {other})")
        from online_loopback import loopback

        lb = loopback(model, path, args.seconds, other)
    print("   " + json.dumps(lb))
    print(f"   input {lb['input_rate_hz']:.0f} samples/s, decisions {lb['decision_rate_hz']:.0f}/s, lag p50 "
          f"{lb['lag_ms']['p50']:.2f} / p99 {lb['lag_ms']['p99']:.2f} / max {lb['lag_ms']['max']:.2f} ms, growth "
          f"{lb.get('lag_growth_ms', float('nan')):.2f} ms, lost packets {lb['lost_packets']}")
    results["loopback"] = lb

    # 3. reaction time
    clf = OnlineClassifier(model)
    t = time.perf_counter()
    summary, _ = evaluate_online(clf, test)
    hc = summary["human_contact"]
    print(f"\n3. continuous evaluation on {args.eval_episodes} unseen episodes ({time.perf_counter() - t:.1f} s): "
          f"accuracy per decision {100 * summary['accuracy']:.1f} %")
    fmt = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    print(f"   human contact: {hc['n']} transitions, {hc['missed']} missed; reaction median {fmt(hc['median_ms'])} ms, "
          f"p95 {fmt(hc['p95_ms'])} ms (target p95 <= 10 ms: "
          f"{'met' if hc['p95_ms'] is not None and hc['p95_ms'] <= 10 and hc['missed'] == 0 else 'NOT met'})")
    for key, row in summary["reaction_time"].items():
        print(f"   {key:<38s} n {row['n']:3d} missed {row['missed']:3d} median {fmt(row['median_ms']):>7s} p95 {fmt(row['p95_ms']):>7s} ms")
    fc = summary["false_collaborative"]
    print(f"   false collaborative: {fmt(fc['per_minute'])} decisions / min of robot-only grinding; "
          f"time to fault (ms): {summary['time_to_fault_ms']}")
    for row in summary["reaction_time"].values():
        row.pop("times_ms", None)
    results["evaluation"] = summary
    return results


def latency_figure(samples: dict, path: str, real_time: dict, load: float):
    """One panel per model kind: the share of decisions slower than x (log-log), per path."""
    import matplotlib.pyplot as plt

    from phri.plots import save_figure

    fig, axes = plt.subplots(1, len(samples), figsize=(6.5 * len(samples), 4.2), squeeze=False)
    for ax, (kind, rows) in zip(axes[0], samples.items()):
        for label, x in rows.items():
            x = np.sort(x)
            ax.loglog(x, 1.0 - np.arange(x.size) / x.size, label=label)
        ax.axvline(50, color="grey", ls=":", lw=1)
        ax.axvline(150, color="grey", ls="--", lw=1)
        ax.axvline(1000, color="black", ls="--", lw=1)
        ax.set(title=f"{kind}: 1 ms blocks, {real_time['scheduler']}, load {load:.1f}", xlabel="latency, us",
               ylabel="share of decisions slower")
        ax.legend(fontsize=7)
    return save_figure(fig, path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="loopback duration")
    ap.add_argument("--model", help="a StateModel file for the lstm kind (default: train the default model here)")
    ap.add_argument("--context-model", help="a context StateModel file (default: fit_context_model here)")
    ap.add_argument("--kinds", default="lstm,context", help="models to time, in this run: lstm, context")
    ap.add_argument("--train-episodes", type=int, default=12)
    ap.add_argument("--eval-episodes", type=int, default=6)
    ap.add_argument("--decisions", type=int, default=20000, help="decisions timed per path")
    ap.add_argument("--json", help="also write the results here")
    ap.add_argument("--save-model", help="save each trained model to PREFIX.KIND.pt")
    ap.add_argument("--publish", action="append", metavar="URL",
                    help="also time the update with publish to this decision sink (repeatable; bench_sinks.py)")
    ap.add_argument("--publish-protocol", choices=("stream", "on-block", "update"), default="stream",
                    help="with --publish: each arm as run_stream and phri stream run it (update_into, the runner's work "
                         "for the sinks), with a live callback that takes the decisions (on-block: objects in every "
                         "arm), or every arm update() then publish (the protocol before; bench_sinks.py --protocol)")
    ap.add_argument("--latency-only", action="store_true", help="section 1 only (no loopback, no evaluation)")
    ap.add_argument("--figure", help="also draw the latency distributions (fast path, whole update) to this PNG")
    ap.add_argument("--rt", default="off", choices=("off", "on", "required"),
                    help="run under phri.online.realtime.realtime: SCHED_FIFO and locked memory on the pinned core "
                         "(as phri stream --rt); what was in effect is printed")
    args = ap.parse_args()

    import torch

    from phri.grinding import simulate

    torch.set_num_threads(1)
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    cpu = pin_one_core()
    print(f"cores visible {len(cpus)}, this process pinned to cpu {cpu}; load average {os.getloadavg()[0]:.1f}")
    test = simulate(n_episodes=args.eval_episodes, seed=1000)
    results = {"load_average": os.getloadavg()[0], "kinds": {}}
    from phri.online.realtime import RealtimeSettings, in_effect, realtime

    with realtime(RealtimeSettings(mode=args.rt, cpu=cpu)) as granted:
        results["real_time"] = {**in_effect(), "refused": granted["refused"]}
        print(f"real time: {results['real_time']}")
        for kind in [k.strip() for k in args.kinds.split(",") if k.strip()]:
            if kind not in ("lstm", "context"):
                raise SystemExit(f"--kinds: got {kind!r}, expected lstm and/or context")
            print(f"\n===== {kind} =====")
            results["kinds"][kind] = run_kind(kind, args, test, cpus, cpu)
    fast = {k: r["latency"][next(iter(r["latency"]))] for k, r in results["kinds"].items()}
    if len(fast) == 2:
        print(f"\ncontext fast path / LSTM fast path, same run: p50 x{fast['context']['p50_us'] / fast['lstm']['p50_us']:.2f}, "
              f"p99 x{fast['context']['p99_us'] / fast['lstm']['p99_us']:.2f}")
    samples = {kind: r.pop("samples_us") for kind, r in results["kinds"].items()}
    if args.figure:
        print(f"figure: {latency_figure(samples, args.figure, results['real_time'], results['load_average'])}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2, default=str)


if __name__ == "__main__":
    main()
