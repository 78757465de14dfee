"""One segment's planner run: single planning, or Dynamic LGP (the paper's Algorithm 1).

Time runs in planner steps ``t = 0, 1, ...`` (10 Hz); the simulation pauses while the
planner plans. At a planning moment (single planning: ``t = 0`` only; Dynamic LGP: every
``trigger_period`` steps, ``t = 0`` included):

1. update the robot, the human (its forecast from ``t``) and the objects; deduce the
   symbolic state ``s_t`` and put in the human's intention (:mod:`lgpjax.lgp.state`);
2. Dynamic LGP with a running skeleton: if its remaining actions do not lead from ``s_t``
   to the goal (:func:`lgpjax.symbolic.skeleton_reaches_goal`), it is infeasible
   symbolically; otherwise its NLP from the elapsed time is re-solved, warm-started from
   the previous solution shifted in time, and it is infeasible geometrically when that
   solve fails. Either way the planner searches again;
3. a search from ``s_t`` ranks every tie-shortest skeleton and solves them in rank order;
   the first feasible one becomes the running skeleton (elapsed time 0). Single planning
   fails at once when none is feasible; Dynamic LGP keeps the robot where it is and
   tries again at the next trigger.

Between planning moments the robot executes one step of its trajectory per step
(:func:`lgpjax.lgp.executor.execute_step`). A run ends when the robot has no action left,
the human's part is over and the deduced state is a goal state (success unless it
collided), or at the timeout (failure). Single planning ends when its plan and the
human's part are over, with success when the deduced state is a goal state and the
robot never collided.

A :class:`SegmentRun` exposes each of these steps separately so that
:mod:`lgpjax.lgp.lockstep` can batch the NLP work of many runs at one moment.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lgpjax.geometry.forecast import HumanForecast
from lgpjax.lgp.executor import Collision, ExecutorConfig, World, execute_step, scene_discs
from lgpjax.lgp.planner import (
    Candidate, ModeConfig, PlannerConfig, Skeleton, candidate_problem, rank_order, remaining_phases,
    remaining_problem, search_skeletons,
)
from lgpjax.lgp.skeleton_nlp import Phase, skeleton_phases
from lgpjax.lgp.state import deduced_state, is_goal, planning_state
from lgpjax.lgp.task import SegmentTask
from lgpjax.nlp.problem import NLPProblem, NLPSolution
from lgpjax.symbolic import ground, skeleton_reaches_goal

Forecaster = Callable[[SegmentTask, int], HumanForecast]
"""What the planner is told about the human at step ``t`` (its step 0 = ``t``)."""


def ground_truth_forecaster(task: SegmentTask, step: int) -> HumanForecast:
    """The true human from ``step`` on (:meth:`HumanForecast.shifted`)."""
    return task.human.shifted(min(step, task.human.n_steps))


@dataclass
class ActivePlan:
    """The running skeleton and its trajectory.

    Attributes:
      skeleton: all its actions; phases: their step ranges (plan steps).
      start: the run step of plan step 0.
      trajectory: ``[T + 1, 2]`` robot positions at plan steps ``0 .. T``.
      solution: the latest solution (the warm start of the next re-solve).
      solution_start: the run step of that solution's ``x_0``.
      ending: plan step -> the phase whose last step it is.
    """

    skeleton: Skeleton
    phases: list[Phase]
    start: int
    trajectory: np.ndarray
    solution: NLPSolution
    solution_start: int
    ending: dict[int, Phase]

    @property
    def T(self) -> int:
        return int(self.trajectory.shape[0] - 1)

    def elapsed(self, step: int) -> int:
        return step - self.start


def _round(points, digits: int = 4) -> list[list[float]]:
    return np.round(np.asarray(points, dtype=float), digits).tolist()


class SegmentRun:
    """The state of one segment's run in one mode (module docstring)."""

    def __init__(self, task: SegmentTask, mode: ModeConfig, config: PlannerConfig,
                 executor: ExecutorConfig = ExecutorConfig(), forecaster: Forecaster = ground_truth_forecaster):
        self.task = task
        self.mode = mode
        self.config = config
        self.executor = executor
        self.forecaster = forecaster
        self.world = World.start(task)
        self.plan: ActivePlan | None = None
        self.finished = False
        self.success = False
        self.goal_reached = False
        self.failure_reason: str | None = None
        self.collisions: list[Collision] = []
        self.searches: list[dict] = []
        self.nlp_events: list[dict] = []
        self.plans: list[dict] = []
        self.robot_path: list[np.ndarray] = [self.world.robot.copy()]
        self.human_discs: list[dict] | None = None
        self.plan_end_step: int | None = None
        self._grounded = None
        self._object_paths: dict[str, list[list[float]]] = {}
        self._record_objects()
        self._last_problem_failure: str | None = None
        # state of the current planning moment
        self._t = -1
        self._forecast: HumanForecast | None = None
        self._state: frozenset | None = None
        self._skeletons: list[Skeleton] = []
        self._search_info: dict = {}
        self._candidates: list[Candidate] = []
        self._order: list[int] = []
        self._cursor = 0
        self._retry: list[Candidate] = []
        self._held: tuple[Candidate, NLPSolution] | None = None
        self._rank_seconds = 0.0
        self._rank_costs = np.zeros((0,))
        self._solve_seconds = 0.0
        self._solved = 0
        self.searching = False

    # ------------------------------------------------------------------ planning moments

    @property
    def step(self) -> int:
        return self.world.step

    def planning_due(self) -> bool:
        """True when the run plans at its current step."""
        if self.finished:
            return False
        if not self.mode.replan:
            return self.step == 0
        return self.step % self.config.trigger_period == 0

    def check(self) -> str:
        """Update the world view and decide: ``"idle"``, ``"reopt"`` (re-solve the running skeleton) or ``"search"``."""
        t = self.step
        self._t = t
        self._forecast = self.forecaster(self.task, t)
        self._state = planning_state(self.task, self.world.robot, self.world.object_xyz(self.task), self.world.carry,
                                     self._forecast, self.config.lookahead_steps)
        if not self.mode.replan:
            return "search"
        if self.plan is not None:
            first, _ = remaining_phases(self.plan.phases, self.plan.elapsed(t))
            rest = self.plan.skeleton[first:]
            if not rest:
                self.plan = None
            elif skeleton_reaches_goal(self._task_grounded(), self._state, rest):
                return "reopt"
            else:
                self._last_problem_failure = "the running skeleton became symbolically infeasible"
                self.plan = None
                return "search"
        return "idle" if is_goal(self.task, self._state) else "search"

    def _task_grounded(self):
        if self._grounded is None:
            self._grounded = ground(self.task.domain, self.task.problem)
        return self._grounded

    def reopt_problem(self) -> NLPProblem:
        """The running skeleton's NLP from now (warm-started from its previous solution)."""
        plan, t = self.plan, self._t
        problem, _ = remaining_problem(
            self.task, plan.skeleton, plan.elapsed(t), self.world.robot, self.world.robot_prev, self._forecast,
            self.mode, self.config, plan.solution, t - plan.solution_start,
            problem_id=f"{self.task.name}|{self.mode.name}|t{t}|reopt",
        )
        return problem

    def accept_reopt(self, problem: NLPProblem, solution: NLPSolution) -> bool:
        """Take the re-solved trajectory if feasible (True); else drop the skeleton (False: search now)."""
        plan, t = self.plan, self._t
        tau = plan.elapsed(t)
        first, _ = remaining_phases(plan.phases, tau)
        self.nlp_events.append({
            "kind": "reopt", "step": t, "skeleton_length": len(plan.skeleton) - first, "T": int(problem.T),
            "nlps_solved": 1, "seconds": float(solution.time_s), "feasible": bool(solution.feasible),
            "status": solution.status,
        })
        if not solution.feasible:
            self._last_problem_failure = (f"the running skeleton became geometrically infeasible at step {t} "
                                          f"({solution.status}, violation {solution.max_violation:.3g} m)")
            self.plan = None
            return False
        traj = np.asarray(solution.trajectory, dtype=float)
        if tau + traj.shape[0] - 1 != plan.T:
            raise AssertionError(f"re-solve horizon {traj.shape[0] - 1} does not end the plan of T {plan.T} at {tau}")
        plan.trajectory = np.concatenate([plan.trajectory[:tau], traj], axis=0)
        self.nlp_events[-1]["x"] = _round(traj, 3)  # the re-solved trajectory from run step t, for the viewer
        plan.solution = solution
        plan.solution_start = t
        return True

    def search(self) -> None:
        """Symbolic search from the current state (its skeletons, in lexicographic order)."""
        skeletons, length, count, seconds, error = search_skeletons(self.task, self._state, self.config.max_skeletons)
        self._skeletons = skeletons
        self._search_info = {"step": self._t, "seconds": seconds, "length": length, "count": count,
                             "ranked": len(skeletons), "error": error}
        self.searches.append(self._search_info)

    def build_candidates(self) -> list[Candidate]:
        """The NLP of every skeleton of the last search."""
        t = self._t
        x_prev = self.world.robot_prev
        self._candidates = [
            Candidate(s, k, candidate_problem(self.task, s, self.world.robot, x_prev, self._forecast, self.mode,
                                              self.config, problem_id=f"{self.task.name}|{self.mode.name}|t{t}|k{k}"))
            for k, s in enumerate(self._skeletons) if s
        ]
        self._order, self._cursor, self._solved, self._solve_seconds = [], 0, 0, 0.0
        self._retry, self._held = [], None
        self.searching = bool(self._candidates)
        if not self._candidates:
            if self._skeletons and not self._skeletons[0]:
                self.searching = False  # the goal holds already: nothing to do
            else:
                self._no_plan(self._search_info.get("error") or "the search found no skeleton")
        return self._candidates

    def set_ranking(self, costs: np.ndarray, seconds: float) -> None:
        """Ranking costs of :meth:`build_candidates`' candidates (same order) and the time attributed to them."""
        self._order = rank_order(costs, [c.index for c in self._candidates], self.config.tie_rtol)
        self._rank_costs = np.asarray(costs, float)
        self._rank_seconds = seconds

    def next_requests(self, width: int) -> list[tuple[Candidate, int]]:
        """``(candidate, starts)`` to solve in this rank round.

        Candidates whose single-start solve failed are retried first with
        ``nlp.retry_starts`` initialisations (multi-start), before any later candidate;
        otherwise the next ``width`` candidates in rank order with ``nlp.search_starts``.
        """
        settings = self.config.nlp
        if self._retry:
            return [(c, settings.retry_starts) for c in self._retry]
        ids = self._order[self._cursor: self._cursor + width]
        self._cursor += len(ids)
        return [(self._candidates[i], settings.search_starts) for i in ids]

    def accept_round(self, requests: list[tuple[Candidate, int]], solutions: list[NLPSolution]) -> None:
        """Take the first feasible candidate in rank order; stop searching when none is left.

        A first attempt that fails is retried with more starts (when ``nlp.retry_starts``
        exceeds ``nlp.search_starts``) before a later candidate of the round, feasible or
        not, may be taken: that one is held until the retries are known.
        """
        settings = self.config.nlp
        self._solved += len(requests)
        self._solve_seconds += float(sum(s.time_s for s in solutions))
        retrying = bool(self._retry)
        self._retry = []
        for (candidate, starts), solution in zip(requests, solutions):
            if solution.feasible:
                if retrying or not self._retry:
                    self._held = None
                    self._take(candidate, solution)
                    return
                self._held = (candidate, solution)
                return
            if not retrying and settings.retry_starts > starts:
                self._retry.append(candidate)
        if retrying and self._held is not None:
            held, self._held = self._held, None
            self._take(*held)
            return
        if not self._retry and self._cursor >= len(self._order):
            n = len(self._order)
            count = self._search_info.get("count", n)
            self._event("search", feasible=False)
            self._no_plan(f"no feasible skeleton among the {n} ranked (of {count} tie-shortest) at step {self._t}")

    def _event(self, kind: str, feasible: bool, skeleton_length: int | None = None, horizon: int | None = None,
               rank: int | None = None) -> None:
        self.nlp_events.append({
            "kind": kind, "step": self._t,
            "skeleton_length": int(skeleton_length if skeleton_length is not None else self._search_info.get("length", 0)),
            "T": None if horizon is None else int(horizon), "ranked": len(self._order), "nlps_solved": self._solved,
            "seconds": self._rank_seconds + self._solve_seconds, "feasible": feasible, "rank_taken": rank,
        })

    def _take(self, candidate: Candidate, solution: NLPSolution) -> None:
        t = self._t
        phases = skeleton_phases(candidate.skeleton, self.config.durations)
        self.plan = ActivePlan(
            skeleton=candidate.skeleton, phases=phases, start=t,
            trajectory=np.asarray(solution.trajectory, dtype=float), solution=solution, solution_start=t,
            ending={p.end: p for p in phases},
        )
        self.searching = False
        self.plan_end_step = t + self.plan.T
        self._event("search", True, len(candidate.skeleton), candidate.problem.T,
                    rank=self._order.index(next(i for i, c in enumerate(self._candidates) if c is candidate)))
        position = next(i for i, c in enumerate(self._candidates) if c is candidate)
        self.plans.append({"step": t, "skeleton": [list(a) for a in candidate.skeleton], "cost": float(solution.cost),
                           "ranking_cost": float(self._rank_costs[position]), "rank": self._order.index(position)})
        # the taken trajectory (plan steps 0 .. T from run step t), for the viewer (lgpjax.eval.viewer)
        self.plans[-1]["x"] = _round(self.plan.trajectory, 3)
        if self.human_discs is None:
            human = [o for o in candidate.problem.obstacles if o.name is not None and o.name.startswith("human")]
            self.human_discs = [
                {"name": o.name, "center": None if o.center is None else list(o.center), "radius": o.radius,
                 "window": None if o.window is None else list(o.window), "moving": o.centers is not None}
                for o in human
            ]

    def _no_plan(self, reason: str) -> None:
        self.searching = False
        self.plan = None
        self._last_problem_failure = reason
        if not self.mode.replan:
            self._finish(False, reason)

    # ------------------------------------------------------------------ execution

    def advance(self) -> None:
        """Execute one step (module docstring) and end the run when it is over."""
        if self.finished:
            return
        plan = self.plan
        target, ending = None, None
        if plan is not None:
            tau = plan.elapsed(self.step)
            if 0 <= tau < plan.T:
                target = plan.trajectory[tau + 1]
                ending = plan.ending.get(tau + 1)
        collisions = execute_step(self.task, self.world, target, ending, self.executor)
        self.collisions.extend(collisions)
        self.robot_path.append(self.world.robot.copy())
        self._record_objects()
        t = self.step
        if collisions and self.executor.stop_on_collision:
            self._finish(False, collisions[0].describe())
            return
        robot_idle = self.plan is None or self.plan.elapsed(t) >= self.plan.T
        human_done = t >= self.task.human_end_step
        if robot_idle and human_done:
            reached = self._goal_now()
            if not self.mode.replan or reached:
                if reached:
                    self._finish(True, None)
                else:
                    self._finish(False, "the plan ended without reaching the goal" + self._events_note())
                return
        if t >= self.config.timeout_steps:
            self._finish(False, f"timeout after {t} steps" + (f" ({self._last_problem_failure})"
                                                             if self._last_problem_failure else ""))

    def _events_note(self) -> str:
        refused = [e for e in self.world.events if not e["done"]]
        if not refused:
            return ""
        e = refused[0]
        return f" ({' '.join(e['action'])} refused at step {e['step']}: {e['why']})"

    def _goal_now(self) -> bool:
        task, world = self.task, self.world
        state = deduced_state(task, world.robot, world.object_xyz(task), world.carry, task.human.carrying(world.step))
        return is_goal(task, state)

    def _finish(self, reached: bool, reason: str | None) -> None:
        self.finished = True
        self.goal_reached = bool(reached) or self._goal_now()
        if self.collisions and reason is None:
            reason = self.collisions[0].describe()
        self.success = reason is None and reached and not self.collisions
        self.failure_reason = None if self.success else (reason or "failed")

    def _record_objects(self) -> None:
        xyz = self.world.object_xyz(self.task)
        for obj, p in xyz.items():
            path = self._object_paths.setdefault(obj, [])
            if not path or abs(path[-1][1] - p[0]) > 1e-3 or abs(path[-1][2] - p[1]) > 1e-3:
                path.append([int(self.step), round(float(p[0]), 4), round(float(p[1]), 4)])

    # ------------------------------------------------------------------ result

    def record(self) -> dict:
        """The JSON-ready result of the finished run."""
        task = self.task
        path = np.asarray(self.robot_path, dtype=float)
        length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))) if len(path) > 1 else 0.0
        completion = int(self.step)
        fps = task.frames_per_step
        human_set, task_set = set(task.human_objects), set(task.objects)
        union = human_set | task_set
        return {
            "segment": dict(task.segment) if task.segment else {"name": task.name},
            "task": task.name,
            "mode": self.mode.name,
            "success": bool(self.success),
            "failure_reason": self.failure_reason,
            "goal_reached": bool(self.goal_reached),
            "n_collisions": len(self.collisions),
            "collisions": [{"step": c.step, "name": c.name, "clearance": round(c.clearance, 4),
                            "robot_speed": round(c.robot_speed, 3), "human_speed": round(c.human_speed, 3)}
                           for c in self.collisions[:20]],
            "min_clearance": {k: round(v, 4) for k, v in self.world.min_clearance.items()},
            "robot_path": _round(path),
            "human_path": _round(task.human.positions),
            "completion_steps": completion,
            "robot_done_step": self.plan_end_step if self.goal_reached else None,
            "completion_frames": completion * fps,
            "human_end_step": int(task.human_end_step),
            "human_duration_frames": int(task.human_duration_frames),
            "human_duration_steps": task.human_duration_frames / fps,
            "task_time_reduction": (completion * fps / task.human_duration_frames) if task.human_duration_frames else None,
            "path_length": length,
            "symbolic_plan_times": [s["seconds"] for s in self.searches],
            "searches": self.searches,
            "n_replans": len(self.searches),
            "nlp": self.nlp_events,
            "plans": self.plans,
            "robot_objects": list(self.world.placed),
            "robot_task_objects": list(task.robot_objects),
            "human_objects": list(task.human_objects),
            "iou": len(human_set & task_set) / len(union) if union else 1.0,
            "scene": {
                "obstacles": [{"name": n, "center": _round(c)[0:2], "radius": r} for n, c, r in scene_discs(task)],
                "locations": [{"name": loc.name, "center": list(loc.center), "obstacle_radius": loc.obstacle_radius,
                               "area_radius": loc.area_radius, "limit_radius": loc.limit_radius}
                              for loc in task.scene.locations],
                "robot_radius": task.scene.robot_radius, "human_radius": task.human.radius,
                "robot_start": list(task.robot_start), "human_discs_first_plan": self.human_discs or [],
            },
            "object_paths": self._object_paths,
            "events": self.world.events,
        }
