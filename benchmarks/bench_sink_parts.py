"""Decision sinks, part by part: what one decision costs the decision thread in each step of a sink's ``publish``.

Real decisions of the paper's LSTM on a simulated stream, one core; every row is the median and p99 of
single calls (ns timer), the rows compared interleaved decision by decision, against the peers in the same run:

* UDP: the probabilities' ``tolist``, the datagram built the old way (``Struct.pack`` of a new bytes object)
  and the sink's way (``pack_into`` its buffer), a bare ``socket.send`` to a reader in another process,
  and the whole ``UdpSink.publish``, ``send=inline`` (encode + send) and ``send=process`` (encode into the
  sender process's ring), interleaved with the bare send, the CPU kept busy 200 us after each;
* the live view: formatting a decision's four topics and logging them to a Foxglove server with a
  subscribed client, on the decision thread (what the sink did before its view process), against the
  sink's part now, ``DecisionRing.publish`` (one slot per decision into shared memory), and with nobody
  subscribed;
* both forked sinks, with the caches evicted before each call (a 16 MB sum, as the model update between two
  decisions does): each sink writing a ring of its own (the feed's datagram, the view's record: two writes)
  against one shared decision ring written once and given the decisions twice (the second call returns).

    python benchmarks/bench_sink_parts.py --model lstm.pt
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import multiprocessing as mp
import os
import socket
import struct
import time

import numpy as np


def _row(name: str, ns: np.ndarray, peer: float | None = None) -> dict:
    r = {"p50_us": float(np.percentile(ns, 50)) / 1e3, "p99_us": float(np.percentile(ns, 99)) / 1e3}
    ratio = f"   x{r['p50_us'] / peer:5.2f} of the peer's p50" if peer else ""
    print(f"   {name:<66s} p50 {r['p50_us']:7.2f} us   p99 {r['p99_us']:7.2f} us{ratio}")
    return r


def _calls(fns: dict, pairs, *, repeat: int = 1, busy_us: float = 0.0, evict: np.ndarray | None = None
           ) -> dict[str, np.ndarray]:
    """ns of each call of each ``fn(block, decision)`` of ``fns``, interleaved decision by decision (their order
    rotating), so that every one sees the same machine; ``busy_us`` of spinning after each call (an update);
    ``evict``: an array summed before each call (the caches evicted, as by a model update)."""
    out, clock, names = {name: [] for name in fns}, time.perf_counter_ns, list(fns)
    for r in range(repeat):
        for k, (block, d) in enumerate(pairs):
            shift = (k + r) % len(names)
            for name in names[shift:] + names[:shift]:
                if evict is not None:
                    evict.sum()
                t0 = clock()
                fns[name](block, d)
                out[name].append(clock() - t0)
                if busy_us:
                    until = clock() + busy_us * 1e3
                    while clock() < until:
                        pass
    return {name: np.array(v, dtype=float) for name, v in out.items()}


def _stop(parent, proc) -> None:
    """Stop a receiver process of bench_sinks (it answers with what it got)."""
    parent.send("stop")
    parent.recv()
    proc.join(5)


def decisions(model, n_blocks: int):
    """(block, decision) of ``n_blocks`` 1 ms blocks of a simulated stream, after the start-up."""
    from phri.grinding import simulate
    from phri.online import OnlineClassifier
    from phri.sensors import SampleBlock

    rec = simulate(n_episodes=2, seed=1000)
    clf = OnlineClassifier(model)
    clf = OnlineClassifier(model, fault_config=dataclasses.replace(clf.fault_config, host_stale=False))
    w, t, pairs = rec.samples, rec.time_s, []
    for k in range(min(n_blocks, w.shape[0] // 7 - 1)):
        a = 7 * k
        block = SampleBlock(t[a:a + 7], w[a:a + 7], np.arange(a, a + 7), np.zeros(7, np.uint32), t[a + 6])
        pairs.extend((block, d) for d in clf.update(block))
    skip = clf.fault_config.recovery_samples // 7 + 1
    return clf.state_names_, rec.channels, pairs[skip:]


def udp_parts(labels, pairs, busy_core) -> dict:
    from sink_receivers import start_udp_reader

    from phri.online.sinks.udp import FAULT_CODES, HEADER, MAGIC, VERSION, UdpSink
    from phri.online.sinks.udp_sender import process_sender_supported

    n = len(labels)
    packet, nan = struct.Struct(HEADER.format + f"{n}f"), (math.nan,) * n

    def old_pack(block, d):  # the sink before: a new bytes object per decision
        p, reason = d.probabilities, d.reason
        return packet.pack(MAGIC, VERSION, (1 if d.stop else 0) | (2 if d.fault else 0), d.label, 0, d.index,
                           d.sequence, d.time_s, block.receive_time_s + d.latency_s, d.latency_s * 1e6,
                           0 if reason is None else FAULT_CODES[reason], n, 0, *(nan if p is None else p.tolist()))

    port, parent, proc = start_udp_reader(mp.get_context("spawn"), busy_core)
    sink = UdpSink("127.0.0.1", port, labels=labels, send="inline")
    ring_sink = UdpSink("127.0.0.1", port, labels=labels, send="process") if process_sender_supported() else None
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.setblocking(False)
    tx.connect(("127.0.0.1", port))
    data = bytes(HEADER.size + 4 * n)
    print(f"\nUDP sink ({len(pairs)} decisions, {HEADER.size + 4 * n}-byte datagrams; a reader in another process)")
    ns = _calls({"timer": lambda b, d: None, "tolist": lambda b, d: d.probabilities.tolist(), "old_pack": old_pack,
                 "encode": sink.encode}, pairs, repeat=3)
    out = {"timer": _row("empty call (the timer)", ns["timer"]),
           "tolist": _row("probabilities.tolist()", ns["tolist"]),
           "old_pack": _row("datagram, the old way: Struct.pack -> new bytes", ns["old_pack"])}
    out["encode"] = _row("datagram, the sink's way: pack_into its buffer (UdpSink.encode)", ns["encode"],
                         out["old_pack"]["p50_us"])
    calls = {"bare_send": lambda b, d: tx.send(data), "publish": lambda b, d: sink.publish(b, (d,))}
    if ring_sink is not None:
        calls["publish_process"] = lambda b, d: ring_sink.publish(b, (d,))
    ns = _calls(calls, pairs, busy_us=200)
    out["bare_send"] = _row("bare socket.send of the datagram (200 us busy after each)", ns["bare_send"])
    out["publish"] = _row("UdpSink.publish, send=inline (encode + send), interleaved with the bare send",
                          ns["publish"], out["bare_send"]["p50_us"])
    if ring_sink is not None:
        out["publish_process"] = _row("UdpSink.publish, send=process (encode into the sender's ring)",
                                      ns["publish_process"], out["bare_send"]["p50_us"])
        ring_sink.close()
    sink.close()
    tx.close()
    _stop(parent, proc)
    return out


def view_parts(labels, channels, pairs, busy_core) -> dict:
    import foxglove
    from sink_receivers import foxglove_client

    from phri.online.sinks.decision_ring import DecisionRing
    from phri.online.sinks.topics import DecisionTopics

    os.environ.setdefault("TOKIO_WORKER_THREADS", "1")
    context = foxglove.Context()
    server = foxglove.start_server(port=0, context=context)
    topics = DecisionTopics(context, labels=labels, channels=channels)  # every decision: the cost per published one
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=foxglove_client, args=(f"ws://127.0.0.1:{server.port}", child, busy_core), daemon=True)
    proc.start()
    parent.recv()
    deadline = time.monotonic() + 10
    while not topics.subscribed() and time.monotonic() < deadline:
        time.sleep(0.01)
    print("\nlive view, the decision thread's part per decision (a Foxglove client subscribed to every topic)")
    ring, unwatched = (DecisionRing(labels=labels, channels=channels) for _ in range(2))
    ring.subscribed = 1
    ns = _calls({"format_and_log": lambda b, d: topics.publish(b, (d,)), "ring_put": lambda b, d: ring.publish(b, (d,)),
                 "unwatched": lambda b, d: unwatched.publish(b, (d,))}, pairs)
    out = {"format_and_log": _row("format the four topics and log them to the server, on this thread",
                                  ns["format_and_log"])}
    out["ring_put"] = _row("DecisionRing.publish: one slot into shared memory (the sink now)", ns["ring_put"],
                           out["format_and_log"]["p50_us"])
    out["ring_put_unwatched"] = _row("DecisionRing.publish with nobody subscribed and no feed", ns["unwatched"],
                                     out["format_and_log"]["p50_us"])
    unwatched.close()
    ring.close()
    _stop(parent, proc)
    topics.close()
    server.stop()
    return out


def shared_ring_parts(labels, channels, pairs) -> dict:
    """Both forked sinks' part of a decision, caches evicted before each call: a ring per sink against one shared."""
    from phri.online.sinks.decision_ring import DecisionRing

    feed, alone, view, shared = (DecisionRing(labels=labels, channels=ch) for ch in ((), (), channels, channels))
    for ring in (feed, alone, shared):
        ring.attach(feed=True)
    view.subscribed = shared.subscribed = 1  # a client watches the view

    def per_sink(b, d):
        ds = (d,)
        feed.publish(b, ds)
        view.publish(b, ds)

    def one_shared(b, d):
        ds = (d,)
        shared.publish(b, ds)
        shared.publish(b, ds)  # the second sink's call: written already

    print("\nboth forked sinks (feed + a watched view), the caches evicted before each call (a 16 MB sum)")
    ns = _calls({"timer": lambda b, d: None, "feed_alone": lambda b, d: alone.publish(b, (d,)), "per_sink": per_sink,
                 "shared": one_shared}, pairs, evict=np.random.default_rng(0).random(2_000_000))
    out = {"timer": _row("empty call (the timer), cold", ns["timer"]),
           "feed_alone": _row("one sink's worth: the feed alone (its ring, the datagram only)", ns["feed_alone"]),
           "per_sink": _row("a ring per sink: the feed's and the view's, each written", ns["per_sink"])}
    out["shared"] = _row("one shared decision ring, written once, given the decisions twice", ns["shared"],
                         out["per_sink"]["p50_us"])
    out["shared_vs_alone"] = out["shared"]["p50_us"] / out["feed_alone"]["p50_us"]
    print(f"   the shared ring against the feed alone: x{out['shared_vs_alone']:.2f} at p50")
    for ring in (feed, alone, view, shared):
        ring.close()
    return out


def stream_rows(model, n_blocks: int):
    """(block, (rows, first, n)) of each 1 ms block that made a decision, as run_stream's chunked loop has them:
    ``update_into`` the run's DecisionLog rows, with the block's true labels."""
    from phri.grinding import simulate
    from phri.online import OnlineClassifier
    from phri.online.decision_log import DecisionLog
    from phri.sensors import SampleBlock

    rec = simulate(n_episodes=2, seed=1000)
    clf = OnlineClassifier(model)
    clf = OnlineClassifier(model, fault_config=dataclasses.replace(clf.fault_config, host_stale=False))
    log, w, t, y, out = DecisionLog.for_classifier(clf), rec.samples, rec.time_s, rec.labels, []
    for k in range(min(n_blocks, w.shape[0] // 7 - 1)):
        a = 7 * k
        block = SampleBlock(t[a:a + 7], w[a:a + 7], np.arange(a, a + 7), np.zeros(7, np.uint32), t[a + 6],
                            labels=y[a:a + 7])
        rows = log.room(clf.max_decisions(7))
        first = rows.n
        n = clf.update_into(block, rows, block.labels)
        if n:
            out.append((block, (rows, first, n)))
    skip = clf.fault_config.recovery_samples // 7 + 1
    return clf.state_names_, rec.channels, out[skip:]


def decision_thread_parts(labels, channels, items, *, evict_mb: float = 16.0) -> dict:
    """The decision thread's share of the feed + the view (one shared ring, a client watching), part by part, the
    caches evicted before each call (an ``evict_mb`` sum; the model update between two blocks evicts some), per block of one
    decision: what run_stream did for its sinks (the block's Decision objects, the true-label list, then the
    ring's publish) against the rows handed to the ring (``DecisionRing.publish_rows``, no object)."""
    from phri.online.decision_buffer import TRUE_LABEL
    from phri.online.sinks.decision_ring import DecisionRing
    from phri.online.sinks.foxglove_server import DEFAULT_VIEW_RATE_HZ
    from phri.online.sinks.topics import ViewThinning

    rings = {}

    def ring(name, view=True, thinned=False):
        r = rings[name] = DecisionRing(labels=labels, channels=channels)
        r.attach(feed=True)
        r.subscribed = int(view)
        r.thinning = ViewThinning(1 / DEFAULT_VIEW_RATE_HZ) if thinned else None  # the view's (where it runs: the tree's)
        return r

    # a ring per call below: a ring given the same rows twice writes them once
    by_objects, by_rows, feed_rows, feed_objects = ring("objects"), ring("rows"), ring("feed_rows", False), \
        ring("feed_objects", False)
    thinned, before, now = ring("rows_thinned", thinned=True), ring("runner_before"), ring("runner_rows", thinned=True)
    n, nan = len(labels), (math.nan,) * len(labels)
    # the per-decision pack of the ring before 21 Dec 2026 (the datagram after its prefix, the true label, the
    # flag, the sample), built here: the alternative to copying the rows, in either tree
    old_slot = struct.Struct(f"<BhQqqddfBBH{n}fhB" + "d" * len(channels))
    pack = old_slot.pack_into
    buffer = bytearray(old_slot.size + 8)
    made = {}  # each block's Decision objects, made once beforehand for the parts that take them

    def objects_of(b, item):
        rows, first, m = item
        key = id(b)
        if key not in made:
            made[key] = rows.decisions(first, first + m)
        return made[key]

    for b, item in items:
        objects_of(b, item)

    def fields(b, item):  # the pack's arguments from the Decision object (attribute loads, tolist, the sample)
        d = objects_of(b, item)[0]
        p = d.probabilities
        return ((1 if d.stop else 0) | (2 if d.fault else 0), d.label, 0, d.index, d.sequence, d.time_s,
                b.receive_time_s + d.latency_s, d.latency_s * 1e6, 0, n, 0, *(nan if p is None else p.tolist()), 0, 1,
                *b.samples[d.index - b.sequence[0]].tolist())

    args = {id(b): fields(b, item) for b, item in items}

    def both_objects(b, item):  # the runner before: objects and labels for the sinks, then the ring (twice)
        rows, first, m = item
        out = rows.decisions(first, first + m)
        rows.codes[first:first + m, TRUE_LABEL].tolist()
        before.publish(b, out)
        before.publish(b, out)

    def both_rows(b, item):
        now.publish_rows(b, *item)
        now.publish_rows(b, *item)

    calls = {
        "timer": lambda b, item: None,
        "objects": lambda b, item: item[0].decisions(item[1], item[1] + item[2]),
        "labels": lambda b, item: item[0].codes[item[1]:item[1] + item[2], TRUE_LABEL].tolist(),
        "p_tolist": lambda b, item: objects_of(b, item)[0].probabilities.tolist(),
        "sample_tolist": lambda b, item: b.samples[0].tolist(),
        "fields": fields,
        "pack_into": lambda b, item: pack(buffer, 8, *args[id(b)]),
        "ring_objects": lambda b, item: by_objects.publish(b, objects_of(b, item)),
        "ring_rows": lambda b, item: by_rows.publish_rows(b, *item),
        "ring_rows_thinned": lambda b, item: thinned.publish_rows(b, *item),
        "feed_objects": lambda b, item: feed_objects.publish(b, objects_of(b, item)),
        "feed_rows": lambda b, item: feed_rows.publish_rows(b, *item),
        "runner_before": both_objects,
        "runner_rows": both_rows,
    }
    print(f"\nthe decision thread's share of feed + watched view, one shared ring, caches evicted before each call "
          f"(a {evict_mb:g} MB sum; {len(items)} blocks of one decision)")
    ns = _calls(calls, items, evict=np.random.default_rng(0).random(int(evict_mb * 2**20 / 8)))
    names = {"timer": "empty call (the timer), cold",
             "objects": "DecisionBuffer.decisions: the block's Decision object (run_stream, for the sinks)",
             "labels": "the runner's true-label list of the block",
             "p_tolist": "probabilities.tolist() of a Decision",
             "sample_tolist": "samples[row].tolist() (the view's sample)",
             "fields": "the pack's arguments built from a Decision (attributes, tolists)",
             "pack_into": "struct.pack_into of a whole slot (the ring before), arguments ready",
             "ring_objects": "DecisionRing.publish(block, objects), view watched",
             "ring_rows": "DecisionRing.publish_rows(block, rows, first, n), view watched",
             "ring_rows_thinned": "DecisionRing.publish_rows, watched, thinned (100/s, where the tree thins)",
             "feed_objects": "DecisionRing.publish, the feed alone (nobody watches)",
             "feed_rows": "DecisionRing.publish_rows, the feed alone",
             "runner_before": "run_stream before: objects + labels + publish for 2 sinks",
             "runner_rows": "run_stream now: publish_rows for 2 sinks (no object), thinned"}
    out = {}
    for name, label in names.items():
        peer = {"ring_rows": "ring_objects", "ring_rows_thinned": "ring_rows", "feed_rows": "feed_objects",
                "runner_rows": "runner_before"}.get(name)
        out[name] = _row(label, ns[name], out[peer]["p50_us"] if peer else None)
    for r in rings.values():
        r.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="a StateModel file (default: the paper's LSTM trained here)")
    ap.add_argument("--blocks", type=int, default=5000)
    ap.add_argument("--evict-mb", type=float, default=16.0, help="the breakdown's eviction before each call, MB")
    ap.add_argument("--only-decision-thread", action="store_true",
                    help="only the decision thread's breakdown (objects, rows, the ring), caches evicted")
    args = ap.parse_args()
    from bench_sinks import bench_model

    model, cpu = bench_model(args.model)
    decision_thread_parts(*stream_rows(model, args.blocks), evict_mb=args.evict_mb)
    if args.only_decision_thread:
        return
    labels, channels, pairs = decisions(model, args.blocks)
    udp_parts(labels, pairs, cpu)
    view_parts(labels, channels, pairs, cpu)
    shared_ring_parts(labels, channels, pairs)
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
