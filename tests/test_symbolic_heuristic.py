"""The goal-count heuristic h(s) = |g \\ s| and its admissible bound, against sets and brute-force search."""

from __future__ import annotations

from collections import deque

import numpy as np

from lgpjax.paths import configs_dir
from lgpjax.symbolic import admissible_lower_bound, goal_count, goal_count_batch, ground, load_domain, load_problem


def _task(k: int):
    domain = load_domain(configs_dir() / "domains" / "set_table.pddl")
    return ground(domain, load_problem(configs_dir() / "problems" / f"set_table_{k}.pddl", domain))


def _reachable(task, limit: int = 400):
    """Breadth-first states from the start with their exact distance to the nearest goal (brute force, sets)."""
    seen, order, queue = {task.init}, [], deque([task.init])
    edges = {}
    while queue and len(order) < limit:
        s = queue.popleft()
        order.append(s)
        edges[s] = [task.apply(s, a) for a in range(len(task.actions)) if task.applicable(s, a)]
        for t in edges[s]:
            if t not in seen:
                seen.add(t)
                queue.append(t)
    return order


def _distance_to_goal(task, s, horizon: int = 12) -> int:
    frontier, depth, seen = {s}, 0, {s}
    while depth <= horizon:
        if any(task.is_goal(x) for x in frontier):
            return depth
        nxt = {task.apply(x, a) for x in frontier for a in range(len(task.actions)) if task.applicable(x, a)} - seen
        seen |= nxt
        frontier, depth = nxt, depth + 1
    return 10**9


def test_goal_count_is_the_number_of_missing_goal_facts():
    task = _task(2)
    goal = task.facts_of(task.goal_pos)
    for s in _reachable(task, 200):
        assert goal_count(task, s) == len(goal - task.facts_of(s))


def test_batched_goal_count_matches_the_scalar_one():
    task = _task(3)
    states = _reachable(task, 150)
    words = np.stack([task.words(s) for s in states])
    np.testing.assert_array_equal(goal_count_batch(task, words), [goal_count(task, s) for s in states])


def test_lower_bound_never_exceeds_the_true_number_of_actions():
    task = _task(2)
    states = _reachable(task, 120)
    bounds = admissible_lower_bound(task, np.stack([task.words(s) for s in states]))
    exact = [_distance_to_goal(task, s) for s in states]
    assert all(b <= e for b, e in zip(bounds, exact))
    assert bounds[0] >= 1 and exact[0] == 8  # two objects: move, pick, move, place each
