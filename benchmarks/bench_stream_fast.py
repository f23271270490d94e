"""`phri grinding stream --fast` throughput: today's loop against the loop before issue 14.4, in the same run.

Both replay the same unseen simulated episodes through the same 5 ms LSTM (the paper's default architecture,
``StateModel(model="lstm", channels="fz_n")``: hidden 64, dense 32, 7 features of fz_n; trained for only ``--iterations`` steps, since
the weights do not change the cost of a decision) with the stream command's live view attached, on one
core (the process is pinned, torch and numba on one thread):

* before: 1 ms blocks (7 samples), staleness judged on the host clock as well (a host stall in a replay
  faster than real time became a stale fault);
* now: ``FAST_BLOCK_S`` blocks (10 ms) and staleness on the sample clock only (``host_stale=False``), as
  ``stream --fast`` runs now. The decisions are the same: they do not depend on how the stream is cut.

Prints the speed of each (seconds of data per second, of wall time and of the process's CPU time: on a
machine shared with other work the wall figure drops with the load, the CPU figure is one whole core's),
their ratio, and the stale faults each gave. Target (issue 14.4): >= 20x real time on one core.

    python benchmarks/bench_stream_fast.py              # 4 episodes (about 34 s of data)
    python benchmarks/bench_stream_fast.py --episodes 2 --repeats 1
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import os
import time


def one_core_setup(doc: str, *, episodes: int, what: str):
    """The command line (``--episodes``, ``--iterations``, ``--repeats``), one core, one thread, and the
    benchmark's 5 ms LSTM: ``(args, model)``. Shared with bench_evaluate_online.py."""
    parser = argparse.ArgumentParser(description=doc.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=episodes, help=f"unseen episodes {what} (about 8.5 s of data each)")
    parser.add_argument("--iterations", type=int, default=100, help="training steps of the benchmark model")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each loop; the best is reported")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    from phri._threads import configure_threads

    configure_threads(1)
    from phri.grinding import simulate, window_dataset
    from phri.models import StateModel

    model = StateModel(model="lstm", channels="fz_n", model_params={"n_iterations": args.iterations}).fit_windows(
        window_dataset(simulate(n_episodes=4, seed=0), 5, n_windows=2000))
    return args, model


def main() -> None:
    args, model = one_core_setup(__doc__, episodes=4, what="replayed")
    from rich.console import Console
    from rich.live import Live

    from phri.cli.stream import _EmptyRun, _View
    from phri.grinding import simulate
    from phri.online import OnlineClassifier
    from phri.online.runner import FAST_BLOCK_S, run_stream
    from phri.sensors import RecordingReplay

    test = simulate(n_episodes=args.episodes, seed=1000)
    fs = test.sample_rate_hz
    loops = {"before (1 ms blocks, host-clock staleness)": (7, True),
             f"now ({1e3 * FAST_BLOCK_S:g} ms blocks, sample-clock staleness)": (round(FAST_BLOCK_S * fs), False)}
    print(f"{test.duration_s:.1f} s of data ({test.n_samples} samples, {args.episodes} unseen episodes), "
          f"5 ms LSTM ({model.n_timesteps_in_} samples), one core")
    results = {}
    for name, (block, host_stale) in loops.items():
        best = None
        for _ in range(args.repeats):
            clf = OnlineClassifier(model)
            clf = OnlineClassifier(model, fault_config=dataclasses.replace(clf.fault_config, host_stale=host_stale))
            view = _View(clf, "replay", realtime=False)
            with Live(view.table(_EmptyRun()), console=Console(file=io.StringIO()), auto_refresh=False) as live:
                start, cpu = time.perf_counter(), time.process_time()
                run = run_stream(clf, RecordingReplay(test, realtime=False, block_size=block), on_block=view.on_block(live))
                elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
            if best is None or cpu < best[1]:
                best = (elapsed, cpu, run.summary())
        elapsed, cpu, summary = best
        results[name] = (test.duration_s / elapsed, test.duration_s / cpu)
        print(f"{name:55s} {results[name][0]:6.1f} x real time by wall clock ({elapsed:.2f} s), {results[name][1]:6.1f} x "
              f"by CPU time ({cpu:.2f} s); {summary['n_decisions']} decisions, stale faults "
              f"{summary['fault_reasons'].get('stale', 0)}, path {clf.path_.name}")
    (before_wall, before_cpu), (now_wall, now_cpu) = results.values()
    print(f"ratio now / before: {now_wall / before_wall:.2f} (wall), {now_cpu / before_cpu:.2f} (CPU); "
          f"target >= 20x real time on one core: {'met' if now_cpu >= 20 else 'NOT met'} ({now_cpu:.1f}x CPU, "
          f"{now_wall:.1f}x wall, load average {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()
