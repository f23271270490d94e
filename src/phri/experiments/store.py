"""A run's folder: refused when it holds an older run, each finished cell written at once, resumed by settings.

``phri grinding reproduce --out-dir DIR`` calls :func:`open_out_dir` before any work:

* a new or empty ``DIR`` is taken;
* a ``DIR`` with anything in it is refused, unless ``overwrite`` (the files an earlier
  run wrote are removed first - ``run.json``, ``cells/``, results, markdown, every PNG
  and each scenario's folder - so no old figure stays beside new results; the feature
  cache ``DIR/cache`` is kept, its files are keyed by their settings) or ``resume``
  (the run in ``DIR`` must have the same settings, recorded in ``DIR/run.json``; a
  difference is an error naming the fields).

A :class:`CellStore` (``DIR/cells``) holds one JSON file per finished cell, keyed by a
hash of the cell (its settings, the cache file's name instead of its path): the sweep
writes each cell the moment it is done, and a resumed run takes the finished ones
from there instead of training them again, so a killed run loses only the cells in
flight (one per worker).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any

from phri.errors import PhriInputError
from phri.experiments.report import write_json

__all__ = ["CellStore", "cell_key", "open_out_dir", "RUN_FILE"]

RUN_FILE = "run.json"
CELLS_DIR = "cells"
CACHE_DIR = "cache"
#: What a reproduce run writes at the top of its folder (besides ``cells/`` and the scenario folders).
_OUTPUTS = (RUN_FILE, "results.json", "table*.md", "*.png")


def cell_key(cell: dict[str, Any]) -> str:
    """A stable hash of a cell's settings; the paths of cached inputs count by their file names only.

    >>> cell_key({"cache": "/a/length_5ms.npz", "seed": 0}) == cell_key({"cache": "/b/length_5ms.npz", "seed": 0})
    True
    """
    plain = {k: (Path(v).name if k in ("cache", "recording") and v else v) for k, v in cell.items()}
    return hashlib.sha256(json.dumps(plain, sort_keys=True, default=str).encode()).hexdigest()[:24]


class CellStore:
    """Finished cells of a run, one JSON file each under ``folder``."""

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)

    def _path(self, cell: dict[str, Any]) -> Path:
        return self.folder / f"{cell_key(cell)}.json"

    def get(self, cell: dict[str, Any]) -> dict[str, Any] | None:
        """The stored result of ``cell``, or ``None`` when it has not finished."""
        path = self._path(cell)
        return json.loads(path.read_text()) if path.exists() else None

    def put(self, cell: dict[str, Any], result: dict[str, Any]) -> Path:
        """Write ``result`` for ``cell`` (atomically: a kill during the write leaves no half file)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        return write_json(result, self._path(cell))

    def __len__(self) -> int:
        return len(list(self.folder.glob("*.json"))) if self.folder.is_dir() else 0


def _differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    """``path (old there, new now)`` for each leaf that differs; dicts by key, lists of dicts by position."""
    if isinstance(old, dict) and isinstance(new, dict):
        return [d for key in sorted(set(old) | set(new)) for d in _differences(old.get(key), new.get(key),
                                                                                f"{prefix}{key}.")]
    if (isinstance(old, list) and isinstance(new, list) and len(old) == len(new)
            and all(isinstance(v, dict) for v in old + new)):
        return [d for i, (a, b) in enumerate(zip(old, new)) for d in _differences(a, b, f"{prefix}{i}.")]
    return [] if old == new else [f"{prefix.rstrip('.')} ({old!r} there, {new!r} now)"]


def _remove_old_outputs(out: Path) -> None:
    for pattern in _OUTPUTS:
        for path in out.glob(pattern):
            if path.is_file():
                path.unlink()
    for path in out.iterdir():
        if path.is_dir() and path.name != CACHE_DIR and (path.name == CELLS_DIR or (path / "results.json").exists()):
            shutil.rmtree(path)


def open_out_dir(out_dir: str | os.PathLike, settings: dict[str, Any], *, overwrite: bool = False,
                 resume: bool = False) -> CellStore:
    """Check ``out_dir`` before any work (see the module docstring), record ``settings``; returns its cell store."""
    out = Path(out_dir)
    if overwrite and resume:
        raise PhriInputError("--overwrite", "with --resume", "one of them: --resume continues a run, --overwrite "
                             "replaces it")
    if out.exists() and not out.is_dir():
        raise PhriInputError("--out-dir", str(out), "a folder (this is a file)")
    settings = json.loads(json.dumps(settings, default=str))          # as it reads back from run.json
    taken = out.is_dir() and any(out.iterdir())
    if taken and resume:
        run_file = out / RUN_FILE
        if not run_file.exists():
            raise PhriInputError("--resume", str(out), f"a folder holding an earlier run ({RUN_FILE})")
        if diff := _differences(json.loads(run_file.read_text()), settings):
            raise PhriInputError("--resume", str(out), "a run with the same settings; it differs in "
                                 + "; ".join(diff[:6]) + (" ..." if len(diff) > 6 else ""))
    elif taken and overwrite:
        _remove_old_outputs(out)
    elif taken:
        raise PhriInputError("--out-dir", str(out), "a new or empty folder (or --overwrite to replace the run in it, "
                             "--resume to continue it)")
    out.mkdir(parents=True, exist_ok=True)
    write_json(settings, out / RUN_FILE)
    return CellStore(out / CELLS_DIR)
