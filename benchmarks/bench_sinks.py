"""Decision sinks: whole-update latency with sinks publishing, against the same run without them.

Three online classifiers of the same model take the same 1 ms blocks (7 samples), interleaved block by
block (their order rotating), on one core, by wall clock and by the thread's CPU time: one alone, one followed by
``publish`` to every sink of ``--publish``, and one followed by as many ``publish`` calls to a sink that does
nothing (``null:``, :class:`NullSink`): its p99 against the update alone is the measurement's own noise, printed
beside the sinks' difference. The sinks open while this process is pinned, as a deployment pins its stream and
then opens them: the live view's process then takes the other cores (``foxglove_server``). A live
receiver for each sink runs in another process on another core: a
Foxglove WebSocket client subscribed to every topic, a UDP reader counting datagrams and timing each
one's age on arrival (its arrival minus the decision's time in it, both ``CLOCK_MONOTONIC``: what the
feed's sender process, or the inline send, adds before a controller has the decision) (``--no-receivers``:
none, for the absent-receiver case: UDP sends to a port where nothing listens). Prints p50 / p99 of
each, the p99 difference (target <= 20 us) and what the receivers got. ``udp://...?send=inline`` times
the feed sent from the decision thread instead of its sender process (the peer of the default). The sinks share
one decision ring, as in ``phri stream`` (:mod:`phri.online.sinks.decision_ring`: each decision written once for
the feed and the view); ``--ring-per-sink`` gives each its own (each decision written once per sink). ``--runs N``
repeats the whole measurement N times in one process, each with its sinks and receivers opened anew, and prints
each run's p99 difference and in how many of the N the target was met (the reliability figure); a run whose null
sink's difference is beyond 20 us either way (its own noise past the target) is counted inconclusive, not met.

Each arm runs the block as ``phri stream`` does (``--protocol stream``, the default): ``update_into`` the run's
preallocated rows, then what ``run_stream``'s chunked loop does for the session's sinks (this tree's: the rows
handed to the sinks that take them, ``publish_rows``; a tree before it: the block's Decision objects and
true-label list, made because a sink is attached, then ``publish``), so the sinks are charged for every object
made for them (a session without a live callback, and ``phri stream``, whose terminal view reads the run through
``on_progress`` since 21 Dec 2026). ``--protocol on-block`` is a session with a live callback that takes the
decisions (``on_block``, as ``phri stream``'s terminal view did before): the runner makes the objects for every
block, in every arm, and the sinks are handed them. ``--protocol update`` is the protocol before: every arm calls ``OnlineClassifier.update``
(Decision objects in all three, the objects not charged to the sinks), then ``publish``.

    python benchmarks/bench_sinks.py --publish udp://127.0.0.1:9870 --publish foxglove://127.0.0.1:8766
    python benchmarks/bench_sinks.py --publish udp://127.0.0.1:9870 --publish foxglove://127.0.0.1:8766 --runs 7
    python benchmarks/bench_sinks.py --publish udp://127.0.0.1:9870 --publish foxglove://127.0.0.1:8766 --protocol update
    python benchmarks/bench_sinks.py --publish udp://127.0.0.1:9870 --publish foxglove://127.0.0.1:8766 --ring-per-sink
    python benchmarks/bench_sinks.py --publish udp://127.0.0.1:9870 --no-receivers
    python benchmarks/bench_sinks.py --publish "udp://127.0.0.1:9870?send=inline" --publish foxglove://127.0.0.1:8766
    python benchmarks/bench_sinks.py --publish udp://127.0.0.1:9870 --publish foxglove://127.0.0.1:8766 \
        --publish mcap:/tmp/bench.mcap
    python benchmarks/bench_online_latency.py --kinds lstm --seconds 5 --publish udp://127.0.0.1:9870 ...
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import os
import time

import numpy as np

from phri.online.sinks.base import register_sink
from sink_receivers import foxglove_client, raw_send_latency, udp_receiver


class NullSink:
    """A decision sink that does nothing: ``null:``, the peer arm of :func:`publish_latency` (its p99 against the
    update alone is the measurement's own noise) and a way to time the sink calls alone."""

    def publish(self, block, decisions) -> None:
        pass

    def publish_rows(self, block, rows, first: int, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def open_null(url: str, *, labels, channels, sample_rate_hz: float) -> NullSink:
    return NullSink()


register_sink("null", open_null, form="null:")


def _as_run_stream(sinks: list, clf, *, null: bool = False, view: bool = False):
    """What :func:`phri.online.runner.run_stream`'s chunked loop does for one block (``step(block)``): the update
    into its rows, then, for the session's sinks (``phri.online.session._Sinks``, every publish guarded), what the
    runner hands them. This tree's runner, if it hands rows (``on_rows``: ``_Sinks.publish_rows``, Decision
    objects made only for a sink that has no ``publish_rows``); else, as the runner before it, the block's
    Decision objects and true-label list, made because a sink is attached, then ``_Sinks.publish``. ``sinks``
    empty: the update alone (no object made, as run_stream without sinks). ``null``: the noise floor's arm, in
    either tree: the rows handed to each of ``sinks`` (null sinks) directly, no ``_Sinks``. ``view``: as
    ``phri stream`` runs, with its terminal view (``on_block``): the objects and the label list are made for
    every block in every arm, sinks or not (not part of the sinks' timed work), and handed to the sinks."""
    from phri.online.decision_buffer import TRUE_LABEL
    from phri.online.decision_log import DecisionLog
    from phri.online.session import _Sinks

    log, room, update_into = DecisionLog.for_classifier(clf), clf.max_decisions, clf.update_into
    session = _Sinks(sinks)
    by_rows = bool(sinks) and (null or hasattr(session, "publish_rows"))
    publish = session.publish_rows if by_rows and not null else session.publish
    if null:
        def publish(block, rows, first, n, decisions):  # noqa: E306,F811 - the same calls, doing nothing
            for sink in sinks:
                sink.publish_rows(block, rows, first, n)

    clock = time.perf_counter

    def step(block) -> int:
        rows = log.room(room(block.n_samples))
        first = rows.n
        n = update_into(block, rows, block.labels)
        out = ()
        if n and view:  # the runner's objects and label list for its on_block (the CLI's terminal view)
            out = rows.decisions(first, first + n)
            rows.codes[first:first + n, TRUE_LABEL].tolist()
        if n and sinks:
            t0 = clock()
            if by_rows:
                publish(block, rows, first, n, out)
            else:
                if not view:
                    out = rows.decisions(first, first + n)
                    rows.codes[first:first + n, TRUE_LABEL].tolist()  # the runner's labels list (for its log)
                publish(block, out)
            step.sink_s = clock() - t0  # the runner's work for the sinks alone, this block
        return n

    step.sink_s = 0.0
    return step


def publish_latency(model, rec, urls: list[str], *, n_blocks: int = 20000, receivers: bool = True,
                    shared_ring: bool = True, protocol: str = "stream") -> dict:
    """Whole-update latency (us) without and with the sinks of ``urls`` publishing, interleaved, one core.

    ``protocol="stream"``: each arm as ``run_stream`` runs it (:func:`_as_run_stream`: ``update_into`` its rows,
    then what the runner does for the sinks: the sinks' share includes any Decision object made for them);
    ``"update"``: each arm calls ``OnlineClassifier.update`` (Decision objects in every arm, so the objects
    made for the sinks are not charged to them), then ``publish``."""
    from phri.online import OnlineClassifier
    from phri.online.sinks import open_sink
    from phri.online.sinks.decision_ring import DecisionRing
    from phri.online.sinks.udp import parse_host_port
    from phri.sensors import SampleBlock

    def classifier():
        clf = OnlineClassifier(model)  # staleness on the sample clock: the blocks are fed faster than real time
        return OnlineClassifier(model, fault_config=dataclasses.replace(clf.fault_config, host_stale=False))

    plain, control, published = classifier(), classifier(), classifier()
    common = {"labels": published.state_names_, "channels": rec.channels, "sample_rate_hz": rec.sample_rate_hz}
    udp = [u.startswith("udp:") for u in urls]
    # one decision ring for the sinks, as phri stream's session hands out (shared_ring=False: each its own)
    shared = {"decision_ring": DecisionRing(labels=common["labels"], channels=common["channels"])} if shared_ring else {}
    opened = {u: open_sink(u, **common, **shared, overwrite=True) for u, is_udp in zip(urls, udp) if not is_udp}
    ctx = mp.get_context("spawn")
    children = []
    busy_core = next(iter(os.sched_getaffinity(0))) if hasattr(os, "sched_getaffinity") else None
    for url, is_udp in zip(urls, udp):
        if not receivers or not (is_udp or url.startswith("foxglove:")):
            continue  # an mcap: log, a null: sink have no receiver
        parent, child = ctx.Pipe()
        target, arg = (udp_receiver, parse_host_port(url, "udp")[1]) if is_udp else (foxglove_client, opened[url].url)
        proc = ctx.Process(target=target, args=(arg, child, busy_core), daemon=True)
        proc.start()
        if not parent.poll(60) or parent.recv() != "ready":
            raise SystemExit(f"no receiver started for {url}")
        children.append((url, proc, parent))
    opened.update({u: open_sink(u, **common, **shared) for u, is_udp in zip(urls, udp) if is_udp})
    sinks = [opened[u] for u in urls]
    null = open_sink("null:", **common)
    time.sleep(0.5)  # subscriptions taken
    w, t, labels = rec.samples, rec.time_s, rec.labels
    n_blocks = min(n_blocks, w.shape[0] // 7 - 1)
    # per block and arm: wall-clock and this thread's CPU time (on a loaded machine the wall clock's tail is the
    # scheduler's). Arms: 0 the update alone, 1 the update + publish to a sink that does nothing (null:, the same
    # calls: the method's own noise floor), 2 the update + publish to the sinks; their order rotates block by block.
    times = np.empty((3, n_blocks, 2))
    per_sink, per_null = np.zeros((n_blocks, len(sinks))), np.zeros((n_blocks, len(sinks)))
    nulls = [null] * len(sinks)
    n_decisions = 0
    clock, cpu = time.perf_counter, time.thread_time
    orders = ((0, 1, 2), (1, 2, 0), (2, 0, 1), (0, 2, 1), (2, 1, 0), (1, 0, 2))
    if protocol in ("stream", "on-block"):  # as run_stream runs: the null arm is a sink that takes rows, does nothing
        view = protocol == "on-block"
        steps = (_as_run_stream([], plain, view=view), _as_run_stream([null] * len(sinks), control, null=True,
                 view=view), _as_run_stream(sinks, published, view=view))
    for k in range(n_blocks):
        a = 7 * k
        block = SampleBlock(t[a:a + 7], w[a:a + 7], np.arange(a, a + 7), np.zeros(7, np.uint32), t[a + 6],
                            labels=None if labels is None else labels[a:a + 7])
        for arm in orders[k % len(orders)]:
            c0, t0 = cpu(), clock()
            if protocol != "update":
                step = steps[arm]
                step.sink_s = 0.0
                got = step(block)
                if arm:
                    (per_sink if arm == 2 else per_null)[k, 0] = step.sink_s
                n_decisions += got if arm == 2 else 0
            elif arm == 0:
                plain.update(block)
            elif arm == 1:
                out = control.update(block)
                for j, sink in enumerate(nulls):  # as many calls as the sinks arm makes, timed the same way
                    s0 = clock()
                    sink.publish(block, out)
                    per_null[k, j] = clock() - s0
            else:
                out = published.update(block)
                for j, sink in enumerate(sinks):
                    s0 = clock()
                    sink.publish(block, out)
                    per_sink[k, j] = clock() - s0
                n_decisions += len(out)
            times[arm, k] = clock() - t0, cpu() - c0
    raw = raw_send_latency(ctx, busy_core, n_blocks, 56 + 4 * len(common["labels"])) if receivers and any(udp) else None
    got = {}
    time.sleep(0.5)  # the live view's process has read its ring (every 5 ms) and sent the last messages
    for url, proc, parent in children:  # the receivers report before the sinks close
        parent.send("stop")
        got[url] = parent.recv() if parent.poll(30) else None
        proc.join(5)
    null.close()
    for url, sink in zip(urls, sinks):
        sink.close()  # the live view drains its ring first: its stats are then complete
        if hasattr(sink, "stats"):
            got[url] = {"sink": sink.stats(), "receiver": got.get(url)}
    skip = published.fault_config.recovery_samples // 7 + 1
    alone, control_, both = (times[arm, skip:] * 1e6 for arm in range(3))
    per_sink, per_null = per_sink[skip:] * 1e6, per_null[skip:] * 1e6
    pct = lambda x: {"p50_us": float(np.percentile(x, 50)), "p99_us": float(np.percentile(x, 99))}  # noqa: E731
    result = {"samples_us": {"without_sinks": alone, "with_sinks": both, "null_sink": control_},
              "without_sinks": pct(alone[:, 0]), "with_sinks": pct(both[:, 0]), "null_sink": pct(control_[:, 0]),
              "without_sinks_cpu": pct(alone[:, 1]), "with_sinks_cpu": pct(both[:, 1]),
              "null_sink_cpu": pct(control_[:, 1]), "n_blocks": int(len(alone)),
              "n_decisions": n_decisions, "receivers": got,
              "protocol": protocol}
    if protocol == "update":  # each sink's publish timed alone
        result.update(publish_only={u: pct(per_sink[:, j]) for j, u in enumerate(urls)},
                      publish_only_null=pct(per_null.sum(axis=1)))
    else:  # the runner's work for all the sinks, whole (objects made for them included), blocks with decisions
        result.update(publish_only={"the runner's sink work (all sinks)": pct(per_sink[:, 0][per_sink[:, 0] > 0])},
                      publish_only_null=pct(per_null[:, 0][per_null[:, 0] > 0]))
    how = {"stream": "as run_stream runs it: update_into its rows, then the runner's work for the sinks",
           "on-block": "with an on_block callback: update_into, the objects made for it, the runner's work for the "
                       "sinks"}.get(protocol, "OnlineClassifier.update, then publish")
    print(f"\nwhole update of a 7-sample block ({how}), with publish to {', '.join(urls)} "
          f"({'live receivers' if receivers else 'no receivers'}; "
          f"{'one shared decision ring' if shared_ring else 'a decision ring per sink'}), interleaved with the same without and with a "
          "null: sink (the same calls, doing nothing), one core:")
    for name in ("without_sinks", "null_sink", "with_sinks", "without_sinks_cpu", "null_sink_cpu", "with_sinks_cpu"):
        print(f"   {name:<18s} p50 {result[name]['p50_us']:7.1f} us   p99 {result[name]['p99_us']:7.1f} us")
    for url, r in {**result.get("publish_only", {}), "null: (as many calls)": result.get("publish_only_null")}.items():
        if r is None:
            continue
        print(f"   publish only (wall), {url:<30s} p50 {r['p50_us']:7.1f} us   p99 {r['p99_us']:7.1f} us")
    for clock_name, suffix in (("wall clock", ""), ("thread CPU time", "_cpu")):
        base = result[f"without_sinks{suffix}"]["p99_us"]
        d = result[f"with_sinks{suffix}"]["p99_us"] - base
        floor = result[f"null_sink{suffix}"]["p99_us"] - base
        result[f"p99_difference{suffix}_us"], result[f"p99_difference_null{suffix}_us"] = d, floor
        print(f"   p99 difference by {clock_name}: {d:.1f} us vs target <= 20 us: {'met' if d <= 20 else 'NOT met'}; "
              f"p99 ratio x{result[f'with_sinks{suffix}']['p99_us'] / base:.2f}; "
              f"the null sink's (the measurement's noise): {floor:.1f} us")
    if raw is not None:
        result["raw_udp_send"] = pct(raw)
        print(f"   peer: a bare socket.send of one {56 + 4 * len(common['labels'])}-byte datagram to a reader in another "
              f"process: p50 {result['raw_udp_send']['p50_us']:.1f} us   p99 {result['raw_udp_send']['p99_us']:.1f} us")
    print(f"   decisions {n_decisions}; receivers got {json.dumps(got)}")
    return result


def plot_latency(result: dict, urls: list[str], path: str) -> None:
    """The distribution (1 - CDF, log scale) of the update time without and with the sinks, wall clock and CPU time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, col, title in zip(axes, (0, 1), ("wall clock", "thread CPU time")):
        for name, style in (("without_sinks", "-"), ("with_sinks", "--")):
            x = np.sort(result["samples_us"][name][:, col])
            ax.step(x, 1.0 - np.arange(x.size) / x.size, style, where="post", label=name.replace("_", " "))
        ax.axhline(0.01, color="grey", lw=0.8)
        what = {"stream": "update_into + the runner's work for the sinks",
                "on-block": "update_into + objects + the runner's work for the sinks"}.get(result.get("protocol"),
                                                                                      "OnlineClassifier.update + publish")
        ax.set(xscale="log", yscale="log", xlabel=f"{what}, us", title=title)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())  # decades only: the minor labels overlap
    axes[0].set_ylabel("fraction of blocks slower (0.01 = p99)")
    axes[0].legend()
    fig.suptitle(f"publish to {', '.join(urls)}; load average {os.getloadavg()[0]:.1f}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bench_model(path: str | None):
    """One torch thread, this process pinned to one core, the model (``path``, or the paper's LSTM trained here).
    Returns the model and the core."""
    import torch

    from bench_online_latency import default_model, pin_one_core

    torch.set_num_threads(1)
    cpu = pin_one_core()
    print(f"this process pinned to cpu {cpu}; load average {os.getloadavg()[0]:.1f}")
    model, info = default_model(path, 12, seed=0)
    print(info)
    return model, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--publish", action="append", required=True, help="a sink URL (repeatable)")
    ap.add_argument("--no-receivers", action="store_true", help="start no receiver (absent-receiver case)")
    ap.add_argument("--ring-per-sink", action="store_true",
                    help="each sink writes a decision ring of its own (the peer of the stream's one shared ring)")
    ap.add_argument("--protocol", choices=("stream", "on-block", "update"), default="stream",
                    help="stream: each arm as run_stream / StreamSession.run / phri stream runs it (update_into, the "
                         "runner's sink work, Decision objects made for the sinks charged to them); on-block: with a "
                         "live callback that takes the decisions (objects made in every arm); update: each arm calls "
                         "update() (the protocol before)")
    ap.add_argument("--blocks", type=int, default=20000)
    ap.add_argument("--runs", type=int, default=1,
                    help="repeat the whole measurement N times in this process (sinks and receivers opened anew "
                         "each time), print each run's p99 difference and in how many the target was met")
    ap.add_argument("--model", help="a StateModel file (default: the paper's LSTM trained here)")
    ap.add_argument("--json", help="also write the results here")
    ap.add_argument("--figure", help="also draw the latency distributions (PNG)")
    args = ap.parse_args()
    from phri.grinding import simulate

    if args.runs < 1:
        raise SystemExit(f"--runs: got {args.runs}, expected at least 1")
    model, _ = bench_model(args.model)
    rec = simulate(n_episodes=2, seed=1000)
    results = []
    for run in range(args.runs):
        if args.runs > 1:
            print(f"\n=== run {run + 1} of {args.runs} (load average {os.getloadavg()[0]:.2f})")
        result = publish_latency(model, rec, args.publish, n_blocks=args.blocks, receivers=not args.no_receivers,
                                 shared_ring=not args.ring_per_sink, protocol=args.protocol)
        result["load_average"] = os.getloadavg()[0]
        if args.figure and run == 0:
            plot_latency(result, args.publish, args.figure)
        result.pop("samples_us")
        results.append(result)
    if args.runs > 1:
        print(f"\nthe p99 difference (with sinks - without, wall clock; target <= 20 us) in each of {args.runs} runs:")
        # a run whose own noise (the null sink's difference) is past the target cannot tell: counted apart
        noisy = [abs(r["p99_difference_null_us"]) > 20 for r in results]
        for run, (r, loud) in enumerate(zip(results, noisy)):
            print(f"   run {run + 1}: {r['p99_difference_us']:6.1f} us   (the null sink's {r['p99_difference_null_us']:5.1f} us;"
                  f" without sinks p99 {r['without_sinks']['p99_us']:6.1f} us; load average {r['load_average']:.2f})"
                  f"{'   inconclusive: the noise is past the target' if loud else ''}")
        met = sum(r["p99_difference_us"] <= 20 for r, loud in zip(results, noisy) if not loud)
        print(f"   met in {met} of {args.runs}" + (f" ({sum(noisy)} inconclusive: the null sink's difference beyond "
                                                   "20 us either way)" if any(noisy) else ""))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results[0] if args.runs == 1 else results, f, indent=2)


if __name__ == "__main__":
    main()
