"""``lgpjax view DIR``: write (and optionally serve) the interactive page of an evaluation."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "view",
        help="write DIR/index.html: every run of an evaluation, interactive (opens from file://)",
        description=(
            "Write DIR/index.html from DIR/segments.jsonl (an `lgpjax eval --out DIR` directory) and print its "
            "path: one self-contained page (data embedded, nothing fetched) with a sortable, filterable table of "
            "every run and, for a chosen run, the room from above beside the other modes' runs of its segment, "
            "with play / pause and a 10 Hz time slider. Open it in a browser from the file system."
        ),
    )
    parser.add_argument("dir", type=Path, metavar="DIR", help="evaluation output directory (holds segments.jsonl)")
    parser.add_argument("--serve", action="store_true", help="also serve the page on http://127.0.0.1:PORT (this machine only)")
    parser.add_argument("--port", type=int, default=8000, help="port for --serve (default 8000; 0: any free port)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lgpjax.eval.viewer import ViewerError, serve, write_view

    if args.serve and not 0 <= args.port <= 65535:
        raise ViewerError(f"--port {args.port}: must be 0 .. 65535")
    path = write_view(args.dir)
    print(path)
    if args.serve:
        serve(path, args.port)
    return 0
