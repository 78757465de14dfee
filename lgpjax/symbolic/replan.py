"""Checks from a new state, for replanning (Dynamic LGP: the running skeleton
must still reach the goal from the state deduced at a trigger, else a new search starts).

A deduced state may hold facts that the grounded task pruned (e.g. the human now
carries an object); such states are re-grounded from the same objects and goal
before the check, so the answers are always those of the full domain.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from lgpjax.symbolic.errors import UnknownActionError, UnreachableGoalError
from lgpjax.symbolic.grounding import ActionName, GroundedTask, ground
from lgpjax.symbolic.problem import check_fact, make_problem
from lgpjax.symbolic.search import search

State = int | Iterable[Iterable[str]]


def _task_for_state(task: GroundedTask, state: State) -> tuple[GroundedTask, int]:
    """``(task, mask)`` for ``state``; re-grounds when the state holds facts the task does not know."""
    if isinstance(state, int):
        return task, state
    facts = [tuple(str(p).lower() for p in f) for f in state]
    if task.knows(facts):
        return task, task.mask(facts)
    problem = task.problem
    for f in facts:
        check_fact(task.domain, problem.objects, f, where="state fact", filename=problem.name)
    regrounded = ground(
        task.domain,
        make_problem(
            task.domain,
            problem.objects,
            facts,
            problem.goal_pos,
            goal_negative=problem.goal_neg,
            name=problem.name,
        ),
    )
    return regrounded, regrounded.init


def goal_reachable_from(task: GroundedTask, state: State) -> bool:
    """True when some action sequence leads from ``state`` (facts or mask) to a goal state."""
    t, s = _task_for_state(task, state)
    try:
        search(t, "bfs", start=s)
    except UnreachableGoalError:
        return False
    return True


def skeleton_reaches_goal(task: GroundedTask, state: State, skeleton: Sequence[Sequence[str]]) -> bool:
    """True when every action of ``skeleton`` is applicable in turn from ``state`` and the last state is a goal.

    Args:
      task: the grounded task.
      state: the current state (fact tuples or a mask).
      skeleton: the remaining actions, ``[("move", "table"), ("place", "cup_red", "table"), ...]``.

    Raises:
      UnknownActionError: an action name or argument the domain cannot ground.
    """
    t, s = _task_for_state(task, state)
    for step in skeleton:
        name = tuple(str(p).lower() for p in step)
        a = t.action_index.get(name)
        if a is None:
            if not _is_valid_action(t, name):
                raise UnknownActionError(f"unknown action {'(' + ' '.join(name) + ')'} for domain {t.domain.name!r}")
            return False  # a well-formed action that is never applicable from this task's reachable facts
        if not t.applicable(s, a):
            return False
        s = t.apply(s, a)
    return t.is_goal(s)


def _is_valid_action(task: GroundedTask, name: ActionName) -> bool:
    try:
        schema = task.domain.action(name[0])
    except KeyError:
        return False
    args = name[1:]
    if len(args) != len(schema.parameters):
        return False
    objects = task.problem.objects
    return all(a in objects and task.domain.is_subtype(objects[a], t) for a, (_, t) in zip(args, schema.parameters))
