"""Grounding and search against independent references.

The references here share nothing with ``lgpjax.symbolic.grounding`` / ``search``:
they ground the parsed action schemas themselves into frozensets of fact tuples
and either enumerate every action sequence (tiny problems) or count every
applicable sequence by length (walk counting over a dict of states). The closed
forms are worked out by hand in the test docstrings.
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest

from lgpjax.paths import configs_dir
from lgpjax.symbolic import (
    UnknownActionError,
    UnreachableGoalError,
    goal_reachable_from,
    ground,
    load_domain,
    load_problem,
    make_problem,
    parse_domain,
    search,
    skeleton_reaches_goal,
)
from lgpjax.symbolic.domain import WILDCARD

DOMAINS = configs_dir() / "domains"
PROBLEMS = configs_dir() / "problems"
# objects in the order the shipped problems use them, with their shelf
SHELVES = [
    ("cup_red", "small_shelf"),
    ("plate_red", "big_shelf"),
    ("cup_green", "small_shelf"),
    ("plate_green", "big_shelf"),
    ("cup_blue", "small_shelf"),
    ("plate_blue", "big_shelf"),
    ("bowl", "small_shelf"),
]


@pytest.fixture(scope="module")
def domain():
    return load_domain(DOMAINS / "set_table.pddl")


@pytest.fixture(scope="module")
def durative():
    return load_domain(DOMAINS / "set_table_durative.pddl")


# --------------------------------------------------------------------------- independent reference


def reference_actions(domain, problem):
    """Every grounded action as (name, pre+, pre-, add, delete patterns, cost) over frozensets of tuples."""
    objs = problem.objects
    out = []
    for schema in domain.actions:
        choices = [[o for o in sorted(objs) if t is None or _is_a(domain, objs[o], t)] for _, t in schema.parameters]
        for combo in itertools.product(*choices):
            b = dict(zip((v for v, _ in schema.parameters), combo))
            sub = lambda atom: (atom.predicate, *(b.get(x, x) for x in atom.args))  # noqa: E731
            out.append(
                (
                    (schema.name, *combo),
                    frozenset(map(sub, schema.pre_pos)),
                    frozenset(map(sub, schema.pre_neg)),
                    frozenset(map(sub, schema.add)),
                    tuple(map(sub, schema.delete)),
                    1 if schema.duration is None else schema.duration,
                )
            )
    return out


def _is_a(domain, t, want):
    while t is not None:
        if t == want:
            return True
        t = domain.types.get(t)
    return False


def reference_step(state, action):
    name, pre, neg, add, dels, _ = action
    if not pre <= state or neg & state:
        return None
    gone = {f for f in state for d in dels if len(d) == len(f) and all(x == WILDCARD or x == y for x, y in zip(d, f))}
    return (state - gone) | add


def reference_is_goal(problem, state):
    return problem.goal_pos <= state and not (problem.goal_neg & state)


def reference_all_shortest(domain, problem, max_len):
    """Every action sequence of minimal length reaching a goal, by enumerating all sequences."""
    actions = reference_actions(domain, problem)
    for length in range(max_len + 1):
        found = []

        def walk(state, prefix):
            if len(prefix) == length:
                if reference_is_goal(problem, state):
                    found.append(tuple(prefix))
                return
            for act in actions:
                nxt = reference_step(state, act)
                if nxt is not None:
                    prefix.append(act[0])
                    walk(nxt, prefix)
                    prefix.pop()

        walk(frozenset(problem.init), [])
        if found:
            return length, found
    return None, []


def reference_walk_count(domain, problem, max_len):
    """(length, number of sequences of that length reaching a goal) counting every applicable sequence."""
    actions = reference_actions(domain, problem)
    layer = {frozenset(problem.init): 1}
    for length in range(max_len + 1):
        hits = sum(n for s, n in layer.items() if reference_is_goal(problem, s))
        if hits:
            return length, hits
        nxt: dict = {}
        for s, n in layer.items():
            for act in actions:
                t = reference_step(s, act)
                if t is not None:
                    nxt[t] = nxt.get(t, 0) + n
        layer = nxt
    return None, 0


def reference_min_cost_count(domain, problem, max_cost):
    """(cost, length, count) of the cheapest sequences (ties broken by length), counting all sequences."""
    actions = reference_actions(domain, problem)
    frontier = {(0, 0): {frozenset(problem.init): 1}}
    while frontier:
        key = min(frontier)
        if key[0] > max_cost:
            break
        layer = frontier.pop(key)
        hits = sum(n for s, n in layer.items() if reference_is_goal(problem, s))
        if hits:
            return key[0], key[1], hits
        for s, n in layer.items():
            for act in actions:
                t = reference_step(s, act)
                if t is not None:
                    bucket = frontier.setdefault((key[0] + act[5], key[1] + 1), {})
                    bucket[t] = bucket.get(t, 0) + n
    return None, None, 0


def set_table_problem(domain, k, *, at=None, human=(), start=()):
    objs = SHELVES[:k]
    init = {("agent-free",), ("agent-avoid-human",), *start}
    for name, shelf in objs:
        init.add(("on", name, "table" if name in human else shelf))
        if name in human:
            init.add(("human-carry", name))
    if at:
        init.add(("agent-at", at))
    goal = {("on", name, "table") for name, _ in objs} | {("agent-at", "table")}
    return make_problem(domain, {n: "object" for n, _ in objs}, init, goal, name=f"k{k}")


# --------------------------------------------------------------------------- against the references


@pytest.mark.parametrize("k", [1, 2])
def test_skeletons_equal_brute_force_enumeration(domain, k):
    problem = set_table_problem(domain, k)
    length, expected = reference_all_shortest(domain, problem, 4 * k)
    result = search(ground(domain, problem))
    got = list(result.skeletons())
    assert result.length == length
    assert result.count == len(expected) == len(got)
    assert set(got) == set(expected)
    assert got == sorted(got)  # lexicographic, deterministic


def test_enumeration_from_a_shelf_with_symmetric_objects(domain):
    """Robot at the small shelf holding two interchangeable cups: orbit search must still list real skeletons."""
    objs = {"cup_red": "object", "cup_green": "object"}
    init = {("agent-free",), ("agent-at", "small_shelf"), ("on", "cup_red", "small_shelf"), ("on", "cup_green", "small_shelf")}
    goal = {("on", "cup_red", "table"), ("on", "cup_green", "table")}
    problem = make_problem(domain, objs, init, goal)
    length, expected = reference_all_shortest(domain, problem, 7)
    for symmetry in (True, False):
        result = search(ground(domain, problem), symmetry=symmetry)
        assert (result.length, result.count) == (length, len(expected)) == (7, 2)
        assert set(result.skeletons()) == set(expected)


@pytest.mark.parametrize(
    "k, at, human",
    [(3, None, ()), (3, "table", ()), (4, "big_shelf", ()), (4, None, ("cup_red",)), (5, "small_shelf", ("plate_red",))],
)
def test_count_equals_walk_counting(domain, k, at, human):
    problem = set_table_problem(domain, k, at=at, human=human)
    length, count = reference_walk_count(domain, problem, 4 * k)
    task = ground(domain, problem)
    for symmetry in (True, False):
        for heuristic in (True, False):
            result = search(task, symmetry=symmetry, heuristic=heuristic)
            assert (result.length, result.count) == (length, count)
            assert len(set(result.skeletons())) == count


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5, 6])
def test_count_matches_closed_form(domain, k):
    """k objects on the shelves, all to the table, the robot at no location, one object carried at a time.

    Each object needs its own block (move shelf, pick, move table, place): pick needs
    (agent-free), so two objects are never carried together, and the robot must move
    to the object's shelf (no action brings it there otherwise) and back to the table.
    A block's four actions are forced in this order and blocks cannot interleave
    (between pick and place the robot is not free), so a shortest skeleton is the
    concatenation of the k blocks in any order: length 4k, count k!.

    Starting at a shelf holding m >= 1 of the objects saves the first move when the
    first block fetches one of those m: length 4k - 1, count m (k - 1)!.
    """
    task = ground(domain, set_table_problem(domain, k))
    result = search(task)
    assert (result.length, result.count) == (4 * k, math.factorial(k))
    m = sum(1 for _, shelf in SHELVES[:k] if shelf == "small_shelf")
    at_shelf = search(ground(domain, set_table_problem(domain, k, at="small_shelf")))
    assert (at_shelf.length, at_shelf.count) == (4 * k - 1, m * math.factorial(k - 1))
    for skeleton in result.skeletons(50):
        blocks = [skeleton[i : i + 4] for i in range(0, 4 * k, 4)]
        assert [b[0][0] for b in blocks] == ["move"] * k
        assert sorted(b[1][1] for b in blocks) == sorted(n for n, _ in SHELVES[:k])


@pytest.mark.parametrize("k", range(1, 8))
def test_shipped_problems(domain, k):
    task = ground(domain, load_problem(PROBLEMS / f"set_table_{k}.pddl", domain))
    result = search(task)
    assert (result.length, result.count) == (4 * k, math.factorial(k))
    first = list(result.skeletons(1000))
    assert len(first) == min(1000, math.factorial(k)) == len(set(first))
    assert first == sorted(first)
    assert all(skeleton_reaches_goal(task, task.init, s) for s in first[:20])


@pytest.mark.parametrize("name, robot_objects", [("set_table_5_human", 3), ("set_table_6_human", 3), ("set_table_7_human", 4)])
def test_shipped_human_problems(domain, name, robot_objects):
    result = search(ground(domain, load_problem(PROBLEMS / f"{name}.pddl", domain)))
    assert (result.length, result.count) == (4 * robot_objects, math.factorial(robot_objects))
    for skeleton in result.skeletons():
        assert not any(a[0] == "pick" and a[1] in ("cup_red", "plate_red") for a in skeleton)


def test_dijkstra_with_durations_matches_reference(durative):
    """Durations move 30, pick 5, place 5: each block costs 70, ties as for BFS."""
    problem = set_table_problem(durative, 3, at="table")
    cost, length, count = reference_min_cost_count(durative, problem, 3 * 70)
    for symmetry in (True, False):
        result = search(ground(durative, problem), "dijkstra", symmetry=symmetry)
        assert (result.cost, result.length, result.count) == (cost, length, count) == (210, 12, 6)
        assert len(set(result.skeletons())) == 6
    bfs = search(ground(durative, problem), "bfs")
    assert (bfs.cost, bfs.length) == (12, 12)


def test_dijkstra_prefers_cheap_over_short():
    """Two cheap drives along roads (1 + 1) beat one flight (5): cost 2, length 2; BFS takes the flight."""
    text = """(define (domain road) (:requirements :strips :durative-actions)
      (:types city) (:constants a b c - city) (:predicates (at ?c - city) (road ?x ?y - city))
      (:durative-action drive :parameters (?x - city ?y - city) :duration (= ?duration 1)
        :condition (and (at start (at ?x)) (over all (road ?x ?y))) :effect (and (at end (not (at ?x))) (at end (at ?y))))
      (:durative-action fly :parameters (?x - city ?y - city) :duration (= ?duration 5)
        :condition (and (at start (at ?x))) :effect (and (at end (not (at ?x))) (at end (at ?y)))))"""
    road = parse_domain(text)
    problem = make_problem(road, {}, {("at", "a"), ("road", "a", "b"), ("road", "b", "c")}, {("at", "c")})
    result = search(ground(road, problem), "dijkstra")
    assert (result.cost, result.length, result.count) == (2, 2, 1)
    assert list(result.skeletons()) == [(("drive", "a", "b"), ("drive", "b", "c"))]
    bfs = search(ground(road, problem))
    assert (bfs.length, bfs.count) == (1, 1)
    assert list(bfs.skeletons()) == [(("fly", "a", "c"),)]
    assert reference_min_cost_count(road, problem, 10) == (2, 2, 1)


def test_fractional_durations_are_exact():
    text = """(define (domain d) (:predicates (p) (q))
      (:durative-action a :parameters () :duration (= ?duration 0.1) :condition () :effect (at end (p)))
      (:durative-action b :parameters () :duration (= ?duration 0.2) :condition (at start (p)) :effect (at end (q))))"""
    dom = parse_domain(text)
    result = search(ground(dom, make_problem(dom, {}, set(), {("q",)})), "dijkstra")
    assert result.cost == Fraction(3, 10) and result.count == 1


def test_wildcard_deletes_every_grounded_fact(domain):
    task = ground(domain, set_table_problem(domain, 1))
    move = task.action_index[("move", "table")]
    deleted = task.facts_of(task.delete_int[move])
    assert deleted == {("agent-at", loc) for loc in ("table", "small_shelf", "big_shelf")}
    state = task.mask({("agent-at", "big_shelf"), ("agent-at", "small_shelf"), ("agent-free",)})
    assert task.facts_of(task.apply(state, move)) == {("agent-at", "table"), ("agent-free",)}


def test_start_state_already_a_goal(domain):
    problem = make_problem(domain, {"jug": "object"}, {("on", "jug", "table"), ("agent-at", "table")}, {("on", "jug", "table")})
    result = search(ground(domain, problem))
    assert (result.length, result.count, list(result.skeletons())) == (0, 1, [()])


def test_unreachable_goal_names_facts_no_action_adds(domain):
    problem = make_problem(domain, {"jug": "object"}, {("agent-free",)}, {("on", "jug", "table")})
    with pytest.raises(UnreachableGoalError, match=r"no action can add.*\(on jug table\)") as info:
        search(ground(domain, problem))
    assert info.value.unachievable == (("on", "jug", "table"),)


def test_unreachable_goal_without_a_missing_adder(domain):
    """The human holds the jug forever: (on jug table) has an adder (place), but pick is never applicable."""
    problem = make_problem(
        domain, {"jug": "object"}, {("agent-free",), ("human-carry", "jug"), ("on", "jug", "big_shelf")}, {("on", "jug", "table")}
    )
    task = ground(domain, problem)
    with pytest.raises(UnreachableGoalError, match="no sequence of actions") as info:
        search(task)
    assert info.value.unachievable == ()
    assert not goal_reachable_from(task, task.init)


def test_goal_reachable_and_running_skeleton_checks(domain):
    problem = set_table_problem(domain, 2)
    task = ground(domain, problem)
    skeleton = next(search(task).skeletons(1))
    assert skeleton_reaches_goal(task, problem.init, skeleton)
    # after the first two actions the rest of the skeleton still works from the new state
    state = task.init
    for step in skeleton[:2]:
        state = task.apply(state, task.action_index[step])
    assert skeleton_reaches_goal(task, task.facts_of(state), skeleton[2:])
    assert not skeleton_reaches_goal(task, task.facts_of(state), skeleton)  # pick again: not applicable
    # the human now carries the object the robot was about to fetch: a fact unknown to the task
    carried = skeleton[5][1]
    changed = set(problem.init) | {("human-carry", carried)}
    assert not skeleton_reaches_goal(task, changed, skeleton)
    assert not goal_reachable_from(task, changed)
    assert goal_reachable_from(task, problem.init)
    with pytest.raises(UnknownActionError):
        skeleton_reaches_goal(task, problem.init, [("fly", "table")])


def test_search_from_another_start(domain):
    problem = set_table_problem(domain, 3)
    task = ground(domain, problem)
    state = set(problem.init) | {("agent-at", "big_shelf")}
    result = search(task, start=state)
    assert (result.length, result.count) == (11, 2)  # plate_red first (the only big-shelf object), then 2!
    assert all(s[0] == ("pick", "plate_red", "big_shelf") for s in result.skeletons())


def test_type_hierarchy_grounds_subtypes():
    text = """(define (domain h) (:types thing - object cup plate - thing place)
      (:predicates (at ?t - thing ?p - place) (done ?t - thing))
      (:action finish :parameters (?t - thing ?p - place) :precondition (at ?t ?p) :effect (done ?t)))"""
    dom = parse_domain(text)
    problem = make_problem(dom, {"c": "cup", "p": "plate", "x": "place"}, {("at", "c", "x"), ("at", "p", "x")}, {("done", "c"), ("done", "p")})
    result = search(ground(dom, problem))
    assert (result.length, result.count) == (2, 2)
    assert reference_walk_count(dom, problem, 3) == (2, 2)


def test_negative_goal():
    text = """(define (domain n) (:predicates (lit ?x) (on))
      (:constants a b)
      (:action off :parameters (?x) :precondition (lit ?x) :effect (not (lit ?x))))"""
    dom = parse_domain(text)
    problem = make_problem(dom, {}, {("lit", "a"), ("lit", "b")}, set(), goal_negative={("lit", "a"), ("lit", "b")})
    result = search(ground(dom, problem))
    assert (result.length, result.count) == (2, 2)
    assert reference_walk_count(dom, problem, 3) == (2, 2)
    stuck = make_problem(dom, {}, {("on",)}, set(), goal_negative={("on",)})
    with pytest.raises(UnreachableGoalError, match=r"no action can delete.*\(on\)"):
        search(ground(dom, stuck))


def test_skeleton_array_and_cap(domain):
    result = search(ground(domain, set_table_problem(domain, 4)))
    arr = result.skeleton_array(5)
    assert arr.shape == (5, 16)
    names = [tuple(result.task.actions[a] for a in row) for row in arr]
    assert names == list(result.skeletons(5))
    assert list(result.skeletons(0)) == []


def test_multi_word_states_with_symmetry(domain):
    """Over 64 facts (two uint64 words): 70 static marks (one class of 70 interchangeable numbers) plus set-table."""
    text = (DOMAINS / "set_table.pddl").read_text()
    text = text.replace("(:types location object)", "(:types location object num)")
    text = text.replace("(human-carry ?x - object)", "(human-carry ?x - object)\n    (mark ?n - num)")
    big = parse_domain(text)
    nums = {f"n{i:02d}": "num" for i in range(70)}
    base = set_table_problem(domain, 3, at="big_shelf")
    init = set(base.init) | {("mark", n) for n in nums}
    objects = {o: t for o, t in base.objects.items() if t == "object" and o in {n for n, _ in SHELVES[:3]}}
    problem = make_problem(big, {**objects, **nums}, init, base.goal_pos)
    task = ground(big, problem)
    assert task.n_words == 2
    expected = reference_walk_count(big, problem, 12)
    for symmetry in (True, False):
        result = search(task, symmetry=symmetry)
        assert (result.length, result.count) == expected == (11, 2)
        assert len(set(result.skeletons())) == 2


def reference_bfs_paths(domain, problem):
    """Every shortest path by a frozenset BFS that keeps all shortest-path parents (no bit masks, no symmetry)."""
    actions = reference_actions(domain, problem)
    start = frozenset(problem.init)
    depth, parents, layer, goals, d = {start: 0}, {start: []}, [start], [], 0
    while layer and not goals:
        d += 1
        nxt = []
        for s in layer:
            for act in actions:
                t = reference_step(s, act)
                if t is None:
                    continue
                if t not in depth:
                    depth[t], parents[t] = d, [(s, act[0])]
                    nxt.append(t)
                elif depth[t] == d:
                    parents[t].append((s, act[0]))
        goals = [t for t in nxt if reference_is_goal(problem, t)]
        layer = nxt
    paths = []

    def back(state, suffix):
        if state == start:
            paths.append(tuple(reversed(suffix)))
        for p, name in parents[state]:
            back(p, suffix + [name])

    for g in goals:
        back(g, [])
    return d, sorted(paths)


@pytest.mark.parametrize("k, at, human", [(4, None, ()), (5, "big_shelf", ("cup_red", "plate_red"))])
def test_skeleton_lists_equal_reference_bfs(domain, k, at, human):
    problem = set_table_problem(domain, k, at=at, human=human)
    length, paths = reference_bfs_paths(domain, problem)
    result = search(ground(domain, problem))
    assert result.length == length
    assert list(result.skeletons()) == paths  # same skeletons, same (lexicographic) order


def test_symmetric_start_in_an_asymmetric_task(domain):
    """The task is grounded from an init where the cups differ; a later start makes them interchangeable."""
    objs = {"cup_red": "object", "cup_green": "object", "plate_red": "object"}
    goal = {("on", o, "table") for o in objs} | {("agent-at", "table")}
    init = {("agent-free",), ("on", "cup_red", "small_shelf"), ("on", "cup_green", "big_shelf"), ("on", "plate_red", "big_shelf")}
    task = ground(domain, make_problem(domain, objs, init, goal))
    start = {("agent-free",), ("agent-at", "table"), ("on", "cup_red", "small_shelf"), ("on", "cup_green", "small_shelf"), ("on", "plate_red", "big_shelf")}
    expected = reference_walk_count(domain, make_problem(domain, objs, start, goal), 12)
    for symmetry in (True, False):
        result = search(task, start=start, symmetry=symmetry)
        assert (result.length, result.count) == expected == (12, 6)
        assert len(set(result.skeletons())) == 6


def _random_domain(rng, n_facts, n_actions, durative):
    facts = [f"f{i}" for i in range(n_facts)]
    kind = ":durative-action" if durative else ":action"
    parts = [f"(define (domain rnd) (:predicates {' '.join(f'({f})' for f in facts)})"]
    for a in range(n_actions):
        roles = rng.choice(5, size=n_facts, p=[0.55, 0.1, 0.08, 0.17, 0.1])  # none, pre+, pre-, add, del
        pre = [f"({f})" for f, r in zip(facts, roles) if r == 1] + [f"(not ({f}))" for f, r in zip(facts, roles) if r == 2]
        eff = [f"({f})" for f, r in zip(facts, roles) if r == 3] + [f"(not ({f}))" for f, r in zip(facts, roles) if r == 4]
        duration = f":duration (= ?duration {int(rng.integers(1, 4))})" if durative else ""
        parts.append(f"({kind} a{a} :parameters () {duration} :precondition (and {' '.join(pre)}) :effect (and {' '.join(eff)}))")
    return parse_domain(" ".join(parts).replace(":precondition", ":condition" if durative else ":precondition") + ")"), facts


@pytest.mark.parametrize("seed", range(24))
def test_random_propositional_tasks_match_reference(seed):
    rng = np.random.default_rng(seed)
    durative = seed % 2 == 1
    dom, facts = _random_domain(rng, 7, 10, durative)
    init = {(f,) for f in facts if rng.random() < 0.3}
    goal = {(f,) for f in facts if (f,) not in init and rng.random() < 0.6}
    goal_neg = {f for f in sorted(init) if rng.random() < 0.3}
    problem = make_problem(dom, {}, init, goal, goal_negative=goal_neg)
    task = ground(dom, problem)
    n_states = 2 ** len(facts)  # a shortest path visits each state at most once
    length, count = reference_walk_count(dom, problem, n_states)
    mode = "dijkstra" if durative else "bfs"
    try:
        result = search(task, mode)
    except UnreachableGoalError:
        assert count == 0
        return
    if durative:
        assert (result.cost, result.length, result.count) == reference_min_cost_count(dom, problem, 3 * n_states)
    else:
        assert (result.length, result.count) == (length, count)
    assert search(task, mode, heuristic=True).count == result.count
    assert len(set(result.skeletons())) == result.count


@pytest.mark.parametrize("seed", range(6))
def test_random_set_table_states_match_reference(domain, seed):
    rng = np.random.default_rng(100 + seed)
    k = int(rng.integers(2, 5))
    names = ["cup_red", "cup_green", "cup_blue", "plate_red"][:k]
    places = ["table", "small_shelf", "big_shelf"]
    init = {("agent-free",)} | {("on", n, str(rng.choice(places[1:] if i < 2 else places))) for i, n in enumerate(names)}
    if rng.random() < 0.7:
        init.add(("agent-at", str(rng.choice(places))))
    goal = {("on", n, "table") for n in names} | {("agent-at", str(rng.choice(places)))}
    problem = make_problem(domain, {n: "object" for n in names}, init, goal)
    expected = reference_walk_count(domain, problem, 4 * k + 2)
    task = ground(domain, problem)
    for symmetry in (True, False):
        result = search(task, symmetry=symmetry)
        assert (result.length, result.count) == expected
        assert len(set(result.skeletons())) == result.count
