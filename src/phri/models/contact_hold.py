"""The contact detector's robot-only learning held while its CUSUM holds evidence of a push.

While the CUSUM has not fired, the detector goes on learning its robot-only statistics (the residual's mean ``m``
over ``baseline_s``, its covariance ``C`` over ``noise_s``, the grinding ratios' regression over ``adapt_s``) from
every sample it does not call contact. A push that rises slowly (a hand loading the handle over tens to hundreds of
ms) is then partly learnt as robot-only grinding while its evidence accumulates: ``m`` follows the residual's shift,
``C`` widens with it, the statistic ``d2`` it is measured against shrinks, and the CUSUM ``S`` grows more slowly than
the push, or stops growing (a high threshold then never fires: a person pushing the tool whom the robot never
notices).

So, with ``learn_hold`` (a share of the CUSUM's threshold, 0: off), the robot-only learning pauses while ``S`` is
above that share of its threshold: the CUSUM then holds more evidence of a lasting change than robot-only grinding
gives it (the calibration's false-alarm level). If the CUSUM has not fired after ``learn_hold_s`` the learning resumes
whatever ``S`` is: a lasting change of the grinding itself (its ratios drifting) is still learnt, and the CUSUM,
measured against the statistics that learn it, falls back.
"""

from __future__ import annotations

from numba import njit

__all__ = ["hold"]


@njit(cache=True, nogil=True, inline="always")
def hold(S, h, held, share, limit_n):  # pragma: no cover - compiled
    """``(paused, held)``: whether this sample's robot-only learning pauses (``S`` above ``share`` of the threshold
    ``h`` for at most ``limit_n`` samples in a row) and the samples it has paused for so far (``held``)."""
    if share <= 0.0 or S <= share * h:
        return False, 0.0
    held += 1.0
    return held <= limit_n, held
