"""The planner's only two calls into the NLP solver: batched ranking and batched solving.

Every trajectory NLP the planner ranks or solves goes through :func:`rank_batch` or
:func:`solve_batch`, so the padded shapes of a whole run (one :class:`lgpjax.nlp.Bucket`
from :func:`run_bucket`) and any later sharding of the batch axis over devices live
here and nowhere else.

Shapes: the solver pads every problem of a call to one bucket (horizon, waypoint and
disc counts) and the batch to a power of two; each distinct padded shape compiles once.
When the solver takes a ``bucket=`` argument the run's bucket is passed, so a whole run
compiles one shape per batch size; ranking lists are padded here to a power of two
(copies of the first problem, costs dropped) so that ranking compiles few batch sizes.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from lgpjax.errors import ConfigError
from lgpjax.nlp.problem import NLPProblem, NLPSolution, Waypoint


@dataclass(frozen=True)
class NLPSettings:
    """Solver settings of a planner run.

    Attributes:
      tol: feasibility tolerance on the largest constraint violation (m).
      dtype: ``float64`` (CPU) or ``float32`` (GPU).
      batch_size: passed to the solver as ``batch_size=`` when it takes one (problems per
        padded batch); None: the solver's default.
      fixed_bucket: pad every call of a run to the run's bucket (one compile per batch size
        for the run) when the solver takes ``bucket=``; False: each call pads to its own.
      search_starts: initialisations of a candidate's first solve in a search.
      retry_starts: a candidate whose first solve is infeasible is solved again from this
        many initialisations (multi-start: the straight initial path plus lateral detours,
        the best feasible one kept) before the next candidate in rank order; 1: no retry.
        From one start the solver ends a few crowded candidates just above ``tol``
        (violations of 1-4 mm where IPOPT converges); 4 starts recover them.
      reopt_starts: initialisations per re-solve of a running skeleton (warm-started).
    """

    tol: float = 1e-3
    dtype: Literal["float64", "float32"] = "float64"
    batch_size: int | None = None
    fixed_bucket: bool = True
    search_starts: int = 1
    retry_starts: int = 4
    reopt_starts: int = 1

    def __post_init__(self) -> None:
        if not self.tol > 0:
            raise ConfigError(f"nlp.tol must be > 0, got {self.tol!r}")
        if self.dtype not in ("float64", "float32"):
            raise ConfigError(f"nlp.dtype must be float64 or float32, got {self.dtype!r}")
        if self.batch_size is not None and (not isinstance(self.batch_size, int) or self.batch_size < 1):
            raise ConfigError(f"nlp.batch_size must be an integer >= 1 or null, got {self.batch_size!r}")
        for name in ("search_starts", "retry_starts", "reopt_starts"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"nlp.{name} must be an integer >= 1, got {value!r}")


def _takes(function, name: str) -> bool:
    try:
        return name in inspect.signature(function).parameters
    except (TypeError, ValueError):  # pragma: no cover - builtins
        return False


def solver_supports_time_features() -> bool:
    """True when the solver honours time-windowed / moving discs and waypoint holds (it takes ``bucket=``)."""
    from lgpjax.nlp import solve_problems

    return _takes(solve_problems, "bucket")


def _for_solver(problems: Sequence[NLPProblem]) -> list[NLPProblem]:
    """``problems`` in a form the installed solver honours exactly.

    A solver without time features (no ``bucket=`` argument) constrains a waypoint at its
    step ``t`` only: a hold ``t .. t_end`` is given to it as one waypoint per step (the same
    equalities). Time-windowed and moving discs cannot be expressed for it: an error.
    """
    problems = list(problems)
    if solver_supports_time_features():
        return problems
    out = []
    for p in problems:
        for i, ob in enumerate(p.obstacles):
            if getattr(ob, "window", None) is not None or getattr(ob, "centers", None) is not None:
                raise ConfigError(
                    f"problem {p.id!r}: obstacles[{i}] is time-windowed or moving, which this NLP solver "
                    "does not support yet; use human_obstacles.kind placements, current or none"
                )
        if any(w.last != w.t for w in p.waypoints):
            steps = tuple(Waypoint(s, w.center, w.radius) for w in p.waypoints for s in range(w.t, w.last + 1))
            p = dataclasses.replace(p, waypoints=steps)
        out.append(p)
    return out


def run_bucket(problems: Sequence[NLPProblem]):
    """The padded shape holding every problem of ``problems`` (:func:`lgpjax.nlp.bucket_for`)."""
    from lgpjax.nlp import bucket_for

    return bucket_for(list(problems))


def fits(bucket, problems: Sequence[NLPProblem]) -> bool:
    """True when ``bucket`` holds every problem of ``problems``."""
    from lgpjax.nlp import bucket_for

    merged = bucket_for(list(problems))
    return all(getattr(merged, f) <= getattr(bucket, f) for f in _int_fields(bucket))


def merge_buckets(bucket, problems: Sequence[NLPProblem]):
    """The smallest bucket at least as large as ``bucket`` in every size that holds ``problems``."""
    from lgpjax.nlp import bucket_for

    grown = bucket_for(list(problems))
    sizes = {f: max(getattr(bucket, f), getattr(grown, f)) for f in _int_fields(bucket)}
    if hasattr(bucket, "_replace"):
        return bucket._replace(**sizes)
    import dataclasses

    return dataclasses.replace(bucket, **sizes)


def _int_fields(bucket) -> list[str]:
    if hasattr(bucket, "_fields"):
        names = list(bucket._fields)
    else:
        import dataclasses

        names = [f.name for f in dataclasses.fields(bucket)]
    return [n for n in names if isinstance(getattr(bucket, n), (int, np.integer)) and not isinstance(getattr(bucket, n), bool)]


def solver_options(settings: NLPSettings, starts: int = 1):
    """The :class:`lgpjax.nlp.SolverOptions` of ``settings`` with ``starts`` initialisations.

    Raises:
      ConfigError: ``starts > 1`` and the solver has no multi-start.
    """
    from lgpjax.nlp import SolverOptions

    fields = {f.name for f in dataclasses.fields(SolverOptions)}
    kwargs = {"tol": settings.tol, "dtype": settings.dtype}
    if starts != 1:
        if "starts" not in fields:
            raise ConfigError(f"nlp: {starts} starts requested, but this NLP solver has no multi-start")
        kwargs["starts"] = starts
    return SolverOptions(**kwargs)


def solve_batch(problems: Sequence[NLPProblem], settings: NLPSettings, bucket=None, *,
                starts: int = 1) -> list[NLPSolution]:
    """Solve ``problems`` in one batched solver call; solutions in input order.

    This is the one place the planner solves NLPs (shard the batch axis here).
    ``starts``: initialisations per problem (multi-start).
    """
    from lgpjax.nlp import solve_problems

    problems = list(problems)
    if not problems:
        return []
    problems = _for_solver(problems)
    kwargs = {}
    if bucket is not None and settings.fixed_bucket and _takes(solve_problems, "bucket"):
        kwargs["bucket"] = bucket
    if settings.batch_size is not None and _takes(solve_problems, "batch_size"):
        kwargs["batch_size"] = settings.batch_size
    return solve_problems(problems, solver_options(settings, starts), **kwargs)


def rank_batch(problems: Sequence[NLPProblem], settings: NLPSettings, bucket=None) -> np.ndarray:
    """``[N]``: the ranking cost (the objective on each problem's initial path), one batched call."""
    from lgpjax.nlp import ranking_costs

    problems = list(problems)
    if not problems:
        return np.zeros((0,), np.float64)
    problems = _for_solver(problems)
    kwargs = {}
    if bucket is not None and settings.fixed_bucket and _takes(ranking_costs, "bucket"):
        kwargs["bucket"] = bucket
    if _takes(ranking_costs, "dtype"):
        kwargs["dtype"] = settings.dtype
    n = len(problems)
    if _takes(ranking_costs, "batch_size") and settings.batch_size is not None:
        kwargs["batch_size"] = settings.batch_size
        padded = problems
    else:
        size = 1 << max(0, (n - 1).bit_length())
        padded = problems + [problems[0]] * (size - n)
    return np.asarray(ranking_costs(padded, **kwargs), dtype=np.float64)[:n]
