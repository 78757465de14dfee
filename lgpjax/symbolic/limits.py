"""Bounds on one skeleton search: a time limit, a memory limit, progress reports.

A search of ``k`` objects that must each be fetched alone settles up to about ``4^k``
states (each object on one of three locations or carried); past about 12 objects with
distinct starts and goals that is minutes and gigabytes. :class:`SearchLimits` bounds it:
the search checks the elapsed time and the bytes of its own arrays (settled-state keys,
the edges of the shortest-path DAG, pending successors; not the interpreter) between
chunks of at most :data:`CHECK_EVERY` expanded states, calls ``progress`` about every
``progress_every_s`` seconds, and stops with a :class:`SearchLimitError` that says which
limit was reached, how far the search got, and what to do.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from lgpjax.errors import ConfigError
from lgpjax.symbolic.errors import SymbolicError

CHECK_EVERY = 1 << 15
"""Most states expanded between two checks of the limits (bounds the temporaries too:
the applicability table of a chunk is ``CHECK_EVERY x n_actions`` booleans)."""


@dataclass(frozen=True)
class SearchProgress:
    """Where a running search is.

    Attributes:
      stage: ``"search"`` (settling states layer by layer), ``"count"`` (counting paths on
        the DAG) or ``"unfold"`` (rebuilding real states from orbits).
      elapsed_s: seconds since the search started.
      depth: number of actions of the layer being settled.
      settled: states settled so far.
      pending: successors generated but not yet settled.
      memory_mb: megabytes held in the search's arrays.
    """

    stage: str
    elapsed_s: float
    depth: int
    settled: int
    pending: int
    memory_mb: float

    def line(self) -> str:
        """One human-readable line."""
        return (f"{self.stage}: {self.elapsed_s:.1f} s, depth {self.depth}, {self.settled:,} states settled, "
                f"{self.pending:,} pending, {self.memory_mb:,.0f} MB")


@dataclass(frozen=True)
class SearchLimits:
    """Limits and progress reporting of one :func:`lgpjax.symbolic.search` call.

    Attributes:
      time_s: wall-clock limit in seconds (None: none).
      memory_mb: limit on the megabytes held in the search's arrays (None: none).
      progress: called with a :class:`SearchProgress` about every ``progress_every_s``
        seconds while the search runs (None: silent).
      progress_every_s: seconds between two progress calls.
    """

    time_s: float | None = None
    memory_mb: float | None = None
    progress: Callable[[SearchProgress], None] | None = None
    progress_every_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("time_s", "memory_mb"):
            value = getattr(self, name)
            if value is not None and not (value > 0 and value < float("inf")):
                raise ConfigError(f"search limit {name} must be a positive number or None, got {value!r}")
        if not self.progress_every_s > 0:
            raise ConfigError(f"progress_every_s must be positive, got {self.progress_every_s!r}")


class SearchLimitError(SymbolicError):
    """The search reached its time or memory limit before finding the tie-shortest skeletons.

    Attributes:
      progress: where the search was when it stopped.
      limit: ``"time"`` or ``"memory"``.
    """

    def __init__(self, message: str, progress: SearchProgress, limit: str):
        self.progress = progress
        self.limit = limit
        super().__init__(message)


class Budget:
    """The running counterpart of :class:`SearchLimits` inside one search."""

    def __init__(self, limits: SearchLimits | None, problem: str, n_unmet: int):
        self.limits = limits or SearchLimits()
        self.problem = problem
        self.n_unmet = n_unmet
        self.t0 = time.perf_counter()
        self.next_report = self.t0 + self.limits.progress_every_s
        self.bytes = 0

    def check(self, stage: str, depth: int, settled: int, pending: int) -> None:
        """Report progress when due; raise :class:`SearchLimitError` past a limit."""
        now = time.perf_counter()
        lim = self.limits
        mb = self.bytes / 2**20
        over_time = lim.time_s is not None and now - self.t0 > lim.time_s
        over_memory = lim.memory_mb is not None and mb > lim.memory_mb
        if not (over_time or over_memory or (lim.progress is not None and now >= self.next_report)):
            return
        info = SearchProgress(stage, now - self.t0, depth, settled, pending, mb)
        if over_time or over_memory:
            which = "time" if over_time else "memory"
            bound = f"{lim.time_s:g} s" if over_time else f"{lim.memory_mb:g} MB"
            raise SearchLimitError(
                f"search of {self.problem!r} stopped at its {which} limit ({bound}) after {info.elapsed_s:.1f} s, "
                f"{info.memory_mb:,.0f} MB: at depth {depth} with {settled:,} states settled and {pending:,} pending "
                f"({self.n_unmet} goal facts false at the start; with k objects that each need their own trip the "
                f"search may settle up to about 4^k states). Pose fewer objects per problem, or raise the limit "
                f"(--time-limit / --memory-limit)",
                info, which,
            )
        self.next_report = now + lim.progress_every_s
        lim.progress(info)
