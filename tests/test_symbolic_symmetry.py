"""Object symmetries: detection and the canonical form, checked against explicit permutations."""

from __future__ import annotations

import numpy as np
import pytest

from lgpjax.paths import configs_dir
from lgpjax.symbolic import ground, load_domain, load_problem, make_problem
from lgpjax.symbolic.symmetry import canonicalize, find_symmetry, symmetric_layout


@pytest.fixture(scope="module")
def task():
    domain = load_domain(configs_dir() / "domains" / "set_table.pddl")
    return ground(domain, load_problem(configs_dir() / "problems" / "set_table_7.pddl", domain))


def test_classes_are_the_objects_sharing_shelf_and_goal(task):
    sym = find_symmetry(task, task.init)
    assert set(sym.classes) == {("bowl", "cup_blue", "cup_green", "cup_red"), ("plate_blue", "plate_green", "plate_red")}
    assert sym.group_order == 24 * 6


def test_no_symmetry_when_objects_differ():
    domain = load_domain(configs_dir() / "domains" / "set_table.pddl")
    problem = make_problem(
        domain,
        {"cup_red": "object", "cup_green": "object"},
        {("on", "cup_red", "small_shelf"), ("on", "cup_green", "big_shelf"), ("agent-free",)},
        {("on", "cup_red", "table"), ("on", "cup_green", "table")},
    )
    t = ground(domain, problem)
    assert find_symmetry(t, t.init) is None


def _permute(state, mapping):
    return frozenset(tuple(mapping.get(p, p) for p in f) for f in state)


def test_canonical_form_is_a_complete_orbit_invariant(task):
    """Random reachable-looking states: canon(pi s) == canon(s) for every permutation pi inside the classes,
    canon(s) is itself a permutation image of s, and states from different orbits get different forms."""
    sym = find_symmetry(task, task.init)
    canon = symmetric_layout(task, sym)
    rng = np.random.default_rng(0)
    objects = [o for c in sym.classes for o in c]
    places = ["table", "small_shelf", "big_shelf"]

    def random_state():
        carried = rng.choice(objects + [None] * 3)
        facts = {("agent-at", str(rng.choice(places)))}
        for o in objects:
            if o == carried:
                facts.add(("agent-carry", o))
            else:
                facts.add(("on", o, str(rng.choice(places))))
        facts.add(("agent-free",) if carried is None else ("agent-avoid-human",))
        return frozenset(facts)

    def form(state):
        words = canon.layout.encode(task.mask(state))[None, :]
        return canonicalize(canon, words)[0].tobytes()

    def orbit_signature(state):
        """Per class, the sorted multiset of each member's fact pattern (a direct orbit invariant)."""
        out = []
        for cls in sym.classes:
            pats = sorted(tuple(sorted(tuple("X" if p == o else p for p in f) for f in state if o in f[1:])) for o in cls)
            out.append(tuple(pats))
        rest = tuple(sorted(f for f in state if not set(f[1:]) & set(objects)))
        return tuple(out), rest

    seen: dict = {}
    for _ in range(200):
        s = random_state()
        mapping = {}
        for cls in sym.classes:
            perm = rng.permutation(len(cls))
            mapping.update({cls[i]: cls[j] for i, j in enumerate(perm)})
        assert form(_permute(s, mapping)) == form(s)
        sig = orbit_signature(s)
        words = canonicalize(canon, canon.layout.encode(task.mask(s))[None, :])[0]
        decoded = frozenset(
            f for i, f in enumerate(task.facts) if int(words[canon.layout.position[i] // 64]) >> int(canon.layout.position[i] % 64) & 1
        )
        assert orbit_signature(decoded) == sig  # the canonical state is in the orbit of s
        if form(s) in seen:
            assert seen[form(s)] == sig  # same canonical form only within one orbit
        seen[form(s)] = sig
    assert len(seen) > 100


def test_auto_symmetry_depends_on_group_order(task):
    from lgpjax.symbolic import search

    big = search(task)
    assert big.symmetry_classes and big.n_settled < 2000  # 144 symmetries: orbit search
    assert big.n_dag_nodes == search(task, symmetry=False).n_dag_nodes  # same real DAG
    domain = task.domain
    small = ground(domain, load_problem(configs_dir() / "problems" / "set_table_4.pddl", domain))
    assert search(small).symmetry_classes == ()  # 4 symmetries: plain search
    assert search(small, symmetry=True).symmetry_classes != ()
