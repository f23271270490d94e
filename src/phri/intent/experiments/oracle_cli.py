"""The command line the oracle experiments share (:mod:`~phri.intent.experiments.ceilings`,
:mod:`~phri.intent.experiments.follower_bound`): the scored seeds, the episodes, JSON or tables, a figure, a fixed peer.

>>> a = oracle_parser("demo", "write it here").parse_args(["--seeds", "2", "--peer", "0.5", "0.0625"])
>>> a.seeds, a.episodes, peer_of(a)
(2, 2, (0.5, 0.0625))
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable

__all__ = ["oracle_parser", "peer_of", "print_progress", "report"]


def oracle_parser(description: str, figure_help: str) -> argparse.ArgumentParser:
    """A parser with the options every oracle experiment takes; the caller adds its own."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--seeds", type=int, default=8, help="the scored seeds 0..n-1")
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of tables")
    p.add_argument("--figure", default=None, help=figure_help)
    p.add_argument("--peer", nargs=2, type=float, default=None, metavar=("M_D_KG", "C_D_NS_PER_M"),
                   help="compare against this fixed admittance instead of the evaluation's retuned one")
    return p


def peer_of(args: argparse.Namespace) -> tuple[float, float] | None:
    """``--peer`` as ``(M_d, C_d)``, or None: the evaluation's retuned peer."""
    return tuple(args.peer) if args.peer else None


def print_progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def report(args: argparse.Namespace, result: dict, figure: Callable[[str, dict], None],
           summary_lines: Callable[[dict], list[str]]) -> None:
    """The figure where ``--figure`` asks for one, then the result as JSON (``--json``) or as tables on stdout."""
    if args.figure:
        figure(args.figure, result)
    print(json.dumps(result, indent=1) if args.json else "\n".join(summary_lines(result)))
