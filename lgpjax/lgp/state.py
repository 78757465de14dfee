"""The symbolic state a planner plans from: deduced geometry plus the human's intention.

1. Geometry -> symbols through the one bridge, :func:`lgpjax.symbolic.deduce_facts`: the
   robot's position, the task objects' positions, what the robot carries and what the
   human carries now give ``agent-at``, ``on``, ``agent-carry`` / ``agent-free``,
   ``human-carry`` and ``agent-avoid-human``.
2. The human's intention enters symbolically: every task object the human carries at
   some step of the look-ahead window ``0 .. W - 1`` of its forecast (the whole forecast
   when ``W`` is None) counts as done: unless the robot carries it, its ``on`` facts are
   replaced by its goal ``on`` fact, so the robot plans only the rest.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from lgpjax.geometry.forecast import HumanForecast
from lgpjax.lgp.task import SegmentTask
from lgpjax.symbolic import deduce_facts
from lgpjax.symbolic.problem import Fact


def deduced_state(
    task: SegmentTask,
    robot_xy: np.ndarray,
    object_xyz: Mapping[str, np.ndarray],
    robot_carry: str | None,
    human_carry: frozenset[str],
) -> frozenset[Fact]:
    """The facts of one geometric snapshot (the task's objects only)."""
    carried = frozenset(o for o in human_carry if o in task.objects and o != robot_carry)
    return frozenset(
        deduce_facts(task.scene, robot_xy, {o: object_xyz[o] for o in task.objects}, robot_carry, carried)
    )


def intended_done(forecast: HumanForecast, task: SegmentTask, lookahead: int | None) -> frozenset[str]:
    """Task objects the human carries within the look-ahead window of ``forecast``."""
    if forecast.n_steps == 0:
        return frozenset()
    last = forecast.n_steps - 1 if lookahead is None else min(forecast.n_steps - 1, max(lookahead, 1) - 1)
    return frozenset(o for o in forecast.carried_within(0, last) if o in task.objects)


def with_human_intention(
    task: SegmentTask, state: frozenset[Fact], done: frozenset[str], robot_carry: str | None
) -> frozenset[Fact]:
    """``state`` with every object of ``done`` (not carried by the robot) moved onto its goal location."""
    goals = task.goal_locations
    facts = set(state)
    for obj in sorted(done):
        if obj == robot_carry or obj not in goals:
            continue
        facts = {f for f in facts if not (f[0] == "on" and len(f) == 3 and f[1] == obj)}
        facts.add(("on", obj, goals[obj]))
    return frozenset(facts)


def planning_state(
    task: SegmentTask,
    robot_xy: np.ndarray,
    object_xyz: Mapping[str, np.ndarray],
    robot_carry: str | None,
    forecast: HumanForecast,
    lookahead: int | None,
) -> frozenset[Fact]:
    """Deduced state with the human's intention (module docstring); ``forecast`` step 0 is now."""
    state = deduced_state(task, robot_xy, object_xyz, robot_carry, forecast.carrying(0))
    return with_human_intention(task, state, intended_done(forecast, task, lookahead), robot_carry)


def is_goal(task: SegmentTask, state: frozenset[Fact]) -> bool:
    """``goal_pos ⊆ state`` and ``goal_neg ∩ state = ∅``."""
    return task.problem.goal_pos <= state and not (task.problem.goal_neg & state)
