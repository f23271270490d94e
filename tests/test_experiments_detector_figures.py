"""The detector's figures: the late onset two detectors differ on, written whole."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np


def test_the_onset_figure_finds_a_late_onset_that_the_growth_glr_enters_sooner(tmp_path):
    from phri.experiments.detector_figures import plot_onset
    from phri.grinding import simulate
    from phri.models.contact_detector import ContactDetectorConfig

    rec = simulate(n_episodes=4, seed=11, truth=True)
    late = ContactDetectorConfig(threshold=25000.0)
    models = {name: SimpleNamespace(contact_detector_={"config": dataclasses.asdict(c)})
              for name, c in (("cusum", late), ("glr", dataclasses.replace(late, growth_threshold=400.0)))}
    out = plot_onset(models, rec, rec.select(["f_human_n"]).samples[:, 0], tmp_path / "onset.png")
    assert (tmp_path / "onset.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out["entered_ms"]["cusum"] > 5.0 and out["entered_ms"]["glr"] < out["entered_ms"]["cusum"]
    assert np.isfinite(out["onset_sample"])
