"""Random skeleton NLPs (lgpjax.lgp.instances): the shapes their docstrings promise, determinism, clear placement.

Promised: a skeleton of ``k`` pick-and-place pairs (``move S, pick X S, move D, place X D``,
``S != D``, plus an optional final move) at move 30 / pick 5 / place 5 steps has ``T = 70 k``
(+30); the NLP holds the robot on the limit circle through each pick / place; the discs are
the 5 furniture / chair discs plus one human disc (r 0.2) per requested kind: ``static``
(no window), ``window`` (20..80 steps), ``moving`` (one centre per step 0..T, walking at 1 m/s
between two free points); a random start is at least 0.1 m clear of every static disc.
"""

from __future__ import annotations

import numpy as np
import pytest

import nlp_reference as ref
from lgpjax.errors import LgpjaxError
from lgpjax.lgp import instances
from lgpjax.nlp.io import problem_to_json
from lgpjax.geometry.scene import HUMAN_RADIUS, reference_scene

SCENE = reference_scene()
FURNITURE = SCENE.static_obstacles()  # [5, 3]: table, two shelves, two chairs


def humans_of(p):
    return [o for o in p.obstacles if o.name is not None and o.name.startswith("human")]


def kind_of(o) -> str:
    return "moving" if o.centers is not None else ("window" if o.window is not None else "static")


def check_instance(p, n_objects: int, final_move: bool, kinds) -> None:
    assert p.T == 70 * n_objects + (30 if final_move else 0)
    # furniture first, unchanged, then one named human disc per kind
    furniture = p.obstacles[: len(FURNITURE)]
    np.testing.assert_allclose([(*o.center, o.radius) for o in furniture], FURNITURE)
    humans = humans_of(p)
    assert len(p.obstacles) == len(FURNITURE) + len(kinds) == len(FURNITURE) + len(humans)
    assert [kind_of(h) for h in humans] == list(kinds)
    assert all(h.radius == HUMAN_RADIUS for h in humans)
    # waypoints: (30, 35), (65, 70) per pair, shifted by 70; the final move ends at T
    want = [(70 * k + 30, 70 * k + 35) for k in range(n_objects)]
    want = [pair for k in range(n_objects) for pair in (want[k], (70 * k + 65, 70 * k + 70))]
    if final_move:
        want.append((p.T, None))
    assert [(w.t, w.t_end) for w in p.waypoints] == want
    limits = {loc.name: (loc.center, loc.limit_radius) for loc in SCENE.locations}
    for w in p.waypoints:
        assert any(np.allclose(w.center, c) and w.radius == r for c, r in limits.values())
    path = np.vstack([p.x0, p.init])  # the initial path meets every equality
    for s, h in ref.equalities(p, path).items():
        assert abs(h) < 1e-9, s
    for h in humans:
        points = [h.center] if h.centers is None else [h.centers[0], h.centers[-1]]
        for point in points:  # standing (or walking from / to) clear of the furniture
            gaps = np.hypot(*(np.asarray(point) - FURNITURE[:, :2]).T) - FURNITURE[:, 2] - h.radius
            assert gaps.min() > 0, (p.id, h.name, gaps.min())
        if h.window is not None:
            a, b = h.window
            assert 0 <= a < b <= p.T and 20 <= b - a <= 80
        if h.centers is not None:
            check_walk(np.asarray(h.centers), p.T)
    standing = [(np.asarray(o.center), o.radius) for o in p.obstacles if o.centers is None]
    for c, r in standing:  # the random start is 0.1 m clear of every static disc
        assert np.hypot(*(np.asarray(p.x0) - c)) >= r + p.robot_radius + 0.1 - 1e-12


def check_walk(centers: np.ndarray, T: int) -> None:
    """``[T + 1, 2]``: stands, walks straight at a constant speed of about 1 m/s (0.1 m a step), stands."""
    assert centers.shape == (T + 1, 2)
    steps = np.diff(centers, axis=0)
    moving = np.hypot(*steps.T) > 1e-12
    idx = np.flatnonzero(moving)
    if idx.size == 0:
        return
    assert np.all(moving[idx[0] : idx[-1] + 1])  # one walk, no pause
    np.testing.assert_allclose(steps[idx], np.broadcast_to(steps[idx[0]], steps[idx].shape), atol=1e-12)
    length = np.hypot(*(centers[-1] - centers[0]))
    speed = np.hypot(*steps[idx[0]]) / 0.1
    if length >= 1.0:
        assert speed == pytest.approx(1.0, rel=0.06)
    else:
        assert speed <= 1.5


@pytest.mark.parametrize("n_objects, final_move", [(1, False), (1, True), (2, True), (3, False)])
def test_random_instances_have_the_promised_shape(n_objects, final_move):
    rng = np.random.default_rng(10 * n_objects + final_move)
    for kinds in (("static",), ("window",), ("moving",), ("static", "window", "moving"), ("moving", "static")):
        p = instances.random_instance(rng, n_objects=n_objects, humans=kinds, final_move=final_move)
        check_instance(p, n_objects, final_move, kinds)


def test_random_skeletons_pair_pick_and_place_between_distinct_locations():
    rng = np.random.default_rng(3)
    for k in (1, 4, 10):
        for final in (False, True):
            sk = instances.random_skeleton(rng, k, SCENE, final_move=final)
            assert len(sk) == 4 * k + final
            objects = [a[1] for a in sk[:4 * k] if a[0] == "pick"]
            assert len(set(objects)) == k
            for i in range(k):
                (m1, s), (pk, x, s2), (m2, d), (pl, x2, d2) = sk[4 * i : 4 * i + 4]
                assert (m1, pk, m2, pl) == ("move", "pick", "move", "place")
                assert s == s2 and d == d2 and x == x2 and s != d
            if final:
                assert sk[-1][0] == "move" and sk[-1][1] != sk[-2][-1]
    for bad in (0, 11):
        with pytest.raises(LgpjaxError, match="n_objects"):
            instances.random_skeleton(rng, bad, SCENE)


def test_window_humans_stand_on_the_route():
    """A windowed human stands in the gap between the limit circles of two consecutive destinations, within
    0.15 m of the straight line, whenever the route has a table-shelf leg (a shelf-to-shelf leg passes through
    the table, so its gap has no free middle: there the human is put at a random free point instead)."""
    rng = np.random.default_rng(4)
    table = np.asarray(SCENE.location("table").center)
    checked = 0
    for _ in range(20):
        p = instances.random_instance(rng, n_objects=1, humans=("window",), final_move=True)
        (h,) = humans_of(p)
        legs = [(np.asarray(a.center), np.asarray(b.center), a.radius, b.radius)
                for a, b in zip(p.waypoints[:-1], p.waypoints[1:]) if a.center != b.center]
        if not any(np.allclose(ca, table) or np.allclose(cb, table) for ca, cb, _, _ in legs):
            continue
        checked += 1
        on_route = False
        for ca, cb, ra, rb in legs:
            u = (cb - ca) / np.linalg.norm(cb - ca)
            rel = np.asarray(h.center) - ca
            along, across = rel @ u, abs(rel @ np.array([-u[1], u[0]]))
            on_route |= bool(ra <= along <= np.linalg.norm(cb - ca) - rb and across <= 0.15 + 1e-9)
        assert on_route, (p.id, h.center)
    assert checked >= 8


def test_the_generators_are_deterministic_by_seed():
    def dump(problems):
        return [problem_to_json(p) for p in problems]

    assert dump(instances.example_problems(4, seed=7)) == dump(instances.example_problems(4, seed=7))
    assert dump(instances.example_problems(4, seed=7)) != dump(instances.example_problems(4, seed=8))
    assert dump(instances.mixed_batch_problems(3, seed=2)) == dump(instances.mixed_batch_problems(5, seed=2)[:3])
    assert dump([instances.single_benchmark_problem(1)]) == dump([instances.single_benchmark_problem(1)])
    a = instances.random_instance(np.random.default_rng(5), n_objects=2, humans=("moving", "window"))
    b = instances.random_instance(np.random.default_rng(5), n_objects=2, humans=("moving", "window"))
    assert problem_to_json(a) == problem_to_json(b)


def test_example_single_and_mixed_sets_have_their_documented_sizes():
    examples = instances.example_problems(12, seed=3, disc_kinds=("window", "moving"))
    assert [p.id for p in examples] == [f"example-3-{k}" for k in range(12)]
    for p in examples:
        humans = humans_of(p)
        assert 1 <= len(humans) <= 3 and {kind_of(h) for h in humans} <= {"window", "moving"}
        assert p.T in {70 * k + f for k in range(1, 5) for f in (0, 30)}
    single = instances.single_benchmark_problem(0, disc_kinds=("static", "moving"))
    assert single.T == 450 and single.x0 == SCENE.robot_start
    assert [kind_of(h) for h in humans_of(single)] == ["static", "moving", "static"]
    assert len(single.obstacles) == 8 and len(single.waypoints) == 13  # 6 pairs of (move + hold) + the final move
    mixed = instances.mixed_batch_problems(16, seed=1, disc_kinds=("static", "window"))
    assert all(70 <= p.T <= 450 and 2 <= len(humans_of(p)) <= 4 for p in mixed)
    assert len({p.T for p in mixed}) >= 4
    with pytest.raises(LgpjaxError, match=">= 1"):
        instances.example_problems(0)
    with pytest.raises(LgpjaxError, match="unknown human disc kind 'sitting'"):
        instances.random_instance(np.random.default_rng(0), n_objects=1, humans=("sitting",))


def test_walking_path_follows_its_definition():
    a, b = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    path = instances.walking_path(a, b, t_start=3, T=20)
    assert path.shape == (21, 2)
    np.testing.assert_allclose(path[:4], 0.0)  # stands at a until step 3
    np.testing.assert_allclose(path[3:14, 0], np.linspace(0.0, 1.0, 11))  # 1 m at 0.1 m a step
    np.testing.assert_allclose(path[13:], np.broadcast_to(b, (8, 2)))  # then stands at b


def test_the_infeasible_instance_has_no_feasible_point():
    p = instances.infeasible_problem(T=40)
    rng = np.random.default_rng(6)
    center, radius = np.asarray(p.waypoints[0].center), p.waypoints[0].radius
    for k in range(20):
        traj = ref.random_trajectory(rng, p)
        if k % 2:  # end exactly on the goal circle
            angle = rng.uniform(0, 2 * np.pi)
            traj[-1] = center + radius * np.array([np.cos(angle), np.sin(angle)])
        assert ref.max_violation(p, traj) >= 0.25 - 1e-12
