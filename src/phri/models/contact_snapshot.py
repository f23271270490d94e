"""The contact detector's robot-only statistics from before a gate spell, and the check that returns to them.

While the gate is on (the state model says idle or cutting in, and for ``holdoff_s`` after) the detector learns its
robot-only statistics (the grinding ratios, the residual's mean and covariance) at the fast rate and claims no
contact: a new pass's ratios must be learnt within its plunge. Where the state model's idle is wrong - under a push
that unloads the sensor - the spell learns the *person's* wrench as robot-only grinding. When the push ends, the
grinding alone is then a lasting shift from those statistics, the detector enters a contact, and with its statistics
frozen in contact nothing ends it until the gate lifts it (measured: 0.7-6.7 s on the independent process,
docs/models.md, "the held false contact").

The statistics of before the spell were learnt on the pass's own grinding at the slow rates. A wrench that they
explain as robot-only (their whitened statistic below the release level) carries no person's force, whatever the
spell learnt: a push adds lateral force and lever-arm torques off the grinding's line ``y = b fz + c`` under any
pass's ratios. So a snapshot is taken as a spell begins and the residual under it is followed; once it has been
robot-only for the release time, a held contact ends, or the CUSUM about to enter one is reset, and the snapshot's
statistics are restored (the spell's are the push's). The snapshot expires after ``noise_s`` of robot-only learning outside the gate
(the present statistics then rest on ungated grinding), and a new spell takes a new one only once it has.

Layout of the state array ``snap`` (:data:`SIZE`): valid, ungated samples learnt since, samples robot-only under it,
the gate's hold at the previous sample; then ``b`` (5), ``c`` (5), the residual ``z`` under it (5), the mean ``m``
(5), ``C`` (25), ``C^-1`` (25) and the regression sums (``2 R``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from phri.models.contact_detector_config import _N, _R

__all__ = ["SIZE", "age", "line", "new_snapshot", "restore", "step", "take"]

_B, _C, _Z, _M = 4, 4 + _N, 4 + 2 * _N, 4 + 3 * _N
_CV = 4 + 4 * _N                    # C, then C^-1, then the sums
_CI = _CV + _N * _N
_REG = _CI + _N * _N
SIZE = _REG + 2 * _R


def new_snapshot() -> np.ndarray:
    """A detector's empty snapshot state (none taken).

    >>> new_snapshot().shape, float(new_snapshot()[0])
    ((100,), 0.0)
    """
    return np.zeros(SIZE)


@njit(cache=True, nogil=True, inline="always")
def line(reg, o, j):  # pragma: no cover - compiled
    """``(b, c, ok)``: component ``j``'s line ``y_j = b fz + c`` from the regression sums ``reg[o:o + R]``
    (``ok`` False while they hold no weight)."""
    w, su, suu = reg[o], reg[o + 1], reg[o + 2]
    if w <= 0:
        return 0.0, 0.0, False
    var = suu - su * su / w
    sy, suy = reg[o + 3 + j], reg[o + 3 + _N + j]
    b = (suy - su * sy / w) / var if var > 1e-6 * w else 0.0
    return b, (sy - b * su) / w, True


@njit(cache=True, nogil=True)
def take(snap, reg, o, z, m, C, Ci):  # pragma: no cover - compiled
    """The present statistics into ``snap`` (the band ``o`` the detector reads its ratios from)."""
    snap[0], snap[1], snap[2] = 1.0, 0.0, 0.0
    for j in range(_N):
        b, c, _ = line(reg, o, j)
        snap[_B + j], snap[_C + j] = b, c
        snap[_Z + j], snap[_M + j] = z[j], m[j]
        for i in range(_N):
            snap[_CV + _N * j + i], snap[_CI + _N * j + i] = C[j, i], Ci[j, i]
    for i in range(2 * _R):
        snap[_REG + i] = reg[i]


@njit(cache=True, nogil=True)
def step(snap, quick, may_take, reg, o, z, m, C, Ci, u, x, a_z, level, release_n):  # pragma: no cover - compiled
    """One sample (``x``: fz ``u``, then the five components) of the detector, its gate's hold ``quick``: a snapshot
    taken where a spell begins (``may_take``: warm and not in contact; none valid yet), the residual under it followed;
    returns True once ``release_n`` samples in a row outside the spell have had their whitened distance under it below
    ``level`` (the wrench is robot-only grinding by the statistics of before the spell)."""
    if quick and snap[3] < 0.5 and snap[0] < 0.5 and may_take:
        take(snap, reg, o, z, m, C, Ci)
    snap[3] = 1.0 if quick else 0.0
    if snap[0] < 0.5:
        return False
    for j in range(_N):
        snap[_Z + j] += a_z * (x[1 + j] - snap[_B + j] * u - snap[_C + j] - snap[_Z + j])
    if quick:
        return False
    d2 = 0.0
    for i in range(_N):
        acc = 0.0
        for j in range(_N):
            acc += snap[_CI + _N * i + j] * (snap[_Z + j] - snap[_M + j])
        d2 += (snap[_Z + i] - snap[_M + i]) * acc
    snap[2] = snap[2] + 1.0 if d2 < level else 0.0
    return snap[2] >= release_n


@njit(cache=True, nogil=True)
def age(snap, n):  # pragma: no cover - compiled
    """One sample of robot-only learning outside a spell; the snapshot expires after ``n`` of them."""
    if snap[0] > 0.5:
        snap[1] += 1.0
        if snap[1] >= n:
            snap[0] = 0.0


@njit(cache=True, nogil=True)
def restore(snap, reg, z, m, C, Ci):  # pragma: no cover - compiled
    """The snapshot's statistics back into the detector's arrays; the snapshot is spent."""
    for j in range(_N):
        z[j], m[j] = snap[_Z + j], snap[_M + j]
        for i in range(_N):
            C[j, i], Ci[j, i] = snap[_CV + _N * j + i], snap[_CI + _N * j + i]
    for i in range(2 * _R):
        reg[i] = snap[_REG + i]
    snap[0], snap[1], snap[2] = 0.0, 0.0, 0.0
