"""The typer apps every CLI module registers on, and the shared error handling."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import typer
from rich.console import Console

app = typer.Typer(help="phri: physical human-robot interaction toolkit.", no_args_is_help=True, add_completion=False,
                  pretty_exceptions_show_locals=False)
grinding_app = typer.Typer(help="Collaborative grinding state recognition (Chen et al. 2022).", no_args_is_help=True)
intent_app = typer.Typer(help="Human intention estimation: phri's recommended estimator is the intention Kalman filter (1 kg limb, the handle's mass identified unheld, guard falling back to a light 0.5 kg / 2 N*s/m admittance, or to 4 kg / 40 N*s/m for a heavy rigid limb, latching after the third divergence; passivity layer; `evaluate`); collect/train/compare reproduce Liu & Hao's RBF network.", no_args_is_help=True)


SMALL_ENV = "PHRI_SMALL"
#: ``PHRI_SMALL=1``: small default sizes, so that any documented command finishes in seconds as a smoke
#: test (the README's commands in CI). Only defaults change: an option given on the command line wins.
#: Keys: command path, then the command function's parameter names.
_SMALL_GENERIC = {"windows": {"n_windows": 500}, "select": {"n_estimators": 10},
                  "train": {"iterations": 20, "n_windows": 500}, "stream": {"seconds": 3.0}}
SMALL_DEFAULTS: dict[str, dict] = {
    "demo": {"episodes": 6, "train_passes": 6},
    **_SMALL_GENERIC,                   # the commands on any recording, at the top level and their old spellings
    "grinding": {**_SMALL_GENERIC,
        "simulate": {"episodes": 4},
        "reproduce": {"episodes": 6, "n_windows": 500, "iterations": 10, "recommended_iterations": 200,
                      "minirocket_train": 200, "config": "varied"},
        "evaluate-online": {"episodes": 1, "timeline_s": 3.0},
    },
    "intent": {"sweep": {"seeds": 2}, "evaluate": {"seeds": 2, "episodes": 1, "test_s": 4.0, "safety": False}},
}


def small_mode() -> bool:
    """True when ``$PHRI_SMALL`` asks for small default sizes (1, true, yes, on)."""
    import os

    return os.environ.get(SMALL_ENV, "").strip().lower() in ("1", "true", "yes", "on")


@app.callback()
def _root(ctx: typer.Context, threads: int | None = typer.Option(
        None, "--threads", envvar="PHRI_THREADS", min=1,
        help="Threads for torch/numba/BLAS in this process (default: the physical core count; "
             "pool workers always use one each).")) -> None:
    """phri: physical human-robot interaction toolkit.

    Set PHRI_SMALL=1 for small default sizes (a quick smoke run of any command).
    """
    from phri._threads import configure_threads

    configure_threads(threads)
    if small_mode():
        ctx.default_map = {**SMALL_DEFAULTS, **(ctx.default_map or {})}


app.add_typer(grinding_app, name="grinding")
app.add_typer(intent_app, name="intent")

console = Console(stderr=True)


@contextmanager
def progress_bar(description: str, total: int) -> Iterator:
    """Progress on stderr, yields ``advance(n=1, total=None, info=None)`` (``total`` corrects the length).

    A rich bar in a terminal, plain periodic lines with done/total and ETA in a log (:mod:`phri._progress`).
    """
    from phri._progress import progress

    with progress(description, total) as advance:
        yield advance


def run(argv: list[str] | None = None) -> int:
    """Run the CLI; bad input, a missing extra, an unfitted model or a diverged run (any
    :class:`~phri.errors.PhriError`) becomes one red line and exit code 2 (no traceback).

    Every command's numeric options are checked first (:func:`phri.cli._validate.install`), and a
    command-line parsing error (text for a number, a missing option) is one line naming the option.
    """
    from phri.cli._help import fill_registry_help, wants_help
    from phri.cli._validate import install, usage_line
    from phri.errors import PhriError

    if wants_help(argv):
        fill_registry_help(app, argv)   # the registered model kinds or sensor schemes, plug-ins included
    try:
        code = install(app)(args=argv, standalone_mode=False)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except (PhriError, FileExistsError) as exc:
        console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        return 2
    except Exception as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":          # `phri grinding` alone: the help, as before
            exc.show()
            return exc.exit_code
        if type(exc).__name__ == "Abort":
            console.print("Aborted!")
            return 1
        if hasattr(exc, "exit_code") and hasattr(exc, "format_message"):   # a click usage error
            console.print(f"[bold red]error:[/] {usage_line(exc)}", highlight=False, soft_wrap=True)
            return exc.exit_code
        import os

        if os.environ.get("PHRI_DEBUG", "").strip() not in ("", "0"):
            raise
        # a bug, not bad input: one line and exit 1 for the user; the traceback with PHRI_DEBUG=1
        console.print(f"[bold red]internal error:[/] {type(exc).__name__}: {' '.join(str(exc).split())[:300]} "
                      "(a bug in phri: run again with PHRI_DEBUG=1 for the traceback, and report it)",
                      highlight=False, soft_wrap=True)
        return 1
    return code if isinstance(code, int) else 0
