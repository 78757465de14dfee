"""All tie-shortest skeletons: layered search, shortest-path DAG, exact count, lazy enumeration.

The search settles states in order of the key ``(f, g, n)`` where ``g`` is the
path cost (number of actions for ``mode="bfs"``, summed durations for
``mode="dijkstra"``), ``n`` the number of actions (a tie-break, so that every
tie-shortest skeleton also has the same length) and ``f = g + h`` with ``h`` an
optional consistent lower bound (the goal-count heuristic, see
:mod:`lgpjax.symbolic.heuristic`; ``h = 0`` gives plain BFS / Dijkstra). All
states of one key are processed at once, vectorised over ``uint64[N, W]`` state
words (in chunks of at most ``limits.CHECK_EVERY`` states): applicability
``s & pre+ == pre+ and s & pre- == 0`` for every (state, action) pair, successors
``(s & ~del) | add``, de-duplication by sorting. Between chunks the search checks its
:class:`~lgpjax.symbolic.limits.SearchLimits` (time, memory of its own arrays) and
reports progress.

Every edge ``p -a-> c`` whose key ``key(p) + (c_a, c_a, 1)`` equals the key at which
``c`` is settled is optimal; these edges form the shortest-path DAG. Keeping the
edges that reach a goal state of the first goal key, the number of tie-shortest
skeletons is ``N(s0) = 1``, ``N(c) = sum_{p -a-> c} N(p)``, summed over the goal
states (Python ints: exact).

With interchangeable objects (:mod:`lgpjax.symbolic.symmetry`) the same search
runs on orbits (canonical states); the sum over (representative, action) edges
still counts real skeletons exactly. The DAG of real states is then rebuilt
depth by depth from ``s0``, keeping a successor iff its orbit is on the orbit
DAG at the right cost. Enumeration: :mod:`lgpjax.symbolic.result`.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from lgpjax.symbolic.domain import Number
from lgpjax.symbolic.errors import SymbolicError, UnreachableGoalError
from lgpjax.symbolic.grounding import GroundedTask
from lgpjax.symbolic.heuristic import _popcount64, max_goal_literals_per_action
from lgpjax.symbolic.layout import BitLayout, make_layout
from lgpjax.symbolic.limits import CHECK_EVERY, Budget, SearchLimits
from lgpjax.symbolic.result import SearchResult
from lgpjax.symbolic.symmetry import Canonicalizer, canonicalize, find_symmetry, symmetric_layout

SearchMode = Literal["bfs", "dijkstra"]
# With symmetry=None the orbit search is used from this group order on (measured on the set-table
# problems: |Γ| = 24 is faster without, |Γ| = 36 about even, |Γ| = 144 about 4x faster with it).
AUTO_SYMMETRY_MIN_ORDER = 32
State = int | Iterable[Iterable[str]]


# --------------------------------------------------------------------------- vectorised helpers


def _keys(states: np.ndarray) -> np.ndarray:
    """One sortable key per row of ``uint64[N, W]``."""
    if states.shape[1] == 1:
        return states[:, 0]
    return np.ascontiguousarray(states).view(np.dtype((np.void, 8 * states.shape[1]))).ravel()


def _unique(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(sorted distinct keys, index of each one's first occurrence, inverse)`` like ``np.unique``."""
    order = np.argsort(keys, kind="stable")
    sk = keys[order]
    flag = np.empty(len(sk), dtype=bool)
    flag[:1] = True
    flag[1:] = sk[1:] != sk[:-1]
    inverse = np.empty(len(sk), dtype=np.int64)
    inverse[order] = np.cumsum(flag) - 1
    return sk[flag], order[flag], inverse


def _merge_sorted(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Sorted union of two sorted, disjoint key arrays (a stable sort of two runs is a merge)."""
    return np.sort(np.concatenate([a, b]), kind="stable")


def _applicable(layout: BitLayout, states: np.ndarray) -> np.ndarray:
    """``bool[N, A]``: action ``a`` applicable in state ``n``."""
    if layout.n_words == 1:
        s = states[:, 0][:, None]
        pre = layout.pre_pos[:, 0][None, :]
        return ((s & pre) == pre) & ((s & layout.pre_neg[:, 0][None, :]) == 0)
    s = states[:, None, :]
    pre = layout.pre_pos[None]
    return np.all((s & pre) == pre, axis=-1) & np.all((s & layout.pre_neg[None]) == 0, axis=-1)


def _goal_mask(layout: BitLayout, states: np.ndarray) -> np.ndarray:
    gp, gn = layout.goal_pos[None, :], layout.goal_neg[None, :]
    return np.all((states & gp) == gp, axis=1) & np.all((states & gn) == 0, axis=1)


# --------------------------------------------------------------------------- search


def search(
    task: GroundedTask,
    mode: SearchMode = "bfs",
    *,
    start: State | None = None,
    heuristic: bool = False,
    symmetry: bool | None = None,
    limits: SearchLimits | None = None,
) -> SearchResult:
    """All tie-shortest skeletons from ``start`` (default: the task's initial state) to a goal state.

    Args:
      task: a grounded task (:func:`lgpjax.symbolic.ground`).
      mode: ``"bfs"`` (every action costs 1) or ``"dijkstra"`` (an action costs its duration).
      start: a start state (fact tuples or a mask); facts unknown to ``task`` are not allowed here
        (:func:`lgpjax.symbolic.replan.goal_reachable_from` re-grounds for such states).
      heuristic: order by ``f = g + h`` with the consistent goal-count bound (same result; off by
        default: on the set-table problems it prunes little and splits the layers into more buckets).
      symmetry: search on orbits of interchangeable objects (:mod:`lgpjax.symbolic.symmetry`);
        same result, far fewer states when several objects share a start and a goal. None (default)
        uses it when the symmetry group has at least ``AUTO_SYMMETRY_MIN_ORDER`` elements (below
        that, unfolding the orbits back to real states costs more than it saves).
      limits: time and memory limits and a progress callback (:class:`SearchLimits`); None: no
        limits, no progress.

    Returns:
      The :class:`SearchResult`.

    Raises:
      UnreachableGoalError: no action sequence reaches the goal; names the goal facts that no
        action can make true when that is the reason.
      SearchLimitError: a limit of ``limits`` was reached (the message says where the search was).
    """
    if mode not in ("bfs", "dijkstra"):
        raise SymbolicError(f"unknown search mode {mode!r}; expected 'bfs' or 'dijkstra'")
    s0 = task.init if start is None else (start if isinstance(start, int) else task.mask(start))
    _check_achievable(task, s0)
    step_costs: list[Number] = [1] * task.n_actions if mode == "bfs" else list(task.costs)
    if any(c <= 0 for c in step_costs):
        raise SymbolicError("Dijkstra needs positive action durations")
    sym = find_symmetry(task, s0) if symmetry or symmetry is None else None
    if symmetry is None and sym is not None and sym.group_order < AUTO_SYMMETRY_MIN_ORDER:
        sym = None
    canon = symmetric_layout(task, sym) if sym is not None else None
    layout = canon.layout if canon is not None else make_layout(task)
    budget = Budget(limits, task.problem.name, bin(task.goal_pos & ~s0).count("1"))
    graph = _layered_search(task, layout, s0, step_costs, heuristic, canon, budget)
    parent, action, child = _prune_to_goals(graph.edges, graph.goal_nodes, graph.n_nodes)
    count = _count_paths(parent, child, graph.goal_nodes, graph.n_nodes, budget)
    result = SearchResult(
        task=task,
        mode=mode,
        start=s0,
        length=int(graph.final_key[2]),
        cost=graph.final_key[1],
        count=count,
        n_settled=graph.n_nodes,
        dag_parent=parent,
        dag_action=action,
        dag_child=child,
        goal_nodes=graph.goal_nodes,
        n_dag_nodes=int(np.count_nonzero(_on_dag(graph.n_nodes, child))),
        symmetry_classes=sym.classes if sym is not None else (),
    )
    if canon is not None:
        _unfold_orbits(result, graph, child, step_costs, canon, budget)
    return result


@dataclass
class _Graph:
    """What the layered search leaves: optimal edges per bucket and per-node keys."""

    edges: list
    goal_nodes: np.ndarray
    n_nodes: int
    final_key: tuple
    node_keys: np.ndarray  # state key of each node, by id
    node_g: list  # cost of each node, by id
    node_n: np.ndarray  # number of actions of each node, by id


def _layered_search(
    task: GroundedTask, layout: BitLayout, s0: int, step_costs: list, heuristic: bool, canon: Canonicalizer | None,
    budget: Budget | None = None,
) -> _Graph:
    n_actions = task.n_actions
    distinct = sorted(set(step_costs))
    group_of = np.array([distinct.index(c) for c in step_costs], dtype=np.int64)
    m = max_goal_literals_per_action(task)
    h_unit = min(distinct) if distinct else 1  # h_cost(s) = ceil(h(s)/m) * min cost: consistent

    def lower_bounds(states: np.ndarray) -> np.ndarray:
        """``ceil(h(s) / m)`` per state (in actions); zeros without the heuristic."""
        if not heuristic:
            return np.zeros(len(states), dtype=np.int64)
        missing = _popcount64(layout.goal_pos[None, :] & ~states) + _popcount64(layout.goal_neg[None, :] & states)
        return -(-missing.sum(axis=1) // m)

    not_delete, add = layout.not_delete, layout.add
    start_words = layout.encode(s0)[None, :]
    if canon is not None:
        start_words = canonicalize(canon, start_words)
    sorted_keys = _keys(start_words).copy()
    key_blocks = [sorted_keys.copy()]
    g_blocks: list = [[0]]
    n_blocks = [np.zeros(1, dtype=np.int64)]
    n_nodes = 1
    edges: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    buckets: dict[tuple, list] = {}
    heap: list[tuple] = []
    budget = budget or Budget(None, task.problem.name, 0)
    held = {"fixed": 0, "pending": 0, "pending_states": 0}  # bytes of kept arrays / pending successors

    def account(sorted_nbytes: int) -> None:
        budget.bytes = held["fixed"] + held["pending"] + sorted_nbytes

    def expand(states: np.ndarray, ids: np.ndarray, g: Number, n: int) -> None:
        for lo in range(0, len(states), CHECK_EVERY):
            expand_chunk(states[lo:lo + CHECK_EVERY], ids[lo:lo + CHECK_EVERY], g, n)
            account(sorted_keys.nbytes)
            budget.check("search", n + 1, n_nodes, held["pending_states"])

    def expand_chunk(states: np.ndarray, ids: np.ndarray, g: Number, n: int) -> None:
        if n_actions == 0 or len(states) == 0:
            return
        i, a = np.nonzero(_applicable(layout, states))
        if len(i) == 0:
            return
        succ = (states[i] & not_delete[a]) | add[a]
        if canon is not None:
            succ = canonicalize(canon, succ)
        parents = ids[i]
        for gi, c in enumerate(distinct):
            sel = group_of[a] == gi if len(distinct) > 1 else slice(None)
            if len(distinct) > 1 and not sel.any():
                continue
            s_sel, p_sel, a_sel = succ[sel], parents[sel], a[sel]
            g2 = g + c
            # f = g2 + h(child): one bucket per distinct key
            if heuristic:
                lb = lower_bounds(s_sel)
                values = np.unique(lb).tolist()
            else:
                lb, values = None, [0]
            for hv in values:
                pick = lb == hv if len(values) > 1 else slice(None)
                key = (g2 + hv * h_unit, g2, n + 1)
                if key not in buckets:
                    buckets[key] = []
                    heapq.heappush(heap, key)
                part = (s_sel[pick], p_sel[pick], a_sel[pick])
                held["pending"] += sum(x.nbytes for x in part)
                held["pending_states"] += len(part[0])
                buckets[key].append(part)

    goal_nodes = np.zeros(0, dtype=np.int64)
    final_key: tuple | None = None
    if _goal_mask(layout, start_words)[0]:
        final_key = (0, 0, 0)
        goal_nodes = np.zeros(1, dtype=np.int64)
    else:
        expand(start_words, np.zeros(1, dtype=np.int64), 0, 0)
    while heap and final_key is None:
        key = heapq.heappop(heap)
        parts = buckets.pop(key)
        held["pending"] -= sum(x.nbytes for part in parts for x in part)
        held["pending_states"] -= sum(len(part[0]) for part in parts)
        succ = np.concatenate([p[0] for p in parts]) if len(parts) > 1 else parts[0][0]
        par = np.concatenate([p[1] for p in parts]) if len(parts) > 1 else parts[0][1]
        act = np.concatenate([p[2] for p in parts]) if len(parts) > 1 else parts[0][2]
        k = _keys(succ)
        pos = np.searchsorted(sorted_keys, k)
        found = sorted_keys[np.minimum(pos, len(sorted_keys) - 1)] == k
        if found.any():
            fresh = ~found
            succ, par, act, k = succ[fresh], par[fresh], act[fresh], k[fresh]
        if len(k) == 0:
            continue
        uniq, first, inverse = _unique(k)
        new_ids = np.arange(n_nodes, n_nodes + len(uniq), dtype=np.int64)
        edges.append((par, act, inverse + n_nodes))
        new_states = succ[first]
        sorted_keys = _merge_sorted(sorted_keys, uniq)
        key_blocks.append(uniq)
        g_blocks.append([key[1]] * len(uniq))
        n_blocks.append(np.full(len(uniq), key[2], dtype=np.int64))
        n_nodes += len(uniq)
        # kept: the key block, the edges, the g list (8 bytes a pointer) and the n block
        held["fixed"] += uniq.nbytes + par.nbytes + act.nbytes + inverse.nbytes + 16 * len(uniq)
        account(sorted_keys.nbytes)
        budget.check("search", int(key[2]), n_nodes, held["pending_states"])
        at_goal = _goal_mask(layout, new_states)
        if at_goal.any():
            final_key = key
            goal_nodes = new_ids[at_goal]
            break
        expand(new_states, new_ids, key[1], key[2])
    if final_key is None:
        raise UnreachableGoalError(
            f"goal unreachable: no sequence of actions of {task.domain.name!r} leads from the start state "
            f"of {task.problem.name!r} to a state with {_goal_text(task)}"
        )
    return _Graph(
        edges=edges,
        goal_nodes=goal_nodes,
        n_nodes=n_nodes,
        final_key=final_key,
        node_keys=np.concatenate(key_blocks),
        node_g=[g for block in g_blocks for g in block],
        node_n=np.concatenate(n_blocks),
    )


def _unfold_orbits(
    result: SearchResult, graph: _Graph, child: np.ndarray, step_costs: list, canon: Canonicalizer,
    budget: Budget | None = None,
) -> None:
    """Replace the orbit DAG in ``result`` by the DAG of real states (needed to name skeletons).

    A real state lies on a tie-shortest path iff its orbit does; an edge ``s -a-> t`` is optimal iff
    ``g([t]) = g([s]) + c_a`` and ``n([t]) = n([s]) + 1``. Walking depth by depth from ``s0`` and keeping
    the successors whose orbit passes this test gives exactly the states and edges of the real DAG.
    """
    layout = canon.layout
    useful = _on_dag(graph.n_nodes, child)
    order = np.argsort(graph.node_keys, kind="stable")
    orbit_keys = graph.node_keys[order]
    exact_int = all(isinstance(g, int) for g in graph.node_g) and all(isinstance(c, int) for c in step_costs)
    node_g = np.asarray(graph.node_g, dtype=np.int64 if exact_int else object)
    cost = np.asarray(step_costs, dtype=np.int64 if exact_int else object)
    not_delete, add = layout.not_delete, layout.add
    frontier = layout.encode(result.start)[None, :]
    frontier_ids = np.zeros(1, dtype=np.int64)
    frontier_orbit = np.zeros(1, dtype=np.int64)
    n_real = 1
    parents, actions, children = [], [], []
    goal_nodes = np.zeros(1, dtype=np.int64)
    for depth in range(1, result.length + 1):
        i, a = np.nonzero(_applicable(layout, frontier))
        succ = (frontier[i] & not_delete[a]) | add[a]
        k = _keys(canonicalize(canon, succ))
        pos = np.minimum(np.searchsorted(orbit_keys, k), len(orbit_keys) - 1)
        hit = orbit_keys[pos] == k
        orbit = np.where(hit, order[pos], 0)
        ok = hit & useful[orbit] & (graph.node_n[orbit] == depth)
        ok &= node_g[orbit] == node_g[frontier_orbit[i]] + cost[a]
        i, a, succ, orbit = i[ok], a[ok], succ[ok], orbit[ok]
        uniq, first, inverse = _unique(_keys(succ))
        new_ids = np.arange(n_real, n_real + len(uniq), dtype=np.int64)
        parents.append(frontier_ids[i])
        actions.append(a)
        children.append(inverse + n_real)
        frontier, frontier_ids, frontier_orbit = succ[first], new_ids, orbit[first]
        n_real += len(uniq)
        goal_nodes = new_ids
        if budget is not None:
            budget.bytes += sum(x.nbytes for x in (parents[-1], actions[-1], children[-1]))
            budget.check("unfold", depth, n_real, len(frontier))
    empty = np.zeros(0, dtype=np.int64)
    object.__setattr__(result, "dag_parent", np.concatenate(parents).astype(np.int64) if parents else empty)
    object.__setattr__(result, "dag_action", np.concatenate(actions).astype(np.int64) if actions else empty)
    object.__setattr__(result, "dag_child", np.concatenate(children).astype(np.int64) if children else empty)
    object.__setattr__(result, "goal_nodes", goal_nodes)
    object.__setattr__(result, "n_dag_nodes", n_real)


def _on_dag(n_nodes: int, child: np.ndarray) -> np.ndarray:
    on = np.zeros(n_nodes, dtype=bool)
    on[0] = True
    on[child] = True
    return on


def _prune_to_goals(edges, goal_nodes: np.ndarray, n_nodes: int):
    """Keep the optimal edges from which a goal node is reachable (buckets walked backwards)."""
    useful = np.zeros(n_nodes, dtype=bool)
    useful[goal_nodes] = True
    kept = []
    for par, act, child in reversed(edges):
        sel = useful[child]
        if sel.any():
            useful[par[sel]] = True
            kept.append((par[sel], act[sel], child[sel]))
    kept.reverse()
    if not kept:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty
    return tuple(np.concatenate([k[i] for k in kept]).astype(np.int64) for i in range(3))


def _count_paths(parent: np.ndarray, child: np.ndarray, goal_nodes: np.ndarray, n_nodes: int,
                 budget: Budget | None = None) -> int:
    """``N(c) = sum_{p -> c} N(p)`` in bucket order (parents always precede children), exact Python ints."""
    if len(parent) == 0:
        return 1 if len(goal_nodes) else 0
    paths = np.zeros(n_nodes, dtype=object)
    paths[:] = 0
    paths[0] = 1
    # edges are stored bucket by bucket and every child lies in its own edge's bucket, so one pass in
    # order of the child's id (ids grow with buckets) sees every parent's final count first.
    order = np.argsort(child, kind="stable")
    p_sorted, c_sorted = parent[order], child[order]
    boundaries = np.flatnonzero(np.diff(c_sorted)) + 1
    starts = np.concatenate([[0], boundaries])
    ends = np.concatenate([boundaries, [len(c_sorted)]])
    p_list = p_sorted.tolist()
    c_list = c_sorted.tolist()
    for k, (s, e) in enumerate(zip(starts.tolist(), ends.tolist())):
        total = 0
        for j in range(s, e):
            total += paths[p_list[j]]
        paths[c_list[s]] = total
        if budget is not None and k % CHECK_EVERY == CHECK_EVERY - 1:
            budget.check("count", 0, n_nodes, 0)
    return int(sum(paths[goal_nodes].tolist()))


def _goal_text(task: GroundedTask) -> str:
    pos = [f for f in task.facts if task.goal_pos >> task.fact_index[f] & 1]
    neg = [f for f in task.facts if task.goal_neg >> task.fact_index[f] & 1]
    parts = [" ".join("(" + " ".join(f) + ")" for f in pos)]
    if neg:
        parts.append("not " + " ".join("(" + " ".join(f) + ")" for f in neg))
    return " and ".join(p for p in parts if p) or "the empty goal"


def _check_achievable(task: GroundedTask, state: int) -> None:
    added = 0
    deleted = 0
    for a, d in zip(task.add_int, task.delete_int):
        added |= a
        deleted |= d
    missing = task.goal_pos & ~state & ~added
    stuck = task.goal_neg & state & ~deleted
    if missing or stuck:
        bad = [f for f in task.facts if (missing | stuck) >> task.fact_index[f] & 1]
        facts = " ".join("(" + " ".join(f) + ")" for f in bad)
        what = []
        if missing:
            what.append("no action can add")
        if stuck:
            what.append("no action can delete")
        raise UnreachableGoalError(
            f"goal unreachable: {' / '.join(what)} the goal fact(s) {facts} of {task.problem.name!r}",
            tuple(bad),
        )
