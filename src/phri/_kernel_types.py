"""numba types for the compiled kernels that take any layout of one array: one compile per dtype, not per layout.

numba compiles a kernel once per argument type at its first call with that type, and an array's type carries its
layout (C, F or A: strided) and whether it is read-only. A batch kernel reached with windows as the caller has them
(a contiguous batch, a channel slice, a transposed or read-only view) then compiles up to five times for one logic
(docs/testing.md, "Measured: numba compiles"). A kernel given the explicit signatures :func:`any_layout_sigs` makes
compiles once per dtype (at import, or loaded from its cache there) and takes every layout of that dtype, as a
read-only strided array, without a copy.
"""

from __future__ import annotations

from numba import types

#: the dtypes a window kernel compiles for (other dtypes are converted to float64 at the boundary)
WINDOW_DTYPES = (types.float32, types.float64)


def any_layout(dtype, ndim: int) -> types.Array:
    """The type every ``ndim``-dimensional array of ``dtype`` converts to: strided ("A"), read-only."""
    return types.Array(dtype, ndim, "A", readonly=True)


def any_layout_sigs(ndim: int, *rest) -> list:
    """``void(any_layout(dtype, ndim), *rest)`` for each of :data:`WINDOW_DTYPES`: the explicit signatures of a kernel
    whose first argument is the windows and whose other arguments (``rest``, numba types) are the ones its callers
    pass (keep them exact: a callee compiled for another type would compile twice)."""
    return [types.void(any_layout(dtype, ndim), *rest) for dtype in WINDOW_DTYPES]
