"""Interference numbers of a finished run (part of its record, :meth:`lgpjax.lgp.dynamic.Run.record`).

Interference with the true human, from the executed paths (robot ``x_t``, human ``p_t``
at the steps with a human, radii ``r_h`` and ``rho``): the clearance
``c_t = ||x_t - p_t|| - r_h - rho``; ``min_human_clearance = min_t c_t``;
``steps_near_human`` = the number of steps with ``c_t < 0.5`` m; collisions are split at
``robot_done_step`` (the end of the robot's last action when it reached the goal) into
those *during the robot's task* (``step <= robot_done_step``, or every collision when it
never finished) and those *after it finished*.
"""

from __future__ import annotations

import numpy as np

def rounded(points, digits: int = 4) -> list[list[float]]:
    """``points`` as JSON-ready nested lists rounded to ``digits`` decimals (1e-4 m: paths; 1e-3 m: plans)."""
    return np.round(np.asarray(points, dtype=float), digits).tolist()


NEAR_HUMAN_M = 0.5
"""A step with a clearance to the human below this (m) counts as near the human."""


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
