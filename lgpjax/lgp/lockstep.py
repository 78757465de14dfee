"""The scheduler: many runs in lockstep, the only place that merges their NLP work into batched calls.

All runs start at step 0 and advance one step together. At every step the runs that
plan (:meth:`lgpjax.lgp.dynamic.Run.planning_due`) each start their planning moment
(:func:`lgpjax.lgp.moment.advance`, a generator of :class:`~lgpjax.lgp.moment.Rank` /
:class:`~lgpjax.lgp.moment.Solve` requests). Until every moment has returned, the
scheduler takes the pending requests of the lowest stage (re-solves, then rankings, then
rank rounds), merges them into ONE ranking call, or ONE solver call per number of
starts, and sends each moment its part of the answer. So:

1. every re-solve of a running plan (and every park-only plan) is one solver call;
2. every candidate of every searching run (those whose plan failed included) is ranked in
   one call;
3. each rank round solves the next candidates (with their timing variants) of every run
   still looking in one call per number of starts.

Every run then executes one step. Single planning and a one-segment run are the same
code with a batch of one. A run's results do not depend on which other runs share its
batches (batched equals one by one, up to floating-point rounding of the batched
solver). The padded NLP shape is the bucket of the largest problems so far, grown when
a later problem does not fit (:class:`ShapeBucket`).

Wall time is split into ``search`` (deduction, symbolic checks and searches),
``ranking`` (building candidate NLPs and the ranking call), ``nlp`` (building re-solve
NLPs and the solver calls) and ``bookkeeping`` (execution, clearance checks, records).
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace

import numpy as np

from lgpjax.lgp.dynamic import Forecaster, Run, ground_truth_forecaster
from lgpjax.lgp.executor import ExecutorConfig
from lgpjax.lgp.moment import Rank, Solve
from lgpjax.lgp.nlp_calls import rank_batch, run_bucket, solve_batch
from lgpjax.lgp.planner import SINGLE, ModeConfig, PlannerConfig, Skeleton
from lgpjax.lgp.task import SegmentTask
from lgpjax.nlp.batch import merge_buckets
from lgpjax.nlp.problem import NLPSolution

STAGES = ("data", "search", "ranking", "nlp", "bookkeeping")


class Timers:
    """Wall time per stage (:data:`STAGES`) and call counts, accumulated."""

    def __init__(self) -> None:
        self.seconds = {s: 0.0 for s in STAGES}
        self.calls = {"rank_calls": 0, "solve_calls": 0, "ranked": 0, "solved": 0}

    @contextmanager
    def stage(self, name: str):
        """Time a stage; inside a JAX profiler trace it shows up as a ``lgpjax:<name>`` span."""
        annotation = contextlib.nullcontext()
        if "jax" in sys.modules:
            annotation = sys.modules["jax"].profiler.TraceAnnotation(f"lgpjax:{name}")
        start = time.perf_counter()
        try:
            with annotation:
                yield
        finally:
            self.seconds[name] += time.perf_counter() - start

    def to_json(self) -> dict:
        return {"seconds": dict(self.seconds), **self.calls}


class ShapeBucket:
    """A run's padded NLP shape: the bucket of the first problems, grown when one does not fit.

    Share one between runs (e.g. the modes of an evaluation) to pad them all alike, so the
    solver compiles its shapes once for all of them.
    """

    def __init__(self) -> None:
        self.bucket = None

    def for_problems(self, problems):
        needed = run_bucket(problems)
        self.bucket = needed if self.bucket is None else merge_buckets(self.bucket, needed)
        return self.bucket


def serve(requests: Sequence[Rank | Solve], config: PlannerConfig, timers: Timers, buckets: ShapeBucket) -> list:
    """The answers of same-stage ``requests``: one ranking call for every :class:`Rank`, one solver call
    per number of starts for the :class:`Solve` requests (problems in request order)."""
    settings = config.nlp
    answers: list = [None] * len(requests)
    ranks = [i for i, r in enumerate(requests) if isinstance(r, Rank)]
    if ranks:
        with timers.stage("ranking"):
            problems = [p for i in ranks for p in requests[i].problems]
            start = time.perf_counter()
            costs = rank_batch(problems, settings, buckets.for_problems(problems)) if problems else np.zeros((0,))
            share = (time.perf_counter() - start) / max(1, len(problems))
            timers.calls["rank_calls"] += 1
            timers.calls["ranked"] += len(problems)
            offset = 0
            for i in ranks:
                n = len(requests[i].problems)
                answers[i] = (costs[offset: offset + n], share * n)
                offset += n
    solves = [i for i, r in enumerate(requests) if isinstance(r, Solve)]
    for starts in sorted({requests[i].starts for i in solves}):
        group = [i for i in solves if requests[i].starts == starts]
        with timers.stage("nlp"):
            problems = [p for i in group for p in requests[i].problems]
            solutions = solve_batch(problems, settings, buckets.for_problems(problems), starts=starts)
            timers.calls["solve_calls"] += 1
            timers.calls["solved"] += len(problems)
        offset = 0
        for i in group:
            n = len(requests[i].problems)
            answers[i] = solutions[offset: offset + n]
            offset += n
    return answers


def drive(moments: Sequence, config: PlannerConfig, timers: Timers, buckets: ShapeBucket) -> list:
    """Run planning-moment generators together (module docstring); their outcomes in order."""
    outcomes: list = [None] * len(moments)
    pending: dict[int, object] = {}
    for i, moment in enumerate(moments):
        try:
            pending[i] = next(moment)
        except StopIteration as stop:
            outcomes[i] = stop.value
    while pending:
        stage = min(r.stage for r in pending.values())
        ids = [i for i, r in pending.items() if r.stage == stage]
        answers = serve([pending[i] for i in ids], config, timers, buckets)
        for i, answer in zip(ids, answers):
            try:
                pending[i] = moments[i].send(answer)
            except StopIteration as stop:
                outcomes[i] = stop.value
                del pending[i]
    return outcomes


def run_lockstep(
    tasks: Sequence[SegmentTask],
    mode: ModeConfig,
    config: PlannerConfig = PlannerConfig(),
    executor: ExecutorConfig = ExecutorConfig(),
    *,
    forecaster: Forecaster = ground_truth_forecaster,
    on_finish: Callable[[dict], None] | None = None,
    timers: Timers | None = None,
    bucket: ShapeBucket | None = None,
) -> list[dict]:
    """Run every task in ``mode`` in lockstep; the records (:meth:`lgpjax.lgp.dynamic.Run.record`) in task order.

    ``on_finish(record)`` is called as soon as each run ends (e.g. to append it to a file);
    ``bucket``: the padded NLP shape to use and grow (a fresh one per call by default).
    """
    timers = timers or Timers()
    runs = [Run(task, mode, config, executor, forecaster) for task in tasks]
    records: list[dict | None] = [None] * len(runs)
    buckets = bucket if bucket is not None else ShapeBucket()

    def finish(i: int) -> None:
        with timers.stage("bookkeeping"):
            records[i] = runs[i].record()
        if on_finish is not None:
            on_finish(records[i])

    while True:
        active = [i for i, run in enumerate(runs) if not run.finished]
        if not active:
            break
        due = [runs[i] for i in active if runs[i].planning_due()]
        if due:
            for run, outcome in zip(due, drive([run.moment(timers.stage) for run in due], config, timers, buckets)):
                run.apply(outcome)
        with timers.stage("bookkeeping"):
            for i in active:
                if not runs[i].finished:
                    runs[i].step()
        for i in active:
            if runs[i].finished and records[i] is None:
                finish(i)
    return records  # type: ignore[return-value]


def run_segment(task: SegmentTask, mode: ModeConfig, config: PlannerConfig = PlannerConfig(),
                executor: ExecutorConfig = ExecutorConfig(), *,
                forecaster: Forecaster = ground_truth_forecaster) -> dict:
    """One task alone (the same as :func:`run_lockstep` with one task)."""
    return run_lockstep([task], mode, config, executor, forecaster=forecaster)[0]


@dataclass(frozen=True)
class PlanResult:
    """The outcome of :func:`plan`.

    Attributes:
      skeleton: the chosen skeleton (None when planning failed).
      trajectory: ``[T + 1, 2]`` its robot path from the start (None when planning failed).
      solution: its NLP solution (None when planning failed).
      failure_reason: why there is no plan, or None.
      search: the search's numbers (``length``, ``count``, ``ranked``, ``seconds``, ``error``).
      nlps_solved: NLPs solved until the first feasible one (or all).
    """

    skeleton: Skeleton | None
    trajectory: np.ndarray | None
    solution: NLPSolution | None
    failure_reason: str | None
    search: dict
    nlps_solved: int


def plan(task: SegmentTask, mode: ModeConfig = SINGLE, config: PlannerConfig = PlannerConfig(), *,
         forecaster: Forecaster = ground_truth_forecaster) -> PlanResult:
    """Single planning at step 0 without execution: one planning moment of a single-planning run.

    Args:
      task: the task (e.g. :func:`lgpjax.lgp.ground_truth.ground_truth_task`).
      mode: path initialisation and human discs (default: the reference's single planning).
      config: planner settings.
      forecaster: ``(task, step) -> HumanForecast`` (default: the task's true human).
    """
    run = Run(task, replace(mode, replan=False), config, forecaster=forecaster)
    outcome = drive([run.moment(Timers().stage)], config, Timers(), ShapeBucket())[0]
    search = outcome.searches[-1] if outcome.searches else {}
    solved = sum(e.get("nlps_solved", 0) for e in outcome.nlp_events)
    if outcome.plan is None or not outcome.plan.skeleton:
        return PlanResult(None, None, None, outcome.failure or "nothing to plan", search, solved)
    p = outcome.plan
    return PlanResult(p.skeleton, np.asarray(p.trajectory), p.solution, None, search, solved)
