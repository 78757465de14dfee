"""Many segments' runs in lockstep: the NLP work of one planning moment batched across segments.

All runs start at step 0 and advance one step together. At every step, the runs that
plan (:meth:`SegmentRun.planning_due`) are handled together:

1. each deduces its state and decides (idle / re-solve the running skeleton / search);
2. every re-solve of a running skeleton is solved in ONE batched solver call;
3. the runs whose skeleton failed (symbolically or geometrically) and those without one
   search; every candidate skeleton of every searching run is ranked in ONE batched
   ranking call;
4. rank rounds: the next ``candidates_per_round`` candidates of every run still looking
   are solved together in one call per round (first attempts with one start; a candidate
   whose first attempt failed is retried with multi-start in the next round, all retries
   of the round in one more call); each run takes its first feasible one in rank order
   and stops looking.

Every run then executes one step. A run's results do not depend on which other runs
share its batches (batched equals one by one, up to floating-point rounding of the
batched solver). The padded NLP shape of a run is the bucket of its largest problems
(those of step 0), grown if a later problem does not fit.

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

import numpy as np

from lgpjax.lgp.dynamic import Forecaster, SegmentRun, ground_truth_forecaster
from lgpjax.lgp.executor import ExecutorConfig
from lgpjax.lgp.nlp_calls import rank_batch, run_bucket, solve_batch
from lgpjax.lgp.planner import ModeConfig, PlannerConfig
from lgpjax.lgp.task import SegmentTask
from lgpjax.nlp.batch import merge_buckets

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


def _planning_moment(runs: list[SegmentRun], config: PlannerConfig, timers: Timers, buckets: ShapeBucket) -> None:
    settings = config.nlp
    searching: list[SegmentRun] = []
    reopt: list[SegmentRun] = []
    with timers.stage("search"):
        for run in runs:
            kind = run.check()
            if kind == "reopt":
                reopt.append(run)
            elif kind == "search":
                searching.append(run)
    if reopt:
        with timers.stage("nlp"):
            problems = [run.reopt_problem() for run in reopt]
            solutions = solve_batch(problems, settings, buckets.for_problems(problems), starts=settings.reopt_starts)
            timers.calls["solve_calls"] += 1
            timers.calls["solved"] += len(problems)
            for run, problem, solution in zip(reopt, problems, solutions):
                if not run.accept_reopt(problem, solution):
                    searching.append(run)
    if not searching:
        return
    with timers.stage("search"):
        for run in searching:
            run.search()
    with timers.stage("ranking"):
        lists = [run.build_candidates() for run in searching]
        problems = [c.problem for cands in lists for c in cands]
        if problems:
            start = time.perf_counter()
            costs = rank_batch(problems, settings, buckets.for_problems(problems))
            share = (time.perf_counter() - start) / len(problems)
            timers.calls["rank_calls"] += 1
            timers.calls["ranked"] += len(problems)
            offset = 0
            for run, cands in zip(searching, lists):
                if cands:
                    run.set_ranking(costs[offset: offset + len(cands)], share * len(cands))
                    offset += len(cands)
    pending = [run for run in searching if run.searching]
    width = config.candidates_per_round
    while pending:
        with timers.stage("nlp"):
            round_ = [(run, run.next_requests(width)) for run in pending]
            solved: dict[tuple[int, int], object] = {}
            for starts in sorted({k for _, requests in round_ for _, k in requests}):
                jobs = [(i, j) for i, (_, requests) in enumerate(round_) for j, (_, k) in enumerate(requests)
                        if k == starts]
                problems = [round_[i][1][j][0].problem for i, j in jobs]
                solutions = solve_batch(problems, settings, buckets.for_problems(problems), starts=starts)
                timers.calls["solve_calls"] += 1
                timers.calls["solved"] += len(problems)
                solved.update(zip(jobs, solutions))
            for i, (run, requests) in enumerate(round_):
                run.accept_round(requests, [solved[(i, j)] for j in range(len(requests))])
        pending = [run for run in pending if run.searching]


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
    """Run every task in ``mode`` in lockstep; the records (:meth:`SegmentRun.record`) in task order.

    ``on_finish(record)`` is called as soon as each run ends (e.g. to append it to a file);
    ``bucket``: the padded NLP shape to use and grow (a fresh one per call by default).
    """
    timers = timers or Timers()
    runs = [SegmentRun(task, mode, config, executor, forecaster) for task in tasks]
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
            _planning_moment(due, config, timers, buckets)
        with timers.stage("bookkeeping"):
            for i in active:
                if not runs[i].finished:
                    runs[i].advance()
        for i in active:
            if runs[i].finished and records[i] is None:
                finish(i)
    return records  # type: ignore[return-value]


def run_segment(task: SegmentTask, mode: ModeConfig, config: PlannerConfig = PlannerConfig(),
                executor: ExecutorConfig = ExecutorConfig(), *,
                forecaster: Forecaster = ground_truth_forecaster) -> dict:
    """One task alone (the same as :func:`run_lockstep` with one task)."""
    return run_lockstep([task], mode, config, executor, forecaster=forecaster)[0]


def plan_once(task: SegmentTask, mode: ModeConfig, config: PlannerConfig = PlannerConfig(), *,
              forecaster: Forecaster = ground_truth_forecaster):
    """Single planning without execution (:func:`lgpjax.lgp.planner.plan`)."""
    from lgpjax.lgp.planner import PlanResult

    run = SegmentRun(task, ModeConfig(mode.name, False, mode.init_mode, mode.human_obstacles), config,
                     forecaster=forecaster)
    _planning_moment([run], config, Timers(), ShapeBucket())
    search = run.searches[-1] if run.searches else {}
    solved = sum(e.get("nlps_solved", 0) for e in run.nlp_events)
    if run.plan is None:
        return PlanResult(None, None, None, run.failure_reason or "nothing to plan", search, solved)
    return PlanResult(run.plan.skeleton, np.asarray(run.plan.trajectory), run.plan.solution, None, search, solved)
