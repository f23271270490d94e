"""``phri demo``: both systems' headline on data they did not see, in about three minutes; ``--full``: everything.

The quick run (the default) simulates grinding passes in both simulator scenarios, trains phri's context model and
the paper's LSTM on the training passes of each episode split and scores every 1 ms decision of the held-out passes
(:func:`phri.experiments.held_out.compare_held_out`), then runs the intention estimation's closed-loop protocol
(:func:`phri.intent.run_evaluate`, small: phri's Kalman filter beside adaptive impedance and the paper's RBF
network). ``--full`` is the longer run: windows at every length, the feature selection, 240 training passes of
another recording, a reduced Table 5, the loopback Net F/T and the paper's intention pipeline (Table 2).
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from phri.cli._apps import app, console
from phri.cli.demo_full import (  # noqa: F401  (DEMO_* and table5_step: the names tests and docs use)
    DEMO_LENGTHS_MS,
    DEMO_MODELS,
    DEMO_PROTOCOLS,
    intent_paper_step,
    model_step,
    online_step,
    selection_step,
    table5_step,
    windows_step,
)
from phri.cli.demo_tables import demo_table

#: Passes simulated per scenario: quick run, ``--full``.
QUICK_EPISODES, FULL_EPISODES = 16, 40
#: Passes of another recording both models train on in ``--full`` (quick: the split's training passes).
FULL_TRAIN_PASSES = 240
#: The context model's training instants per class: quick run, ``--full`` (``fit_context_model``'s default).
QUICK_CONTEXT_INSTANTS, FULL_CONTEXT_INSTANTS = 10_000, 40_000
#: The context network's training steps in the quick run (``--full``: the kind's own, 12,000; docs/models.md).
QUICK_CONTEXT_STEPS = 4000
#: The intention step's closed-loop protocol, small (``phri intent evaluate`` runs 8 seeds, 2 episodes of 20 s).
INTENT_SETTINGS = {"n_seeds": 2, "n_episodes": 1, "test_s": 8.0, "n_tuning_seeds": 1, "with_safety": False,
                   "population": "realistic"}   # the default of `phri intent evaluate` (docs/intent-population.md)


def _targets_line(scenario: str) -> str:
    """A scenario's targets as the demo prints them, from the one table the scores are judged by."""
    from phri.online.scoring import TARGETS

    names = {"per_decision_accuracy": "per decision", "accuracy_away_from_transitions": ">= 50 ms from a change",
             "human_reaction_ms_p95": "contact p95 ms", "joins_missed": "contacts missed",
             "false_collaborative_per_min_elsewhere": "false contacts/min elsewhere",
             "false_collaborative_per_min_near": "false contacts/min near a push"}
    out = []
    for figure, sense, bound in TARGETS[scenario]:
        value = f"{100 * bound:g} %" if figure.startswith(("per_", "accuracy")) else f"{bound:g}"
        out.append(f"{names.get(figure, figure)} {'>=' if sense == 'min' else '<='} {value}")
    return ", ".join(out)


def _pct(value) -> str:
    return "–" if value is None else f"{100 * value:.1f} %"


def _ms(value) -> str:
    return "–" if value is None else f"{value:.0f}"


def recommended_step(out_dir: Path, recordings: dict, seed: int, train_passes: int = 0,
                     context_instants: int = FULL_CONTEXT_INSTANTS, context_steps: int | None = None) -> list[Path]:
    """phri's recommended context model beside the paper's LSTM on every 1 ms decision of held-out passes.

    For each scenario (``{name: recording}``) both models are trained on the same passes - ``train_passes``
    passes of another simulated recording (seed + 2: other set-ups, another taring), or with 0 the training passes
    of the episode split - and scored on the split's held-out passes (:func:`phri.experiments.held_out.compare_held_out`).
    Writes each scenario's context model file and a timeline figure of its decisions; returns the files written.
    """
    from phri.cli.grinding import simulate_with_progress
    from phri.grinding import scenario_config
    from phri.experiments.held_out import HELD_OUT_MODELS, compare_held_out
    from phri.online.timeline import plot_timeline

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for scenario, rec in recordings.items():
        training = simulate_with_progress(scenario_config(scenario), train_passes, seed + 2) if train_passes else None
        result = compare_held_out(rec, training=training, seed=seed, context_instants_per_class=context_instants,
                                  context_params=None if context_steps is None else {"n_iterations": int(context_steps)},
                                  progress=lambda message: console.print(f"{scenario}: {message} ..."))
        where = (f"{result['n_train_passes']} passes of another recording (seed {seed + 2})" if train_passes
                 else f"{result['n_train_passes']} passes")
        table = demo_table(f"{scenario}: trained on {where}, scored on {result['n_held_out_passes']} held-out passes "
                           f"({result['held_out_s']:.0f} s, every 1 ms decision; a fault or the context model's 2 s "
                           "start-up counts as wrong)", "measure", *(m.replace(" (", "\n(") for m in HELD_OUT_MODELS))
        rows = (("accuracy per decision", lambda s: _pct(s["per_decision_accuracy"])),
                ("... >= 50 ms from a change", lambda s: _pct(s["accuracy_away_from_transitions"])),
                ("human contact p50 / p95 ms", lambda s: f"{_ms(s['human_reaction_ms_p50'])} / "
                                                         f"{_ms(s['human_reaction_ms_p95'])}"),
                ("human contacts missed", lambda s: f"{s['joins_missed']} of {s.get('joins', '?')}"),
                ("false contacts/min, near a change / elsewhere",
                 lambda s: f"{_ms(s['false_collaborative_per_min_near'])} / "
                           f"{_ms(s['false_collaborative_per_min_elsewhere'])}"))
        for name, cell in rows:
            table.add_row(name, *(cell(result["summaries"][m]) for m in HELD_OUT_MODELS))
        console.print(table)
        written.append(result["models"][HELD_OUT_MODELS[0]].save(out_dir / f"context_{scenario}.pt", overwrite=True))
        written.append(plot_timeline(result["traces"][HELD_OUT_MODELS[0]], out_dir / f"timeline_{scenario}.png",
                                     title=f"{scenario}: context model (phri) on held-out passes"))
    console.print(f"targets (varied, phri.online.scoring.TARGETS): {_targets_line('varied')}; "
                  "why some are missed: docs/models.md")
    return written


def intent_step(out_dir: Path) -> list[Path]:
    """phri's closed-loop intention protocol, small: the headline methods beside the adaptive-impedance baseline."""
    from phri.intent import run_evaluate
    from phri.intent.experiments.evaluation_report import FIGURE_METHODS

    s = INTENT_SETTINGS
    console.print(f"intention estimation, phri's closed-loop protocol on the {s['population']} population (tuned on "
                  f"other seeds; reduced: {s['n_seeds']} "
                  f"seeds x {s['n_episodes']} episode of {s['test_s']:g} s per family; `phri intent evaluate` runs "
                  "8 x 2 of 20 s) ...")
    payload = run_evaluate(out_dir, progress=lambda message: console.print(f"intention: {message} ..."), **s)
    families = payload["json"]["families"]
    table = demo_table("mean |force|: the adaptive-impedance baseline's, and each method's change from it (worst "
                       "seed in brackets); lag in the worst episode", "family / method", "mean |force|", "lag ms")
    for family, methods in families.items():
        table.add_row(f"[bold]{family}[/bold]", "", "")
        for m in FIGURE_METHODS:
            r = methods.get(m)
            if r is None or r.get("change_vs_baseline") is None:
                continue
            change = (f"baseline: {r['mean_abs_force_n']:.1f} N" if m == FIGURE_METHODS[0] else
                      f"{100 * r['change_vs_baseline']:+.1f} % ({100 * r['change_worst_seed']:+.1f})")
            table.add_row(f"  {m}", change, f"{r['lag_ms_worst_episode']:.0f}")
    console.print(table)
    return sorted(out_dir.glob("*.png"))


@app.command("demo")
def demo_cmd(
    out_dir: Path = typer.Option(Path("phri-demo"), "--out-dir", "-o", help="Folder for the demo's files."),
    episodes: int | None = typer.Option(
        None, "--episodes", "-n", min=4,
        help=f"Simulated grinding passes per scenario (default {QUICK_EPISODES}; --full: {FULL_EPISODES})."),
    seed: int = typer.Option(0, help="Random seed."),
    train_passes: int | None = typer.Option(
        None, "--train-passes", min=0,
        help="Passes of another simulated recording that the recommended model and the paper's LSTM are both "
             f"trained on before scoring the held-out passes (0: the split's training passes; default 0, --full: "
             f"{FULL_TRAIN_PASSES})."),
    full: bool = typer.Option(False, "--full",
                              help="The longer run (about 15 minutes on an idle 2-core machine): adds windows at "
                                   "every length, the feature selection, a reduced Table 5, the loopback Net F/T "
                                   "and the paper's intention pipeline. The whole Table 5: phri grinding reproduce."),
) -> None:
    """Both systems on data they did not see: grinding state recognition (phri's model beside the paper's LSTM,
    both scenarios) and intention estimation (phri's Kalman filter beside adaptive impedance and the RBF network)."""
    from phri.cli.grinding import simulate_with_progress, state_table
    from phri.grinding import scenario_config
    from phri.io import write_recording
    from phri.plots import plot_states

    start = time.perf_counter()
    episodes = episodes or (FULL_EPISODES if full else QUICK_EPISODES)
    train_passes = (FULL_TRAIN_PASSES if full else 0) if train_passes is None else train_passes
    out_dir.mkdir(parents=True, exist_ok=True)
    recordings = {s: simulate_with_progress(scenario_config(s), episodes, seed) for s in ("varied", "paper-setup")}
    rec = recordings["varied"]
    figures = [plot_states(rec, out_dir / "figure2_states.png", overwrite=True)]
    write_recording(rec, out_dir / "grinding.h5", overwrite=True)
    console.print(f"simulated {episodes} grinding passes at {rec.sample_rate_hz:g} Hz in each scenario: "
                  + ", ".join(f"{s} ({r.duration_s:.0f} s)" for s, r in recordings.items()))
    console.print(state_table(rec))
    if full:
        windows_step(rec, out_dir, seed)
        selection_step(rec, out_dir, seed)
        model_step(rec, out_dir, seed)
    written = recommended_step(out_dir / "recommended", recordings, seed, train_passes,
                               FULL_CONTEXT_INSTANTS if full else QUICK_CONTEXT_INSTANTS,
                               None if full else QUICK_CONTEXT_STEPS)
    figures += [p for p in written if p.suffix == ".png"]
    if full:
        table5_step(out_dir / "table5", episodes, seed, False)
        online_step(written[0], out_dir / "online")
        intent_paper_step(out_dir / "intent" / "paper")
    figures += intent_step(out_dir / "intent" / ("evaluate" if full else ""))
    missing = [p for p in figures if not Path(p).is_file()]
    if missing:
        raise RuntimeError(f"the demo announced figures it did not write: {missing}")
    console.print("figures: " + ", ".join(str(p) for p in figures))
    elapsed = time.perf_counter() - start
    console.print(f"demo finished in {elapsed:.0f} s; files in {out_dir}/"
                  + ("" if full else "; `phri demo --full` adds the feature selection, Table 5, the loopback Net F/T "
                                     "and the paper's intention pipeline (about 15 minutes idle)"))
