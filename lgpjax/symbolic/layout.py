"""Bit layout of the search: where each fact's bit sits in the ``uint64[W]`` state words.

The grounded task numbers facts ``0..F-1``; the search may store fact ``i`` at
another bit ``position[i]`` (the symmetry reduction puts the facts of each
interchangeable object in one contiguous block, so that an object's code is one
shift and mask). A layout holds the task's masks re-encoded in its positions;
applicability and successors are layout-independent bit operations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgpjax.symbolic.grounding import GroundedTask, int_to_words


@dataclass(frozen=True, eq=False)
class BitLayout:
    """A task's masks in one bit layout.

    Attributes:
      position: ``int64[F]``, bit position of each fact id.
      n_words: ``W``, uint64 words per state.
      pre_pos, pre_neg, add, not_delete: ``uint64[A, W]`` action masks (``not_delete = ~del``).
      goal_pos, goal_neg: ``uint64[W]`` goal masks.
    """

    position: np.ndarray
    n_words: int
    pre_pos: np.ndarray
    pre_neg: np.ndarray
    add: np.ndarray
    not_delete: np.ndarray
    goal_pos: np.ndarray
    goal_neg: np.ndarray

    def encode(self, state: int) -> np.ndarray:
        """A task state mask (fact-id bits) as ``uint64[W]`` in this layout."""
        out = 0
        i = 0
        while state:
            if state & 1:
                out |= 1 << int(self.position[i])
            state >>= 1
            i += 1
        return int_to_words(out, self.n_words)


def make_layout(task: GroundedTask, position: np.ndarray | None = None, n_bits: int | None = None) -> BitLayout:
    """The layout with fact ``i`` at bit ``position[i]`` (default: bit ``i``, the task's own words)."""
    if position is None:
        return BitLayout(
            position=np.arange(task.n_facts, dtype=np.int64),
            n_words=task.n_words,
            pre_pos=task.pre_pos,
            pre_neg=task.pre_neg,
            add=task.add,
            not_delete=~task.delete,
            goal_pos=task.words(task.goal_pos),
            goal_neg=task.words(task.goal_neg),
        )
    n_bits = int(position.max()) + 1 if n_bits is None else n_bits
    n_words = max(1, (n_bits + 63) // 64)
    layout = BitLayout(position, n_words, *(np.zeros(0),) * 4, *(np.zeros(0),) * 2)

    def stack(masks) -> np.ndarray:
        arr = np.zeros((len(masks), n_words), dtype=np.uint64)
        for i, m in enumerate(masks):
            arr[i] = layout.encode(m)
        return arr

    return BitLayout(
        position=position,
        n_words=n_words,
        pre_pos=stack(task.pre_pos_int),
        pre_neg=stack(task.pre_neg_int),
        add=stack(task.add_int),
        not_delete=~stack(task.delete_int),
        goal_pos=layout.encode(task.goal_pos),
        goal_neg=layout.encode(task.goal_neg),
    )
