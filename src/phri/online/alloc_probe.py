"""What a repeated step allocates, as Python's allocator sees it: the measure behind "allocation-free".

:func:`allocations` runs ``step`` ``n`` times with the garbage collector off and reports, beside the same
loop around an empty step (the probe's own overhead, subtracted):

* ``net_blocks``: ``sys.getallocatedblocks()`` after minus before - memory blocks still held (a growing
  list, a cached object, a leak);
* ``net_bytes`` / ``peak_bytes``: :mod:`tracemalloc`'s traced memory after minus before, and its peak
  above the start - the largest amount allocated at once inside the loop, transient objects included
  (a step that makes one 200-byte object per call and frees it shows ``peak_bytes`` ~200 and
  ``net_bytes`` 0; one that keeps it shows ``net_bytes`` ~200 ``n``).

Not seen: memory from the C allocator directly (numba's runtime wraps every array argument of a compiled
call in a small record it mallocs and frees during the call; see docs/online.md, "What allocation-free
covers"), and objects served from CPython's free lists (floats, small tuples), which reuse memory
already traced.
"""

from __future__ import annotations

import gc
import sys
import tracemalloc
from collections.abc import Callable

__all__ = ["allocations"]


def _loop(step: Callable[[], object], n: int) -> tuple[int, int, int]:
    for _ in range(min(n, 50)):  # free lists and caches filled before counting
        step()
    tracemalloc.start()
    try:
        blocks = sys.getallocatedblocks()
        start, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for _ in range(n):
            step()
        now, peak = tracemalloc.get_traced_memory()
        return sys.getallocatedblocks() - blocks, now - start, peak - start
    finally:
        tracemalloc.stop()


def allocations(step: Callable[[], object], n: int = 1000) -> dict[str, int]:
    """``step()`` ``n`` times: blocks and bytes still held after, the transient peak (above an empty loop's).

    >>> kept = []
    >>> allocations(lambda: kept.append(object()), 1000)["net_blocks"] >= 1000
    True
    >>> allocations(lambda: bytes(100_000), 1000)["peak_bytes"] > 90_000    # transient: seen at its peak
    True
    >>> allocations(lambda: None, 1000)["peak_bytes"] < 4096                 # an empty step: nothing of its own
    True

    tracemalloc sees every thread: another thread that allocates during the loops (a test runner's messenger, a
    server's) adds its bytes to ``peak_bytes``; measure in a quiet process.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        base = _loop(lambda: None, n)
        got = _loop(step, n)
    finally:
        if was_enabled:
            gc.enable()
    return {"n": n, "net_blocks": got[0] - base[0], "net_bytes": got[1] - base[1],
            "peak_bytes": max(0, got[2] - base[2])}
