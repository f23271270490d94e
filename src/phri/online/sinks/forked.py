"""The processes a sink forks beside the stream (the live view's, the UDP feed's sender): how each leaves the
stream's core and signals alone, and how the stream ends it.

A sink that would cost the decision thread a system call or a formatter per decision forks a process
when it opens and hands it the work through shared memory. Such a process must never compete with the
decision thread for its core nor inherit what belongs to the stream: right after the fork the stream
moves it to the CPUs the stream is not pinned to (on any, if the stream is not pinned: pin the stream
first, then open its sinks) and out of a real-time scheduling class it inherited (:func:`settle_child`:
a busy loop in SCHED_FIFO would lock its core); the process itself (:func:`detach_from_stream`)
ignores Ctrl-C (the stream closes its sinks) and freezes the objects it inherited (``gc.freeze``: their
pages stay shared, not copied). :func:`end_process` waits for it, and kills it
if it does not finish.
"""

from __future__ import annotations

import gc
import os
import signal
import time

__all__ = ["can_fork", "detach_from_stream", "end_process", "other_cores", "settle_child"]


def can_fork() -> bool:
    """Whether this host can fork a sink's process (Linux, macOS)."""
    return hasattr(os, "fork")


def other_cores() -> set[int]:
    """The CPUs this process is not pinned to (empty: not pinned, or a host that cannot say)."""
    if not hasattr(os, "sched_getaffinity"):
        return set()
    return set(range(os.cpu_count() or 1)) - os.sched_getaffinity(0)


def _leave_real_time(pid: int) -> None:
    if hasattr(os, "sched_setscheduler"):
        try:  # a real-time class inherited from the decision thread is not a sink process's
            os.sched_setscheduler(pid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


def settle_child(pid: int, *, real_time_below: bool = False) -> None:
    """From the stream's side, right after the fork: move child ``pid`` to the CPUs the stream is not pinned to
    (if there are any: on the decision thread's core it costs the decision thread's tail,
    benchmarks/bench_view_process.py) and out of a real-time class. The stream does it, not the child: a child
    forked by a SCHED_FIFO decision thread shares its core and priority, so it could not run until the stream
    blocks. ``real_time_below``: a child that never busy-waits keeps a real-time class one priority below the
    stream's (the UDP feed's sender: the controller's path), where the stream has one."""
    policy = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else None
    if real_time_below and policy in (getattr(os, "SCHED_FIFO", None), getattr(os, "SCHED_RR", None)):
        priority = max(os.sched_getparam(0).sched_priority - 1, os.sched_get_priority_min(policy))
        try:
            os.sched_setscheduler(pid, policy, os.sched_param(priority))
        except OSError:
            _leave_real_time(pid)
    else:
        _leave_real_time(pid)
    others = other_cores()
    if others:
        try:
            os.sched_setaffinity(pid, others)
        except OSError:  # none of them in this process's cpuset: stay where the stream may run
            pass


def detach_from_stream(*, nice: int, real_time: bool = False) -> None:
    """In a sink's forked process, first thing: Ctrl-C ignored, the inherited objects frozen, ``nice`` added to
    its niceness, and out of a real-time class unless ``real_time`` (its cores and class are
    :func:`settle_child`'s, set by the stream)."""
    gc.freeze()  # the stream's objects, inherited: never traversed here, so their pages stay shared
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the stream's: it closes the sink
    if not real_time:
        _leave_real_time(0)
    if nice:
        os.nice(nice)


def end_process(pid: int, *, timeout_s: float = 10.0) -> None:
    """Wait for the forked process ``pid`` to exit; kill it if it has not within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    try:
        while os.waitpid(pid, os.WNOHANG) == (0, 0):
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                break
            time.sleep(0.01)
    except ChildProcessError:  # reaped already (SIGCHLD ignored by the program)
        pass
