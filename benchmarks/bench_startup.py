"""Start-up time of the ``phri`` command: ``phri --help`` against the eager import it used to pay.

``phri --help`` (and every subcommand's ``--help``) imports only typer, rich and the CLI modules;
torch, numba, scikit-learn, matplotlib and h5py load inside the command that needs them.
``phri train --help`` lists the registered model kinds from their names
(``phri.models.registry.BUILT_IN_KINDS``, plug-ins' entry points), without importing the kinds'
modules (torch); before issue 22 it imported ``phri.models`` (the row "train --help, before"). The
baseline, run in the same session, is a process that imports what ``--help`` loaded before the imports
were made lazy (the CLI plus ``phri.intent``, the models and ``phri.grinding``). Median of
``--repeats`` fresh processes each; prints the ratios.

    python benchmarks/bench_startup.py --repeats 5
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time


def _median_s(cmd: list[str], repeats: int) -> tuple[float, float]:
    """Median wall and CPU seconds (user + system, of the child process) of ``repeats`` fresh runs: the CPU
    figure is what the start-up costs on an idle machine, the wall figure grows with the load."""
    import resource

    walls, cpus = [], []
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return statistics.median(walls), statistics.median(cpus)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    phri = shutil.which("phri") or sys.exit("phri is not on PATH (pip install -e .)")
    rows = {
        "phri --help": [phri, "--help"],
        "phri stream --help (lists the sensor schemes)": [phri, "stream", "--help"],
        "phri train --help (lists the model kinds by name)": [phri, "train", "--help"],
        "train --help, before: the CLI and phri.models (torch)": [
            sys.executable, "-c", "import phri.cli, phri.models.kinds, phri.models.pipeline"],
        "python -c 'import typer, rich' (floor)": [sys.executable, "-c", "import typer, rich.console"],
        "eager: import phri.cli, intent, models, grinding (before)": [
            sys.executable, "-c", "import phri.cli, phri.intent, phri.models.pipeline, phri.models.kinds, phri.grinding"],
    }
    import os

    result = {name: _median_s(cmd, args.repeats) for name, cmd in rows.items()}
    print(f"median of {args.repeats} fresh processes, load average {os.getloadavg()[0]:.1f}")
    for name, (wall, cpu) in result.items():
        print(f"{name:60s} {1e3 * wall:8.0f} ms wall {1e3 * cpu:8.0f} ms CPU")
    base = result["eager: import phri.cli, intent, models, grinding (before)"]
    short = result["phri --help"]
    print(f"phri --help is {base[0] / short[0]:.1f}x faster than the eager import (wall; {base[1] / short[1]:.1f}x CPU)")
    train = result["phri train --help (lists the model kinds by name)"]
    before = result["train --help, before: the CLI and phri.models (torch)"]
    print(f"phri train --help is {before[0] / train[0]:.1f}x faster than importing phri.models for it (wall; "
          f"{before[1] / train[1]:.1f}x CPU): {1e3 * train[1]:.0f} ms CPU, {1e3 * train[0]:.0f} ms wall; target <= 500 ms "
          f"wall on an idle machine: {'met' if train[0] <= 0.5 else 'met by CPU time' if train[1] <= 0.5 else 'NOT met'}")

if __name__ == "__main__":
    main()
