"""PDDL reader: accepted syntax and every error case (class, position, message)."""

from __future__ import annotations

from fractions import Fraction

import pytest

from lgpjax.paths import configs_dir
from lgpjax.symbolic import (
    ArityError,
    DomainMismatchError,
    DuplicateDefinitionError,
    PddlSyntaxError,
    TypeMismatchError,
    UnknownObjectError,
    UnknownPredicateError,
    UnknownTypeError,
    UnknownVariableError,
    UnsupportedPddlError,
    load_domain,
    load_problem,
    make_problem,
    parse_domain,
    parse_problem,
)
from lgpjax.symbolic.domain import Atom
from lgpjax.symbolic.errors import SymbolicError

DOMAINS = configs_dir() / "domains"

MINI = """; a tiny domain
(define (domain mini)
  (:requirements :strips :typing)
  (:types place thing)
  (:constants home - place)
  (:predicates (at ?t - thing ?p - place) (free))
  (:action go
    :parameters (?t - thing ?p - place)
    :precondition (and (free) (not (at ?t ?p)))
    :effect (and (not (at ?t ?*)) (at ?t ?p))))
"""


def test_shipped_domain_matches_the_design():
    d = load_domain(DOMAINS / "set_table.pddl")
    assert d.name == "set_table"
    assert set(d.types) == {"object", "location"}
    assert {c for c, t in d.constants.items() if t == "location"} == {"table", "small_shelf", "big_shelf"}
    assert len([c for c, t in d.constants.items() if t == "object"]) == 10
    assert d.predicates["on"] == ("object", "location") and d.predicates["agent-free"] == ()
    move, pick, place = (d.action(n) for n in ("move", "pick", "place"))
    assert move.pre_pos == () and move.delete == (Atom("agent-at", ("?*",)),) and move.add == (Atom("agent-at", ("?l",)),)
    assert set(pick.pre_pos) == {Atom("agent-at", ("?l",)), Atom("on", ("?x", "?l")), Atom("agent-free", ())}
    assert pick.pre_neg == (Atom("human-carry", ("?x",)),)
    assert set(pick.delete) == {Atom("on", ("?x", "?l")), Atom("agent-free", ())}
    assert set(place.add) == {Atom("on", ("?x", "?l")), Atom("agent-free", ())}
    assert move.duration is None and move.cost == 1


def test_durative_domain_flattens_and_keeps_durations():
    plain = load_domain(DOMAINS / "set_table.pddl")
    d = load_domain(DOMAINS / "set_table_durative.pddl")
    assert {a.name: a.duration for a in d.actions} == {"move": 30, "pick": 5, "place": 5}
    assert all(a.durative for a in d.actions)
    for a in d.actions:
        b = plain.action(a.name)
        for part in ("pre_pos", "pre_neg", "add", "delete"):
            assert set(getattr(a, part)) == set(getattr(b, part)), (a.name, part)


def test_case_insensitive_and_comments():
    upper = parse_domain(MINI.upper().replace("; A TINY DOMAIN", "; comment (with parens"))
    lower = parse_domain(MINI)
    assert upper.predicates == lower.predicates and upper.actions == lower.actions
    p = parse_problem("(DEFINE (PROBLEM P) (:DOMAIN MINI) (:OBJECTS Box - THING) (:INIT (FREE)) (:GOAL (AT box HOME)))", lower)
    assert p.init == {("free",)} and p.goal_pos == {("at", "box", "home")}
    assert p.objects["box"] == "thing" and p.objects["home"] == "place"


def test_fractional_duration_and_functions_section():
    d = parse_domain(
        "(define (domain t) (:functions (f)) (:predicates (p))"
        " (:durative-action a :parameters () :duration (= ?duration 2.5) :condition () :effect (at end (p))))"
    )
    assert d.actions[0].duration == Fraction(5, 2)


def test_problem_may_repeat_a_constant_with_its_type():
    d = parse_domain(MINI)
    p = parse_problem("(define (problem p) (:domain mini) (:objects home - place b - thing) (:init) (:goal (and (at b home))))", d)
    assert p.objects == {"home": "place", "b": "thing"}


def test_negative_goal_and_empty_and():
    d = parse_domain(MINI)
    p = parse_problem("(define (problem p) (:domain mini) (:objects b - thing) (:init (free)) (:goal (and (not (free)) (and))))", d)
    assert p.goal_neg == {("free",)} and p.goal_pos == frozenset()


def _err(cls, match, text, *, problem=None, line=None, column=None):
    with pytest.raises(cls, match=match) as info:
        if problem is None:
            parse_domain(text, "x.pddl")
        else:
            parse_problem(problem, parse_domain(text), "x.pddl")
    err = info.value
    assert str(err).startswith("x.pddl:"), str(err)
    if line is not None:
        assert (err.line, err.column) == (line, column), str(err)
    return err


def test_missing_close_paren_names_position_and_expectation():
    err = _err(PddlSyntaxError, r"expected '\)' to close the '\(' opened at line 2 column 3", "(define (domain d)\n  (:predicates (p)\n")
    assert str(err).startswith("x.pddl:3:1: expected ')'")


def test_syntax_errors():
    _err(PddlSyntaxError, r"expected end of file .* found '\)'", "(define (domain d)))", line=1, column=20)
    _err(PddlSyntaxError, r"unexpected '\)'", ")(define (domain d))", line=1, column=1)
    _err(PddlSyntaxError, "expected 'define'", "(domian (domain d))", line=1, column=2)
    _err(PddlSyntaxError, "expected end of file", "(define (domain d)) (extra)")
    _err(PddlSyntaxError, "expected one of :requirements", "(define (domain d) (:predicate (p)))", line=1, column=21)
    _err(PddlSyntaxError, "empty file", "  ; nothing\n")
    _err(PddlSyntaxError, r"expected '\(' starting '\(= \?duration N\)', found '5'", "(define (domain d) (:predicates (p)) (:durative-action a :parameters () :duration 5 :effect (at end (p))))")
    _err(PddlSyntaxError, r"expected '\(= \?duration N\)'", "(define (domain d) (:predicates (p)) (:durative-action a :parameters () :duration (= 5) :effect (at end (p))))")
    _err(PddlSyntaxError, "wildcard", "(define (domain d) (:predicates (p ?x)) (:action a :parameters () :precondition (p ?*) :effect (p ?*)))")
    _err(PddlSyntaxError, "expected a type name after '-'", "(define (domain d) (:types a -))")
    _err(PddlSyntaxError, "positive duration", "(define (domain d) (:predicates (p)) (:durative-action a :parameters () :duration (= ?duration 0) :effect (at end (p))))")


def test_unknown_type():
    _err(UnknownTypeError, "unknown type 'thing'", "(define (domain d) (:constants a - thing))", line=1, column=36)
    _err(UnknownTypeError, "unknown type 'box'", "(define (domain d) (:predicates (p ?x - box)))")
    _err(UnknownTypeError, "unknown type 'box'", "(define (domain d) (:predicates (p)) (:action a :parameters (?x - box) :effect (p)))")
    _err(UnknownTypeError, "parent", "(define (domain d) (:types a - b))")
    _err(UnknownTypeError, "unknown type 'box'", MINI, problem="(define (problem p) (:domain mini) (:objects b - box) (:init) (:goal (free)))")
    with pytest.raises(UnknownTypeError):
        make_problem(parse_domain(MINI), {"b": "box"}, set(), set())


def test_unknown_object():
    _err(UnknownObjectError, "unknown object 'away'", "(define (domain d) (:predicates (p ?x)) (:action a :parameters () :effect (p away)))")
    err = _err(UnknownObjectError, "unknown object 'ghost'", MINI, problem="(define (problem p) (:domain mini)\n (:init (at ghost home)) (:goal (free)))")
    assert (err.line, err.column) == (2, 9)
    _err(UnknownObjectError, "unknown object 'nowhere'", MINI, problem="(define (problem p) (:domain mini) (:objects b - thing) (:init) (:goal (at b nowhere)))")
    with pytest.raises(UnknownObjectError, match="ghost"):
        make_problem(parse_domain(MINI), {}, {("at", "ghost", "home")}, set())


def test_unknown_predicate():
    _err(UnknownPredicateError, "unknown predicate 'lit'", "(define (domain d) (:predicates (p)) (:action a :parameters () :precondition (lit) :effect (p)))", line=1, column=78)
    _err(UnknownPredicateError, "unknown predicate 'gone'", MINI, problem="(define (problem p) (:domain mini) (:init (gone)) (:goal (free)))")
    with pytest.raises(UnknownPredicateError, match="'fly'"):
        make_problem(parse_domain(MINI), {}, set(), {("fly",)})


def test_arity_mismatch():
    _err(ArityError, "takes 1 argument", "(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x) :effect (p ?x ?x)))")
    _err(ArityError, "takes 2 argument", MINI, problem="(define (problem p) (:domain mini) (:objects b - thing) (:init (at b)) (:goal (free)))")
    with pytest.raises(ArityError):
        make_problem(parse_domain(MINI), {}, {("free", "home")}, set())


def test_duplicate_definitions():
    _err(DuplicateDefinitionError, "type 'a' defined twice", "(define (domain d) (:types a a))")
    _err(DuplicateDefinitionError, "constant 'c' defined twice", "(define (domain d) (:constants c c))")
    _err(DuplicateDefinitionError, "predicate 'p' defined twice", "(define (domain d) (:predicates (p) (p ?x)))")
    _err(DuplicateDefinitionError, "action 'a' defined twice", "(define (domain d) (:predicates (p)) (:action a :effect (p)) (:action a :effect (p)))")
    _err(DuplicateDefinitionError, r"parameter \?x", "(define (domain d) (:predicates (p)) (:action a :parameters (?x ?x) :effect (p)))")
    _err(DuplicateDefinitionError, "duplicate section :predicates", "(define (domain d) (:predicates (p)) (:predicates (q)))")
    _err(DuplicateDefinitionError, "object 'b' defined twice", MINI, problem="(define (problem p) (:domain mini) (:objects b b - thing) (:init) (:goal (free)))")
    _err(DuplicateDefinitionError, "'home'", MINI, problem="(define (problem p) (:domain mini) (:objects home - thing) (:init) (:goal (free)))")


def test_other_semantic_errors():
    _err(UnknownVariableError, r"unknown variable \?y", "(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x) :effect (p ?y)))")
    _err(TypeMismatchError, "argument 1 of 'at' is \\?p of type 'place', the predicate expects 'thing'", MINI.replace("(at ?t ?p))))", "(at ?p ?t))))"))
    _err(TypeMismatchError, "expects 'place'", MINI, problem="(define (problem p) (:domain mini) (:objects b - thing) (:init (at b b)) (:goal (free)))")
    _err(UnsupportedPddlError, "'or' is not supported", "(define (domain d) (:predicates (p) (q)) (:action a :precondition (or (p) (q)) :effect (p)))")
    _err(UnsupportedPddlError, "either", "(define (domain d) (:types a b) (:predicates (p ?x - (either a b))))")
    _err(DomainMismatchError, "domain 'other'", MINI, problem="(define (problem p) (:domain other) (:init) (:goal (free)))")
    _err(PddlSyntaxError, r"\(:goal", MINI, problem="(define (problem p) (:domain mini) (:init))")


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(SymbolicError, match="no such PDDL file"):
        load_domain(tmp_path / "missing.pddl")
    bad = tmp_path / "bad.pddl"
    bad.write_text("(define (domain d)\n  (:predicates (p)\n")
    with pytest.raises(PddlSyntaxError, match=rf"^{bad}:3:1: expected '\)'"):
        load_domain(bad)
    with pytest.raises(SymbolicError, match="no such PDDL file"):
        load_problem(tmp_path / "missing.pddl", parse_domain(MINI))


# --- the paper's domain verbatim, declared requirements, nesting ---------------------------


def _paper_domain_text() -> str:
    """The shipped domain with pick's precondition as the paper prints it: ``(at start (agent-free))``."""
    text = (DOMAINS / "set_table.pddl").read_text()
    paper = text.replace("(not (human-carry ?x)) (agent-free))", "(not (human-carry ?x)) (at start (agent-free)))")
    assert paper != text
    return paper


def test_paper_domain_parses_verbatim_with_one_warning():
    from lgpjax.symbolic.pddl import PddlWarning

    with pytest.warns(PddlWarning) as record:
        paper = parse_domain(_paper_domain_text(), "paper.pddl")
    assert len(record) == 1 and len(paper.warnings) == 1
    line = paper.warnings[0]
    assert "\n" not in line and line.startswith("paper.pddl:") and "'(at start ...)'" in line and "'pick'" in line
    shipped = load_domain(DOMAINS / "set_table.pddl")
    assert shipped.warnings == ()
    # flattened: the same action schemas as the shipped domain
    for a, b in zip(paper.actions, shipped.actions):
        assert (a.name, set(a.pre_pos), set(a.pre_neg), set(a.add), set(a.delete)) == \
            (b.name, set(b.pre_pos), set(b.pre_neg), set(b.add), set(b.delete))


def test_timed_literals_in_a_plain_action_warn_once_per_specifier():
    from lgpjax.symbolic.pddl import PddlWarning

    text = ("(define (domain d) (:predicates (p) (q)) (:action a :parameters () "
            ":precondition (and (at start (p)) (at start (q)) (over all (q))) :effect (and (at end (p)) (at end (not (q))))))")
    with pytest.warns(PddlWarning):
        d = parse_domain(text, "x.pddl")
    assert len(d.warnings) == 3  # precondition/at start, precondition/over all, effect/at end
    (a,) = d.actions
    assert set(a.pre_pos) == {Atom("p", ()), Atom("q", ())} and set(a.add) == {Atom("p", ())}
    assert set(a.delete) == {Atom("q", ())}


@pytest.mark.parametrize("flag", [":adl", ":conditional-effects", ":equality", ":fluents", ":disjunctive-preconditions",
                                  ":universal-preconditions", ":numeric-fluents", ":derived-predicates"])
def test_declared_requirements_that_are_not_implemented_are_refused(flag):
    err = _err(UnsupportedPddlError, f"requirement {flag} is not implemented",
               f"(define (domain d) (:requirements :strips {flag}) (:predicates (p)))", line=1, column=43)
    assert ":negative-preconditions" in str(err)  # the message lists what is supported
    _err(UnsupportedPddlError, f"requirement {flag}", MINI,
         problem=f"(define (problem p) (:domain mini) (:requirements {flag}) (:init) (:goal (free)))")


def test_supported_requirements_parse():
    d = parse_domain("(define (domain d) (:requirements :strips :typing :negative-preconditions :durative-actions) (:predicates (p)))")
    assert d.requirements == ("strips", "typing", "negative-preconditions", "durative-actions")


def test_deep_nesting_fails_fast_at_the_first_level_too_deep():
    import time

    from lgpjax.symbolic.sexpr import MAX_DEPTH

    text = "(" * 200_000 + ")" * 200_000
    t0 = time.perf_counter()
    err = _err(PddlSyntaxError, f"nested deeper than {MAX_DEPTH} levels", text, line=1, column=MAX_DEPTH + 1)
    assert time.perf_counter() - t0 < 1.0, err
    # the limit is far above real nesting: the shipped domains nest well below it
    ok = "(define (domain d) (:predicates (p)) (:action a :parameters () :precondition " + "(and " * 40 + "(p)" + ")" * 40 + "))"
    assert parse_domain(ok).actions[0].pre_pos == (Atom("p", ()),)
