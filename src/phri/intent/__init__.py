"""Human intention estimation in physical HRI: phri's recommended estimator and Liu & Hao's RBF network.

A person holds the handle of a one-axis slide (and, beyond the paper, the end point of a planar two-link arm).
phri's recommended estimator (:mod:`~phri.intent.control.recommended`) is a Kalman filter on a 1 kg limb model
reading the hand's force (the handle beyond the force sensor identified once, unheld:
:mod:`~phri.intent.control.commissioning`), inside its release/divergence guard (which restarts it with half the
mass after a divergence, or twice the mass after one that alternates from tick to tick) and a passivity layer;
the paper's pipeline (adaptive impedance control,
Eq. 6-7, collects data; the data are matched; an RBF network, Eq. 8-10, learns the intended velocity) is the
reproduction. The package follows the loop, in three layers:

* :mod:`phri.intent.plant`: the slide (:mod:`~phri.intent.plant.robot`), the arm (:mod:`~phri.intent.plant.arm2dof`),
  the person protocol and the realistic person (:mod:`~phri.intent.plant.person`), the sensor and encoder
  (:mod:`~phri.intent.plant.sensor`);
* :mod:`phri.intent.control`: :mod:`~phri.intent.control.admittance`, :mod:`~phri.intent.control.rbf_network`,
  :mod:`~phri.intent.control.network_file`, :mod:`~phri.intent.control.network_reference`,
  :mod:`~phri.intent.control.kalman`, :mod:`~phri.intent.control.multiple_model`, :mod:`~phri.intent.control.guard`,
  :mod:`~phri.intent.control.passivity`, :mod:`~phri.intent.control.handle`, :mod:`~phri.intent.control.sensor_noise`,
  :mod:`~phri.intent.control.commissioning`, :mod:`~phri.intent.control.recommended`;
* :mod:`phri.intent.experiments`: :mod:`~phri.intent.experiments.closed_loop`, :mod:`~phri.intent.experiments.motions`,
  :mod:`~phri.intent.experiments.matching`, :mod:`~phri.intent.experiments.experiment` (the paper reproduction),
  :mod:`~phri.intent.experiments.arm_experiment`, :mod:`~phri.intent.experiments.evaluation` and
  :mod:`~phri.intent.experiments.evaluation_report` (the protocol behind ``phri intent evaluate``),
  :mod:`~phri.intent.experiments.safety`, :mod:`~phri.intent.experiments.report`, :mod:`~phri.intent.experiments.sweep`,
  :mod:`~phri.intent.experiments.tuning` (the screening) and :mod:`~phri.intent.experiments.lag_mechanism`.

The workflows behind ``phri intent collect | train | compare | sweep | evaluate`` are :func:`run_collect`,
:func:`run_train`, :func:`run_compare`, :func:`run_sweep` and :func:`run_evaluate`. Units and choices:
``docs/intent.md``; the realistic population: ``docs/intent-population.md``.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from phri.intent.control.admittance import AdaptiveImpedance
from phri.intent.experiments.closed_loop import EpisodeResult, run_episode
from phri.intent.experiments.collection import collect
from phri.intent.config import (AdmittanceConfig, ArmConfig, CollectionConfig, GuardConfig, IntentConfig, KalmanConfig,
                                LimbModel, NetworkConfig, PassivityConfig, ScenarioConfig, SensorConfig, SlideConfig)
from phri.intent.experiments.evaluation_report import run_evaluate
from phri.intent.control.kalman import IntentionKalmanFilter
from phri.intent.control.recommended import RECOMMENDED, recommended_config
from phri.intent.plant.person import Person, RealisticPerson
from phri.intent.experiments.matching import estimate_delay_s, match, model_delay_s
from phri.intent.experiments.motions import IntendedMotion, fast_random, random_smooth, sine_profile
from phri.intent.control.network_file import load_network, save_network
from phri.intent.control.rbf_network import RBFNetworkRegressor, select_n_centers, weighted_mean_radius

__all__ = ["IntentConfig", "SlideConfig", "AdmittanceConfig", "SensorConfig", "NetworkConfig", "CollectionConfig",
           "ArmConfig", "AdaptiveImpedance", "RBFNetworkRegressor", "select_n_centers", "weighted_mean_radius",
           "IntendedMotion", "sine_profile", "random_smooth", "fast_random", "EpisodeResult", "run_episode", "collect",
           "estimate_delay_s", "model_delay_s", "match", "save_network", "load_network", "run_full", "run_collect",
           "run_train", "run_compare", "run_sweep", "run_intent_demo", "run_evaluate", "IntentionKalmanFilter",
           "KalmanConfig", "LimbModel", "GuardConfig", "ScenarioConfig", "PassivityConfig", "Person", "RealisticPerson",
           "RECOMMENDED", "recommended_config"]

NETWORK_FILE = "network.npz"


def run_full(out_dir: Path, config: IntentConfig, seed: int, *, with_arm: bool = True, figures: bool = True,
             progress=lambda s: None, command: str = "") -> dict:
    """Collect -> train -> compare (1-D, and 2-D when ``with_arm``), writing results.json/.md and PNGs."""
    from phri.intent.experiments.arm_experiment import run_arm_experiment
    from phri.intent.experiments.experiment import run_experiment
    from phri.intent.experiments.report import markdown_table, plot_comparison, summarise, write_results

    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    results = run_experiment(config, seed, progress)
    timings = {"one_axis_s": time.perf_counter() - t0}
    extra = {}
    if with_arm:
        progress("two-link arm: collect, train, compare")
        t1 = time.perf_counter()
        extra["arm2dof"], _ = run_arm_experiment(config, seed)
        timings["arm2dof_s"] = time.perf_counter() - t1
    summary = summarise(results, config, seed, timings, extra)
    write_results(out_dir, summary, markdown_table(summary, command))
    if figures:
        progress("figures")
        plot_comparison(out_dir, results, config.collection.break_force_n)
    return summary


def run_collect(out_dir: Path, config: IntentConfig, seed: int, *,
                network: RBFNetworkRegressor | str | os.PathLike | None = None, overwrite: bool = False,
                progress=lambda s: None) -> tuple[dict, str]:
    """One collection round -> ``collected.h5``, ``collection.png``, results.json/.md; returns (payload, markdown).

    Round 1 runs under adaptive impedance; with ``network`` (fitted, or a file from :func:`save_network`,
    read before anything is simulated) round 2 runs under the network's control.
    """
    from phri.intent.experiments.experiment import collect_round, matching_report
    from phri.intent.experiments.report import collect_summary, collection_figure, write_results
    from phri.io import write_recording

    net = load_network(network) if isinstance(network, (str, os.PathLike)) else network
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    progress("simulating the collection runs (1 kHz)")
    rec, episodes = collect_round(config, seed, net, 1 if net is None else 2)
    progress("writing collected.h5")
    write_recording(rec, out_dir / "collected.h5", overwrite=overwrite)
    progress("matching report and figure")
    matching = matching_report(config, rec)
    collection_figure(out_dir / "collection.png", episodes)
    payload, md = collect_summary(config, seed, rec, matching, under_network=net is not None)
    write_results(out_dir, payload, md)
    return payload, md


def run_train(data: Sequence[str | os.PathLike], out_dir: Path, config: IntentConfig, seed: int, *,
              progress=lambda s: None) -> tuple[dict, str]:
    """Match the recordings ``data`` (one per round), fit the RBF network -> ``network.npz``, results, Wmv figure.

    The network file (see :mod:`~phri.intent.control.network_file`) embeds the config, the seed and the data paths.
    Returns (payload, markdown) of ``results.json`` / ``results.md``.
    """
    from phri.config import config_to_dict
    from phri.intent.experiments.experiment import train_network
    from phri.intent.experiments.report import train_summary, wmv_figure, write_results
    from phri.io import read_recording

    out_dir = Path(out_dir)
    progress("reading recordings")
    recs = [read_recording(p) for p in data]
    progress("matching and fitting (K enumeration, gradient descent)")
    t = time.perf_counter()
    net, reports = train_network(config, recs, seed)
    fit_s = time.perf_counter() - t
    progress(f"writing {NETWORK_FILE}")
    out_dir.mkdir(parents=True, exist_ok=True)
    save_network(net, out_dir / NETWORK_FILE, overwrite=True,
                 extra={"config": config_to_dict(config), "seed": seed, "data": [str(p) for p in data]})
    payload, md = train_summary(config, seed, net, reports, fit_s)
    write_results(out_dir, payload, md)
    wmv_figure(out_dir / "wmv_elbow.png", net)
    return payload, md


def run_compare(out_dir: Path, config: IntentConfig, seed: int, *,
                networks: Sequence[str | os.PathLike] | None = None, with_arm: bool = True,
                progress=lambda s: None, command: str = "") -> dict:
    """Adaptive impedance vs RBF networks on unseen motions, the fragile item and (``with_arm``) the 2-D arm.

    Without ``networks`` this is :func:`run_full` (collect, train two rounds, compare). With them, each
    file from :func:`save_network` is read first (a bad file fails before any simulation) and compared
    as ``"RBF network (<its folder>)"``. Writes results.json/.md and the figures; returns the summary.
    """
    if not networks:
        return run_full(out_dir, config, seed, with_arm=with_arm, progress=progress, command=command)
    from phri.intent.experiments.arm_experiment import run_arm_experiment
    from phri.intent.experiments.experiment import compare, fragile_test, test_motions
    from phri.intent.experiments.report import markdown_table, plot_comparison, summarise, write_results

    out_dir = Path(out_dir)
    nets = {"adaptive impedance": None}
    for i, p in enumerate(networks):
        nets[f"RBF network ({Path(p).parent.name or i + 1})"] = load_network(p)
    progress("comparing on unseen intended motions")
    metrics, episodes = compare(config, test_motions(config, np.random.default_rng([seed, 500])), nets, seed)
    progress("fragile-item test")
    fragile, fragile_eps = fragile_test(config, nets, seed)
    results = {"recordings": [], "networks": nets, "matching": [], "metrics": metrics, "episodes": episodes,
               "fragile": fragile, "fragile_episodes": fragile_eps, "test_motions": []}
    progress("two-link arm")
    extra = {"arm2dof": run_arm_experiment(config, seed)[0]} if with_arm else {}
    summary = summarise(results, config, seed, {}, extra)
    write_results(out_dir, summary, markdown_table(summary, command))
    progress("figures")
    plot_comparison(out_dir, results, config.collection.break_force_n)
    return summary


def run_sweep(out_dir: Path, config: IntentConfig, seeds: int, *, alternatives: bool = True, alt_seed: int = 0,
              with_arm: bool = True, progress=lambda s: None, command: str = "") -> tuple[dict, str]:
    """Seeds 0..``seeds``-1 of the default experiment and (``alternatives``) each open choice once.

    Writes results.json/.md into ``out_dir``; returns (payload, markdown).
    """
    from phri.config import config_to_dict
    from phri.intent.experiments.report import write_results
    from phri.intent.experiments.sweep import alternatives as run_alternatives, seed_sweep, sweep_markdown

    sweep = seed_sweep(config, list(range(seeds)), progress, with_arm=with_arm) if seeds > 0 else None
    alts = run_alternatives(config, alt_seed, progress) if alternatives else None
    payload = {"command": command, "config": config_to_dict(config), "seed_sweep": sweep, "alternatives": alts}
    md = sweep_markdown(sweep, alts, command)
    write_results(Path(out_dir), payload, md)
    return payload, md


def run_intent_demo(out_dir: Path, *, quick: bool = True) -> dict:
    """The ``phri demo`` step: collect -> train -> compare; returns the headline numbers.

    ``quick`` shortens the test motions (10 s instead of 20 s) and the 2-D runs; the numbers are
    then noisier than those of ``phri intent compare``.
    """
    config = IntentConfig()
    if quick:
        config = dataclasses.replace(config, collection=dataclasses.replace(config.collection, test_s=10.0))
    summary = run_full(Path(out_dir), config, seed=0, with_arm=True, command="phri demo")
    h = summary["headline"]
    return {"mean_force_admittance_n": h["mean_force_admittance_n"], "mean_force_rbf_n": h["mean_force_rbf_n"],
            "reduction_percent": h["reduction_percent"], "lag_admittance_s": h["lag_admittance_s"],
            "lag_rbf_s": h["lag_rbf_s"], "estimate_rmse_m_per_s": h["estimate_rmse_m_per_s"],
            "reduction_percent_round2": (summary["headline_round2"] or {}).get("reduction_percent"),
            "reduction_percent_fallback": (summary["headline_fallback"] or {}).get("reduction_percent"),
            "arm2dof_reduction_percent": summary["arm2dof"]["reduction_percent"], "out_dir": str(out_dir)}
