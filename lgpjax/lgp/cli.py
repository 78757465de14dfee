"""``lgpjax nlp example``: random skeleton NLPs on the reference scene, registered beside their builder.

The command belongs to the ``nlp`` group (it writes the input format of ``lgpjax nlp solve``),
but its problems come from the planner's skeleton -> NLP builder
(:func:`lgpjax.lgp.instances.example_problems`), so it is registered here, into the group that
:mod:`lgpjax.nlp.cli` created: the NLP package imports nothing from the planner.
"""

from __future__ import annotations

import argparse

from lgpjax.nlp.cli import _count, subcommands


def _disc_kinds(text: str) -> str:
    kinds = [k.strip() for k in text.split(",") if k.strip()]
    known = ("static", "window", "moving")
    bad = [k for k in kinds if k not in known]
    if not kinds or bad:
        raise argparse.ArgumentTypeError(f"--humans takes a comma-separated subset of {', '.join(known)}, got {text!r}")
    return ",".join(kinds)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``example`` to the ``nlp`` group (which :mod:`lgpjax.nlp.cli` must have registered first)."""
    example = subcommands(subparsers).add_parser(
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
