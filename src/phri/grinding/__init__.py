"""Collaborative grinding (Chen et al. 2022): simulator, labels and the window data set."""

from phri.grinding.config import SCENARIOS, GrindingConfig, scenario_config
from phri.grinding.dataset import PAPER_N_WINDOWS, PAPER_WINDOW_MS, window_dataset
from phri.grinding.labels import GRINDING_STATES
from phri.grinding.simulate import (
           TRUTH_CHANNELS,
           GrindingEpisode,
           simulate,
           simulate_episode,
)

__all__ = [
           "GRINDING_STATES",
           "PAPER_N_WINDOWS",
           "PAPER_WINDOW_MS",
           "SCENARIOS",
           "TRUTH_CHANNELS",
           "GrindingConfig",
           "GrindingEpisode",
           "scenario_config",
           "simulate",
           "simulate_episode",
           "window_dataset",
]
