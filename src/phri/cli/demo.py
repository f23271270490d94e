"""``phri demo``: the main job on simulated data, end to end, no services needed."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from phri.cli._apps import app, console


def selection_step(rec, out_dir: Path, seed: int) -> None:
    """Features of the 5 ms windows, the Spearman + RF-RFE selection, and the paper's selection beside ours."""
    from rich.table import Table

    from phri.cli._apps import progress_bar
    from phri.features import PAPER_SELECTION, extract_features, select_features
    from phri.grinding import window_dataset

    ws = window_dataset(rec, 5, seed=seed)
    features = extract_features(ws, channels="fz_n")   # the paper's pipeline: the normal force
    with progress_bar("RF-RFE feature elimination (5 ms)", len(features.names)) as advance:
        report = select_features(features, random_state=seed, callback=lambda done, total: advance(total=total))
    report.write(out_dir / "selection_5ms")
    table = Table(title="feature selection on 5 ms windows (Spearman > 0.9, then RF-RFE)")
    table.add_column("feature")
    table.add_column("Spearman group")
    table.add_column("RFE rank", justify="right")
    table.add_column("phri", justify="center")
    table.add_column("paper", justify="center")
    group_of = {m: rep for rep, members in report.groups for m in members}
    for name in features.names:
        table.add_row(name, f"-> {group_of[name]}" if name in group_of else "", str(report.ranking.get(name, "")),
                      "x" if name in report.selected else "", "x" if name in PAPER_SELECTION else "")
    console.print(table)


def model_step(rec, out_dir: Path, seed: int) -> Path:
    """Train the paper's LSTM on 5 ms windows of the training episodes; save the model file for the online step."""
    from phri import episode_split
    from phri.grinding import window_dataset
    from phri.models import StateModel

    ws = window_dataset(rec, 5, seed=seed)
    train, test = episode_split(ws, seed=seed)                # train/test WindowSets, disjoint episodes
    model = StateModel(random_state=seed).fit_windows(train)
    accuracy = float(model.score(test.X, test.y))
    path = model.save(out_dir / "state_5ms.pt", overwrite=True, extra={"test_accuracy_episode_split": accuracy})
    console.print(f"LSTM on the selected features of 5 ms windows: {100 * accuracy:.1f} % on held-out episodes "
                  f"(paper, shuffled windows: 97.0 %); model file {path}")
    return path


#: The reduced Table 5 of the demo: the first decision window and the one where the paper reaches 99 %.
DEMO_LENGTHS_MS = (5, 40)
DEMO_PROTOCOLS = ("paper", "episode")


def table5_step(out_dir: Path, episodes: int, seed: int, full: bool, **overrides) -> dict:
    """Table 5 (LSTM, LSTM-FCN, raw LSTM) through ``run_table``, the paper's value beside ours.

    ``overrides`` are further :class:`~phri.experiments.tables.ReproduceConfig` fields (the tests
    shrink the run with them). Returns the run's results.
    """
    from rich.table import Table

    from phri.cli._apps import progress_bar
    from phri.experiments.outputs import write_outputs
    from phri.experiments.paper import TABLE5
    from phri.experiments.tables import TABLE5_MODELS, ReproduceConfig, paper_table, run_table

    models = TABLE5_MODELS if full else tuple(TABLE5)      # reduced: the paper's three models, no peer
    cfg = ReproduceConfig(table=5, n_episodes=episodes, seed=seed, models=models,
                          **({} if full else {"lengths_ms": DEMO_LENGTHS_MS, "protocols": DEMO_PROTOCOLS}), **overrides)
    console.print(f"Table 5 ({'full' if full else 'reduced: ' + ', '.join(f'{L} ms' for L in DEMO_LENGTHS_MS)}; "
                  f"protocol {', '.join(cfg.protocols)}) ...")
    results = run_table(cfg, cache_dir=out_dir / "cache", n_workers=2, progress=progress_bar)
    write_outputs(results, out_dir)
    paper = paper_table(5)
    for protocol, ours in results["tables"].items():
        table = Table(title=f"Table 5, protocol {protocol}: accuracy % ours (paper's, shuffled 3:1 split)")
        table.add_column("window")
        for m in models:
            table.add_column(m, justify="right")
        for L, row in ours.items():
            table.add_row(f"{L:g} ms", *(f"{100 * row[m]:.1f} ({100 * paper[float(L)][m]:.1f})"
                                         if m in row and m in paper[float(L)]
                                         else (f"{100 * row[m]:.1f}" if m in row else "–") for m in models))
        console.print(table)
    t = results["timings_s"]
    console.print(f"Table 5: {len(results['cells'])} trainings in {t['total']:.0f} s; results.json, table5.md, "
                  f"heat maps and Figure 8 in {out_dir}/" + (f"; skipped {results['skipped']}" if results["skipped"] else ""))
    return results


def online_step(model_path: Path, out_dir: Path) -> None:
    """Replay a simulated pass through the simulated Net F/T device into the online classifier."""
    from rich.table import Table

    from phri.grinding import simulate
    from phri.online.demo import online_demo

    console.print("online: simulated Net F/T (loopback RDT, 7 kHz) -> online classifier, a decision every 1 ms ...")
    summary = online_demo(model_path, simulate(n_episodes=2, seed=1000), out_dir, seconds=10.0)  # 2 passes >= 10 s
    table = Table(title="online reaction time (true change -> first stable correct decision)")
    for col in ("transition", "changes", "detected", "median [ms]", "p95 [ms]"):
        table.add_column(col, justify="right")

    def ms(value):
        return "–" if value is None else f"{value:.1f}"

    for name, r in summary.get("reaction_time", {}).items():
        table.add_row(name, str(r["n"]), str(r["detected"]), ms(r["median_ms"]), ms(r["p95_ms"]))
    human = summary.get("human_contact", {})
    table.add_row("human contact (any -> collaborative)", str(human.get("n", 0)), str(human.get("detected", 0)),
                  ms(human.get("median_ms")), ms(human.get("p95_ms")))
    console.print(table)
    console.print(f"time to fault after an injected sensor fault: {ms(summary.get('time_to_fault_ms'))} ms; "
                  f"timeline figure in {out_dir}/")


def intent_step(out_dir: Path) -> None:
    """Liu & Hao: collect under adaptive impedance, train the RBF network, compare in closed loop."""
    from rich.table import Table

    from phri.intent import run_intent_demo

    console.print("intention estimation: collect -> train RBF network -> closed-loop comparison ...")
    h = run_intent_demo(out_dir, quick=True)
    table = Table(title="human intention estimation (1-D slide; paper: Liu & Hao, Table 2)")
    for col in ("", "adaptive impedance", "RBF network", "change"):
        table.add_column(col, justify="right")
    table.add_row("mean |force| [N]", f"{h['mean_force_admittance_n']:.1f}", f"{h['mean_force_rbf_n']:.1f}",
                  f"{-h['reduction_percent']:+.1f} %")
    table.add_row("paper", "24.2", "3.9", "-83.8 %")
    table.add_row("lag [ms]", f"{1000 * h['lag_admittance_s']:.0f}", f"{1000 * h['lag_rbf_s']:.0f}",
                  f"{1000 * (h['lag_rbf_s'] - h['lag_admittance_s']):+.0f} ms")
    table.add_row("paper", "", "", "about -70 ms")
    console.print(table)
    console.print(f"estimate RMSE {h['estimate_rmse_m_per_s']:.3f} m/s; planar arm: mean force "
                  f"{-h['arm2dof_reduction_percent']:+.1f} %; files in {out_dir}/")


@app.command("demo")
def demo_cmd(
    out_dir: Path = typer.Option(Path("phri-demo"), "--out-dir", "-o", help="Folder for the demo's files."),
    episodes: int = typer.Option(40, "--episodes", "-n", help="Simulated grinding passes."),
    seed: int = typer.Option(0, help="Random seed."),
    full: bool = typer.Option(False, "--full",
                              help="Run the whole Table 5 (11 lengths, both protocols; ~35 min on 2 cores)."),
) -> None:
    """Grinding: simulate, windows, features + selection, Figure 2, train, reduced Table 5, online. Intention: RBF."""
    from rich.table import Table

    from phri.cli.grinding import simulate_with_progress, state_table
    from phri.grinding import PAPER_WINDOW_MS, GrindingConfig, window_dataset
    from phri.io import write_recording, write_windows
    from phri.plots import plot_states

    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rec = simulate_with_progress(GrindingConfig(), episodes, seed)
    write_recording(rec, out_dir / "grinding.h5", overwrite=True)
    console.print(f"simulated {rec}")
    console.print(state_table(rec))

    table = Table(title="window data set (balanced, pure windows)")
    for col in ("length", "windows", "timesteps", "per class", "episodes"):
        table.add_column(col, justify="right")
    for length in PAPER_WINDOW_MS:
        ws = window_dataset(rec, length, seed=seed)
        if length in (5, 40, 100):
            write_windows(ws, out_dir / f"windows_{length}ms.h5", overwrite=True)
        table.add_row(f"{length} ms", str(ws.n_windows), str(ws.n_timesteps), str(min(ws.class_counts().values())),
                      str(len(set(ws.episode.tolist()))))
    console.print(table)
    selection_step(rec, out_dir, seed)
    figure = plot_states(rec, out_dir / "figure2_states.png")
    console.print(f"figure: {figure}")
    model_path = model_step(rec, out_dir, seed)
    table5_step(out_dir / "table5", episodes, seed, full)
    online_step(model_path, out_dir / "online")
    intent_step(out_dir / "intent")
    console.print(f"demo finished in {time.perf_counter() - start:.1f} s; files in {out_dir}/")
