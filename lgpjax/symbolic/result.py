"""The result of a skeleton search: the shortest-path DAG, its count and lazy enumeration.

Skeletons are enumerated by a depth-first walk of the DAG of real states taking
actions in sorted order (action ids are sorted by their ``(name, arg, ...)``
tuples), so they come out in lexicographic order; chains of single-successor
nodes are collapsed and rows are built on first visit, so the first ``n``
skeletons cost about ``n`` tuple concatenations.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from lgpjax.symbolic.domain import Number
from lgpjax.symbolic.grounding import ActionName, GroundedTask


@dataclass(frozen=True, eq=False)
class SearchResult:
    """The shortest-path DAG of one search and what it gives.

    Attributes:
      task: the grounded task searched.
      mode: ``"bfs"`` (unit costs) or ``"dijkstra"`` (durations as costs).
      start: the start state mask.
      length: number of actions of every tie-shortest skeleton.
      cost: their cost (``length`` for BFS, summed durations for Dijkstra).
      count: exact number of tie-shortest skeletons.
      n_settled: number of states (orbits, with the symmetry reduction) the search settled.
      dag_parent, dag_action, dag_child: ``int64[E]`` edges between real states that lie on some
        tie-shortest skeleton (node 0 is the start; node ids grow along every edge).
      goal_nodes: DAG node ids of the goal states reached.
      n_dag_nodes: number of real states on tie-shortest skeletons.
      symmetry_classes: the interchangeable object classes used (empty without the reduction).
    """

    task: GroundedTask
    mode: str
    start: int
    length: int
    cost: Number
    count: int
    n_settled: int
    dag_parent: np.ndarray
    dag_action: np.ndarray
    dag_child: np.ndarray
    goal_nodes: np.ndarray
    n_dag_nodes: int = 0
    symmetry_classes: tuple[tuple[str, ...], ...] = ()
    _adjacency: dict = field(default_factory=dict, repr=False)

    def _chains(self) -> tuple:
        """Lazily built adjacency of the DAG with chains of single-successor nodes collapsed.

        Returns ``(chains_of, goals)``: ``chains_of(p)`` lists ``(action ids, end node)`` in action
        order: from ``p`` take one action, then follow the only successor until a node that
        branches or is a goal. Rows are built on first visit only.
        """
        if not self._adjacency:
            order = np.lexsort((self.dag_action, self.dag_parent))
            parents = self.dag_parent[order]
            n = int(max(parents.max(initial=0), self.dag_child.max(initial=0))) + 1
            starts = np.searchsorted(parents, np.arange(n + 1)).tolist()
            acts = self.dag_action[order].tolist()
            kids = self.dag_child[order].tolist()
            goals = set(self.goal_nodes.tolist())
            memo: dict[int, list[tuple[tuple[int, ...], int]]] = {}

            def chains_of(p: int) -> list[tuple[tuple[int, ...], int]]:
                row = memo.get(p)
                if row is None:
                    row = []
                    for e in range(starts[p], starts[p + 1]):
                        ids = [acts[e]]
                        c = kids[e]
                        while c not in goals and starts[c + 1] - starts[c] == 1:
                            ids.append(acts[starts[c]])
                            c = kids[starts[c]]
                        row.append((tuple(ids), c))
                    memo[p] = row
                return row

            self._adjacency["chains_of"] = chains_of
            self._adjacency["goals"] = goals
        return self._adjacency["chains_of"], self._adjacency["goals"]

    def _walk(self, max_n: int | None, label) -> Iterator[tuple]:
        """Depth-first walk over collapsed chains; ``label`` maps a chain's action ids to its output pieces."""
        if max_n is not None and max_n <= 0:
            return
        if self.length == 0:
            yield ()
            return
        chains_of, goals = self._chains()
        labelled: dict[tuple[int, ...], tuple] = {}
        prefixes: list[tuple] = [()]
        stack = [iter(chains_of(0))]
        produced = 0
        while stack:
            step = next(stack[-1], None)
            if step is None:
                stack.pop()
                prefixes.pop()
                continue
            ids, c = step
            piece = labelled.get(ids)
            if piece is None:
                piece = labelled[ids] = label(ids)
            if c in goals:
                yield prefixes[-1] + piece
                produced += 1
                if max_n is not None and produced >= max_n:
                    return
                continue
            prefixes.append(prefixes[-1] + piece)
            stack.append(iter(chains_of(c)))

    def skeleton_ids(self, max_n: int | None = None) -> Iterator[tuple[int, ...]]:
        """Tie-shortest skeletons as action-id tuples, lazily, in lexicographic order, at most ``max_n``."""
        return self._walk(max_n, lambda ids: ids)

    def skeletons(self, max_n: int | None = None) -> Iterator[tuple[ActionName, ...]]:
        """Tie-shortest skeletons as tuples of ``(name, arg, ...)``, lazily, lexicographic, at most ``max_n``."""
        names = self.task.actions
        return self._walk(max_n, lambda ids: tuple(names[a] for a in ids))

    def skeleton_array(self, max_n: int | None = None) -> np.ndarray:
        """The first ``max_n`` skeletons as ``int32[n, length]`` action ids (for batched ranking)."""
        rows = list(self.skeleton_ids(max_n))
        return np.asarray(rows, dtype=np.int32).reshape(len(rows), self.length)
