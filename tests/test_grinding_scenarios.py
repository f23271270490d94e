"""Named scenarios (varied, paper-setup) and parallel simulation."""

import numpy as np
import pytest

from phri.cli import run
from phri.cli.grinding import load_grinding_config
from phri.errors import PhriInputError
from phri.grinding import (
    SCENARIOS,
    GrindingConfig,
    scenario_config,
    simulate,
    simulate_episode,
)
from phri.io import read_recording


def test_scenarios_are_named_configs():
    assert SCENARIOS == ("varied", "paper-setup")
    assert scenario_config("varied") == GrindingConfig()
    with pytest.raises(PhriInputError, match="paper-setup"):
        scenario_config("paper")


def test_paper_setup_is_one_rig_at_2000_rpm():
    cfg = scenario_config("paper-setup")
    params = [simulate_episode(cfg, np.random.default_rng(s)).plan.params for s in range(3)]
    for name in ("wheel_speed_rpm", "blade_count", "feed_rate_m_per_s", "steady_force_n", "contact_stiffness",
                 "removal_coefficient_per_n", "wheel_tilt_deg", "handle_radius_m", "force_noise_n"):
        assert len({getattr(p, name) for p in params}) == 1, name
    assert params[0].wheel_speed_rpm == 2000.0
    assert len({p.person.stiffness_n_per_m for p in params}) == 3        # the person still varies
    varied = [simulate_episode(GrindingConfig(), np.random.default_rng(s)).plan.params for s in range(3)]
    assert len({p.steady_force_n for p in varied}) == 3


def test_config_option_takes_a_scenario_name_or_a_file(tmp_path):
    assert load_grinding_config("paper-setup") == scenario_config("paper-setup")
    assert load_grinding_config(None) == GrindingConfig()
    toml = tmp_path / "c.toml"
    toml.write_text("blade_count = [6, 6]\n")
    assert load_grinding_config(toml).blade_count == (6.0, 6.0)
    with pytest.raises(PhriInputError, match="scenario name"):
        load_grinding_config("paper_setup")
    out = tmp_path / "g.h5"
    assert run(["grinding", "simulate", "-n", "1", "-o", str(out), "--config", "paper-setup"]) == 0
    assert read_recording(out).metadata["simulator_config"]["wheel_speed_rpm"] == [2000.0, 2000.0]


def test_the_recording_is_the_same_whatever_n_jobs():
    one = simulate(n_episodes=3, seed=7, truth=True)
    ticks = []
    two = simulate(n_episodes=3, seed=7, truth=True, n_jobs=2, progress=ticks.append)
    assert one.equals(two) and ticks == [1, 1, 1]
    with pytest.raises(PhriInputError, match="n_jobs"):
        simulate(n_episodes=1, n_jobs=0)
