"""PDDL reader: domain and problem files (on the s-expressions of :mod:`lgpjax.symbolic.sexpr`).

Supported: ``:requirements`` (the flags of :data:`SUPPORTED_REQUIREMENTS`; a declared
flag this reader does not implement is refused rather than silently ignored),
``:types`` with a hierarchy (``a b - parent``), ``:constants`` / ``:objects``,
``:predicates``, ``:functions`` (read, unused), ``:action`` and ``:durative-action``
(``:duration (= ?duration N)``; ``at start``, ``at end`` and ``over all`` flattened),
``and`` / ``not`` in conditions, effects and goals, the ``?*`` wildcard in delete
effects, ``;`` comments. Names are case-insensitive (everything is lower-cased). Every
error names the file, line and column: ``configs/x.pddl:12:5: expected ')' ...``.

The paper prints pick's precondition with ``(at start (agent-free))`` inside a plain
``:action``. Such a time specifier has no meaning without a duration; it is flattened
like a durative action's and reported as one warning per action and specifier
(:class:`PddlWarning`, also kept in ``Domain.warnings``), so the paper's domain parses
verbatim.
"""

from __future__ import annotations

import warnings as _warnings
from fractions import Fraction
from pathlib import Path

from lgpjax.symbolic.domain import ROOT_TYPE, WILDCARD, ActionSchema, Atom, Domain, Number
from lgpjax.symbolic.errors import (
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
)
from lgpjax.symbolic.problem import Problem, check_fact, merge_objects
from lgpjax.symbolic.sexpr import Node, SList, Token, read_sexpr

SUPPORTED_REQUIREMENTS: tuple[str, ...] = ("strips", "typing", "negative-preconditions", "durative-actions")
"""``:requirements`` flags this reader implements. Others (``:adl``, ``:equality``,
``:conditional-effects``, ``:disjunctive-preconditions``, ``:fluents``, ...) are refused
where they are declared: accepting them would promise semantics the search does not have.
Flags need not be declared: a domain using negative preconditions without
``:negative-preconditions`` parses (the reference implementation's domains do so)."""


class PddlWarning(UserWarning):
    """Something in a PDDL file that is read, but not as written (the message names file, line, column)."""


# --------------------------------------------------------------------------- shared helpers


class _Reader:
    """Helpers bound to one file name so that every error carries it."""

    def __init__(self, filename: str):
        self.filename = filename
        self.warnings: list[str] = []

    def warn(self, node: Node, message: str) -> None:
        """Record a one-line warning at ``node``'s position and issue it as a :class:`PddlWarning`."""
        text = f"{self.filename}:{node.line}:{node.column}: {message}"
        self.warnings.append(text)
        _warnings.warn(text, PddlWarning, stacklevel=4)

    def requirements(self, body: tuple[Node, ...]) -> list[str]:
        """The flags of a ``(:requirements ...)`` section; unimplemented ones are refused."""
        out = []
        for tok in body:
            req = self.word(tok, "a requirement flag such as ':strips'")
            if not req.startswith(":"):
                raise self.fail(tok, f"expected a requirement flag starting with ':', found {req!r}")
            if req[1:] not in SUPPORTED_REQUIREMENTS:
                raise self.fail(
                    tok, f"requirement {req} is not implemented by this planner (supported: "
                    f"{', '.join(':' + r for r in SUPPORTED_REQUIREMENTS)}); remove it if the domain does not "
                    "use it", UnsupportedPddlError,
                )
            out.append(req[1:])
        return out

    def fail(self, node: Node, message: str, cls: type = PddlSyntaxError):
        return cls(message, self.filename, node.line, node.column)

    def word(self, node: Node, what: str) -> str:
        if not isinstance(node, Token) or node.text in "()":
            raise self.fail(node, f"expected {what}, found a list")
        return node.text

    def name(self, node: Node, what: str) -> str:
        text = self.word(node, what)
        if text.startswith("?") or text.startswith(":") or text == "-":
            raise self.fail(node, f"expected {what}, found {text!r}")
        return text

    def slist(self, node: Node, what: str) -> SList:
        if not isinstance(node, SList):
            raise self.fail(node, f"expected '(' starting {what}, found {node.text!r}")
        return node

    def head(self, node: SList) -> str | None:
        if node.items and isinstance(node.items[0], Token):
            return node.items[0].text
        return None

    def typed_list(self, items: tuple[Node, ...], what: str, default: str | None) -> list[tuple[Token, str | None, Node | None]]:
        """``a b - t c - u d`` -> ``[(a, t), (b, t), (c, u), (d, default)]`` with the type's token."""
        out: list[tuple[Token, str | None, Node | None]] = []
        pending: list[Token] = []
        i = 0
        while i < len(items):
            node = items[i]
            if isinstance(node, Token) and node.text == "-":
                if not pending:
                    raise self.fail(node, f"expected {what} before '-'")
                if i + 1 >= len(items):
                    raise self.fail(node, "expected a type name after '-'")
                type_node = items[i + 1]
                if isinstance(type_node, SList):
                    if self.head(type_node) == "either":
                        raise self.fail(type_node, "'(either ...)' types are not supported", UnsupportedPddlError)
                    raise self.fail(type_node, "expected a type name after '-', found a list")
                type_name = self.name(type_node, "a type name after '-'")
                out.extend((tok, type_name, type_node) for tok in pending)
                pending = []
                i += 2
                continue
            if not isinstance(node, Token):
                raise self.fail(node, f"expected {what}, found a list")
            pending.append(node)
            i += 1
        out.extend((tok, default, None) for tok in pending)
        return out


# --------------------------------------------------------------------------- domain


_DOMAIN_SECTIONS = (":requirements", ":types", ":constants", ":predicates", ":functions", ":action", ":durative-action")


def parse_domain(text: str, filename: str = "<string>") -> Domain:
    """Parse a PDDL domain from ``text``; ``filename`` is used in messages."""
    r = _Reader(filename)
    root = read_sexpr(text, filename)
    items = _expect_define(r, root, "domain")
    name = items[0]
    requirements: list[str] = []
    types: dict[str, str | None] = {ROOT_TYPE: None}
    type_nodes: dict[str, Node] = {}
    constants: dict[str, str] = {}
    predicates: dict[str, tuple[str | None, ...]] = {}
    action_nodes: list[SList] = []
    seen_sections: set[str] = set()
    for section in items[1]:
        sec = r.slist(section, "a domain section such as '(:predicates ...)'")
        head = r.head(sec)
        if head not in _DOMAIN_SECTIONS:
            where = sec.items[0] if sec.items else sec
            raise r.fail(where, f"expected one of {', '.join(_DOMAIN_SECTIONS)}, found {head or '()'!r}")
        if head not in (":action", ":durative-action"):
            if head in seen_sections:
                raise r.fail(sec, f"duplicate section {head}", DuplicateDefinitionError)
            seen_sections.add(head)
        body = sec.items[1:]
        if head == ":requirements":
            requirements.extend(r.requirements(body))
        elif head == ":types":
            for tok, parent, _pnode in r.typed_list(body, "a type name", None):
                t = r.name(tok, "a type name")
                if t in types and t != ROOT_TYPE:
                    raise r.fail(tok, f"type {t!r} defined twice", DuplicateDefinitionError)
                if t == ROOT_TYPE and parent is not None:
                    raise r.fail(tok, "the root type 'object' cannot have a parent")
                types[t] = parent
                type_nodes[t] = tok
            for t, parent in types.items():
                if parent is not None and parent not in types:
                    raise r.fail(type_nodes[t], f"unknown type {parent!r} as the parent of {t!r}", UnknownTypeError)
            _check_type_cycles(r, types, type_nodes)
        elif head == ":constants":
            _read_objects(r, body, types, constants, "constant")
        elif head == ":predicates":
            for p in body:
                pl = r.slist(p, "a predicate declaration '(name ?arg - type ...)'")
                if not pl.items:
                    raise r.fail(pl, "expected a predicate name, found '()'")
                pname = r.name(pl.items[0], "a predicate name")
                if pname in predicates:
                    raise r.fail(pl, f"predicate {pname!r} defined twice", DuplicateDefinitionError)
                arg_types: list[str | None] = []
                seen_vars: set[str] = set()
                for tok, t, tnode in r.typed_list(pl.items[1:], "a '?variable'", None):
                    var = r.word(tok, "a '?variable'")
                    if not var.startswith("?"):
                        raise r.fail(tok, f"expected a '?variable' in predicate {pname!r}, found {var!r}")
                    if var in seen_vars:
                        raise r.fail(tok, f"parameter {var} of predicate {pname!r} defined twice", DuplicateDefinitionError)
                    seen_vars.add(var)
                    _check_type(r, types, t, tnode)
                    arg_types.append(t)
                predicates[pname] = tuple(arg_types)
        elif head == ":functions":
            pass  # numeric fluents are read but play no part in the search
        else:
            action_nodes.append(sec)
    domain = Domain(name, tuple(requirements), types, constants, predicates, (), filename)
    actions: list[ActionSchema] = []
    for sec in action_nodes:
        schema = _read_action(r, domain, sec)
        if any(a.name == schema.name for a in actions):
            raise r.fail(sec, f"action {schema.name!r} defined twice", DuplicateDefinitionError)
        actions.append(schema)
    return Domain(name, tuple(requirements), types, constants, predicates, tuple(actions), filename,
                  tuple(r.warnings))


def _expect_define(r: _Reader, root: SList, kind: str) -> tuple[str, tuple[Node, ...]]:
    if r.head(root) != "define":
        where = root.items[0] if root.items else root
        raise r.fail(where, f"expected 'define' after '(', found {r.head(root) or 'a list'!r}")
    if len(root.items) < 2:
        raise r.fail(root, f"expected '({kind} NAME)' after 'define'")
    header = r.slist(root.items[1], f"'({kind} NAME)'")
    if r.head(header) != kind or len(header.items) != 2:
        raise r.fail(header, f"expected '({kind} NAME)' after 'define'")
    return r.name(header.items[1], f"a {kind} name"), root.items[2:]


def _check_type(r: _Reader, types: dict[str, str | None], t: str | None, node: Node | None) -> None:
    if t is not None and t not in types:
        raise r.fail(node, f"unknown type {t!r}; declared types: {', '.join(sorted(types))}", UnknownTypeError)


def _check_type_cycles(r: _Reader, types: dict[str, str | None], nodes: dict[str, Node]) -> None:
    for t in types:
        seen = {t}
        p = types[t]
        while p is not None:
            if p in seen:
                raise r.fail(nodes.get(t, Token(t, 0, 0)), f"type hierarchy has a cycle through {t!r}")
            seen.add(p)
            p = types.get(p)


def _read_objects(
    r: _Reader, body: tuple[Node, ...], types: dict[str, str | None], out: dict[str, str], what: str
) -> None:
    for tok, t, tnode in r.typed_list(body, f"a {what} name", ROOT_TYPE):
        obj = r.name(tok, f"a {what} name")
        _check_type(r, types, t, tnode)
        if obj in out:
            raise r.fail(tok, f"{what} {obj!r} defined twice", DuplicateDefinitionError)
        out[obj] = t


def _read_action(r: _Reader, domain: Domain, sec: SList) -> ActionSchema:
    durative = r.head(sec) == ":durative-action"
    if len(sec.items) < 2:
        raise r.fail(sec, "expected an action name")
    name = r.name(sec.items[1], "an action name")
    fields: dict[str, Node] = {}
    i = 2
    allowed = (":parameters", ":precondition", ":effect") + ((":duration", ":condition") if durative else ())
    while i < len(sec.items):
        key_node = sec.items[i]
        key = r.word(key_node, f"one of {', '.join(allowed)}")
        if key not in allowed:
            raise r.fail(key_node, f"expected one of {', '.join(allowed)} in action {name!r}, found {key!r}")
        if key in fields or (key in (":condition", ":precondition") and {":condition", ":precondition"} & set(fields)):
            raise r.fail(key_node, f"{key} given twice in action {name!r}", DuplicateDefinitionError)
        if i + 1 >= len(sec.items):
            raise r.fail(key_node, f"expected a value after {key} in action {name!r}")
        fields[key] = sec.items[i + 1]
        i += 2
    params: list[tuple[str, str | None]] = []
    if ":parameters" in fields:
        plist = r.slist(fields[":parameters"], "the parameter list")
        for tok, t, tnode in r.typed_list(plist.items, "a '?variable'", None):
            var = r.word(tok, "a '?variable'")
            if not var.startswith("?") or var == WILDCARD:
                raise r.fail(tok, f"expected a '?variable' in the parameters of {name!r}, found {var!r}")
            if any(v == var for v, _ in params):
                raise r.fail(tok, f"parameter {var} of action {name!r} defined twice", DuplicateDefinitionError)
            _check_type(r, domain.types, t, tnode)
            params.append((var, t))
    scope = dict(params)
    ctx = _AtomContext(r, domain, scope, name)
    pre_pos: list[Atom] = []
    pre_neg: list[Atom] = []
    cond = fields.get(":precondition", fields.get(":condition"))
    if cond is not None:
        ctx.literals(cond, pre_pos, pre_neg, allow_wildcard=False, timed=durative, what="precondition")
    add: list[Atom] = []
    delete: list[Atom] = []
    if ":effect" in fields:
        ctx.literals(fields[":effect"], add, delete, allow_wildcard=True, timed=durative, what="effect")
    duration: Number | None = None
    if durative:
        if ":duration" not in fields:
            raise r.fail(sec, f"expected ':duration (= ?duration N)' in durative action {name!r}")
        duration = _read_duration(r, fields[":duration"], name)
    return ActionSchema(
        name,
        tuple(params),
        _unique(pre_pos),
        _unique(pre_neg),
        _unique(add),
        _unique(delete),
        duration,
        durative,
    )


def _unique(atoms: list[Atom]) -> tuple[Atom, ...]:
    return tuple(dict.fromkeys(atoms))


def _read_duration(r: _Reader, node: Node, action: str) -> Number:
    d = r.slist(node, "'(= ?duration N)'")
    if len(d.items) != 3 or r.head(d) != "=" or not isinstance(d.items[1], Token) or d.items[1].text != "?duration":
        raise r.fail(d, f"expected '(= ?duration N)' in action {action!r}")
    value_node = d.items[2]
    if isinstance(value_node, SList):
        raise r.fail(value_node, f"expected a number as the duration of {action!r} (numeric expressions are not supported)", UnsupportedPddlError)
    try:
        value = Fraction(value_node.text)
    except ValueError:
        raise r.fail(value_node, f"expected a number as the duration of {action!r}, found {value_node.text!r}") from None
    if value <= 0:
        raise r.fail(value_node, f"expected a positive duration for {action!r}, found {value_node.text}")
    return int(value) if value.denominator == 1 else value


class _AtomContext:
    """Reads literals inside one action, checking predicates, arity, variables, constants and types."""

    _TIMED = ("at", "over")
    _UNSUPPORTED = ("or", "imply", "forall", "exists", "when", "increase", "decrease", "assign", "=", "<", ">", "<=", ">=")

    def __init__(self, r: _Reader, domain: Domain, scope: dict[str, str | None], action: str):
        self.r, self.domain, self.scope, self.action = r, domain, scope, action
        self.flattened: set[tuple[str, str]] = set()  # (what, spec) already warned about

    def literals(self, node: Node, pos: list[Atom], neg: list[Atom], *, allow_wildcard: bool, timed: bool, what: str) -> None:
        r = self.r
        lst = r.slist(node, f"the {what} of {self.action!r}")
        head = r.head(lst)
        if not lst.items:
            return  # "()" is the empty conjunction
        if head == "and":
            for child in lst.items[1:]:
                self.literals(child, pos, neg, allow_wildcard=allow_wildcard, timed=timed, what=what)
        elif head == "not":
            if len(lst.items) != 2:
                raise r.fail(lst, f"expected exactly one atom in '(not ...)' in the {what} of {self.action!r}")
            inner = r.slist(lst.items[1], "an atom inside '(not ...)'")
            if r.head(inner) in ("and", "not", *self._UNSUPPORTED) or self._is_timed(inner):
                raise r.fail(inner, f"'(not ...)' must wrap a single atom in the {what} of {self.action!r}", UnsupportedPddlError)
            neg.append(self.atom(inner, allow_wildcard=allow_wildcard, what=what))
        elif head in self._TIMED and self._is_timed(lst):
            self._timed(lst, pos, neg, allow_wildcard=allow_wildcard, timed=timed, what=what)
        elif head in self._UNSUPPORTED:
            raise r.fail(lst, f"'{head}' is not supported in the {what} of {self.action!r}", UnsupportedPddlError)
        else:
            pos.append(self.atom(lst, allow_wildcard=False, what=what))

    @staticmethod
    def _is_timed(lst: SList) -> bool:
        """``(at start ..)``, ``(at end ..)``, ``(over all ..)`` (a predicate may itself be called ``at``)."""
        second = lst.items[1] if len(lst.items) > 1 else None
        if not isinstance(second, Token):
            return False
        return (lst.items[0].text, second.text) in (("at", "start"), ("at", "end"), ("over", "all"))

    def _timed(self, lst: SList, pos, neg, *, allow_wildcard: bool, timed: bool, what: str) -> None:
        r = self.r
        items = lst.items
        spec = " ".join(t.text for t in items[:2] if isinstance(t, Token))
        if spec not in ("at start", "at end", "over all") or len(items) != 3:
            raise r.fail(lst, f"expected '(at start ...)', '(at end ...)' or '(over all ...)' in the {what} of {self.action!r}")
        if not timed:
            if (what, spec) not in self.flattened:
                self.flattened.add((what, spec))
                r.warn(lst, f"'({spec} ...)' in the {what} of the plain :action {self.action!r} has no meaning "
                            "without a duration; flattened (its literals are read as plain ones)")
        self.literals(items[2], pos, neg, allow_wildcard=allow_wildcard, timed=False, what=what)

    def atom(self, lst: SList, *, allow_wildcard: bool, what: str) -> Atom:
        r, domain = self.r, self.domain
        pred = r.name(lst.items[0], "a predicate name")
        if pred not in domain.predicates:
            raise r.fail(
                lst,
                f"unknown predicate {pred!r} in the {what} of {self.action!r}; "
                f"declared: {', '.join(sorted(domain.predicates))}",
                UnknownPredicateError,
            )
        declared = domain.predicates[pred]
        args_nodes = lst.items[1:]
        if len(args_nodes) != len(declared):
            raise r.fail(
                lst,
                f"predicate {pred!r} takes {len(declared)} argument(s), found {len(args_nodes)} in the {what} of {self.action!r}",
                ArityError,
            )
        args: list[str] = []
        for i, (node, want) in enumerate(zip(args_nodes, declared)):
            arg = r.word(node, "a '?variable' or a constant")
            if arg == WILDCARD:
                if not allow_wildcard:
                    raise r.fail(node, f"the wildcard '?*' is only allowed in delete effects ('(not ...)' in an :effect), found in the {what} of {self.action!r}")
                have = None
            elif arg.startswith("?"):
                if arg not in self.scope:
                    raise r.fail(node, f"unknown variable {arg} in action {self.action!r}; parameters: {', '.join(self.scope) or 'none'}", UnknownVariableError)
                have = self.scope[arg]
            else:
                if arg not in domain.constants:
                    raise r.fail(node, f"unknown object {arg!r} in action {self.action!r} (not a domain constant)", UnknownObjectError)
                have = domain.constants[arg]
            if not domain.is_subtype(have, want):
                raise r.fail(node, f"argument {i + 1} of {pred!r} is {arg} of type {have!r}, the predicate expects {want!r}", TypeMismatchError)
            args.append(arg)
        return Atom(pred, tuple(args))


# --------------------------------------------------------------------------- problem


_PROBLEM_SECTIONS = (":domain", ":requirements", ":objects", ":constants", ":init", ":goal")


def parse_problem(text: str, domain: Domain, filename: str = "<string>") -> Problem:
    """Parse a PDDL problem posed in ``domain``; ``filename`` is used in messages."""
    r = _Reader(filename)
    root = read_sexpr(text, filename)
    name, sections = _expect_define(r, root, "problem")
    objects: dict[str, str] = {}
    init_nodes: list[SList] = []
    goal_node: Node | None = None
    seen: set[str] = set()
    for section in sections:
        sec = r.slist(section, "a problem section such as '(:init ...)'")
        head = r.head(sec)
        if head not in _PROBLEM_SECTIONS:
            where = sec.items[0] if sec.items else sec
            raise r.fail(where, f"expected one of {', '.join(_PROBLEM_SECTIONS)}, found {head or '()'!r}")
        key = ":objects" if head == ":constants" else head
        if key in seen:
            raise r.fail(sec, f"duplicate section {head}", DuplicateDefinitionError)
        seen.add(key)
        body = sec.items[1:]
        if head == ":domain":
            if len(body) != 1:
                raise r.fail(sec, "expected '(:domain NAME)'")
            dname = r.name(body[0], "a domain name")
            if dname != domain.name:
                raise r.fail(body[0], f"problem is for domain {dname!r}, but the domain given is {domain.name!r}", DomainMismatchError)
        elif head in (":objects", ":constants"):
            _read_objects(r, body, domain.types, objects, "object")
            for tok, _t, _n in r.typed_list(body, "an object name", ROOT_TYPE):
                const_type = domain.constants.get(tok.text)
                if const_type is not None and const_type != objects[tok.text]:
                    raise r.fail(
                        tok,
                        f"object {tok.text!r} declared as {objects[tok.text]!r} but the domain defines it as a {const_type!r} constant",
                        DuplicateDefinitionError,
                    )
        elif head == ":init":
            for node in body:
                init_nodes.append(r.slist(node, "an initial fact '(predicate arg ...)'"))
        elif head == ":requirements":
            r.requirements(body)
        else:
            if len(body) != 1:
                raise r.fail(sec, "expected exactly one goal formula in '(:goal ...)'")
            goal_node = body[0]
    if ":domain" not in seen:
        raise r.fail(root, "expected a '(:domain NAME)' section")
    if goal_node is None:
        raise r.fail(root, "expected a '(:goal ...)' section")
    try:
        merged = merge_objects(domain, objects, filename=filename)
    except (UnknownTypeError, DuplicateDefinitionError) as error:
        raise r.fail(root, error.detail, type(error)) from None
    init = set()
    for node in init_nodes:
        if r.head(node) in ("not", "and", "="):
            raise r.fail(node, "expected a positive ground atom in :init (negative or numeric facts are not supported)", UnsupportedPddlError)
        init.add(_ground_fact(r, domain, merged, node, "initial fact"))
    goal_pos: set = set()
    goal_neg: set = set()
    _read_goal(r, domain, merged, goal_node, goal_pos, goal_neg)
    return Problem(name, domain, merged, frozenset(init), frozenset(goal_pos), frozenset(goal_neg), filename)


def _ground_fact(r: _Reader, domain: Domain, objects: dict[str, str], node: SList, where: str):
    if not node.items:
        raise r.fail(node, f"expected a predicate name in the {where}, found '()'")
    words = [r.name(item, "a predicate name or object name") for item in node.items]
    return check_fact(domain, objects, words, where=where, filename=r.filename, line=node.line, column=node.column)


def _read_goal(r: _Reader, domain: Domain, objects: dict[str, str], node: Node, pos: set, neg: set) -> None:
    lst = r.slist(node, "the goal formula")
    head = r.head(lst)
    if not lst.items:
        return
    if head == "and":
        for child in lst.items[1:]:
            _read_goal(r, domain, objects, child, pos, neg)
    elif head == "not":
        if len(lst.items) != 2:
            raise r.fail(lst, "expected exactly one atom in '(not ...)' in the goal")
        neg.add(_ground_fact(r, domain, objects, r.slist(lst.items[1], "an atom inside '(not ...)'"), "goal fact"))
    elif head in _AtomContext._UNSUPPORTED:
        raise r.fail(lst, f"'{head}' is not supported in goals", UnsupportedPddlError)
    else:
        pos.add(_ground_fact(r, domain, objects, lst, "goal fact"))


# --------------------------------------------------------------------------- files


MAX_PDDL_BYTES = 4 * 2**20
"""Largest PDDL file read (4 MiB; the shipped domain and problems are a few KiB)."""


def _read_text(path: str | Path) -> tuple[str, str]:
    """The text of the PDDL file ``path`` (at most :data:`MAX_PDDL_BYTES`, UTF-8).

    A file whose first character outside comments and white space is not ``(`` is refused
    as "not a PDDL file" without quoting it (it may be any file a typo named).
    """
    from lgpjax.fileio import InputFileError, decode_utf8, read_input_bytes
    from lgpjax.symbolic.errors import SymbolicError

    try:
        text = decode_utf8(read_input_bytes(path, limit=MAX_PDDL_BYTES, what="PDDL file"), path, "PDDL file")
    except InputFileError as error:
        message = str(error)
        if not Path(path).exists() and not Path(path).is_symlink():
            raise SymbolicError(f"{path}: no such PDDL file") from None
        raise SymbolicError(message) from None
    for line in text.splitlines():
        stripped = line.split(";", 1)[0].strip()
        if stripped:
            if not stripped.startswith("("):
                raise SymbolicError(f"{path}: not a PDDL file (its first statement does not start with "
                                      "'(', as '(define ...)' does)")
            break
    return text, str(path)


def load_domain(path: str | Path) -> Domain:
    """Read and parse a PDDL domain file."""
    text, name = _read_text(path)
    return parse_domain(text, name)


def load_problem(path: str | Path, domain: Domain) -> Problem:
    """Read and parse a PDDL problem file posed in ``domain``."""
    text, name = _read_text(path)
    return parse_problem(text, domain, name)
