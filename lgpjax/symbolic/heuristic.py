"""Goal-count heuristic ``h(s) = |g \\ s|``.

``h(s) = popcount(g+ & ~s) + popcount(g- & s)``: the number of goal facts not yet
satisfied. It orders states (fewer missing goal facts first). Divided by the
largest number of goal literals one action can satisfy, ``ceil(h / m)``, it is
an admissible lower bound on the number of actions still needed (each action
fixes at most ``m`` goal literals), used to prune the search against an upper
bound.
"""

from __future__ import annotations

import numpy as np

from lgpjax.symbolic.grounding import GroundedTask


def _popcount64(x: np.ndarray) -> np.ndarray:
    """Bit count of every uint64 (SWAR, no Python loop)."""
    x = x.astype(np.uint64, copy=True)
    x -= (x >> np.uint64(1)) & np.uint64(0x5555555555555555)
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return ((x * np.uint64(0x0101010101010101)) >> np.uint64(56)).astype(np.int64)


def goal_count(task: GroundedTask, state: int) -> int:
    """``h(s) = |g+ \\ s| + |g- ∩ s|`` for one state mask."""
    return (task.goal_pos & ~state).bit_count() + (task.goal_neg & state).bit_count()


def goal_count_batch(task: GroundedTask, states: np.ndarray) -> np.ndarray:
    """``h`` for ``states: uint64[N, W]`` -> ``int64[N]``."""
    gp = task.words(task.goal_pos)[None, :]
    gn = task.words(task.goal_neg)[None, :]
    return (_popcount64(gp & ~states) + _popcount64(gn & states)).sum(axis=1)


def max_goal_literals_per_action(task: GroundedTask) -> int:
    """``m``: the most goal literals a single action can make true (adds in g+, deletes in g-), at least 1."""
    best = 1
    for add, delete in zip(task.add_int, task.delete_int):
        best = max(best, (add & task.goal_pos).bit_count() + (delete & task.goal_neg).bit_count())
    return best


def admissible_lower_bound(task: GroundedTask, states: np.ndarray) -> np.ndarray:
    """``ceil(h(s) / m)`` for ``states: uint64[N, W]``: never more than the true number of actions to a goal."""
    m = max_goal_literals_per_action(task)
    return -(-goal_count_batch(task, states) // m)
