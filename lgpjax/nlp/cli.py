"""``lgpjax nlp``: solve trajectory NLPs from a JSONL file, write example problems.

* ``lgpjax nlp solve PROBLEMS.jsonl --out SOLUTIONS.jsonl [--backend jax|ipopt] [--tol 1e-3]``
  reads and validates every problem first (any defect: one-line error, exit 2, no
  output file), then solves them — the ``jax`` backend in one batched call over the
  whole file (bucketed by shape), the ``ipopt`` backend one after the other — and
  writes one solution a line in input order, atomically. Exit 0 when the file was
  solved, whatever the verdicts (infeasible problems are results, not errors).
* ``lgpjax nlp example --out FILE [--n N] [--seed S]`` writes ``N`` random realistic
  problems on the reference scene (:func:`lgpjax.lgp.instances.example_problems`).

Argument parsing is light; JAX and CasADi are imported by the handlers.
"""

from __future__ import annotations

import argparse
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


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``nlp`` with its subcommands ``solve`` and ``example`` to the top-level parser."""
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

    solve = commands.add_parser(
        "solve",
        help="solve every problem of a JSONL file and write the solutions as JSONL",
        description=(
            "Read PROBLEMS.jsonl (one problem a line, validated in full before solving), solve them and "
            "write one solution a line, in input order, to --out: id, status (solved / infeasible / "
            "max_iter), feasible, cost, max_violation, trajectory (T+1 points incl. x0), iterations, "
            "time_s. Bad input: a one-line error naming the line and field, exit code 2, no output file."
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
    solve.add_argument("--no-compile-cache", action="store_true",
                       help="jax: do not use the persistent compilation cache (also: LGPJAX_COMPILE_CACHE=0)")
    solve.set_defaults(func=_solve)

    example = commands.add_parser(
        "example",
        help="write random realistic problems (reference scene) as a JSONL problems file",
        description=(
            "Write N random skeleton NLPs on the reference scene (table, shelves, chairs, 1-3 humans; "
            "moves end on limit circles, pick / place hold there; move 30 / pick 5 / place 5 steps) to "
            "--out, ready for 'nlp solve'."
        ),
    )
    example.add_argument("--out", required=True, metavar="FILE", help="output JSONL file (written atomically)")
    example.add_argument("--n", type=_count, default=8, help="number of problems (default 8)")
    example.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    example.add_argument("--humans", default="static,window,moving", type=_disc_kinds,
                         help="kinds of human discs to draw from: static, window (a time window), moving "
                              "(a walking path); comma-separated (default all three)")
    example.set_defaults(func=_example)


def _disc_kinds(text: str) -> str:
    kinds = [k.strip() for k in text.split(",") if k.strip()]
    known = ("static", "window", "moving")
    bad = [k for k in kinds if k not in known]
    if not kinds or bad:
        raise argparse.ArgumentTypeError(f"--humans takes a comma-separated subset of {', '.join(known)}, got {text!r}")
    return ",".join(kinds)


def _print_help(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def _solve(args: argparse.Namespace) -> int:
    from lgpjax.fileio import check_output_path as check_not_an_input
    from lgpjax.nlp.io import check_output_path, read_problems, write_solutions

    check_not_an_input(args.out, inputs=[args.problems])  # --out X.jsonl must not replace the problems
    problems = read_problems(args.problems)
    check_output_path(args.out)
    start = time.perf_counter()
    if args.backend == "jax":
        from lgpjax.nlp.compile_cache import enable_compile_cache
        from lgpjax.nlp.solver import SolverOptions, solve_problems

        enable_compile_cache(disabled=args.no_compile_cache)
        solutions = solve_problems(problems, SolverOptions(tol=args.tol, starts=args.starts))
    elif args.backend == "ipopt":
        from lgpjax.nlp.ipopt import solve_problems_ipopt

        solutions = solve_problems_ipopt(problems, tol=args.tol)
    else:  # pragma: no cover - argparse restricts the choices
        raise ConfigError(f"unknown backend {args.backend!r}; choose one of {', '.join(BACKENDS)}")
    elapsed = time.perf_counter() - start
    if [s.id for s in solutions] != [p.id for p in problems]:  # pragma: no cover - a solver bug
        raise RuntimeError("the solver returned solutions out of input order")
    write_solutions(args.out, solutions)
    for s in solutions:
        for note in s.warnings:
            print(f"lgpjax nlp solve: warning: problem {s.id!r}: {note}", file=sys.stderr)
    n_feasible = sum(bool(s.feasible) for s in solutions)
    print(
        f"{len(solutions)} problems, {n_feasible} feasible at tol {args.tol:g} "
        f"({args.backend}, {elapsed:.2f} s) -> {args.out}",
        file=sys.stdout,
    )
    return 0


def _example(args: argparse.Namespace) -> int:
    from lgpjax.fileio import check_output_path, check_seed
    from lgpjax.lgp.instances import example_problems
    from lgpjax.nlp.io import write_problems

    check_seed(args.seed)
    check_output_path(args.out)
    problems = example_problems(args.n, seed=args.seed, disc_kinds=tuple(args.humans.split(",")))
    write_problems(args.out, problems)
    print(f"{len(problems)} problems (seed {args.seed}) -> {args.out}")
    return 0
