"""The JSON record of a finished run (one line of ``segments.jsonl``) and its interference numbers.

Interference with the true human, from the executed paths (robot ``x_t``, human ``p_t``
at the steps with a human, radii ``r_h`` and ``rho``): the clearance
``c_t = ||x_t - p_t|| - r_h - rho``; ``min_human_clearance = min_t c_t``;
``steps_near_human`` = the number of steps with ``c_t < 0.5`` m; collisions are split at
``robot_done_step`` (the end of the robot's last action when it reached the goal) into
those *during the robot's task* (``step <= robot_done_step``, or every collision when it
never finished) and those *after it finished*.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lgpjax.lgp.executor import scene_discs

if TYPE_CHECKING:
    from lgpjax.lgp.dynamic import Run

NEAR_HUMAN_M = 0.5
"""A step with a clearance to the human below this (m) counts as near the human."""


def _round(points, digits: int = 4) -> list[list[float]]:
    return np.round(np.asarray(points, dtype=float), digits).tolist()


def interference(robot_path: np.ndarray, human_path: np.ndarray, human_radius: float, robot_radius: float,
                 collisions: list[dict], done_step: int | None) -> dict:
    """The interference numbers of the module docstring."""
    n = min(len(robot_path), len(human_path))
    gap = (np.linalg.norm(np.asarray(robot_path[:n], float) - np.asarray(human_path[:n], float), axis=1)
           - human_radius - robot_radius) if n else np.zeros((0,))
    during = [c for c in collisions if done_step is None or c["step"] <= done_step]
    after = [c for c in collisions if done_step is not None and c["step"] > done_step]
    return {
        "min_human_clearance": None if n == 0 else round(float(gap.min()), 4),
        "steps_near_human": int(np.sum(gap < NEAR_HUMAN_M)),
        "collisions_during_task": len(during),
        "collisions_after_task": len(after),
        "human_collisions_during_task": sum(1 for c in during if c["name"] == "human"),
        "human_collisions_after_task": sum(1 for c in after if c["name"] == "human"),
    }


def run_record(run: Run) -> dict:
    """The JSON-ready result of a finished :class:`lgpjax.lgp.dynamic.Run`."""
    task = run.task
    path = np.asarray(run.robot_path, dtype=float)
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))) if len(path) > 1 else 0.0
    completion = int(run.world.step)
    fps = task.frames_per_step
    human_set, task_set = set(task.human_objects), set(task.objects)
    union = human_set | task_set
    done = run.robot_done_step if run.goal_reached else None
    if run.goal_reached and done is None:
        done = 0  # the human did everything: the robot had no task
    collisions = [{"step": c.step, "name": c.name, "clearance": round(c.clearance, 4),
                   "robot_speed": round(c.robot_speed, 3), "human_speed": round(c.human_speed, 3)}
                  for c in run.collisions]
    human_discs = []
    if run.first_problem is not None:
        human_discs = [
            {"name": o.name, "center": None if o.center is None else list(o.center), "radius": o.radius,
             "window": None if o.window is None else list(o.window), "moving": o.centers is not None}
            for o in run.first_problem.obstacles if o.name is not None and o.name.startswith("human")
        ]
    return {
        "segment": dict(task.segment) if task.segment else {"name": task.name},
        "task": task.name,
        "mode": run.mode.name,
        "success": bool(run.success),
        "failure_reason": run.failure_reason,
        "goal_reached": bool(run.goal_reached),
        "n_collisions": len(run.collisions),
        "collisions": collisions[:20],
        "min_clearance": {k: round(v, 4) for k, v in run.world.min_clearance.items()},
        "interference": interference(path, task.human.positions, task.human.radius, task.scene.robot_radius,
                                     collisions, done),
        "robot_path": _round(path),
        "human_path": _round(task.human.positions),
        "dt": run.config.dt,
        "completion_steps": completion,
        "robot_done_step": done,
        "completion_frames": completion * fps,
        "human_end_step": int(task.human_end_step),
        "human_duration_frames": int(task.human_duration_frames),
        "human_duration_steps": task.human_duration_frames / fps,
        "task_time_reduction": (completion * fps / task.human_duration_frames) if task.human_duration_frames else None,
        "path_length": length,
        "symbolic_plan_times": [s["seconds"] for s in run.searches],
        "searches": run.searches,
        "n_replans": len(run.searches),
        "nlp": run.nlp_events,
        "plans": run.plans,
        "robot_objects": list(run.world.placed),
        "robot_task_objects": list(task.robot_objects),
        "human_objects": list(task.human_objects),
        "iou": len(human_set & task_set) / len(union) if union else 1.0,
        "scene": {
            "obstacles": [{"name": n, "center": _round(c)[0:2], "radius": r} for n, c, r in scene_discs(task)],
            "locations": [{"name": loc.name, "center": list(loc.center), "obstacle_radius": loc.obstacle_radius,
                           "area_radius": loc.area_radius, "limit_radius": loc.limit_radius}
                          for loc in task.scene.locations],
            "robot_radius": task.scene.robot_radius, "human_radius": task.human.radius,
            "robot_start": list(task.robot_start), "human_discs_first_plan": human_discs,
        },
        "object_paths": run.object_paths,
        "events": run.world.events,
    }
