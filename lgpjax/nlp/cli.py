"""``lgpjax nlp``: solve trajectory NLPs from a JSONL file, write example problems.

* ``lgpjax nlp solve PROBLEMS.jsonl --out SOLUTIONS.jsonl [--backend jax|ipopt] [--tol 1e-3] [--chunk N]``
  reads and validates every problem first, streaming (any defect: one-line error, exit 2,
  no output file), then reads them again in chunks of ``--chunk`` problems, solves each
  chunk — the ``jax`` backend in one batched call per chunk, the ``ipopt`` backend one
  after the other — and streams one solution a line in input order into a temporary file
  that replaces ``--out`` when the last chunk is written (atomically). Memory is bounded
  by the chunk, not the file; progress goes to stderr. Exit 0 when the file was solved,
  whatever the verdicts (infeasible problems are results, not errors).

``lgpjax nlp example`` (random problems on the reference scene) is registered by
:mod:`lgpjax.lgp.cli`, next to the instances it writes: this package imports nothing
from the planner. Other packages add ``nlp`` subcommands through :func:`subcommands`.

Argument parsing is light; JAX and CasADi are imported by the handlers.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from lgpjax.errors import ConfigError
from lgpjax.nlp.problem import DEFAULT_TOL

BACKENDS = ("jax", "ipopt")


def _positive_tol(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--tol must be a number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"--tol must be a finite number > 0, got {text!r}")
    return value


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


DEFAULT_CHUNK = 256
"""Problems per chunk of ``nlp solve`` (each chunk is one batched solver call)."""

MAX_CHUNK = 8192


def _chunk(text: str) -> int:
    value = _count(text)
    if value > MAX_CHUNK:
        raise argparse.ArgumentTypeError(f"--chunk must be at most {MAX_CHUNK}, got {value}")
    return value


def subcommands(subparsers: argparse._SubParsersAction) -> argparse._SubParsersAction:
    """The subcommand action of the ``nlp`` parser that :func:`register` added to ``subparsers``."""
    return subparsers.choices["nlp"].subcommands


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``nlp`` with its subcommand ``solve`` to the top-level parser."""
    nlp = subparsers.add_parser(
        "nlp",
        help="solve batched trajectory NLPs (JAX augmented-Lagrangian Gauss-Newton, or IPOPT)",
        description=(
            "Trajectory NLPs of LGP skeletons: minimise acceleration + obstacle potential subject to "
            "waypoint circles and obstacle clearance (static, time-windowed and moving discs)."
        ),
    )
    nlp.set_defaults(func=lambda args: _print_help(nlp))
    commands = nlp.add_subparsers(dest="nlp_command", metavar="SUBCOMMAND")
    nlp.subcommands = commands

    solve = commands.add_parser(
        "solve",
        help="solve every problem of a JSONL file and write the solutions as JSONL",
        description=(
            "Read PROBLEMS.jsonl (one problem a line, validated in full before solving), solve them in "
            "chunks and write one solution a line, in input order, to --out: id, status (solved / "
            "infeasible / max_iter), feasible, cost, max_violation, trajectory (T+1 points incl. x0), "
            "iterations, time_s. Bad input: a one-line error naming the line and field, exit code 2, no "
            "output file."
        ),
    )
    solve.add_argument("problems", metavar="PROBLEMS.jsonl", help="input problems, one JSON object a line")
    solve.add_argument("--out", required=True, metavar="SOLUTIONS.jsonl", help="output file (written atomically)")
    solve.add_argument(
        "--backend", choices=BACKENDS, default="jax",
        help="jax: the whole file in one batched call (default); ipopt: CasADi/IPOPT one by one (needs the ipopt extra)",
    )
    solve.add_argument(
        "--tol", type=_positive_tol, default=DEFAULT_TOL,
        help=f"feasibility tolerance on max_violation, metres (default {DEFAULT_TOL:g})",
    )
    solve.add_argument("--starts", type=_count, default=1,
                       help="jax: solve every problem from this many initialisations in the same batch and keep "
                            "the best feasible one (default 1)")
    solve.add_argument("--no-homotopy", action="store_true",
                       help="jax: no extra starts round the discs of a gap the straight path threads")
    solve.add_argument("--no-penalty-starts", action="store_true",
                       help="jax: one solve per start at the default initial penalty, without the second solve at a "
                            "soft one (about half the time; more problems end in costlier local optima)")
    solve.add_argument("--chunk", type=_chunk, default=DEFAULT_CHUNK,
                       help=f"problems read, solved and written at a time (bounded memory; default {DEFAULT_CHUNK})")
    solve.add_argument("--no-compile-cache", action="store_true",
                       help="jax: do not use the persistent compilation cache (also: LGPJAX_COMPILE_CACHE=0)")
    solve.set_defaults(func=_solve)



def _print_help(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def _solve(args: argparse.Namespace) -> int:
    from lgpjax.fileio import atomic_write_text
    from lgpjax.fileio import check_output_path as check_not_an_input
    from lgpjax.nlp.io import check_output_path, iter_problems, solution_to_json

    check_not_an_input(args.out, inputs=[args.problems])  # --out X.jsonl must not replace the problems
    total = sum(1 for _ in iter_problems(args.problems))  # validate everything, bounded memory
    check_output_path(args.out)
    if args.backend == "jax":
        from lgpjax.nlp.compile_cache import enable_compile_cache
        from lgpjax.nlp.solver import SolverOptions, solve_problems

        enable_compile_cache(disabled=args.no_compile_cache)
        options = SolverOptions(tol=args.tol, starts=args.starts, homotopy=not args.no_homotopy,
                                penalty_starts=() if args.no_penalty_starts else SolverOptions.penalty_starts)
        solve_chunk = lambda chunk: solve_problems(chunk, options)  # noqa: E731
    elif args.backend == "ipopt":
        from lgpjax.nlp.ipopt import solve_problems_ipopt

        solve_chunk = lambda chunk: solve_problems_ipopt(chunk, tol=args.tol)  # noqa: E731
    else:  # pragma: no cover - argparse restricts the choices
        raise ConfigError(f"unknown backend {args.backend!r}; choose one of {', '.join(BACKENDS)}")
    start = time.perf_counter()
    counts = {"solved": 0, "feasible": 0}

    def lines():
        chunk = []
        for problem in iter_problems(args.problems):
            chunk.append(problem)
            if len(chunk) == args.chunk:
                yield from _solved_lines(chunk)
                chunk = []
        if chunk:
            yield from _solved_lines(chunk)

    def _solved_lines(chunk):
        solutions = solve_chunk(chunk)
        if [s.id for s in solutions] != [p.id for p in chunk]:  # pragma: no cover - a solver bug
            raise RuntimeError("the solver returned solutions out of input order")
        for s in solutions:
            for note in s.warnings:
                print(f"lgpjax nlp solve: warning: problem {s.id!r}: {note}", file=sys.stderr)
        counts["solved"] += len(solutions)
        counts["feasible"] += sum(bool(s.feasible) for s in solutions)
        if total > len(chunk):
            print(f"lgpjax nlp solve: {counts['solved']} / {total} problems solved "
                  f"({time.perf_counter() - start:.1f} s)", file=sys.stderr, flush=True)
        for s in solutions:
            yield json.dumps(solution_to_json(s), allow_nan=False, separators=(",", ":")) + "\n"

    atomic_write_text(args.out, lines())
    elapsed = time.perf_counter() - start
    print(
        f"{counts['solved']} problems, {counts['feasible']} feasible at tol {args.tol:g} "
        f"({args.backend}, {elapsed:.2f} s) -> {args.out}",
        file=sys.stdout,
    )
    return 0
