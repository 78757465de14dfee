"""Object symmetries of a grounded task and the canonical form of states.

Two objects ``x, y`` of the same type are *interchangeable* when no action schema
names them as constants and swapping them maps the start state, ``g+`` and ``g-``
onto themselves (e.g. two cups on the same shelf that must both go to the table).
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

from lgpjax.symbolic.grounding import GroundedTask


@dataclass(frozen=True, eq=False)
class Symmetry:
    """Interchangeable object classes of a task and the bit layout of their facts.

    Attributes:
      classes: object classes of size >= 2 (sorted names).
      slots: per class, ``int64[m, q]`` fact ids: row ``j`` lists the facts about object ``j``
        in the order of the first object's facts.
      class_mask: ``uint64[W]`` bits of every fact about a class member.
    """

    classes: tuple[tuple[str, ...], ...]
    slots: tuple[np.ndarray, ...]
    class_mask: np.ndarray

    @property
    def keep_mask(self) -> np.ndarray:
        """``uint64[W]``: the bits canonicalisation leaves alone."""
        return self._cache["keep"]

    def __post_init__(self) -> None:
        # All classes padded to one [C, m, q] layout so that canonicalisation is a fixed
        # number of array operations whatever the number of classes. Padding members get
        # the sentinel code 2^q (sorted last) and contribute no bits.
        n_classes = len(self.slots)
        m = max(slot.shape[0] for slot in self.slots)
        q = max(slot.shape[1] for slot in self.slots)
        ids = np.zeros((n_classes, m, q), dtype=np.int64)
        valid = np.zeros((n_classes, m, q), dtype=bool)
        member = np.zeros((n_classes, m), dtype=bool)
        for c, slot in enumerate(self.slots):
            ids[c, : slot.shape[0], : slot.shape[1]] = slot
            valid[c, : slot.shape[0], : slot.shape[1]] = True
            member[c, : slot.shape[0]] = True
        n_words = len(self.class_mask)
        cache = {
            "keep": ~self.class_mask,
            "words": ids // 64,
            "bits": (ids % 64).astype(np.uint64),
            "valid": valid.astype(np.uint64),
            "sentinel": np.where(member, np.uint64(0), np.uint64(1) << np.uint64(q)).astype(np.uint64),
            "shifts": np.arange(q, dtype=np.uint64),
            "word_masks": [(w, (ids // 64 == w) & valid) for w in range(n_words)],
        }
        object.__setattr__(self, "_cache", cache)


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
        return frozenset(tuple(y if p == x else x if p == y else p for p in f) for f in facts)

    def interchangeable(x: str, y: str) -> bool:
        if objects[x] != objects[y]:
            return False
        return all(swapped(s, x, y) == s for s in (start_facts, goal_pos, goal_neg))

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
    mask = 0
    for cls in classes:
        first = sorted(mentioned[cls[0]])
        rows = []
        for o in cls:
            row = []
            for f in first:
                g = tuple(o if p == cls[0] else p for p in f)
                if g not in task.fact_index:
                    return None
                row.append(task.fact_index[g])
                mask |= 1 << task.fact_index[g]
            rows.append(row)
        if len(first) > 62:
            return None
        slots.append(np.asarray(rows, dtype=np.int64))
    return Symmetry(tuple(tuple(c) for c in classes), tuple(slots), task.words(mask))


def canonicalize(sym: Symmetry, states: np.ndarray) -> np.ndarray:
    """Canonical representatives of ``states: uint64[N, W]`` (see the module docstring)."""
    c = sym._cache
    n = states.shape[0]
    gathered = states[:, c["words"]] if states.shape[1] > 1 else states[:, 0][:, None, None, None]
    fact_bits = (gathered >> c["bits"]) & c["valid"]  # [N, C, m, q]
    codes = (fact_bits << c["shifts"]).sum(axis=3, dtype=np.uint64) | c["sentinel"]  # [N, C, m]
    codes.sort(axis=2)  # canonical order of each class's member codes; sentinels last
    placed = (((codes[..., None] >> c["shifts"]) & c["valid"]) << c["bits"])  # [N, C, m, q]
    out = states & c["keep"]
    if states.shape[1] == 1:
        out[:, 0] |= placed.reshape(n, -1).sum(axis=1, dtype=np.uint64)  # distinct bits: sum == or
    else:
        for w, mask in c["word_masks"]:
            if mask.any():
                out[:, w] |= (placed * mask).reshape(n, -1).sum(axis=1, dtype=np.uint64)
    return out
