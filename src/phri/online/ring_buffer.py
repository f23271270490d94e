"""A fixed-length ring buffer of the newest samples, read as one contiguous window.

The online classifier keeps the model's window of the stream here. Each sample is
written twice, at ``i`` and ``i + n_timesteps`` of a buffer twice the window long,
so that the newest window is always the contiguous slice ``[head, head + T)``: a
read is a view, with no copy and no wrap-around arithmetic. Appending is compiled and
allocates nothing (:meth:`RingBuffer.extend_range`: rows of a caller's buffer, no slice).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from phri.errors import PhriInputError

__all__ = ["RingBuffer"]

_HEAD, _SEEN = 0, 1  # the state array: position of the oldest sample of the window, samples seen


@njit(cache=True, nogil=True)
def _extend(buf, state, samples, start, stop):  # pragma: no cover - compiled
    """Rows ``start:stop`` of ``samples`` ``(n, channels)`` into ``buf`` ``(channels, 2 T)``, oldest first."""
    T = buf.shape[1] // 2
    h = state[_HEAD]
    first = max(start, stop - T)  # older rows would be overwritten in this same call
    for i in range(first, stop):
        for j in range(buf.shape[0]):
            v = samples[i, j]
            buf[j, h] = v
            buf[j, h + T] = v
        h = h + 1 if h + 1 < T else 0
    state[_HEAD] = h
    state[_SEEN] += stop - start


class RingBuffer:
    """The newest ``n_timesteps`` samples of ``n_channels`` channels.

    Samples go in as ``(n_samples, n_channels)`` (the recording convention); the
    window comes out as ``(n_channels, n_timesteps)``, oldest sample first (the window
    convention). Memory is O(``n_timesteps``), an append O(1) per sample.

    Examples
    --------
    >>> import numpy as np
    >>> rb = RingBuffer(3, 2)
    >>> rb.extend(np.arange(10.0).reshape(5, 2))
    >>> rb.window().tolist()
    [[4.0, 6.0, 8.0], [5.0, 7.0, 9.0]]
    >>> rb.n_seen, rb.is_full
    (5, True)
    """

    def __init__(self, n_timesteps: int, n_channels: int, *, dtype=np.float32):
        for name, value in (("n_timesteps", n_timesteps), ("n_channels", n_channels)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise PhriInputError(name, value, "a positive whole number")
        self.n_timesteps = int(n_timesteps)
        self.n_channels = int(n_channels)
        self._buf = np.zeros((self.n_channels, 2 * self.n_timesteps), dtype=dtype)  # (channels, 2 T)
        self._state = np.zeros(2, dtype=np.int64)  # head, n_seen

    def reset(self) -> None:
        self._buf[:] = 0
        self._state[:] = 0

    @property
    def n_seen(self) -> int:
        """Samples appended since the start (or the last :meth:`reset`)."""
        return int(self._state[_SEEN])

    @property
    def is_full(self) -> bool:
        return bool(self._state[_SEEN] >= self.n_timesteps)

    def extend(self, samples: np.ndarray) -> None:
        """Append ``samples`` ``(n, n_channels)``, oldest first."""
        self.extend_range(samples, 0, samples.shape[0])

    def extend_range(self, samples: np.ndarray, start: int, stop: int) -> None:
        """Append rows ``start:stop`` of ``samples`` ``(n, n_channels)``, oldest first; allocates nothing."""
        _extend(self._buf, self._state, samples, start, stop)

    def append(self, sample: np.ndarray) -> None:
        """Append one sample ``(n_channels,)``."""
        self.extend_range(np.asarray(sample)[None], 0, 1)

    def window(self) -> np.ndarray:
        """The newest ``n_timesteps`` samples ``(n_channels, n_timesteps)``, oldest first (a read-only view)."""
        h = int(self._state[_HEAD])
        view = self._buf[:, h:h + self.n_timesteps]
        view.flags.writeable = False
        return view
