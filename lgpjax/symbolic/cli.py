"""``lgpjax skeletons``: all tie-shortest skeletons of a PDDL problem.

Output contract (other tools depend on it): with ``--json`` one JSON object
``{"length": L, "count": C, "skeletons": [[["move", "big_shelf"], ...], ...]}``
(plus ``"cost"`` with ``--search dijkstra``), at most ``--max`` skeletons, ``count``
the exact total. Without ``--json`` a readable listing. Bad input and an
unreachable goal give a one-line message and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from fractions import Fraction

DEFAULT_MAX = 100


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``skeletons`` subcommand."""
    parser = subparsers.add_parser(
        "skeletons",
        help="list all tie-shortest action skeletons of a PDDL problem",
        description=(
            "Parse a PDDL domain and problem, search breadth-first (or by Dijkstra over action "
            "durations) for every tie-shortest skeleton, and print its length, the exact number of "
            "tie-shortest skeletons and the first --max of them in lexicographic order."
        ),
    )
    parser.add_argument("domain", metavar="DOMAIN", help="PDDL domain file, e.g. configs/domains/set_table.pddl")
    parser.add_argument("problem", metavar="PROBLEM", help="PDDL problem file, e.g. configs/problems/set_table_4.pddl")
    parser.add_argument("--json", action="store_true", help='print one JSON object {"length", "count", "skeletons"}')
    parser.add_argument(
        "--max", type=_non_negative, default=DEFAULT_MAX, metavar="N",
        help=f"print at most N skeletons (default {DEFAULT_MAX}); the count is always the exact total",
    )
    parser.add_argument(
        "--search", choices=("bfs", "dijkstra"), default="bfs",
        help="bfs: every action costs 1 (default); dijkstra: an action costs its :duration",
    )
    parser.set_defaults(func=run)


def _non_negative(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {value}")
    return value


def _number(value):
    if isinstance(value, Fraction):
        return value.numerator if value.denominator == 1 else float(value)
    return value


def run(args: argparse.Namespace) -> int:
    """Handler of ``lgpjax skeletons``."""
    from lgpjax.symbolic.grounding import ground
    from lgpjax.symbolic.pddl import load_domain, load_problem
    from lgpjax.symbolic.search import search

    domain = load_domain(args.domain)
    problem = load_problem(args.problem, domain)
    result = search(ground(domain, problem), args.search)
    skeletons = [[list(action) for action in skeleton] for skeleton in result.skeletons(args.max)]
    if args.json:
        out = {"length": result.length, "count": result.count}
        if args.search == "dijkstra":
            out["cost"] = _number(result.cost)
        out["skeletons"] = skeletons
        json.dump(out, sys.stdout)
        sys.stdout.write("\n")
        return 0
    lines = [f"problem {problem.name} (domain {domain.name}), search {args.search}"]
    lines.append(f"length {result.length}")
    if args.search == "dijkstra":
        lines.append(f"cost {_number(result.cost)}")
    lines.append(f"count {result.count}")
    shown = len(skeletons)
    lines.append(f"skeletons (showing {shown} of {result.count}):")
    width = len(str(shown))
    for i, skeleton in enumerate(skeletons, 1):
        steps = " ".join("(" + " ".join(action) + ")" for action in skeleton) or "(empty: the start state is a goal)"
        lines.append(f"  {i:>{width}}. {steps}")
    print("\n".join(lines))
    return 0
