"""The ``lgpjax`` command line.

Subcommands are registered by the subsystems (each ``lgpjax/<part>/cli.py`` has a
``register(subparsers)`` that adds its parsers and sets ``func``); this module only
dispatches. Argument parsing imports nothing heavy, so ``lgpjax --help`` is fast;
JAX is imported by the handlers that need it.

Any :class:`lgpjax.errors.LgpjaxError` becomes one line on stderr and exit code 2.
Anything else that escapes a handler is a bug, not bad input: it is reported on one line
as an internal error with exit code 1 (``LGPJAX_TRACEBACK=1`` shows the traceback), except a
write that hit a limit of the machine (the file-size limit of ``ulimit -f``, a full disk or
quota), which is bad circumstance, not a bug: one line with the reason and exit code 2;
running out of memory is reported the same way. Ctrl-C (SIGINT) prints ``lgpjax: interrupted`` and exits with 130. When the process is
the command line itself (``main()`` called without ``argv``: the console script and
``python -m lgpjax``), it then ends with :func:`os._exit` instead of a normal
interpreter shutdown: XLA's worker threads may still be inside an interrupted
computation, and finalising the interpreter under them crashes (SIGSEGV, exit 139).
Everything that matters is done by then: output files are written atomically and the
temporary ones are removed while the interrupt unwinds; stdout and stderr are flushed.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import sys
from collections.abc import Sequence

from lgpjax import __version__
from lgpjax.errors import LgpjaxError

# Modules that contribute subcommands, in the order they appear in --help.
COMMAND_MODULES: tuple[str, ...] = (
    "lgpjax.symbolic.cli",
    "lgpjax.nlp.cli",
    "lgpjax.data.cli",
    "lgpjax.eval.cli",
    "predict.cli",
)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="lgpjax",
        description=(
            "JAX-accelerated Dynamic Logic-Geometric Programming for human-robot collaboration: "
            "symbolic skeleton search, batched trajectory NLPs, MoGaze-format data."
        ),
    )
    parser.add_argument("--version", action="version", version=f"lgpjax {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as error:
            if error.name == name:  # subsystem not present in this build
                continue
            raise
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0 if args.command is None else 2
    try:
        return int(args.func(args) or 0)
    except LgpjaxError as error:
        message = " ".join(str(error).split("\n"))
        print(f"lgpjax {args.command}: error: {message}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("lgpjax: interrupted", file=sys.stderr)
        if argv is None:  # the process's own command line: skip the interpreter shutdown
            _hard_exit(130)
        return 130
    except MemoryError:
        print(f"lgpjax {args.command}: error: out of memory (the input asks for more than this machine has)",
              file=sys.stderr)
        return 1
    except Exception as error:  # a bug: one line, the traceback on request
        if isinstance(error, OSError) and error.errno in _WRITE_LIMITS:  # a full disk, ulimit -f: not a bug
            from lgpjax.fileio import write_failure

            where = f"{error.filename}: " if error.filename else ""
            print(f"lgpjax {args.command}: error: {where}a write failed ({write_failure(error)})", file=sys.stderr)
            return 2
        if os.environ.get("LGPJAX_TRACEBACK"):
            raise
        message = " ".join(str(error).split())[:500]
        print(f"lgpjax {args.command}: internal error: {type(error).__name__}: {message} "
              "(a bug; LGPJAX_TRACEBACK=1 shows the traceback)", file=sys.stderr)
        return 1


_WRITE_LIMITS = (errno.EFBIG, errno.ENOSPC, errno.EDQUOT)


def _hard_exit(code: int) -> None:
    """Flush stdout / stderr and end the process at once (no finalisation, see the module docstring)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
