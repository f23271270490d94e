"""The per-length data of an experiment, computed once and cached: features, raw windows, both splits.

A table is up to 132 trainings over 11 window lengths; the windows and their
features depend only on the length, so :func:`prepare_length` computes them once
per length and writes one ``.npz`` that every training cell of that length reads
(:func:`load_length`). The file holds, for windows ``(n, C, T)`` of the
recording:

* ``features_f{k}`` - all 16 features of :data:`~phri.features.FEATURE_NAMES`
  per frame, ``(n, 16, k)`` (:class:`~phri.features.FrameFeatures`, ``n_frames=k``);
  ``features_f1`` is always there (feature selection reads it);
* ``raw`` - the raw samples of the feature channel(s), float32 ``(n, c, T)``
  (the raw-signal LSTM and MiniRocket read these);
* ``y``, ``episode``, ``start`` (each window's first sample in the recording: a model that
  reads longer context finds its instants there);
* ``train_paper``/``test_paper`` (:func:`~phri.windows.shuffled_split`, the
  paper's shuffled 3:1) and ``train_episode``/``test_episode``
  (:func:`~phri.windows.episode_split`, disjoint episodes).

A column subset of ``features_f{k}`` equals what ``FrameFeatures(features=subset)``
computes (each feature is computed on its own), so a cell that slices it trains
exactly the network a :class:`~phri.models.StateModel` would.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from phri._atomic import atomic_path
from phri.features import FEATURE_NAMES, FrameFeatures
from phri.windows import PROTOCOLS, WindowSet, split_indices

__all__ = ["PROTOCOLS", "prepare_length", "load_length", "split_indices"]



def prepare_length(windows: WindowSet, path: str | os.PathLike, *, n_frames: Sequence[int] = (1,),
                   channels: str | Sequence[str] = "fz_n", seed: int = 0, meta: dict[str, Any] | None = None) -> Path:
    """Compute features (per ``n_frames``), raw channel windows and both splits of ``windows``; write ``path``."""
    names = list(windows.channels)
    wanted = [channels] if isinstance(channels, str) else list(channels)
    arrays: dict[str, np.ndarray] = {}
    for k in sorted(set(n_frames) | {1}):
        arrays[f"features_f{k}"] = FrameFeatures(n_frames=k, channels=channels, channel_names=names,
                                                 sample_rate_hz=windows.sample_rate_hz).fit_transform(windows.X)
    arrays["raw"] = np.ascontiguousarray(windows.X[:, [names.index(c) for c in wanted], :], dtype=np.float32)
    arrays["y"] = np.asarray(windows.y)
    arrays["episode"] = np.asarray(windows.episode)
    arrays["start"] = np.asarray(windows.start)
    for protocol in PROTOCOLS:
        arrays[f"train_{protocol}"], arrays[f"test_{protocol}"] = split_indices(windows, protocol, seed=seed)
    info = {"window_ms": windows.window_ms, "sample_rate_hz": windows.sample_rate_hz, "channels": wanted,
            "feature_names": list(FEATURE_NAMES), "label_names": list(windows.label_names or ()),
            "n_windows": int(windows.n_windows), "n_timesteps": int(windows.n_timesteps), "split_seed": seed,
            **(meta or {})}
    arrays["info"] = np.array(json.dumps(info))
    with atomic_path(path, overwrite=True) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    return Path(path)


def load_length(path: str | os.PathLike, keys: Sequence[str] | None = None
                ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays (all, or only ``keys``) and the info dict written by :func:`prepare_length`.

    Never unpickles: a file that is not such a cache (a pickle, a truncated or foreign file) is a
    :class:`~phri.errors.PhriInputError` naming it.
    """
    import zipfile

    from phri.errors import PhriInputError

    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files if k != "info" and (keys is None or k in keys)}
            info = json.loads(str(data["info"]))
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise PhriInputError("cache", str(path), f"a feature cache .npz written by phri (delete it to recompute; "
                             f"{type(exc).__name__})") from None
    return arrays, info
