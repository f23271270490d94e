"""How many threads phri's numeric libraries use: set once, deliberately.

Torch's default intra-op thread count, and OpenMP/MKL/numba's, is every CPU the
process can see, in every process. Inside a process pool, beside another job or
with hyper-threads, that oversubscribes the cores (the issue that asked for this
measured a 300-step ``phri grinding train`` at 157 s with torch's default beside
other work, 33 s with one thread; ``benchmarks/bench_threads.py`` measures the
ratio on your machine). So phri chooses:

* a pool worker (``worker=True``): **one** thread, the pool supplies the parallelism;
* otherwise: the number of **physical cores** the process may run on (hyper-threads
  add nothing to dense float work and slow it through cache contention);
* overridden by an explicit ``n``, by ``phri --threads N`` (which calls
  :func:`configure_threads`), or by the ``PHRI_THREADS`` environment variable;
  an ``OMP_NUM_THREADS`` you exported is taken as your choice too.

Libraries not imported yet are told through ``OMP_NUM_THREADS``,
``MKL_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` and ``NUMBA_NUM_THREADS`` (read when they
load; child processes inherit them); those already imported are told directly.
Nothing heavy is imported here, so calling it costs a CLI's start-up nothing.

Examples
--------
>>> from phri._threads import configure_threads
>>> configure_threads(1)
1
>>> configure_threads(worker=True)
1
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from phri.errors import PhriInputError

__all__ = ["THREADS_ENV", "configure_threads", "physical_cores"]

THREADS_ENV = "PHRI_THREADS"
_LIBRARY_ENVS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")


def _usable_cpus() -> list[int]:
    """Logical CPUs this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def physical_cores() -> int:
    """Physical cores among the CPUs this process may use (hyper-thread siblings counted once); >= 1.

    Read from Linux's CPU topology; where that is absent, the usable logical CPU count.
    """
    cpus = _usable_cpus()
    cores = set()
    for cpu in cpus:
        siblings = Path(f"/sys/devices/system/cpu/cpu{cpu}/topology/thread_siblings_list")
        try:
            cores.add(siblings.read_text().strip())
        except OSError:
            return max(len(cpus), 1)
    return max(len(cores), 1)


def _parse(value: object, field: str) -> int:
    try:
        n = int(str(value).strip())
    except ValueError:
        n = 0
    if isinstance(value, bool) or n < 1:
        raise PhriInputError(field, value, "a positive whole number of threads")
    return n


def configure_threads(n: int | None = None, *, worker: bool = False) -> int:
    """Set the thread count of torch, numba, OpenMP, MKL and OpenBLAS; returns the count chosen.

    ``n`` wins when given; else a pool worker (``worker=True``) gets 1; else
    ``$PHRI_THREADS``; else an exported ``$OMP_NUM_THREADS``; else the physical
    core count (:func:`physical_cores`).
    Safe to call more than once (the last call wins for torch and numba; the
    environment variables only reach libraries loaded after the first call).
    """
    if n is not None:
        chosen = _parse(n, "threads")
    elif worker:
        chosen = 1
    elif os.environ.get(THREADS_ENV, "").strip():
        chosen = _parse(os.environ[THREADS_ENV], THREADS_ENV)
    elif os.environ.get("OMP_NUM_THREADS", "").strip():
        chosen = _parse(os.environ["OMP_NUM_THREADS"], "OMP_NUM_THREADS")
    else:
        chosen = physical_cores()
    numba = sys.modules.get("numba")
    for var in _LIBRARY_ENVS:
        if var == "NUMBA_NUM_THREADS" and numba is not None:
            # numba re-reads this variable at every compile and refuses a value other than the size its thread
            # pool was launched with: once numba is loaded, only set_num_threads below may change its count
            continue
        os.environ[var] = str(chosen)
    if numba is not None:
        # numba's pool is sized when it loads (NUMBA_NUM_THREADS then); it can only shrink below that
        numba.set_num_threads(max(1, min(chosen, numba.config.NUMBA_NUM_THREADS)))
    threadpoolctl = sys.modules.get("threadpoolctl")
    if threadpoolctl is not None:            # BLAS/OpenMP pools numpy or scikit-learn already loaded
        threadpoolctl.threadpool_limits(chosen)
    # torch last: numba's OpenMP layer may share torch's libgomp and reset its count to numba's
    torch = sys.modules.get("torch")        # importing torch here would cost every caller its start-up
    if torch is not None:
        torch.set_num_threads(chosen)
    return chosen
