"""Ground problems: objects, initial facts and goal, from a file or built from data.

A fact is a tuple of lower-case strings, ``("on", "cup_red", "big_shelf")``;
a state is a set of facts (closed world: every other fact is false). The goal
is a conjunction: positive facts that must hold and negative facts that must
not (``g+ ⊆ s`` and ``g- ∩ s = ∅``).

:func:`make_problem` is the programmatic constructor the planner uses for
problems deduced from a scene; the PDDL reader calls the same validation.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from lgpjax.symbolic.domain import Domain
from lgpjax.symbolic.errors import (
    ArityError,
    DuplicateDefinitionError,
    TypeMismatchError,
    UnknownObjectError,
    UnknownPredicateError,
    UnknownTypeError,
)

Fact = tuple[str, ...]


@dataclass(frozen=True, eq=False)
class Problem:
    """A ground planning problem over a domain.

    Attributes:
      name: problem name.
      domain: the domain it is posed in.
      objects: every object of the task (the domain's constants included) -> type.
      init: facts true at the start.
      goal_pos: facts that must hold in a goal state.
      goal_neg: facts that must not hold in a goal state.
      filename: the source file, for messages.
    """

    name: str
    domain: Domain
    objects: dict[str, str]
    init: frozenset[Fact]
    goal_pos: frozenset[Fact]
    goal_neg: frozenset[Fact] = field(default_factory=frozenset)
    filename: str = "<problem>"


def merge_objects(
    domain: Domain, objects: Mapping[str, str], *, filename: str = "<problem>"
) -> dict[str, str]:
    """The domain's constants plus ``objects`` (name -> type), lower-cased and checked.

    A problem object may repeat a constant with the same type (common in PDDL
    files); with another type it is a duplicate definition.
    """
    merged = dict(domain.constants)
    for raw_name, raw_type in objects.items():
        name, type_ = raw_name.lower(), raw_type.lower()
        if type_ not in domain.types:
            raise UnknownTypeError(
                f"unknown type {type_!r} of object {name!r}; the domain declares {', '.join(sorted(domain.types))}",
                filename,
            )
        if name in merged and merged[name] != type_:
            raise DuplicateDefinitionError(
                f"object {name!r} declared as {type_!r} but already defined as {merged[name]!r}", filename
            )
        merged[name] = type_
    return merged


def check_fact(
    domain: Domain,
    objects: Mapping[str, str],
    fact: Iterable[str],
    *,
    where: str = "fact",
    filename: str = "<problem>",
    line: int = 0,
    column: int = 0,
) -> Fact:
    """Lower-case ``fact`` and check its predicate, arity, objects and argument types."""
    fact = tuple(str(part).lower() for part in fact)
    if not fact:
        raise UnknownPredicateError(f"empty {where}", filename, line, column)
    predicate, args = fact[0], fact[1:]
    if predicate not in domain.predicates:
        raise UnknownPredicateError(
            f"unknown predicate {predicate!r} in {where} {_show(fact)}; "
            f"the domain declares {', '.join(sorted(domain.predicates))}",
            filename,
            line,
            column,
        )
    declared = domain.predicates[predicate]
    if len(args) != len(declared):
        raise ArityError(
            f"predicate {predicate!r} takes {len(declared)} argument(s), {where} {_show(fact)} gives {len(args)}",
            filename,
            line,
            column,
        )
    for i, (arg, type_) in enumerate(zip(args, declared)):
        if arg not in objects:
            raise UnknownObjectError(f"unknown object {arg!r} in {where} {_show(fact)}", filename, line, column)
        if not domain.is_subtype(objects[arg], type_):
            raise TypeMismatchError(
                f"argument {i + 1} of {_show(fact)} is {arg!r} of type {objects[arg]!r}, "
                f"predicate {predicate!r} expects {type_!r}",
                filename,
                line,
                column,
            )
    return fact


def make_problem(
    domain: Domain,
    objects: Mapping[str, str],
    init: Iterable[Iterable[str]],
    goal: Iterable[Iterable[str]],
    *,
    goal_negative: Iterable[Iterable[str]] = (),
    name: str = "problem",
) -> Problem:
    """Build a validated :class:`Problem` from data.

    Args:
      domain: the domain (e.g. ``load_domain(configs_dir() / "domains/set_table.pddl")``).
      objects: object name -> type; the domain's constants are added automatically.
      init: facts true at the start, e.g. ``{("on", "cup_red", "big_shelf"), ("agent-free",)}``.
      goal: facts that must hold at the end.
      goal_negative: facts that must not hold at the end.
      name: a name for messages.

    Returns:
      The problem; every fact is checked against the domain's predicates, arities and types.
    """
    merged = merge_objects(domain, objects, filename=name)
    init_facts = frozenset(check_fact(domain, merged, f, where="initial fact", filename=name) for f in init)
    goal_pos = frozenset(check_fact(domain, merged, f, where="goal fact", filename=name) for f in goal)
    goal_neg = frozenset(check_fact(domain, merged, f, where="goal fact", filename=name) for f in goal_negative)
    return Problem(name, domain, merged, init_facts, goal_pos, goal_neg, filename=name)


def _show(fact: Fact) -> str:
    return "(" + " ".join(fact) + ")"
