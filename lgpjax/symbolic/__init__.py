"""Symbolic layer: PDDL parsing, grounding to bit masks, all tie-shortest skeletons, symbol deduction.

Typical use::

    from lgpjax.symbolic import load_domain, load_problem, ground, search
    domain = load_domain("configs/domains/set_table.pddl")
    task = ground(domain, load_problem("configs/problems/set_table_4.pddl", domain))
    result = search(task)            # BFS; search(task, "dijkstra") uses durations
    result.length, result.count      # 16, 24
    first = list(result.skeletons(10))
"""

from lgpjax.symbolic.deduction import deduce_facts
from lgpjax.symbolic.domain import WILDCARD, ActionSchema, Atom, Domain
from lgpjax.symbolic.errors import (
    ArityError,
    DomainMismatchError,
    DuplicateDefinitionError,
    PddlError,
    PddlSyntaxError,
    SymbolicError,
    TypeMismatchError,
    UnknownActionError,
    UnknownObjectError,
    UnknownPredicateError,
    UnknownTypeError,
    UnknownVariableError,
    UnreachableGoalError,
    UnsupportedPddlError,
)
from lgpjax.symbolic.grounding import GroundedTask, ground
from lgpjax.symbolic.heuristic import admissible_lower_bound, goal_count, goal_count_batch
from lgpjax.symbolic.pddl import load_domain, load_problem, parse_domain, parse_problem
from lgpjax.symbolic.problem import Fact, Problem, make_problem
from lgpjax.symbolic.replan import goal_reachable_from, skeleton_reaches_goal
from lgpjax.symbolic.result import SearchResult
from lgpjax.symbolic.search import search

__all__ = [
    "WILDCARD",
    "ActionSchema",
    "ArityError",
    "Atom",
    "Domain",
    "DomainMismatchError",
    "DuplicateDefinitionError",
    "Fact",
    "GroundedTask",
    "PddlError",
    "PddlSyntaxError",
    "Problem",
    "SearchResult",
    "SymbolicError",
    "TypeMismatchError",
    "UnknownActionError",
    "UnknownObjectError",
    "UnknownPredicateError",
    "UnknownTypeError",
    "UnknownVariableError",
    "UnreachableGoalError",
    "UnsupportedPddlError",
    "admissible_lower_bound",
    "deduce_facts",
    "goal_count",
    "goal_count_batch",
    "goal_reachable_from",
    "ground",
    "load_domain",
    "load_problem",
    "make_problem",
    "parse_domain",
    "parse_problem",
    "search",
    "skeleton_reaches_goal",
]
