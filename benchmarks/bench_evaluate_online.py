"""`phri grinding evaluate-online`'s stream: through a StreamSession (today) against a bare classifier loop.

Since issue 22, :func:`phri.online.evaluate.stream_recording` streams each test pass through a
:class:`~phri.online.session.StreamSession` (the workflow of ``phri stream``: a replay of the pass on a
simulated host clock, the classifier, no log, a sink timing each decision). The peer is the loop it had
before: ``classifier.update`` on each block, timed around the call. Both see the same unseen simulated
passes through the same 5 ms LSTM (``--iterations`` training steps only: the weights do not change the
cost of a decision), on one core, torch and numba on one thread, the runs interleaved (best of
``--repeats`` by CPU time). Prints the seconds of each, their ratio, and whether the decisions are the same.

    python benchmarks/bench_evaluate_online.py              # 6 passes (about 50 s of data)
    python benchmarks/bench_evaluate_online.py --episodes 2 --repeats 1
"""

from __future__ import annotations

import time


def bare_loop(classifier, recording, block_size: int = 7):
    """The pre-session ``stream_recording``: each block into ``update``, its wall time as the latency."""
    import numpy as np

    from phri.online.evaluate import _arrays
    from phri.sensors.base import SampleBlock

    classifier.reset()
    t, w, seq, st = _arrays(recording)
    decisions, latency = [], []
    for a in range(0, seq.size, block_size):
        b = min(a + block_size, seq.size)
        block = SampleBlock(time_s=t[a:b], samples=w[a:b], sequence=seq[a:b], status=st[a:b],
                            receive_time_s=float(t[b - 1]))
        t0 = time.perf_counter()
        new = classifier.update(block)
        dt = time.perf_counter() - t0
        decisions.extend(new)
        latency.extend([dt] * len(new))
    return decisions, np.array(latency)


def main() -> None:
    from bench_stream_fast import one_core_setup     # the same command line, core, threads and model

    args, model = one_core_setup(__doc__, episodes=6, what="streamed")
    import numpy as np

    from phri.grinding import simulate
    from phri.online import OnlineClassifier
    from phri.online.evaluate import stream_recording

    test = simulate(n_episodes=args.episodes, seed=1000)
    clf = OnlineClassifier(model)
    print(f"{test.duration_s:.1f} s of data ({test.n_samples} samples, {args.episodes} unseen passes), "
          f"5 ms LSTM, path {clf.path_.name}, one core")
    paths = {"bare classifier loop (before)": lambda: bare_loop(clf, test),
             "StreamSession (now)": lambda: stream_recording(clf, test)}
    best: dict[str, tuple[float, float]] = {}
    out: dict = {}
    for _ in range(args.repeats):
        for name, call in paths.items():
            start, cpu = time.perf_counter(), time.process_time()
            out[name] = call()
            elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
            if name not in best or cpu < best[name][1]:
                best[name] = (elapsed, cpu)
    for name, (elapsed, cpu) in best.items():
        print(f"{name:32s} {cpu:7.2f} s CPU ({elapsed:7.2f} s wall)")
    (_, before), (_, now) = best.values()
    decisions, _ = out["bare classifier loop (before)"]
    trace = out["StreamSession (now)"]
    same = (trace.n_decisions == len(decisions)
            and np.array_equal(trace.label, [d.label for d in decisions])
            and np.array_equal(trace.index, [d.index for d in decisions]))
    print(f"ratio now / before (CPU): {now / before:.3f}; {trace.n_decisions} decisions, the same in both: {same}")


if __name__ == "__main__":
    main()
