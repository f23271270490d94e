"""Running the online loop real-time: the garbage collector kept out of it, and the OS asked for a core.

A 1 ms decision period leaves no room for a full garbage collection (tens of milliseconds with torch and numba
loaded, more on a loaded machine), for the scheduler giving the core to another job, or for a page fault on
memory swapped out. :func:`gc_paused` freezes what was allocated so far (start-up: the model, numba, torch)
out of the collector's sight and turns automatic collection off for the loop; the loop then collects the
youngest generation itself when it has time (between blocks, while nothing arrived), and freezes again after
its warm-up (:func:`freeze_after_warm_up`). :func:`realtime` (``phri stream --rt``) pins the process to a core,
asks for ``SCHED_FIFO`` (root or ``CAP_SYS_NICE``) and locks its memory (``mlockall``: root or
``CAP_IPC_LOCK``, or a large enough ``RLIMIT_MEMLOCK``), each as far as the OS grants it, and puts everything
back afterwards; :func:`in_effect` reads back from the OS what is in effect now (the stream summary's
``real_time`` entry). See docs/online.md, "Running real-time".
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import gc
import os
import sys
from collections.abc import Iterator

from phri.errors import PhriInputError

__all__ = ["MODES", "RealtimeSettings", "collect_when_idle", "freeze_after_warm_up", "gc_paused", "in_effect",
           "realtime", "realtime_priority"]

#: ``RealtimeSettings.mode``: ``off`` (change nothing), ``on`` (ask; a one-line notice for what was refused, and go
#: on), ``required`` (ask; refuse to run - ``PhriInputError`` - unless SCHED_FIFO and the memory lock were granted).
MODES = ("off", "on", "required")
#: Blocks after which the stream loop freezes the objects of its warm-up (compiled kernels' first calls, buffers).
WARM_UP_BLOCKS = 200
_MCL_CURRENT, _MCL_FUTURE = 1, 2  # <sys/mman.h> on x86 and ARM Linux


@dataclasses.dataclass(frozen=True)
class RealtimeSettings:
    """What :func:`realtime` asks the OS for.

    Examples
    --------
    >>> RealtimeSettings(mode="on", cpu=1).priority
    50
    >>> RealtimeSettings(mode="always")
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: mode: got 'always', expected one of ['off', 'on', 'required']
    """

    mode: str = "off"
    cpu: int | None = None  # the core to pin to (default: the last one this process may use)
    priority: int = 50      # SCHED_FIFO priority, 1-99
    lock_memory: bool = True

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise PhriInputError("mode", self.mode, f"one of {list(MODES)}")
        if self.cpu is not None and (isinstance(self.cpu, bool) or not isinstance(self.cpu, int) or self.cpu < 0):
            raise PhriInputError("cpu", self.cpu, "a core number (0, 1, ...)")
        if isinstance(self.priority, bool) or not isinstance(self.priority, int) or not 1 <= self.priority <= 99:
            raise PhriInputError("priority", self.priority, "a SCHED_FIFO priority in 1-99")


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """Inside: no automatic garbage collection; what existed before is frozen (never scanned again).

    >>> import gc
    >>> with gc_paused():
    ...     gc.isenabled()
    False
    >>> gc.isenabled()
    True
    """
    was_enabled = gc.isenabled()
    gc.freeze()  # no collection first: the source may already be streaming, and a full one takes 0.1-1 s
    gc.disable()
    try:
        yield
    finally:
        gc.unfreeze()
        if was_enabled:
            gc.enable()


def freeze_after_warm_up() -> None:
    """Move what the warm-up allocated (inside :func:`gc_paused`) out of the collector's sight as well."""
    if not gc.isenabled():
        gc.collect(0)
        gc.freeze()


def collect_when_idle() -> None:
    """Collect the youngest generation (a few microseconds): call it when the loop waits for data anyway."""
    if not gc.isenabled():
        gc.collect(0)


def realtime_priority(*, cpu: int | None = None, priority: int = 50) -> dict:
    """Pin this process to ``cpu`` (default: the last one it may use) and ask for ``SCHED_FIFO`` at ``priority``.

    Returns what was granted (``{"cpu": ..., "sched_fifo": True/False, "why": ...}``); never raises: without the
    privilege the loop still runs, at normal priority.
    """
    granted: dict = {"cpu": None, "sched_fifo": False, "why": ""}
    try:
        cpus = sorted(os.sched_getaffinity(0))
        target = cpus[-1] if cpu is None else int(cpu)
        os.sched_setaffinity(0, {target})
        granted["cpu"] = target
    except (AttributeError, OSError, ValueError) as exc:
        granted["why"] = f"affinity: {exc}"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        granted["sched_fifo"] = True
    except (AttributeError, OSError, ValueError) as exc:
        granted["why"] = (granted["why"] + "; " if granted["why"] else "") + f"SCHED_FIFO: {exc}"
    return granted


def _memlock_kb() -> int | None:
    """Locked memory of this process (``VmLck``), kB; ``None`` where the OS does not say."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmLck:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


def in_effect() -> dict:
    """What is in effect for this process now, read back from the OS (JSON-ready).

    >>> sorted(in_effect())
    ['cpus', 'gc', 'gc_frozen_objects', 'memory_locked_kb', 'priority', 'scheduler']
    """
    out: dict = {"scheduler": None, "priority": None, "cpus": None, "memory_locked_kb": _memlock_kb(),
                 "gc": "automatic" if gc.isenabled() else "paused", "gc_frozen_objects": gc.get_freeze_count()}
    if hasattr(os, "sched_getscheduler"):
        policy = os.sched_getscheduler(0)
        names = {getattr(os, n): n for n in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH", "SCHED_IDLE")
                 if hasattr(os, n)}
        out["scheduler"] = names.get(policy, str(policy))
        out["priority"] = os.sched_getparam(0).sched_priority
    if hasattr(os, "sched_getaffinity"):
        out["cpus"] = sorted(os.sched_getaffinity(0))
    return out


def _mlockall() -> str:
    """Lock all memory, now and future; ``""`` on success, else why not."""
    if not sys.platform.startswith("linux"):
        return "mlockall: Linux only"
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
        return f"mlockall: {os.strerror(ctypes.get_errno())}"
    return ""


def _munlockall() -> None:
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).munlockall()


@contextlib.contextmanager
def realtime(settings: RealtimeSettings) -> Iterator[dict]:
    """Inside: this process pinned to a core, at ``SCHED_FIFO``, its memory locked, as far as granted.

    Yields what was granted: ``{"mode", "cpu", "sched_fifo", "memory_locked", "refused"}`` (``refused``: one
    line, empty when everything asked for was granted). ``mode="required"`` raises
    :class:`~phri.errors.PhriInputError` (nothing left changed) unless SCHED_FIFO and (with ``lock_memory``)
    the memory lock were granted. On the way out the scheduler, the affinity and the memory lock are put back.
    """
    granted = {"mode": settings.mode, "cpu": None, "sched_fifo": False, "memory_locked": False, "refused": ""}
    if settings.mode == "off":
        yield granted
        return
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    policy = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else None
    param = os.sched_getparam(0) if hasattr(os, "sched_getparam") else None
    got = realtime_priority(cpu=settings.cpu, priority=settings.priority)
    why = [got["why"]] if got["why"] else []
    granted.update(cpu=got["cpu"], sched_fifo=got["sched_fifo"])
    if settings.lock_memory:
        failed = _mlockall()
        granted["memory_locked"] = not failed
        if failed:
            why.append(failed)
    granted["refused"] = "; ".join(why)
    try:
        if settings.mode == "required" and (not granted["sched_fifo"] or
                                            (settings.lock_memory and not granted["memory_locked"])):
            raise PhriInputError("--rt", "required", f"SCHED_FIFO and locked memory (refused: {granted['refused']}; "
                                 "run as root or with CAP_SYS_NICE and CAP_IPC_LOCK, or use --rt on)")
        yield granted
    finally:
        if granted["memory_locked"]:
            _munlockall()
        if granted["sched_fifo"] and policy is not None:
            os.sched_setscheduler(0, policy, param)
        if affinity is not None:
            os.sched_setaffinity(0, affinity)
