"""Compiled kernels that take any layout of their windows: one compile per dtype, not per layout.

numba compiles a kernel once per argument type at its first call with that type, and an array's type carries its
layout (C, F or A: strided) and whether it is read-only. A batch kernel reached with windows as the callers have them
(a contiguous batch, a channel slice, a transposed or read-only view) then compiled up to five times for one logic
(docs/testing.md, "Measured: numba compiles"). :func:`any_layout_kernel` compiles the kernel at its first call with
float32 (float64) windows for every layout of float32 (float64) windows at once - a read-only strided array, which
each of them converts to without a copy - and only then: a process that never calls it compiles nothing at import.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit, types

#: the dtypes of the windows such a kernel takes (callers convert others to float64: the kernels read values as float64)
WINDOW_DTYPES = {np.dtype(np.float32): types.float32, np.dtype(np.float64): types.float64}


def any_layout_kernel(py_func: Callable, ndim: int, rest: tuple, **options) -> Callable:
    """``py_func(windows, *args)`` compiled (``njit(cache=True, **options)``) once per dtype of ``windows``
    (``ndim``-dimensional, float32 or float64, any layout), with ``rest`` the numba types of the other arguments
    as the callers pass them (keep them exact: a kernel called inside it would otherwise compile once more).
    Called only from Python."""
    compiled: dict = {}

    def call(windows, *args):
        kernel = compiled.get(windows.dtype)
        if kernel is None:
            if windows.dtype not in WINDOW_DTYPES:
                raise TypeError(f"{py_func.__name__}: windows of dtype {windows.dtype}, expected float32 or float64")
            any_layout = types.Array(WINDOW_DTYPES[windows.dtype], ndim, "A", readonly=True)
            kernel = compiled[windows.dtype] = njit([types.void(any_layout, *rest)], cache=True, **options)(py_func)
        return kernel(windows, *args)

    call.__name__, call.__doc__, call.py_func = py_func.__name__, py_func.__doc__, py_func
    call.compiled = compiled          # dtype -> the dispatcher compiled for it (one signature each)
    return call
