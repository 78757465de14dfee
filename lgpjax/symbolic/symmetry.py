"""Object symmetries of a grounded task and the canonical form of states.

Two objects ``x, y`` of the same type are *interchangeable* when no action schema
names them as constants and swapping them maps the start state, ``g+``, ``g-`` and
the grounded fact and action tables onto themselves (e.g. two cups on the same shelf that must both go to the table).
Swaps compose, so interchangeability is an equivalence; its classes generate a
group ``Γ`` of object permutations that maps the task onto itself. Every path
from ``s0`` then has images under ``Γ`` that are paths of the same cost, and the
search may work on orbits ``[s] = {π s : π ∈ Γ}`` instead of states.

Canonical form (exact when every fact names at most one object of a non-trivial
class, which :func:`find_symmetry` checks): for a class ``C = (o_1..o_m)`` let
``code_j(s)`` be the bits of the facts about ``o_j`` (the facts about ``o_1``
with ``o_1`` renamed ``o_j``, in a fixed order). The canonical state sorts the
codes of each class and writes them back to ``o_1..o_m``: two states get the same
canonical form iff one is a permutation image of the other.

Counting on orbits: with ``M(O)`` the number of optimal paths from ``s0`` into
orbit ``O`` and ``r_P`` the representative of ``P``,
``M(C) = sum_P M(P) * #{a : r_P -a-> state in C}``; i.e. summing over the
(representative, action) edges of the orbit graph counts the real paths exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import math

from lgpjax.symbolic.grounding import GroundedTask, int_to_words
from lgpjax.symbolic.layout import BitLayout, make_layout


@dataclass(frozen=True, eq=False)
class Symmetry:
    """Interchangeable object classes of a task and the bit layout of their facts.

    Attributes:
      classes: object classes of size >= 2 (sorted names).
      slots: per class, ``int64[m, q]`` fact ids: row ``j`` lists the facts about object ``j``
        in the order of the first object's facts.
    """

    classes: tuple[tuple[str, ...], ...]
    slots: tuple[np.ndarray, ...]

    @property
    def group_order(self) -> int:
        """``|Γ| = prod_C |C|!``."""
        out = 1
        for c in self.classes:
            out *= math.factorial(len(c))
        return out


@dataclass(frozen=True, eq=False)
class Canonicalizer:
    """Tables of the canonical form in a :class:`BitLayout` where each member's facts are one block.

    Member ``j`` of class ``c`` has its ``q_c`` facts at bits ``shift[c, j] .. shift[c, j] + q_c - 1``
    of word ``word[c, j]``; its code is ``(s[word] >> shift) & (2^q_c - 1)``. Classes are padded to
    ``m`` members; padding members have code mask 0 and the sentinel ``2^63`` (sorted last).

    Attributes:
      layout: the bit layout the search uses.
      word, shift: ``[C, m]`` block word and bit offset of each member.
      code_mask: ``uint64[C, m]`` ``2^q_c - 1`` for members, 0 for padding.
      sentinel: ``uint64[C, m]`` 0 for members, ``2^63`` for padding.
      keep: ``uint64[W]`` bits outside every block.
      word_select: per word ``w``, the ``[C, m]`` members whose block lies in ``w``.
    """

    layout: BitLayout
    word: np.ndarray
    shift: np.ndarray
    code_mask: np.ndarray
    sentinel: np.ndarray
    keep: np.ndarray
    word_select: tuple[tuple[int, np.ndarray], ...]


def symmetric_layout(task: GroundedTask, sym: Symmetry) -> Canonicalizer:
    """Place each class member's facts in one block (never across a word) and build the tables."""
    n_classes = len(sym.classes)
    m = max(len(c) for c in sym.classes)
    position = np.full(task.n_facts, -1, dtype=np.int64)
    word = np.zeros((n_classes, m), dtype=np.int64)
    shift = np.zeros((n_classes, m), dtype=np.uint64)
    code_mask = np.zeros((n_classes, m), dtype=np.uint64)
    sentinel = np.full((n_classes, m), np.uint64(1) << np.uint64(63), dtype=np.uint64)
    bit = 0
    for c, slot in enumerate(sym.slots):
        members, q = slot.shape
        for j in range(members):
            if bit % 64 + q > 64:
                bit += 64 - bit % 64
            position[slot[j]] = bit + np.arange(q)
            word[c, j], shift[c, j] = bit // 64, bit % 64
            code_mask[c, j] = (1 << q) - 1
            sentinel[c, j] = 0
            bit += q
    block_bits = bit
    for i in np.flatnonzero(position < 0).tolist():
        position[i] = bit
        bit += 1
    layout = make_layout(task, position, n_bits=bit)
    block_mask = 0
    for p in position.tolist():
        if p < block_bits:
            block_mask |= 1 << p
    keep = ~int_to_words(block_mask, layout.n_words)
    word_select = tuple(
        (w, (word == w) & (code_mask > 0)) for w in range(layout.n_words) if ((word == w) & (code_mask > 0)).any()
    )
    return Canonicalizer(layout, word, shift, code_mask, sentinel, keep, word_select)


def _schema_constants(task: GroundedTask) -> set[str]:
    names: set[str] = set()
    for schema in task.domain.actions:
        for atoms in (schema.pre_pos, schema.pre_neg, schema.add, schema.delete):
            for atom in atoms:
                names.update(a for a in atom.args if not a.startswith("?"))
    return names


def find_symmetry(task: GroundedTask, start: int) -> Symmetry | None:
    """Interchangeable objects for a search from ``start``; None when there are none (or not exact)."""
    start_facts = task.facts_of(start)
    goal_pos = task.facts_of(task.goal_pos)
    goal_neg = task.facts_of(task.goal_neg)
    mentioned: dict[str, list] = {}
    for f in task.facts:
        for a in f[1:]:
            mentioned.setdefault(a, []).append(f)
    fixed = _schema_constants(task)
    objects = task.problem.objects
    candidates = sorted(o for o in mentioned if o not in fixed and o in objects)

    def swapped(facts: frozenset, x: str, y: str) -> frozenset:
        return frozenset((f[0], *(y if p == x else x if p == y else p for p in f[1:])) for f in facts)

    all_facts = frozenset(task.facts)
    all_actions = frozenset(task.actions)

    def interchangeable(x: str, y: str) -> bool:
        # the start, the goal, and the grounded fact and action tables (pruned from the task's own
        # initial state, which may differ from ``start``) must all map onto themselves
        if objects[x] != objects[y]:
            return False
        return all(swapped(s, x, y) == s for s in (start_facts, goal_pos, goal_neg, all_facts, all_actions))

    classes: list[list[str]] = []
    for o in candidates:
        for cls in classes:
            if interchangeable(cls[0], o):
                cls.append(o)
                break
        else:
            classes.append([o])
    classes = [c for c in classes if len(c) > 1]
    if not classes:
        return None
    member = {o for c in classes for o in c}
    for f in task.facts:
        if sum(a in member for a in f[1:]) > 1:
            return None  # a fact relating two symmetric objects: sorted codes would not be canonical
    slots = []
    for cls in classes:
        first = sorted(mentioned[cls[0]])
        rows = []
        for o in cls:
            row = []
            for f in first:
                g = (f[0], *(o if p == cls[0] else p for p in f[1:]))
                if g not in task.fact_index:
                    return None
                row.append(task.fact_index[g])
            rows.append(row)
        if len(first) > 62:
            return None
        slots.append(np.asarray(rows, dtype=np.int64))
    return Symmetry(tuple(tuple(c) for c in classes), tuple(slots))


def canonicalize(canon: Canonicalizer, states: np.ndarray) -> np.ndarray:
    """Canonical representatives of ``states: uint64[N, W]`` (in ``canon.layout``; see the module docstring)."""
    n = states.shape[0]
    codes = ((states[:, canon.word] >> canon.shift) & canon.code_mask) | canon.sentinel  # [N, C, m]
    codes.sort(axis=2)  # each class's member codes in canonical order, padding last
    placed = (codes & canon.code_mask) << canon.shift  # [N, C, m]: disjoint bits, so sum == or
    out = states & canon.keep
    if len(canon.word_select) == 1 and canon.layout.n_words == 1:
        out[:, 0] |= placed.reshape(n, -1).sum(axis=1, dtype=np.uint64)
    else:
        for w, sel in canon.word_select:
            out[:, w] |= placed[:, sel].sum(axis=1, dtype=np.uint64)
    return out
