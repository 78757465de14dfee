"""Lifted PDDL domains: types, predicates, action schemas.

A domain is static host-side data (frozen dataclasses of tuples and strings).
Atoms are ``Atom(predicate, args)`` where each argument is a parameter
(``?x``), a constant, or the wildcard ``?*`` (delete effects only: delete every
grounded fact of the predicate whatever that argument is).
Durative actions keep their duration; their ``at start`` / ``at end`` /
``over all`` conditions and effects are flattened into one STRIPS action
(applicability ``pre+ ⊆ s``, ``pre- ∩ s = ∅``; transition ``s' = (s \\ del) ∪ add``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

WILDCARD = "?*"
ROOT_TYPE = "object"

Number = int | Fraction


@dataclass(frozen=True)
class Atom:
    """``(predicate arg ...)`` with lifted arguments (variables, constants or ``?*``)."""

    predicate: str
    args: tuple[str, ...]

    def __str__(self) -> str:
        return "(" + " ".join((self.predicate, *self.args)) + ")"


@dataclass(frozen=True)
class ActionSchema:
    """A lifted action.

    Attributes:
      name: lower-case action name.
      parameters: ``(variable, type)`` pairs, e.g. ``(("?x", "object"), ("?l", "location"))``;
        type ``None`` means untyped (any object).
      pre_pos: atoms that must hold.
      pre_neg: atoms that must not hold.
      add: atoms made true.
      delete: atoms made false (may contain ``?*``).
      duration: ``N`` of ``:duration (= ?duration N)``, or None for a plain ``:action``.
      durative: True for a ``:durative-action``.
    """

    name: str
    parameters: tuple[tuple[str, str | None], ...]
    pre_pos: tuple[Atom, ...] = ()
    pre_neg: tuple[Atom, ...] = ()
    add: tuple[Atom, ...] = ()
    delete: tuple[Atom, ...] = ()
    duration: Number | None = None
    durative: bool = False

    @property
    def cost(self) -> Number:
        """Cost used by Dijkstra: the duration when given, else 1."""
        return 1 if self.duration is None else self.duration


@dataclass(frozen=True, eq=False)
class Domain:
    """A parsed PDDL domain.

    Attributes:
      name: domain name.
      requirements: the ``:requirements`` flags, without the colon.
      types: type -> parent type (None for a root type). ``object`` is always present.
      constants: constant -> type.
      predicates: predicate -> declared argument types (None = untyped).
      actions: action schemas in file order.
      filename: the source file, for messages.
      warnings: one line per thing read but not as written (``file:line:col: message``), e.g. a
        ``(at start ...)`` flattened inside a plain ``:action``.
    """

    name: str
    requirements: tuple[str, ...] = ()
    types: dict[str, str | None] = field(default_factory=lambda: {ROOT_TYPE: None})
    constants: dict[str, str] = field(default_factory=dict)
    predicates: dict[str, tuple[str | None, ...]] = field(default_factory=dict)
    actions: tuple[ActionSchema, ...] = ()
    filename: str = "<string>"
    warnings: tuple[str, ...] = ()

    def is_subtype(self, child: str | None, parent: str | None) -> bool:
        """True when ``child`` equals ``parent`` or descends from it (None = untyped matches anything)."""
        if parent is None or child is None:
            return True
        seen = set()
        while child is not None and child not in seen:
            if child == parent:
                return True
            seen.add(child)
            child = self.types.get(child)
        return False

    def action(self, name: str) -> ActionSchema:
        for schema in self.actions:
            if schema.name == name:
                return schema
        raise KeyError(name)
