"""The release/stable arbiter fused after the network: the decided side changes only on a clear lead.

Physics and signal (docs/models.md, "the release/stable boundary"). In a pass the removal excess ``F/F* - 1``
decays towards 0 with the embedding's time constant ``tau`` (0.2-1.4 s), and the labels call it deformation release
until the excess is below 0.10, stable cutting again only above 0.12 (``phri.grinding.labels``): the truth crosses
the boundary once per decay, slowly (0.02 of excess takes 0.1-0.3 s). The network's ``P(release)`` jitters near the
boundary from one 1 ms decision to the next (``|dP|`` p90 0.25-0.30 within 0.25 s of a true change, 60 validation
passes; at the ripple's rate), so an arg-max between the two flickers there: the errors are short spells (p50 2 ms,
p90 10 ms) at a true excess of 0.05-0.15. The arbiter keeps the previous decision's side (release or stable) unless
the other side's probability leads it by ``margin`` (0.4: a swing of +-0.2 in ``P(release)`` is one of +-0.4 in the
lead); every other class, and the first decision after another class, is the fused label as before. ``margin`` 0
is the arg-max (the rule before; a file saved without the setting).

The setting is plain JSON in the model file, beside the contact detector's (``contact_detector["release_arbiter"]``,
:func:`release_arbiter_spec`); :mod:`phri.online._update_kernel` applies it per decision.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numba import njit

from phri.config import config_from_mapping
from phri.errors import PhriInputError

__all__ = ["DEFAULT_MARGIN", "ReleaseArbiterConfig", "arbitrate", "release_arbiter_spec"]

#: The margin new model files get: the full width of the network's decision-to-decision jitter of ``P(release)``
#: at the boundary (+-0.2, measured on validation passes; docs/models.md).
DEFAULT_MARGIN = 0.4


@dataclasses.dataclass(frozen=True)
class ReleaseArbiterConfig:
    """``margin``: the probability lead the other side (release or stable cutting) needs over the previous
    decision's side to take over; 0 switches the arbiter off.

    Examples
    --------
    >>> cfg = ReleaseArbiterConfig(margin=0.4)
    >>> cfg.check(); ReleaseArbiterConfig.from_dict(cfg.to_dict()) == cfg
    True
    """

    margin: float = 0.0

    def check(self) -> None:
        if not (isinstance(self.margin, (int, float)) and np.isfinite(self.margin) and 0.0 <= self.margin <= 1.0):
            raise PhriInputError("release_arbiter.margin", self.margin, "a probability lead in [0, 1] (0: off)")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Any) -> ReleaseArbiterConfig:
        """A model file's ``release_arbiter`` mapping, each setting refused by name (:func:`~phri.config.config_from_mapping`)."""
        return config_from_mapping(cls, data, where="release_arbiter")


def release_arbiter_spec(spec: dict[str, Any] | None) -> ReleaseArbiterConfig:
    """The arbiter of a model file's fusion spec (its ``contact_detector`` mapping); off where it has none (a file
    saved before the arbiter, or without a detector)."""
    if not spec or "release_arbiter" not in spec:
        return ReleaseArbiterConfig()
    return ReleaseArbiterConfig.from_dict(spec["release_arbiter"])


@njit(cache=True, nogil=True)
def arbitrate(p, previous, phase, release, stable, margin):  # pragma: no cover - compiled
    """The class of a decision whose fused arg-max is ``phase``, the previous decision's class ``previous``: the
    previous side kept unless the other leads it by ``margin`` (both release/stable, else ``phase``).

    >>> p = np.array([0.0, 0.0, 0.55, 0.45, 0.0])
    >>> int(arbitrate(p, 3, 2, 2, 3, 0.4)), int(arbitrate(p, 3, 2, 2, 3, 0.0)), int(arbitrate(p, 1, 2, 2, 3, 0.4))
    (3, 2, 2)
    """
    if margin > 0.0 and phase != previous and (phase == release or phase == stable) \
            and (previous == release or previous == stable) and p[phase] - p[previous] < margin:
        return previous
    return phase
