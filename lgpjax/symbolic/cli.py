"""``lgpjax skeletons``: all tie-shortest skeletons of a PDDL problem.

Output contract (other tools depend on it): with ``--json`` one JSON object
``{"length": L, "count": C, "skeletons": [[["move", "big_shelf"], ...], ...]}``
(plus ``"cost"`` with ``--search dijkstra``), at most ``--max`` skeletons, ``count``
the exact total. Without ``--json`` a readable listing. Both are streamed: skeletons
are written as they are enumerated, so ``--max 200000`` holds one skeleton at a time,
not the whole list. Bad input, an unreachable goal and a search stopped by
``--time-limit`` / ``--memory-limit`` give a one-line message and exit code 2; PDDL
warnings (a time specifier flattened in a plain action) are one line each on stderr.
Progress of a long search is shown on stderr: a live line on a terminal (every second),
one line every 10 s otherwise, nothing for a search that ends sooner (``--no-progress``:
never).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from fractions import Fraction

DEFAULT_MAX = 100
DEFAULT_MEMORY_LIMIT_MB = 2048.0
PROGRESS_EVERY_S = {"terminal": 1.0, "pipe": 10.0}  # a live line on a terminal; a line every 10 s otherwise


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
    parser.add_argument(
        "--time-limit", type=_positive, default=None, metavar="SECONDS",
        help="stop the search after SECONDS with a message saying how far it got (default: no limit)",
    )
    parser.add_argument(
        "--memory-limit", type=_positive, default=DEFAULT_MEMORY_LIMIT_MB, metavar="MB",
        help=f"stop the search when its arrays hold more than MB megabytes (default {DEFAULT_MEMORY_LIMIT_MB:g})",
    )
    parser.add_argument(
        "--progress", action=argparse.BooleanOptionalAction, default=None,
        help="report the search's progress on stderr every second (default: every second on a terminal, "
        "every 10 s otherwise, starting after that long; --no-progress: never)",
    )
    parser.set_defaults(func=run)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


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


def _progress_printer(to_terminal: bool, after_s: float):
    """A progress callback writing one line per report (rewritten in place on a terminal),
    silent for the first ``after_s`` seconds (a quick search shows nothing)."""
    state = {"shown": False}

    def report(progress) -> None:
        if progress.elapsed_s < after_s:
            return
        line = f"lgpjax skeletons: {progress.line()}"
        if to_terminal:
            sys.stderr.write("\r" + line + "\033[K")
        else:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()
        state["shown"] = True

    def finish() -> None:
        if state["shown"] and to_terminal:
            sys.stderr.write("\r\033[K")
            sys.stderr.flush()

    return report, finish


def _stream_json(out, header: dict, skeletons) -> None:
    """Write ``{**header, "skeletons": [...]}`` exactly as ``json.dump`` would, one skeleton at a time."""
    head = json.dumps(header)
    out.write(head[:-1] + ', "skeletons": [')
    for k, skeleton in enumerate(skeletons):
        if k:
            out.write(", ")
        out.write(json.dumps([list(action) for action in skeleton]))
    out.write("]}\n")


def run(args: argparse.Namespace) -> int:
    """Handler of ``lgpjax skeletons``."""
    from lgpjax.symbolic.grounding import ground
    from lgpjax.symbolic.limits import SearchLimits
    from lgpjax.symbolic.pddl import PddlWarning, load_domain, load_problem
    from lgpjax.symbolic.search import search

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PddlWarning)  # printed below, one line each
        domain = load_domain(args.domain)
    for line in domain.warnings:
        print(f"lgpjax skeletons: warning: {line}", file=sys.stderr)
    problem = load_problem(args.problem, domain)
    terminal = sys.stderr.isatty()
    every = PROGRESS_EVERY_S["terminal" if terminal or args.progress else "pipe"]
    if args.progress is False:
        report, finish = None, lambda: None
    else:
        report, finish = _progress_printer(terminal, every)
    limits = SearchLimits(time_s=args.time_limit, memory_mb=args.memory_limit, progress=report,
                          progress_every_s=every)
    try:
        result = search(ground(domain, problem), args.search, limits=limits)
    finally:
        finish()
    skeletons = result.skeletons(args.max)
    out = sys.stdout
    if args.json:
        header = {"length": result.length, "count": result.count}
        if args.search == "dijkstra":
            header["cost"] = _number(result.cost)
        _stream_json(out, header, skeletons)
        return 0
    out.write(f"problem {problem.name} (domain {domain.name}), search {args.search}\n")
    out.write(f"length {result.length}\n")
    if args.search == "dijkstra":
        out.write(f"cost {_number(result.cost)}\n")
    out.write(f"count {result.count}\n")
    shown = min(args.max, result.count)
    out.write(f"skeletons (showing {shown} of {result.count}):\n")
    width = len(str(shown))
    for i, skeleton in enumerate(skeletons, 1):
        steps = " ".join("(" + " ".join(action) + ")" for action in skeleton) or "(empty: the start state is a goal)"
        out.write(f"  {i:>{width}}. {steps}\n")
    return 0
