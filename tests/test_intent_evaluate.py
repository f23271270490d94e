"""The closed-loop protocol (phri intent evaluate): JSON shape, tuning seeds apart from scored ones."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from phri.cli import app
from phri.intent.control.recommended import RECOMMENDED
from phri.intent.experiments.evaluation import (
    BASELINE,
    FAMILIES,
    JSON_KEYS,
    TUNED,
    TUNING_SEED_BASE,
    family_summary,
)


def test_cli_json_has_exactly_the_protocol_fields(tmp_path):
    res = CliRunner().invoke(app, ["intent", "evaluate", "--out-dir", str(tmp_path), "--seeds", "1", "--episodes", "1",
                                   "--test-s", "3", "--no-safety", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert set(out) == {"families", "population"} and out["population"] == "realistic"     # the default
    assert set(FAMILIES) <= set(out["families"])
    for methods in out["families"].values():
        assert BASELINE in methods and "Kalman filter" in methods and RECOMMENDED in methods and TUNED in methods
        assert methods[TUNED]["change_vs_tuned_admittance"] == 0.0
        for v in methods.values():
            assert tuple(v) == JSON_KEYS
        assert methods[BASELINE]["change_vs_baseline"] == 0.0
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["json"] == out
    assert all(s >= TUNING_SEED_BASE for s in saved["protocol"]["tuning_seeds"])     # never a scored seed
    for peer in ("retuned_admittance", "variable_admittance"):                     # the best pair of all it tried
        info = saved["protocol"][peer]
        path, chosen = info["search"]["path"], (info["mass_kg"], info["damping_ns_per_m"])
        forces = {(p["mass_kg"], p["damping_ns_per_m"]): p["mean_abs_force_n"] for p in path}
        assert forces[chosen] == min(f for f in forces.values() if f is not None) and info["search"]["stopped_by"]
        assert len(path) == len(forces) >= 16 + 4 and path[-1]["stage"] == "refine"   # the grid, then its neighbours
    assert len(list(tmp_path.glob("intent_*.png"))) == len(FAMILIES)
    assert saved["population"]["name"] == "realistic" and saved["population"]["rejected"] >= 0
    assert saved["population"]["scored_episodes"] == len(FAMILIES)                     # 1 seed x 1 episode each
    assert saved["population"]["rejected_before_scored_episodes"] >= 0


def test_cli_population_nominal_and_a_bad_population(tmp_path):
    res = CliRunner().invoke(app, ["intent", "evaluate", "--out-dir", str(tmp_path), "--population", "nominal", "--seeds",
                                   "1", "--episodes", "1", "--test-s", "2", "--no-safety", "--no-arm", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout.strip().splitlines()[-1])["population"] == "nominal"
    bad = CliRunner().invoke(app, ["intent", "evaluate", "--out-dir", str(tmp_path), "--population", "robots"])
    assert bad.exit_code == 2 and "population" in bad.output


def test_summary_reports_the_worst_seed_and_episode():
    rows = {BASELINE: [{"seed": s, "episode": 0, "mean_abs_force_n": 10.0, "peak_force_n": 30.0, "lag_ms": 100.0,
                        "rmse_robot_m_per_s": 0.1, "rmse_estimate_m_per_s": 0.1} for s in (0, 1)],
            "m": [{"seed": 0, "episode": 0, "mean_abs_force_n": 1.0, "peak_force_n": 3.0, "lag_ms": -2.0,
                   "rmse_robot_m_per_s": 0.01, "rmse_estimate_m_per_s": 0.01},
                  {"seed": 1, "episode": 0, "mean_abs_force_n": 3.0, "peak_force_n": 9.0, "lag_ms": 12.0,
                   "rmse_robot_m_per_s": 0.01, "rmse_estimate_m_per_s": 0.01}]}
    s = family_summary(rows, break_force_n=5.0, tuned=BASELINE)["m"]
    assert np.isclose(s["change_vs_tuned_admittance"], -0.8) and np.isclose(s["change_vs_tuned_worst_seed"], -0.7)
    assert np.isclose(s["change_vs_baseline"], -0.8) and np.isclose(s["change_worst_seed"], -0.7)
    assert s["lag_ms_worst_episode"] == 12.0 and s["peak_force_n"] == 9.0 and s["n_broken"] == 1


def test_train_without_data_reads_what_collect_wrote_in_the_same_out_dir(tmp_path):
    missing = CliRunner().invoke(app, ["intent", "train", "--out-dir", str(tmp_path)])
    assert missing.exit_code == 2 and "collected.h5" in missing.output
    from phri.intent.experiments.collection import collect
    from phri.intent.config import IntentConfig
    from phri.intent.experiments.motions import sine_profile
    from phri.io import write_recording
    rec, _ = collect(IntentConfig(), [sine_profile(3.0, (0.1, 0.3)), sine_profile(3.0, (0.2,), kind="cosine")],
                     np.random.default_rng(0))
    write_recording(rec, tmp_path / "collected.h5")
    res = CliRunner().invoke(app, ["intent", "train", "--out-dir", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "network.npz").is_file()
    from phri.intent.control.network_file import load_network
    assert load_network(tmp_path / "network.npz").n_centers_ >= 1


def test_the_screening_covers_the_arm_and_the_heavy_rigid_person():
    from phri.intent.experiments.tuning import SCREEN_SEED_BASE, screen

    out = screen("safe-medium", [SCREEN_SEED_BASE], families=("2-D arm", "far person"), n_episodes=1, test_s=2.0)
    assert set(out) == {"2-D arm", "far person"}
    for fam in out.values():
        assert fam["n_episodes"] == 1 and 0.0 < fam["mean_abs_force_n"] < fam["peak_force_n"] < 1e3
        assert 0.0 <= fam["fallback_mean"] <= 1.0


def test_a_screening_block_below_the_screening_seeds_is_refused_by_name(capsys):
    from phri.intent.experiments.tuning import SCREEN_SEED_BASE, main

    with pytest.raises(SystemExit) as stop:
        main(["--seed-base", "3", "--seeds", "1"])           # the scored seeds: never screened
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "--seed-base" in err and "got 3" in err and str(SCREEN_SEED_BASE) in err
