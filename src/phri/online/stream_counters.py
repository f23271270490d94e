"""The online classifier's counters: samples, decisions, fault decisions and model-output faults of the stream.

They live in the classifier's int64 state array ``_cst`` (the layout of :mod:`phri.online._update_kernel`),
which its compiled bookkeeping advances in place; :class:`StreamCounters` reads them as properties.
"""

from __future__ import annotations

import numpy as np

from phri.online import _update_kernel as _uk

__all__ = ["StreamCounters"]


class StreamCounters:
    """The counters of a stream, read from ``self._cst`` (``(N_STATE,)`` int64, :mod:`phri.online._update_kernel`).

    A base class of :class:`~phri.online.classifier.OnlineClassifier`; zero after its ``reset()``.

    Examples
    --------
    >>> import numpy as np
    >>> from phri.online import _update_kernel
    >>> class Counted(StreamCounters):
    ...     def __init__(self):
    ...         self._cst = np.zeros(_update_kernel.N_STATE, dtype=np.int64)
    >>> c = Counted()
    >>> c._cst[_update_kernel.N_SEEN], c._cst[_update_kernel.N_DECISIONS] = 70, 10
    >>> c.n_samples_, c.n_decisions_, c.n_fault_decisions_, c.n_model_faults_
    (70, 10, 0, 0)
    """

    _cst: np.ndarray

    @property
    def n_samples_(self) -> int:
        """Samples received since the start (or the last ``reset``)."""
        return int(self._cst[_uk.N_SEEN])

    @property
    def n_decisions_(self) -> int:
        """Decisions made since the start (or the last ``reset``), fault decisions included."""
        return int(self._cst[_uk.N_DECISIONS])

    @property
    def n_fault_decisions_(self) -> int:
        """Fault decisions (``state == "fault"``) since the start (or the last ``reset``)."""
        return int(self._cst[_uk.N_FAULT_DECISIONS])

    @property
    def n_model_faults_(self) -> int:
        """Decisions where the model's probabilities were not finite (each a ``model_output`` fault)."""
        return int(self._cst[_uk.N_MODEL_FAULTS])
