"""Small compiled linear algebra that allocates nothing: for kernels on the 1 kHz decision path.

>>> import numpy as np
>>> a, out = np.array([[0.0, 2.0], [4.0, 0.0]]), np.zeros((2, 2))
>>> invert_into(a.copy(), out); out.tolist()
[[0.0, 0.25], [0.5, 0.0]]
"""

from __future__ import annotations

from numba import njit

__all__ = ["invert_into", "quadratic_form", "weighted_trace"]


@njit(cache=True, nogil=True)
def invert_into(A, out):  # pragma: no cover - compiled
    """``out = inv(A)`` by Gauss-Jordan elimination with partial pivoting, in place (``A`` is overwritten)."""
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0
    for col in range(n):
        p = col
        for r in range(col + 1, n):
            if abs(A[r, col]) > abs(A[p, col]):
                p = r
        if p != col:
            for j in range(n):
                A[col, j], A[p, j] = A[p, j], A[col, j]
                out[col, j], out[p, j] = out[p, j], out[col, j]
        inv_pivot = 1.0 / A[col, col]
        for j in range(n):
            A[col, j] *= inv_pivot
            out[col, j] *= inv_pivot
        for r in range(n):
            if r != col:
                f = A[r, col]
                if f != 0.0:
                    for j in range(n):
                        A[r, j] -= f * A[col, j]
                        out[r, j] -= f * out[col, j]


@njit(cache=True, nogil=True, inline="always")
def quadratic_form(A, v):  # pragma: no cover - compiled
    """``v^T A v`` (a whitened squared distance where ``A`` is an inverse covariance)."""
    out = 0.0
    for i in range(v.size):
        acc = 0.0
        for j in range(v.size):
            acc += A[i, j] * v[j]
        out += v[i] * acc
    return out


@njit(cache=True, nogil=True, inline="always")
def weighted_trace(w, o, A):  # pragma: no cover - compiled
    """``sum_j w[o + j] A_jj`` over ``A``'s diagonal (a diagonal quadratic form's mean under the covariance ``A``;
    the weights read in place at offset ``o``: no slice per call)."""
    out = 0.0
    for j in range(A.shape[0]):
        out += w[o + j] * A[j, j]
    return out
