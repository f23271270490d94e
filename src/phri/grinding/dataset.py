"""The window data set of the paper: balanced ("homogenised") windows of length l.

Chen et al. cut their recordings into segments of l in {5, 10, 20, ..., 100} ms,
drop the invalid ones and balance the classes to 14,300 windows. Here each
window keeps its episode id, so train and test sets can also come from disjoint
episodes (:func:`phri.windows.episode_split`).
"""

from __future__ import annotations

from collections.abc import Sequence

from phri.recording import Recording
from phri.windows import WindowSet, sample_windows

__all__ = ["PAPER_N_WINDOWS", "PAPER_WINDOW_MS", "window_dataset"]

#: The 11 segment lengths of the paper, in ms.
PAPER_WINDOW_MS: tuple[int, ...] = (5, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100)
#: The paper's data set size after balancing.
PAPER_N_WINDOWS = 14_300


def window_dataset(recording: Recording, window_ms: float, *, n_windows: int = PAPER_N_WINDOWS, seed: int = 0,
                   channels: Sequence[str] | None = None, labelling: str = "pure", balance: bool = True) -> WindowSet:
    """Balanced windows of ``window_ms`` drawn from ``recording`` (see :func:`phri.windows.sample_windows`).

    With ``labelling="pure"`` (default) windows that straddle a state change are
    dropped; ``labelling="last"`` labels by the newest sample instead (online use).
    The recording's metadata, including the simulator config and seed, travels
    in ``WindowSet.metadata["recording"]``.

    >>> from phri.grinding import simulate
    >>> ws = window_dataset(simulate(n_episodes=3, seed=0), 5, n_windows=500)
    >>> ws.X.shape, sorted(set(ws.class_counts().values()))
    ((500, 6, 35), [100])
    """
    return sample_windows(recording, window_ms, n_windows, seed=seed, balance=balance, channels=channels,
                          labelling=labelling)
