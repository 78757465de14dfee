"""Errors of the symbolic layer.

Every error here is an :class:`lgpjax.errors.LgpjaxError`, so the command line
prints it on one line and exits with code 2. Errors found while reading a PDDL
file carry its name, line and column and read ``file:line:col: message``.
"""

from __future__ import annotations

from lgpjax.errors import LgpjaxError


class SymbolicError(LgpjaxError):
    """Base class of the symbolic layer's errors (bad PDDL, bad problem, impossible request)."""


class PddlError(SymbolicError):
    """An error at a position of a PDDL source.

    Attributes:
      filename: the source's name (a path, or ``<string>``).
      line: 1-based line, or 0 when unknown.
      column: 1-based column, or 0 when unknown.
      detail: the message without the position prefix.
    """

    def __init__(self, detail: str, filename: str = "<string>", line: int = 0, column: int = 0):
        self.filename = filename
        self.line = line
        self.column = column
        self.detail = detail
        where = f"{filename}:{line}:{column}" if line else filename
        super().__init__(f"{where}: {detail}")


class PddlSyntaxError(PddlError):
    """Malformed PDDL: the message says what was expected at the position."""


class UnsupportedPddlError(PddlError):
    """Well-formed PDDL that uses a feature this planner does not implement (``or``, ``forall``, ...)."""


class UnknownTypeError(PddlError):
    """A type that no ``:types`` section declares."""


class UnknownObjectError(PddlError):
    """An object or constant that neither the domain nor the problem declares."""


class UnknownPredicateError(PddlError):
    """A predicate that the domain's ``:predicates`` does not declare."""


class UnknownVariableError(PddlError):
    """A ``?variable`` that is not a parameter of the action using it."""


class ArityError(PddlError):
    """A predicate used with the wrong number of arguments."""


class TypeMismatchError(PddlError):
    """An argument whose type is not the predicate's declared type (or a subtype of it)."""


class DuplicateDefinitionError(PddlError):
    """A type, constant, object, predicate, action or parameter defined twice."""


class DomainMismatchError(PddlError):
    """A problem written for another domain than the one given."""


class UnreachableGoalError(SymbolicError):
    """No sequence of actions leads from the start state to a goal state.

    Attributes:
      unachievable: goal facts (as tuples) that are false at the start and no
        grounded action can add (empty when the reason is elsewhere).
    """

    def __init__(self, message: str, unachievable: tuple[tuple[str, ...], ...] = ()):
        self.unachievable = unachievable
        super().__init__(message)


class UnknownActionError(SymbolicError):
    """A skeleton names an action that is not in the grounded task."""
