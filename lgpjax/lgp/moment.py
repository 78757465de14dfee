"""One planning moment of a run as a pure step that *asks* for batched work.

:func:`advance` is a generator: it yields :class:`Rank` and :class:`Solve` requests and
receives their answers, and returns an :class:`Outcome` (the new plan, the searches and
NLP events of the moment) without changing its inputs. The scheduler
(:mod:`lgpjax.lgp.lockstep`) drives many moments at once and merges their requests into
one ranking / solving call per kind; driven alone it is the same code with a batch of one.

One trigger of Algorithm 1 at step ``t`` (robot at ``x_0``, the human's forecast from ``t``):

1. deduce ``s_t`` with the human's intention (:func:`lgpjax.lgp.state.planning_state`);
2. Dynamic LGP with a running plan: check it (``planner.feasibility_check``):
   ``remaining``: its remaining actions must lead from ``s_t`` to the goal; ``reference``:
   while a move remains, the whole skeleton (executed actions included) must, and when it
   does not the plan is dropped and the search waits for the next trigger. A plan that
   passes is re-solved from the elapsed time (:class:`Solve`, stage ``RESOLVE``); when that
   fails, search. With only a park phase left (or no plan) and the goal holding, a mode
   with ``park`` re-solves / plans the park phase alone;
3. search from ``s_t``; every tie-shortest skeleton's NLP (its variant without a wait)
   is ranked (:class:`Rank`); rank rounds (:class:`Solve`, stage ``ROUND``) solve the next
   ``candidates_per_round`` candidates with all their timing variants; a candidate whose
   first attempt failed is retried with ``nlp.retry_starts`` before a later one may be
   taken. The first feasible candidate in rank order is taken, with its cheapest feasible
   variant. Single planning gives up when none is.

Stages order the requests of many moments: the scheduler serves the lowest stage present
first (every re-solve, then every ranking, then the rank rounds), so moments that search
after a failed re-solve share the ranking call of those that search at once.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Generator
from dataclasses import dataclass, field, replace

import numpy as np

from lgpjax.geometry.forecast import HumanForecast
from lgpjax.lgp.phases import Phase, actions_end, actions_of, remaining_phases, timed_phases
from lgpjax.lgp.planner import (
    Candidate, ModeConfig, PlannerConfig, Skeleton, candidate_variants, park_end, phases_problem, rank_order,
    remaining_problem, search_skeletons,
)
from lgpjax.lgp.record import rounded
from lgpjax.lgp.state import is_goal, planning_state
from lgpjax.lgp.task import SegmentTask
from lgpjax.nlp.problem import NLPProblem, NLPSolution
from lgpjax.symbolic import skeleton_reaches_goal

RESOLVE, RANK, ROUND = 0, 1, 2
"""Request stages (module docstring)."""


@dataclass(frozen=True)
class Rank:
    """Ask for the ranking costs of ``problems``; the answer is ``(costs [N], seconds)``."""

    problems: tuple[NLPProblem, ...]
    stage: int = RANK


@dataclass(frozen=True)
class Solve:
    """Ask for ``problems`` solved from ``starts`` initialisations; the answer is their solutions."""

    problems: tuple[NLPProblem, ...]
    starts: int
    stage: int


Request = Rank | Solve


@dataclass(frozen=True)
class Plan:
    """The running plan.

    Attributes:
      skeleton: its symbolic actions; phases: their timed phases (plan steps), waits and park included.
      start: the run step of plan step 0.
      trajectory: ``[T + 1, 2]`` robot positions at plan steps ``0 .. T``.
      solution: the latest solution (the warm start of the next re-solve).
      solution_start: the run step of that solution's ``x_0``.
    """

    skeleton: Skeleton
    phases: tuple[Phase, ...]
    start: int
    trajectory: np.ndarray
    solution: NLPSolution
    solution_start: int

    @property
    def T(self) -> int:
        return int(self.trajectory.shape[0] - 1)

    @property
    def actions_end(self) -> int:
        """Plan step at which the last action ends."""
        return actions_end(self.phases)

    def elapsed(self, step: int) -> int:
        return step - self.start

    def ending(self, plan_step: int) -> Phase | None:
        """The phase whose last step is ``plan_step``."""
        return next((p for p in self.phases if p.end == plan_step), None)


@dataclass(frozen=True)
class Snapshot:
    """What a moment reads of its run: the step, the robot, the objects and the running plan.

    ``search_due``: the reference check dropped the plan at the previous trigger (search now).
    """

    step: int
    robot: np.ndarray
    robot_prev: np.ndarray
    object_xyz: dict
    carry: str | None
    plan: Plan | None
    search_due: bool = False


@dataclass
class Outcome:
    """The result of a moment (all new; the run applies it).

    Attributes:
      plan: the plan to execute from now (None: stay).
      searches, nlp_events, taken: records of the symbolic searches, NLP work and plans taken.
      failure: why the last plan was dropped or none was found (None: nothing failed).
      give_up: single planning found no feasible skeleton: the run fails with ``failure``.
      search_due: search at the next trigger (reference check).
      first_problem: the NLP of the plan taken (its human discs are recorded once).
    """

    plan: Plan | None
    searches: list[dict] = field(default_factory=list)
    nlp_events: list[dict] = field(default_factory=list)
    taken: list[dict] = field(default_factory=list)
    failure: str | None = None
    give_up: bool = False
    search_due: bool = False
    first_problem: NLPProblem | None = None


Timer = Callable[[str], contextlib.AbstractContextManager]


def _no_timer(name: str) -> contextlib.AbstractContextManager:
    return contextlib.nullcontext()


def advance(task: SegmentTask, mode: ModeConfig, config: PlannerConfig, snap: Snapshot, forecast: HumanForecast,
            timer: Timer = _no_timer) -> Generator[Request, object, Outcome]:
    """One planning moment (module docstring): yields requests, returns the :class:`Outcome`."""
    t = snap.step
    pid = f"{task.name}|{mode.name}|t{t}"
    out = Outcome(plan=snap.plan)
    with timer("search"):
        state = planning_state(task, snap.robot, snap.object_xyz, snap.carry, forecast, config.lookahead_steps)
    plan = snap.plan
    if mode.replan and plan is not None and not snap.search_due:
        tau = plan.elapsed(t)
        first, _ = remaining_phases(plan.phases, tau)
        rest = actions_of(plan.phases[first:])
        if (config.feasibility_check == "reference" and any(a[0] == "move" for a in rest)
                and not skeleton_reaches_goal(task.grounded, state, plan.skeleton)):
            out.plan, out.search_due = None, True
            out.failure = f"the running skeleton failed the whole-skeleton check at step {t}"
            return out
        keep = (bool(rest) and skeleton_reaches_goal(task.grounded, state, rest)) or (
            not rest and first < len(plan.phases) and is_goal(task, state))
        if keep:
            with timer("nlp"):
                problem, phases = remaining_problem(task, plan.phases, tau, snap.robot, snap.robot_prev, forecast,
                                                    mode, config, plan.solution, t - plan.solution_start,
                                                    problem_id=f"{pid}|reopt")
            solution = (yield Solve((problem,), config.nlp.reopt_starts, RESOLVE))[0]
            out.nlp_events.append({
                "kind": "reopt", "step": t, "skeleton_length": len(rest), "T": int(problem.T), "nlps_solved": 1,
                "seconds": float(solution.time_s), "feasible": bool(solution.feasible), "status": solution.status,
            })
            if solution.feasible:
                # the re-solved trajectory from run step t, for the viewer (lgpjax.eval.viewer)
                out.nlp_events[-1]["x"] = rounded(solution.trajectory, 3)
                out.plan = _resolved(plan, tau, first, phases, solution, t)
                return out
            out.failure = (f"the running skeleton became geometrically infeasible at step {t} "
                           f"({solution.status}, violation {solution.max_violation:.3g} m)")
        elif rest:
            out.failure = "the running skeleton became symbolically infeasible"
        elif is_goal(task, state):
            return (yield from _park_only(task, mode, config, snap, forecast, out, pid, timer))
        out.plan = None
    elif mode.replan and is_goal(task, state):
        return (yield from _park_only(task, mode, config, snap, forecast, out, pid, timer))
    return (yield from _search(task, mode, config, snap, forecast, state, out, pid, timer))


def _resolved(plan: Plan, tau: int, first: int, phases: list[Phase], solution: NLPSolution, t: int) -> Plan:
    """``plan`` with its trajectory from now replaced by ``solution`` (phases from ``first`` re-timed)."""
    offset = plan.phases[first].start if first < len(plan.phases) else tau
    new_phases = tuple(plan.phases[:first]) + tuple(
        Phase(p.action, p.location, p.start + offset, p.end + offset) for p in phases)
    traj = np.asarray(solution.trajectory, dtype=float)
    if tau + traj.shape[0] - 1 != new_phases[-1].end:
        raise AssertionError(f"re-solve horizon {traj.shape[0] - 1} does not end the plan at {new_phases[-1].end}")
    trajectory = np.concatenate([plan.trajectory[:tau], traj], axis=0)
    return replace(plan, phases=new_phases, trajectory=trajectory, solution=solution, solution_start=t)


def _park_only(task, mode, config, snap, forecast, out: Outcome, pid: str, timer, evade: bool = False):
    """The goal holds: with ``park``, plan a park phase alone up to the forecast's end; else stay.

    It ends on the goal's ``agent-at`` location and is recorded as a ``park`` event; with ``evade``
    (no feasible plan) it ends on the location nearest the robot and is recorded as ``evade``."""
    out.plan = None
    until = park_end(forecast, mode)
    if until is None or until < 1:
        return out
    with timer("nlp"):
        phases = timed_phases((), config.durations, park_until=until, park_at=_park_location(task, snap.robot, evade))
        problem = phases_problem(task, phases, snap.robot, snap.robot_prev, forecast, mode, config, f"{pid}|park")
    solution = (yield Solve((problem,), config.nlp.reopt_starts, RESOLVE))[0]
    out.nlp_events.append({"kind": "evade" if evade else "park", "step": snap.step, "skeleton_length": 0, "T": int(problem.T),
                           "nlps_solved": 1, "seconds": float(solution.time_s), "feasible": bool(solution.feasible),
                           "status": solution.status})
    if solution.feasible:
        out.nlp_events[-1]["x"] = rounded(solution.trajectory, 3)  # the park trajectory, for the viewer
        out.plan = Plan((), tuple(phases), snap.step, np.asarray(solution.trajectory, float), solution, snap.step)
    return out


def _park_location(task: SegmentTask, robot: np.ndarray, nearest: bool = False) -> str:
    """Where a park-only plan ends: the goal's ``agent-at`` location (unless ``nearest``), else the location
    nearest the robot."""
    goal = [f[1] for f in task.problem.goal_pos if f[0] == "agent-at" and len(f) == 2]
    if goal and not nearest:
        return goal[0]
    return min(task.scene.locations, key=lambda loc: float(np.linalg.norm(np.asarray(loc.center) - robot))).name


def _search(task, mode, config, snap, forecast, state, out: Outcome, pid: str, timer):
    """Search, rank and solve in rank order (module docstring, step 3)."""
    t = snap.step
    with timer("search"):
        skeletons, length, count, seconds, error = search_skeletons(task, state, config.max_skeletons)
    info = {"step": t, "seconds": seconds, "length": length, "count": count, "ranked": len(skeletons), "error": error}
    out.searches.append(info)
    out.plan = None
    if skeletons and not skeletons[0]:  # the goal holds already
        return (yield from _park_only(task, mode, config, snap, forecast, out, pid, timer))
    if not skeletons:
        return (yield from _no_plan_or_evade(task, mode, config, snap, forecast, out, pid, timer,
                                             error or "the search found no skeleton"))
    with timer("ranking"):
        candidates = [Candidate(s, k, candidate_variants(task, s, snap.robot, snap.robot_prev, forecast, mode, config,
                                                         problem_id=f"{pid}|k{k}"))
                      for k, s in enumerate(skeletons)]
    costs, rank_seconds = yield Rank(tuple(c.problem for c in candidates))
    costs = np.asarray(costs, float)
    order = rank_order(costs, [c.index for c in candidates], config.tie_rtol)
    settings = config.nlp
    cursor, retry, held, solved, solve_seconds = 0, [], None, 0, 0.0

    def event(feasible: bool, skeleton_length: int, horizon: int | None, rank: int | None) -> None:
        out.nlp_events.append({
            "kind": "search", "step": t, "skeleton_length": int(skeleton_length), "T": horizon,
            "ranked": len(order), "nlps_solved": solved, "seconds": rank_seconds + solve_seconds,
            "feasible": feasible, "rank_taken": rank,
        })

    def take(position: int, variant: int, solution: NLPSolution) -> Outcome:
        candidate = candidates[position]
        phases, problem = candidate.variants[variant]
        out.plan = Plan(candidate.skeleton, phases, t, np.asarray(solution.trajectory, float), solution, t)
        out.first_problem = problem
        out.failure = None
        event(True, len(candidate.skeleton), int(problem.T), order.index(position))
        wait = sum(p.end - p.start for p in phases if p.action[0] == "wait")
        out.taken.append({"step": t, "skeleton": [list(a) for a in candidate.skeleton], "cost": float(solution.cost),
                          "ranking_cost": float(costs[position]), "rank": order.index(position), "wait": int(wait),
                          "variants": len(candidate.variants)})
        return out

    while True:
        retrying = bool(retry)
        if retrying:
            batch, starts = retry, settings.retry_starts
        else:
            batch, starts = order[cursor: cursor + config.candidates_per_round], settings.search_starts
            cursor += len(batch)
        if not batch:
            break
        problems = tuple(p for i in batch for _, p in candidates[i].variants)
        solutions = yield Solve(problems, starts, ROUND)
        solved += len(problems)
        solve_seconds += float(sum(s.time_s for s in solutions))
        retry = []
        offset = 0
        for i in batch:
            n = len(candidates[i].variants)
            best = _cheapest_feasible(solutions[offset: offset + n], config.tie_rtol)
            offset += n
            if best is not None:
                if retrying or not retry:
                    return take(i, best, solutions[offset - n + best])
                held = (i, best, solutions[offset - n + best])
                break
            if not retrying and settings.retry_starts > starts:
                retry.append(i)
        else:
            if retrying and held is not None:
                return take(*held)
            if not retry and cursor >= len(order):
                break
            continue
        # a later candidate is held while earlier ones are retried
    event(False, length, None, None)
    return (yield from _no_plan_or_evade(task, mode, config, snap, forecast, out, pid, timer,
                                         f"no feasible skeleton among the {len(order)} ranked (of {count} "
                                         f"tie-shortest) at step {t}"))


def _cheapest_feasible(solutions, tie_rtol: float) -> int | None:
    """Index of the cheapest feasible solution (ties within ``tie_rtol``: the first, the shorter wait)."""
    best = None
    for k, s in enumerate(solutions):
        if not s.feasible:
            continue
        if best is None or s.cost < solutions[best].cost - tie_rtol * max(1.0, abs(solutions[best].cost)):
            best = k
    return best


def _no_plan_or_evade(task, mode, config, snap, forecast, out: Outcome, pid: str, timer, reason: str):
    """No feasible plan: with ``mode.evade`` (Dynamic LGP with ``park``) the robot keeps clear of the
    forecast human with a park phase alone until the next trigger searches again; else :func:`_no_plan`."""
    out = _no_plan(out, mode, reason)
    if not mode.evade:  # ModeConfig allows evade only with replan and park
        return out
    return (yield from _park_only(task, mode, config, snap, forecast, out, f"{pid}|evade", timer, evade=True))


def _no_plan(out: Outcome, mode: ModeConfig, reason: str) -> Outcome:
    out.plan = None
    out.failure = reason
    out.give_up = not mode.replan
    return out
