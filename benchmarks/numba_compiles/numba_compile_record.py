"""Records each numba compile of this process (numba 0.68 fires ``numba:compile`` only on a cache miss) and writes
them at exit to ``$NBPROF_DIR/compile_<pid>.json`` (default /tmp/numba-compiles): one row per compile,
``[kernel, seconds (with the kernels it compiled inside), seconds (its own), "compile", argument types, pid,
seconds since the process imported numba, depth (0: compiled from Python)]``."""
import atexit
import json
import os
import time

from numba.core import event

_T0 = time.perf_counter()
_rows = []
_stack = []


class _Listener(event.Listener):
    def on_start(self, ev):
        _stack.append([time.perf_counter(), 0.0])

    def on_end(self, ev):
        if not _stack:
            return
        t0, inner = _stack.pop()
        dt = time.perf_counter() - t0
        if _stack:
            _stack[-1][1] += dt
        data = ev.data if isinstance(ev.data, dict) else {}
        f = getattr(data.get("dispatcher"), "py_func", None)
        name = getattr(f, "__module__", "") + "." + getattr(f, "__qualname__", "?")
        _rows.append((name, round(dt, 4), round(dt - inner, 4), "compile", str(data.get("args")), os.getpid(),
                      round(t0 - _T0, 2), len(_stack)))


event.register("numba:compile", _Listener())


def _write():
    folder = os.environ.get("NBPROF_DIR", "/tmp/numba-compiles")
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, f"compile_{os.getpid()}.json"), "w") as fh:
        json.dump(_rows, fh)


atexit.register(_write)
