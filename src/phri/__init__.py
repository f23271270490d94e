"""phri: a toolkit for physical human-robot interaction.

Two systems, one data type at the centre (:class:`~phri.recording.Recording`):

* collaborative grinding state recognition (:mod:`phri.grinding`);
* human intention estimation (:mod:`phri.intent`).

The names below are imported on first use (PEP 562), so ``import phri`` and the
command line's ``--help`` do not load numpy and numba.
"""

from __future__ import annotations

from phri._lazy import lazy_names

from phri.errors import PhriInputError

__version__ = "0.1.0"

_LAZY = {"Recording": "phri.recording", "UNLABELLED": "phri.recording", "WRENCH_CHANNELS": "phri.recording",
         "WindowSet": "phri.windows", "make_windows": "phri.windows", "sample_windows": "phri.windows",
         "episode_split": "phri.windows", "shuffled_split": "phri.windows"}

__all__ = ["PhriInputError", "Recording", "WindowSet", "UNLABELLED", "WRENCH_CHANNELS", "make_windows",
           "sample_windows", "episode_split", "shuffled_split", "__version__"]

__getattr__, __dir__ = lazy_names("phri", globals(), _LAZY)
