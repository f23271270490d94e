"""``phri grinding simulate | label-stats | evaluate-online``: simulated grinding data, its label statistics, and
the online classifier scored on simulated passes (:func:`phri.online.results.run_online_evaluation`)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from phri.cli._apps import console, grinding_app, progress_bar
from phri.errors import PhriInputError

CONFIG_HELP = ("A scenario name (varied, paper-setup) or a TOML/JSON file with GrindingConfig overrides "
               "(see docs/grinding-simulator.md). Default: varied.")


def load_grinding_config(path: Path | str | None):
    """The :class:`~phri.grinding.GrindingConfig` that ``--config`` names: a scenario name, a TOML/JSON file, or None (varied)."""
    from phri.config import load_config
    from phri.grinding import SCENARIOS, GrindingConfig, scenario_config

    if path is None:
        return GrindingConfig()
    if str(path) in SCENARIOS:
        return scenario_config(str(path))
    if not Path(path).is_file():
        raise PhriInputError("--config", str(path), f"a scenario name ({', '.join(SCENARIOS)}) or an existing .toml or .json file")
    return load_config(GrindingConfig, path)


def simulate_with_progress(config, n_episodes: int, seed: int, truth: bool = False, n_jobs: int | None = None):
    from phri.grinding import simulate

    with progress_bar("simulating episodes", n_episodes) as advance:
        return simulate(config, n_episodes=n_episodes, seed=seed, truth=truth, progress=advance, n_jobs=n_jobs)


@grinding_app.command("simulate")
def simulate_cmd(
    out: Path = typer.Option(..., "--out", "-o", help="Recording file to write (.h5 or .csv)."),
    episodes: int = typer.Option(40, "--episodes", "-n", help="Number of grinding passes to simulate."),
    seed: int = typer.Option(0, help="Random seed; episode k is the same for any --episodes."),
    config: str | None = typer.Option(None, "--config", help=CONFIG_HELP),
    truth: bool = typer.Option(False, help="Also store the hidden state (embedding, contact and human force, ...)."),
    jobs: int = typer.Option(1, "--jobs", "-j", help="Processes simulating episodes in parallel (-1: one per core); same result."),
    overwrite: bool = typer.Option(False, help="Replace OUT if it exists."),
) -> None:
    """Simulate collaborative grinding episodes into a labelled 6-axis wrench recording."""
    from phri.cli._validate import check_output
    from phri.io import write_recording

    check_output(out, overwrite=overwrite, field="--out", suffixes=(".h5", ".hdf5", ".csv"))  # before the work

    if episodes < 1:
        raise PhriInputError("--episodes", episodes, "a positive whole number")
    rec = simulate_with_progress(load_grinding_config(config), episodes, seed, truth, n_jobs=jobs)
    write_recording(rec, out, overwrite=overwrite)
    console.print(f"wrote {out}: {rec}")
    console.print(state_table(rec))


def state_table(rec):
    """A rich table of seconds and share per state."""
    from rich.table import Table

    table = Table(title="time per state")
    table.add_column("state")
    table.add_column("seconds", justify="right")
    table.add_column("share", justify="right")
    names = list(rec.label_names) + ["(unlabelled)"]
    for k, name in enumerate(names):
        value = -1 if k == len(names) - 1 else k
        n = int((rec.labels == value).sum())
        table.add_row(name, f"{n / rec.sample_rate_hz:.1f}", f"{100 * n / rec.n_samples:.1f} %")
    return table


@grinding_app.command("label-stats")
def label_stats_cmd(
    recording: Path | None = typer.Argument(None, help="Labelled recording (.h5 or .csv); default: simulate."),
    episodes: int = typer.Option(40, "--episodes", "-n", help="Passes to simulate when no RECORDING is given."),
    seed: int = typer.Option(0, help="Random seed of the simulation."),
    config: str | None = typer.Option(None, "--config", help=CONFIG_HELP),
    label_rule: str | None = typer.Option(None, "--label-rule", help="Override the config's label_rule: hysteresis or legacy."),
    json_out: bool = typer.Option(False, "--json", help="Print the statistics as one JSON object."),
    plot: Path | None = typer.Option(None, "--plot", help="Also write a PNG of the first pass labelled by both rules (simulated only)."),
    overwrite: bool = typer.Option(False, help="Replace the --plot file if it exists."),
) -> None:
    """Label flips per minute and run lengths per state (median, runs under 100 ms) of a labelled recording."""
    import dataclasses
    import json

    from phri.cli._validate import check_output
    from phri.config import validate_config
    from phri.grinding.label_stats import label_statistics

    check_output(plot, overwrite=overwrite, field="--plot", suffixes=(".png",))   # refused before the work
    if plot is not None and recording is not None:
        raise PhriInputError("--plot", str(plot), "a simulation (no RECORDING): the figure relabels a simulated pass by both rules")
    if recording is not None:
        from phri.io import read_recording

        rec = read_recording(recording)
    else:
        cfg = load_grinding_config(config)
        if label_rule is not None:
            cfg = dataclasses.replace(cfg, label_rule=label_rule)
            validate_config(cfg, where="--label-rule")
        rec = simulate_with_progress(cfg, episodes, seed)
    if plot is not None:
        from phri.grinding.label_stats import plot_label_rules

        plot_label_rules(cfg, plot, seed=seed, overwrite=overwrite)
    stats = label_statistics(rec)
    if json_out:
        print(json.dumps(stats))
        return
    console.print(label_stats_table(stats))


def label_stats_table(stats):
    """A rich table of :func:`phri.grinding.label_stats.label_statistics`."""
    from rich.table import Table

    table = Table(title=f"labels: {stats['flips_per_min']:.1f} flips per minute over {stats['minutes']:.1f} min")
    for name in ("state", "share", "runs", "median run", "runs < 100 ms", "time in runs < 100 ms"):
        table.add_column(name, justify="left" if name == "state" else "right")
    for name, s in stats["states"].items():
        table.add_row(name, f"{100 * s['share']:.1f} %", str(s["runs"]), f"{s['median_run_ms']:.0f} ms",
                      str(s["runs_under_100ms"]), f"{100 * s['time_in_runs_under_100ms']:.1f} %")
    return table


@grinding_app.command("evaluate-online")
def evaluate_online_cmd(
    model: Path = typer.Option(..., "--model", "-m", help="State model file."),
    episodes: int = typer.Option(40, "--episodes", "-n", help="Simulated passes, streamed back to back (>= 40 for per-minute figures)."),
    seed: int = typer.Option(1000, help="Simulator seed (use one the model was not trained on)."),
    out_dir: Path = typer.Option(..., "--out-dir", "-o", help="Folder for results.json and timeline.png."),
    config: str | None = typer.Option(None, "--config", help="Simulator scenario (varied, paper-setup) or a "
                                      "TOML/JSON file of GrindingConfig overrides (default: varied)."),
    stable: int = typer.Option(3, help="Consecutive correct decisions that make a reaction 'stable'."),
    timeline_s: float = typer.Option(20.0, help="Seconds of the run drawn in the timeline."),
    resample: bool = typer.Option(False, "--resample", help="A simulated sensor at another rate than the model's "
                                  "(e.g. a 1 kHz sensor in --config) is resampled onto the model's grid (else refused)."),
    as_json: bool = typer.Option(False, "--json", help="Print the results as one JSON object on stdout."),
    overwrite: bool = typer.Option(False, help="Replace results.json and timeline.png in OUT_DIR."),
    recording: Path | None = typer.Option(None, "--recording", help="Score on this labelled recording (.h5 or "
                                          ".csv, e.g. another simulator's) instead of simulated passes; the "
                                          "targets are --config's scenario's (default varied), no causal ceiling."),
) -> None:
    """Every 1 ms decision scored on continuous simulated passes: accuracy, human-contact reaction, false contacts."""
    from phri.grinding.ceiling import causal_ceiling_release_stable
    from phri.online.results import RESULT_FILES, run_online_evaluation

    if episodes < 1:
        raise PhriInputError("--episodes", episodes, "a positive whole number")
    scenario = config or "varied"
    if recording is not None:
        from phri.io import read_recording

        if not recording.is_file():
            raise PhriInputError("--recording", str(recording), "an existing labelled recording file")
        source, ceiling, about = (lambda: read_recording(recording)), None, f"{recording.name} (targets: {scenario})"
        run = {"recording": str(recording), "scenario": scenario}
    else:
        grinding_config = load_grinding_config(config)
        source, ceiling = (lambda: simulate_with_progress(grinding_config, episodes, seed)), causal_ceiling_release_stable
        about = f"{episodes} episodes ({scenario}), seed {seed}"
        run = {"episodes": episodes, "seed": seed, "scenario": scenario}
    with console.status("streaming the episodes through the online classifier"):
        summary = run_online_evaluation(model, source, out_dir, stable_decisions=stable, timeline_s=timeline_s,
                                        scenario=scenario, resample=resample, causal_ceiling=ceiling, run=run,
                                        title=f"{model.name} on {about}", overwrite=overwrite)
    if as_json:
        typer.echo(json.dumps(summary))
    else:
        console.print(_online_scores_table(summary, f"online evaluation: {about}"))
    console.print("wrote " + " and ".join(str(out_dir / n) for n in RESULT_FILES))


def _online_scores_table(summary: dict, title: str):
    from rich.table import Table

    def pct(v):
        return "-" if v is None else f"{100 * v:.1f} %"

    def num(v, unit=""):
        return "-" if v is None else f"{v:.1f}{unit}"

    table = Table(title=title)
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_row("per-decision accuracy (every decision; a fault is wrong)", pct(summary["per_decision_accuracy"]))
    table.add_row(f"  >= {summary['away_from_transitions_ms']:g} ms from any true change",
                  pct(summary["accuracy_away_from_transitions"]))
    table.add_row("  non-fault decisions (coverage)", f"{pct(summary['accuracy'])} ({pct(summary['coverage'])})")
    table.add_row("human contact: reaction p50 / p95",
                  f"{num(summary['human_reaction_ms_p50'])} / {num(summary['human_reaction_ms_p95'], ' ms')}")
    table.add_row("  joins missed", f"{summary['joins_missed']} of {summary['joins']}")
    table.add_row("false collaborative / min of robot-only grinding: near a contact / elsewhere",
                  f"{num(summary['false_collaborative_per_min_near'])} / "
                  f"{num(summary['false_collaborative_per_min_elsewhere'])}")
    by_pass = sorted(summary.get("false_collaborative", {}).get("by_pass", []), key=lambda r: -r["decisions_elsewhere"])
    if by_pass and by_pass[0]["decisions_elsewhere"]:   # where the false contact far from a person lies
        w = by_pass[0]
        table.add_row("  elsewhere: the most in one pass (results.json: false_collaborative.by_pass)",
                      f"pass {w['pass']}: {w['decisions_elsewhere']} of "
                      f"{summary['false_collaborative']['decisions_elsewhere']} decisions, {w['first_s']:g}-{w['last_s']:g} s")
    table.add_row("recall per state", ", ".join(f"{k} {pct(v)}" for k, v in summary["per_class_recall"].items()))
    table.add_row("decision latency p50 / p99 (whole update, this host)",
                  f"{num(summary['decision_latency_us_p50'])} / {num(summary['decision_latency_us_p99'], ' us')}")
    for key, row in summary["reaction_time"].items():
        table.add_row(f"  reaction {key} (n {row['n']}, missed {row['missed']})",
                      f"{num(row['median_ms'])} / {num(row['p95_ms'], ' ms')}")
    table.add_row("time to fault", ", ".join(f"{k} {num(v)} ms" for k, v in summary["time_to_fault_ms"].items()))
    return table
