"""The results of ``phri grinding evaluate-online``: the payload, ``results.json`` and ``timeline.png``.

:func:`run_online_evaluation` streams a labelled recording through a model's online classifier
(:func:`phri.online.evaluate.evaluate_online`: the simulated host clock, so the scores do not depend on
the machine), and writes the scores with the run's settings and versions (:func:`online_results`) and
the timeline figure. The command line only parses its options, simulates the passes and prints.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from phri.errors import PhriInputError
from phri.online.classifier import OnlineClassifier

__all__ = ["RESULT_FILES", "online_results", "run_online_evaluation"]

#: The files :func:`run_online_evaluation` writes into its folder.
RESULT_FILES = ("results.json", "timeline.png")


def online_results(classifier: OnlineClassifier, summary: Mapping[str, Any], *, run: Mapping[str, Any],
                   timing_s: float) -> dict:
    """The JSON payload: ``config`` (``run``'s settings and the classifier's hop, window, path, fault settings),
    ``versions``, ``timing_s``, then every key of ``summary`` (:func:`~phri.online.evaluate.evaluate_online`).

    >>> class Clf:
    ...     hop_samples, n_timesteps = 7, 35
    ...     class path_: name = "numpy"
    ...     class fault_config: stale_after_s, recovery_samples = 0.01, 70
    >>> out = online_results(Clf(), {"accuracy": 0.9}, run={"seed": 1}, timing_s=2.0)
    >>> out["config"]["hop_samples"], out["accuracy"], sorted(out["versions"])
    (7, 0.9, ['numpy', 'phri'])
    """
    import phri

    fc = classifier.fault_config
    config = {**run, "hop_samples": classifier.hop_samples, "window_samples": classifier.n_timesteps,
              "path": classifier.path_.name,
              "fault_config": {"stale_after_s": fc.stale_after_s, "recovery_samples": fc.recovery_samples}}
    return {"config": config, "versions": {"phri": phri.__version__, "numpy": np.__version__},
            "timing_s": timing_s, **summary}


def run_online_evaluation(model, recording, out_dir: str | os.PathLike, *,
                          stable_decisions: int = 3, timeline_s: float = 20.0, run: Mapping[str, Any] | None = None,
                          title: str = "", overwrite: bool = False, scenario: str = "varied",
                          resample: bool = False, causal_ceiling=None) -> dict:
    """Score ``model`` (a model file, or a fitted ``StateModel``) online on ``recording``; write
    ``results.json`` and ``timeline.png``.

    ``recording``: a labelled :class:`~phri.recording.Recording`, or a function of no arguments that returns
    one (a simulation: called only once the model file is read and the outputs are free, so bad input is
    refused before that work).

    ``causal_ceiling``: the scenario's oracle (see :func:`phri.online.evaluate.evaluate_online`).
    ``resample``: a recording at another rate is resampled onto the model's grid (else refused).
    ``scenario`` names the targets the figures are judged against (:data:`phri.online.scoring.TARGETS`).
    ``run`` is stored in the payload's ``config`` (the command's settings: episodes, seed, scenario), with
    ``model`` (the file's name, unless ``run`` names it) and ``stable_decisions``. Existing result files are refused before any work unless
    ``overwrite``; each file is written whole (temporary file, then renamed). Returns the payload.
    """
    from phri._atomic import atomic_path
    from phri.online.evaluate import evaluate_online
    from phri.online.timeline import plot_timeline

    out_dir = Path(out_dir)
    if stable_decisions < 1:
        raise PhriInputError("--stable", stable_decisions, "a positive whole number of decisions")
    if not timeline_s > 0:
        raise PhriInputError("--timeline-s", timeline_s, "a positive number of seconds")
    is_file = isinstance(model, (str, os.PathLike))
    if is_file and not Path(model).is_file():
        raise PhriInputError("--model", str(model), "an existing model file")
    name = str(model) if is_file else type(model).__name__
    outputs = [out_dir / name for name in RESULT_FILES]
    if not overwrite and (existing := [str(p) for p in outputs if p.exists()]):
        raise PhriInputError("--out-dir", str(out_dir), f"a folder without {existing} (or --overwrite)")
    clf = OnlineClassifier(model)       # a file that is not a model is refused here, before the recording is made
    if callable(recording):
        recording = recording()
    start = time.perf_counter()
    summary, trace = evaluate_online(clf, recording, stable_decisions=stable_decisions, scenario=scenario,
                                     resample=resample, causal_ceiling=causal_ceiling)
    payload = online_results(clf, summary, run={"model": name, **(run or {}), "stable_decisions": stable_decisions},
                             timing_s=time.perf_counter() - start)
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(outputs[0], overwrite=True) as tmp:
        tmp.write_text(json.dumps(payload, indent=2))
    plot_timeline(trace, outputs[1], seconds=timeline_s, overwrite=True, title=title or f"{Path(name).name} online")
    return payload
