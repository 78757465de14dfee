"""One segment's run: single planning, or Dynamic LGP (the paper's Algorithm 1).

Time runs in planner steps ``t = 0, 1, ...`` at ``planner.dt``; the simulation pauses
while the planner plans. A :class:`Run` holds the run's state (world, running plan,
records) and does three things:

* :meth:`Run.moment`: at a planning moment (single planning: ``t = 0`` only; Dynamic
  LGP: every ``trigger_period`` steps) it asks the forecaster for the human from ``t``
  and returns the pure planning step :func:`lgpjax.lgp.moment.advance`, which the
  scheduler drives; :meth:`Run.apply` takes its outcome;
* :meth:`Run.step`: one step of the world (:func:`lgpjax.lgp.executor.execute_step`),
  the robot following its plan's trajectory (or staying without one);
* the end: a run ends when the robot has nothing left to execute, the human's part is
  over and the deduced state is a goal state (success unless it collided), or at the
  timeout (failure). Single planning ends when its plan and the human's part are over,
  with success when the deduced state is a goal state and the robot never collided.

The record (:meth:`Run.record`) is what ``segments.jsonl`` holds.
"""

from __future__ import annotations

from collections.abc import Callable, Generator

import numpy as np

from lgpjax.geometry.forecast import HumanForecast
from lgpjax.lgp.executor import Collision, ExecutorConfig, World, execute_step, scene_discs
from lgpjax.lgp.moment import Outcome, Plan, Request, Snapshot, Timer, advance
from lgpjax.lgp.planner import ModeConfig, PlannerConfig, check_forecast
from lgpjax.lgp.record import interference, rounded
from lgpjax.lgp.state import deduced_state, is_goal
from lgpjax.lgp.task import SegmentTask

Forecaster = Callable[[SegmentTask, int], HumanForecast]
"""What the planner is told about the human at step ``t`` (its step 0 = ``t``)."""


def ground_truth_forecaster(task: SegmentTask, step: int) -> HumanForecast:
    """The true human from ``step`` on (:meth:`HumanForecast.shifted`)."""
    return task.human.shifted(min(step, task.human.n_steps))


class Run:
    """The state of one segment's run in one mode (module docstring).

    Attributes (read by the record):
      world: the simulated world now; plan: the running plan (None: the robot stays).
      finished, success, goal_reached, failure_reason: the outcome once finished.
      collisions, searches, nlp_events, plans: what happened, in order.
      robot_path: the robot's position at every step so far.
      robot_done_step: the step the robot's last action of its last plan ends (its task).
      first_problem: the NLP of the first plan taken (its human discs are recorded).
    """

    def __init__(self, task: SegmentTask, mode: ModeConfig, config: PlannerConfig,
                 executor: ExecutorConfig = ExecutorConfig(), forecaster: Forecaster = ground_truth_forecaster):
        self.task, self.mode, self.config, self.executor, self.forecaster = task, mode, config, executor, forecaster
        self.world = World.start(task)
        self.plan: Plan | None = None
        self.search_due = False
        self.finished = self.success = self.goal_reached = False
        self.failure_reason: str | None = None
        self.last_failure: str | None = None
        self.collisions: list[Collision] = []
        self.searches: list[dict] = []
        self.nlp_events: list[dict] = []
        self.plans: list[dict] = []
        self.robot_path: list[np.ndarray] = [self.world.robot.copy()]
        self.robot_done_step: int | None = None
        self.first_problem = None
        self.object_paths: dict[str, list[list[float]]] = {}
        self._record_objects()

    @property
    def step_index(self) -> int:
        return self.world.step

    def planning_due(self) -> bool:
        """True when the run plans at its current step."""
        if self.finished:
            return False
        if not self.mode.replan:
            return self.world.step == 0
        return self.world.step % self.config.trigger_period == 0

    def moment(self, timer: Timer) -> Generator[Request, object, Outcome]:
        """The planning moment now (:func:`lgpjax.lgp.moment.advance`); raises on a forecast off the time base."""
        t = self.world.step
        forecast = self.forecaster(self.task, t)
        check_forecast(forecast, self.config)
        world = self.world
        snap = Snapshot(t, world.robot.copy(), world.robot_prev.copy(), world.object_xyz(self.task), world.carry,
                        self.plan, self.search_due)
        return advance(self.task, self.mode, self.config, snap, forecast, timer)

    def apply(self, outcome: Outcome) -> None:
        """Take a moment's outcome: the plan to execute and the records."""
        self.plan = outcome.plan
        self.search_due = outcome.search_due
        self.searches.extend(outcome.searches)
        self.nlp_events.extend(outcome.nlp_events)
        if outcome.taken:
            plan = self.plan
            self.plans.extend({**p, "x": rounded(plan.trajectory, 3)} for p in outcome.taken)
        if outcome.first_problem is not None and self.first_problem is None:
            self.first_problem = outcome.first_problem
        if outcome.failure is not None:
            self.last_failure = outcome.failure
        if self.plan is not None and self.plan.skeleton:
            self.robot_done_step = self.plan.start + self.plan.actions_end
        if outcome.give_up:
            self._finish(False, outcome.failure)

    # ------------------------------------------------------------------ execution

    def step(self) -> None:
        """Execute one step (module docstring) and end the run when it is over."""
        if self.finished:
            return
        plan, world = self.plan, self.world
        target, ending = None, None
        if plan is not None:
            tau = plan.elapsed(world.step)
            if 0 <= tau < plan.T:
                target = plan.trajectory[tau + 1]
                ending = plan.ending(tau + 1)
        collisions = execute_step(self.task, world, target, ending, self.executor, dt=self.config.dt)
        self.collisions.extend(collisions)
        self.robot_path.append(world.robot.copy())
        self._record_objects()
        t = world.step
        if collisions and self.executor.stop_on_collision:
            self._finish(False, collisions[0].describe())
            return
        robot_idle = plan is None or plan.elapsed(t) >= plan.T
        if robot_idle and t >= self.task.human_end_step:
            reached = self.goal_now()
            if not self.mode.replan or reached:
                self._finish(reached, None if reached else "the plan ended without reaching the goal" + self._events_note())
                return
        if t >= self.config.timeout_steps:
            self._finish(False, f"timeout after {t} steps" + (f" ({self.last_failure})" if self.last_failure else ""))

    def _events_note(self) -> str:
        refused = [e for e in self.world.events if not e["done"]]
        if not refused:
            return ""
        e = refused[0]
        return f" ({' '.join(e['action'])} refused at step {e['step']}: {e['why']})"

    def goal_now(self) -> bool:
        """The deduced state of the world now is a goal state."""
        task, world = self.task, self.world
        state = deduced_state(task, world.robot, world.object_xyz(task), world.carry, task.human.carrying(world.step))
        return is_goal(task, state)

    def _finish(self, reached: bool, reason: str | None) -> None:
        self.finished = True
        self.goal_reached = bool(reached) or self.goal_now()
        if self.collisions and reason is None:
            reason = self.collisions[0].describe()
        self.success = reason is None and reached and not self.collisions
        self.failure_reason = None if self.success else (reason or "failed")

    def _record_objects(self) -> None:
        xyz = self.world.object_xyz(self.task)
        for obj, p in xyz.items():
            path = self.object_paths.setdefault(obj, [])
            if not path or abs(path[-1][1] - p[0]) > 1e-3 or abs(path[-1][2] - p[1]) > 1e-3:
                path.append([int(self.world.step), round(float(p[0]), 4), round(float(p[1]), 4)])

    def record(self) -> dict:
        """The JSON-ready result of the finished run (interference: :func:`lgpjax.lgp.record.interference`)."""
        task = self.task
        path = np.asarray(self.robot_path, dtype=float)
        length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))) if len(path) > 1 else 0.0
        completion = int(self.world.step)
        fps = task.frames_per_step
        human_set, task_set = set(task.human_objects), set(task.objects)
        union = human_set | task_set
        done = self.robot_done_step if self.goal_reached else None
        if self.goal_reached and done is None:
            done = 0  # the human did everything: the robot had no task
        collisions = [{"step": c.step, "name": c.name, "clearance": round(c.clearance, 4),
                       "robot_speed": round(c.robot_speed, 3), "human_speed": round(c.human_speed, 3)}
                      for c in self.collisions]
        human_discs = []
        if self.first_problem is not None:
            human_discs = [
                {"name": o.name, "center": None if o.center is None else list(o.center), "radius": o.radius,
                 "window": None if o.window is None else list(o.window), "moving": o.centers is not None}
                for o in self.first_problem.obstacles if o.name is not None and o.name.startswith("human")
            ]
        return {
            "segment": dict(task.segment) if task.segment else {"name": task.name},
            "task": task.name,
            "mode": self.mode.name,
            "success": bool(self.success),
            "failure_reason": self.failure_reason,
            "goal_reached": bool(self.goal_reached),
            "n_collisions": len(self.collisions),
            "collisions": collisions[:20],
            "min_clearance": {k: round(v, 4) for k, v in self.world.min_clearance.items()},
            "interference": interference(path, task.human.positions, task.human.radius, task.scene.robot_radius,
                                         collisions, done),
            "robot_path": rounded(path),
            "human_path": rounded(task.human.positions),
            "dt": self.config.dt,
            "completion_steps": completion,
            "robot_done_step": done,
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
                "obstacles": [{"name": n, "center": rounded(c)[0:2], "radius": r} for n, c, r in scene_discs(task)],
                "locations": [{"name": loc.name, "center": list(loc.center), "obstacle_radius": loc.obstacle_radius,
                               "area_radius": loc.area_radius, "limit_radius": loc.limit_radius}
                              for loc in task.scene.locations],
                "robot_radius": task.scene.robot_radius, "human_radius": task.human.radius,
                "robot_start": list(task.robot_start), "human_discs_first_plan": human_discs,
            },
            "object_paths": self.object_paths,
            "events": self.world.events,
        }

