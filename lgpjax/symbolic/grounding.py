"""Grounding: integer fact ids and bit-mask actions.

Facts get integer ids ``0..F-1``; a state is a bit mask, both as a Python int
(bit ``i`` set when fact ``i`` holds) and, for the vectorised search, as
``W = ceil(F / 64)`` little-endian ``uint64`` words. A grounded action ``a`` is
four masks ``pre+_a, pre-_a, add_a, del_a``:

* applicable in ``s`` iff ``s & pre+ == pre+`` and ``s & pre- == 0``;
* successor ``s' = (s & ~del) | add``.

Only facts and actions reachable in the delete relaxation from the initial state
are kept (a fixpoint ``R = init ∪ {add_a : pre+_a ⊆ R}``), so any state made of
known facts has all its applicable actions in the task. Negative preconditions on
facts outside ``R`` are always satisfied and dropped. A delete atom with ``?*``
deletes every kept fact of its predicate that agrees on the other arguments.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from lgpjax.symbolic.domain import WILDCARD, Atom, Domain, Number
from lgpjax.symbolic.errors import SymbolicError
from lgpjax.symbolic.problem import Fact, Problem

ActionName = tuple[str, ...]


@dataclass(frozen=True, eq=False)
class GroundedTask:
    """A ground STRIPS task with bit-mask states (static, host-side).

    Attributes:
      domain: the lifted domain.
      problem: the problem it was grounded from.
      facts: fact id -> fact tuple, sorted.
      fact_index: fact tuple -> id.
      actions: action id -> ``(name, arg, ...)``, sorted (the enumeration order).
      action_index: action tuple -> id.
      costs: action id -> cost (duration, or 1 for plain actions).
      n_words: ``W``, number of uint64 words of a state.
      pre_pos, pre_neg, add, delete: ``uint64[A, W]`` masks.
      pre_pos_int, pre_neg_int, add_int, delete_int: the same masks as Python ints.
      init: initial state mask.
      goal_pos: mask of the facts that must hold in a goal state.
      goal_neg: mask of the facts that must not hold.
      unachievable: goal facts no action can make true (false at the start and never added),
        or make false (negative goal facts true at the start and never deleted).
    """

    domain: Domain
    problem: Problem
    facts: tuple[Fact, ...]
    fact_index: dict[Fact, int]
    actions: tuple[ActionName, ...]
    action_index: dict[ActionName, int]
    costs: tuple[Number, ...]
    n_words: int
    pre_pos: np.ndarray
    pre_neg: np.ndarray
    add: np.ndarray
    delete: np.ndarray
    pre_pos_int: tuple[int, ...]
    pre_neg_int: tuple[int, ...]
    add_int: tuple[int, ...]
    delete_int: tuple[int, ...]
    init: int
    goal_pos: int
    goal_neg: int
    unachievable: tuple[Fact, ...]

    @property
    def n_facts(self) -> int:
        return len(self.facts)

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    def knows(self, facts: Iterable[Fact]) -> bool:
        """True when every fact has an id in this task."""
        return all(tuple(f) in self.fact_index for f in facts)

    def mask(self, facts: Iterable[Iterable[str]]) -> int:
        """Bit mask of ``facts``; a fact the task does not know raises :class:`SymbolicError`."""
        m = 0
        for f in facts:
            key = tuple(str(p).lower() for p in f)
            try:
                m |= 1 << self.fact_index[key]
            except KeyError:
                raise SymbolicError(f"fact {_show(key)} is not part of the grounded task") from None
        return m

    def facts_of(self, state: int) -> frozenset[Fact]:
        """The facts set in ``state``."""
        return frozenset(f for i, f in enumerate(self.facts) if state >> i & 1)

    def is_goal(self, state: int) -> bool:
        return state & self.goal_pos == self.goal_pos and not state & self.goal_neg

    def applicable(self, state: int, action: int) -> bool:
        return state & self.pre_pos_int[action] == self.pre_pos_int[action] and not state & self.pre_neg_int[action]

    def apply(self, state: int, action: int) -> int:
        """``(s & ~del) | add`` (no applicability check)."""
        return (state & ~self.delete_int[action]) | self.add_int[action]

    def words(self, state: int) -> np.ndarray:
        """``state`` as ``uint64[W]``."""
        return int_to_words(state, self.n_words)


def int_to_words(value: int, n_words: int) -> np.ndarray:
    """Little-endian split of a non-negative int into ``n_words`` uint64 words."""
    mask64 = (1 << 64) - 1
    return np.array([(value >> (64 * w)) & mask64 for w in range(n_words)], dtype=np.uint64)


def _objects_of_type(domain: Domain, objects: dict[str, str], type_: str | None) -> list[str]:
    return sorted(o for o, t in objects.items() if domain.is_subtype(t, type_))


def _bind(atom: Atom, binding: dict[str, str]) -> tuple[str, ...]:
    return (atom.predicate, *(binding.get(a, a) for a in atom.args))


def _ground_schemas(domain: Domain, objects: dict[str, str]):
    """Every binding of every schema: ``(name, pre+, pre-, add, del_patterns, cost)`` with fact tuples."""
    out = []
    for schema in domain.actions:
        domains_ = [_objects_of_type(domain, objects, t) for _, t in schema.parameters]
        names = [v for v, _ in schema.parameters]
        for combo in itertools.product(*domains_):
            binding = dict(zip(names, combo))
            out.append(
                (
                    (schema.name, *combo),
                    frozenset(_bind(a, binding) for a in schema.pre_pos),
                    frozenset(_bind(a, binding) for a in schema.pre_neg),
                    frozenset(_bind(a, binding) for a in schema.add),
                    tuple(_bind(a, binding) for a in schema.delete),
                    schema.cost,
                )
            )
    return out


def _matches(pattern: tuple[str, ...], fact: Fact) -> bool:
    return len(pattern) == len(fact) and all(p == WILDCARD or p == f for p, f in zip(pattern, fact))


def ground(domain: Domain, problem: Problem) -> GroundedTask:
    """Ground ``problem`` into bit masks (see the module docstring for the semantics).

    Args:
      domain: the lifted domain.
      problem: a problem over it (from :func:`load_problem` or :func:`make_problem`).

    Returns:
      The grounded task. Unachievable goal facts are recorded in ``unachievable``,
      not raised; the search raises :class:`UnreachableGoalError`.
    """
    candidates = _ground_schemas(domain, problem.objects)
    reached: set[Fact] = set(problem.init)
    kept: list = []
    pending = candidates
    changed = True
    while changed:  # relaxed reachability fixpoint
        changed = False
        rest = []
        for cand in pending:
            if cand[1] <= reached:
                kept.append(cand)
                new = cand[3] - reached
                if new:
                    reached |= new
                    changed = True
            else:
                rest.append(cand)
        pending = rest
    facts = tuple(sorted(reached | problem.goal_pos | problem.goal_neg))
    fact_index = {f: i for i, f in enumerate(facts)}
    by_predicate: dict[str, list[Fact]] = {}
    for f in sorted(reached):
        by_predicate.setdefault(f[0], []).append(f)

    def mask(fs: Iterable[Fact]) -> int:
        m = 0
        for f in fs:
            m |= 1 << fact_index[f]
        return m

    kept.sort(key=lambda c: c[0])
    rows = []
    for name, pre_pos, pre_neg, add, del_patterns, cost in kept:
        deleted: set[Fact] = set()
        for pattern in del_patterns:
            if WILDCARD in pattern:
                deleted.update(f for f in by_predicate.get(pattern[0], ()) if _matches(pattern, f))
            elif pattern in fact_index:
                deleted.add(pattern)
        rows.append(
            (name, mask(pre_pos), mask(f for f in pre_neg if f in fact_index), mask(add), mask(deleted), cost)
        )
    n_words = max(1, (len(facts) + 63) // 64)

    def stack(col: int) -> np.ndarray:
        arr = np.zeros((len(rows), n_words), dtype=np.uint64)
        for i, row in enumerate(rows):
            arr[i] = int_to_words(row[col], n_words)
        return arr

    added_anywhere = set().union(*(c[3] for c in kept)) if kept else set()
    deletable = 0
    for row in rows:
        deletable |= row[4]
    unachievable = [f for f in sorted(problem.goal_pos) if f not in problem.init and f not in added_anywhere]
    unachievable += [
        f for f in sorted(problem.goal_neg) if f in problem.init and not (deletable >> fact_index[f]) & 1
    ]
    return GroundedTask(
        domain=domain,
        problem=problem,
        facts=facts,
        fact_index=fact_index,
        actions=tuple(r[0] for r in rows),
        action_index={r[0]: i for i, r in enumerate(rows)},
        costs=tuple(r[5] for r in rows),
        n_words=n_words,
        pre_pos=stack(1),
        pre_neg=stack(2),
        add=stack(3),
        delete=stack(4),
        pre_pos_int=tuple(r[1] for r in rows),
        pre_neg_int=tuple(r[2] for r in rows),
        add_int=tuple(r[3] for r in rows),
        delete_int=tuple(r[4] for r in rows),
        init=mask(problem.init),
        goal_pos=mask(problem.goal_pos),
        goal_neg=mask(problem.goal_neg),
        unachievable=tuple(unachievable),
    )


def _show(fact: Fact) -> str:
    return "(" + " ".join(fact) + ")"
