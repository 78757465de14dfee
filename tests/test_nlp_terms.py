"""The NLP's terms (lgpjax.nlp.terms through padded batches) and the IPOPT backend's evaluation vs plain numpy.

The reference is the numpy transcription in ``nlp_reference`` (written from the formulation:
isometric obstacle term, soft-min over the discs present at each step, holds, ``x_prev``).
"""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest

import nlp_reference as ref
from lgpjax.errors import LgpjaxError
from lgpjax.lgp import instances
from lgpjax.nlp import (
    Bucket,
    NLPProblem,
    Obstacle,
    Waypoint,
    Weights,
    bucket_for,
    build_batch,
    initial_path,
    merge_buckets,
    ranking_costs,
    to_device,
)
from lgpjax.nlp import terms


@jax.jit
def _cost_and_violation(x, batch):
    return jax.vmap(terms.cost)(x, batch), jax.vmap(terms.max_violation)(x, batch)


def evaluate_batch(problems, trajectories, bucket, rng):
    """``(cost [N], violation [N])`` from terms via one padded float64 batch; padded steps hold garbage."""
    batch = build_batch(problems, bucket)
    S = batch.init.shape[1]
    x = rng.normal(0.0, 50.0, (len(problems), S, 2))  # padded steps: anything, they must not count
    for i, (p, traj) in enumerate(zip(problems, trajectories)):
        x[i, : p.T] = np.asarray(traj)[1:]
    with jax.enable_x64(True):
        c, v = _cost_and_violation(jax.numpy.asarray(x), to_device(batch))
        return np.asarray(c), np.asarray(v)


def _problems(seed: int):
    """Random problems of different T and disc layouts (static, windowed past T, moving, moving in a window, none)."""
    rng = np.random.default_rng(seed)
    specs = [
        dict(T=5, n_static=1, n_window=0, n_moving=0),
        dict(T=9, n_static=3, n_window=2, n_moving=1, x_prev=False),
        dict(T=13, n_static=0, n_window=1, n_moving=0, n_moving_window=1),
        dict(T=20, n_static=5, n_window=1, n_moving=2, n_moving_window=1, velocity=3.0),
        dict(T=7, n_static=0, n_window=0, n_moving=0),  # no disc at all
        dict(T=16, n_static=2, n_window=0, n_moving=0, gamma=0.5, alpha=0.3),
    ]
    problems = [ref.random_problem(rng, pid=f"p{k}", **spec) for k, spec in enumerate(specs)]
    trajectories = [ref.random_trajectory(rng, p) for p in problems]
    return problems, trajectories, rng


@pytest.mark.parametrize("seed", [0, 1])
def test_cost_and_violation_match_numpy_in_one_padded_bucket(seed):
    problems, trajectories, rng = _problems(seed)
    bucket = merge_buckets(bucket_for(problems, step_multiple=8), Bucket(24, 8, 4))
    cost, violation = evaluate_batch(problems, trajectories, bucket, rng)
    want_cost = np.array([ref.cost(p, x) for p, x in zip(problems, trajectories)])
    want_violation = np.array([ref.max_violation(p, x) for p, x in zip(problems, trajectories)])
    np.testing.assert_allclose(cost, want_cost, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(violation, want_violation, rtol=1e-11, atol=1e-12)
    assert np.all(want_violation > 0) and np.ptp(want_cost) > 0  # the random points are not trivially feasible


def test_padding_never_changes_a_term():
    """A problem alone in its smallest bucket, and in a big bucket beside the others: the same numbers."""
    problems, trajectories, rng = _problems(2)
    together = evaluate_batch(problems, trajectories, Bucket(64, 16, 4), rng)
    for i in (3, 5):  # static, windowed, moving and windowed-moving discs + velocity; small gamma and alpha
        p, x = problems[i], trajectories[i]
        alone = evaluate_batch([p], [x], bucket_for([p], step_multiple=1), rng)
        np.testing.assert_allclose([together[0][i], together[1][i]], [alone[0][0], alone[1][0]], rtol=1e-13, atol=1e-14)


def test_ipopt_evaluation_matches_numpy():
    ipopt = pytest.importorskip("lgpjax.nlp.ipopt")
    pytest.importorskip("casadi")
    problems, trajectories, _ = _problems(3)
    for p, x in zip(problems, trajectories):
        f, v = ipopt.evaluate_trajectory(p, x)
        assert f == pytest.approx(ref.cost(p, x), rel=1e-11, abs=1e-11), p.id
        assert v == pytest.approx(ref.max_violation(p, x), rel=1e-11, abs=1e-12), p.id
        f2, v2 = ipopt.evaluate_trajectory(p, x[1:])  # [T, 2] without x_0
        assert (f2, v2) == (f, v)


def _hand_problem(**changes) -> NLPProblem:
    """T = 3 from the origin; one disc at (1, 0), r 0.5, present at steps 1..2 only; rho 0.1; goal circle at step 3."""
    base = dict(
        id="hand", x0=(0.0, 0.0), T=3,
        waypoints=(Waypoint(3, (3.0, 0.0), 0.0),),
        obstacles=(Obstacle((1.0, 0.0), 0.5, window=(1, 2)),),
        dt=0.5, robot_radius=0.1, weights=Weights(acceleration=2.0, velocity=1.0, obstacle=4.0, alpha=1.0, gamma=60.0),
    )
    base.update(changes)
    return NLPProblem(**base)


def test_a_hand_computed_instance():
    """Worked by hand: x = (0,0), (1,0), (2,0), (3,0) at dt 0.5.

    acceleration: t=0: x_1 - 2x_0 + x_{-1} = (1,0) (x_{-1} = x_0), t=1, 2: 0 -> 2 * 0.5 * 1 / 0.5^4 = 16;
    velocity: 3 steps of length 1 -> 1 * 0.5 * 3 / 0.25 = 6;
    obstacle: t=0 has no disc (window 1..2) -> 0; t=1: d = |1-1| - 0.5 - 0.1 = -0.6, t=2: d = 1 - 0.6 = 0.4:
    4 * 0.5 * (e^0.6 + e^-0.4) / 0.25;
    violation: g_1 = 0.6 (inside), g_2 = -0.4, step 3 has no disc; h_3 = 0.
    """
    p = _hand_problem()
    x = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    want = 16.0 + 6.0 + 8.0 * (math.exp(0.6) + math.exp(-0.4))
    assert ref.cost(p, x) == pytest.approx(want, rel=1e-14)
    assert ref.max_violation(p, x) == pytest.approx(0.6, rel=1e-14)
    cost, violation = evaluate_batch([p], [x], Bucket(8, 8, 2), np.random.default_rng(0))
    assert cost[0] == pytest.approx(want, rel=1e-12)
    assert violation[0] == pytest.approx(0.6, rel=1e-12)
    # x_prev = (-1, 0): the robot was moving at 2 m/s, so the first acceleration vanishes: 16 -> 0
    moving = _hand_problem(x_prev=(-1.0, 0.0))
    cost, _ = evaluate_batch([moving], [x], Bucket(8, 8, 2), np.random.default_rng(0))
    assert cost[0] == pytest.approx(want - 16.0, rel=1e-12)


def test_masked_discs_are_excluded_exactly_even_with_a_tiny_gamma():
    """gamma = 0.01: a padded disc given any finite "far" distance would shift the soft-min by O(1/gamma)."""
    p = _hand_problem(weights=Weights(acceleration=2.0, velocity=1.0, obstacle=4.0, alpha=1.0, gamma=0.01))
    x = np.array([[0.0, 0.0], [1.0, 0.2], [2.0, 0.1], [3.0, 0.0]])
    for bucket in (Bucket(3, 1, 0), Bucket(8, 8, 2), Bucket(64, 16, 4)):
        cost, violation = evaluate_batch([p], [x], bucket, np.random.default_rng(1))
        assert cost[0] == pytest.approx(ref.cost(p, x), rel=1e-12), bucket
        assert violation[0] == pytest.approx(ref.max_violation(p, x), rel=1e-12), bucket


def test_windows_and_moving_discs_count_only_where_present():
    """A disc that sits on the path outside its window, or a walker that is elsewhere at that step, costs nothing."""
    x = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    on_path = _hand_problem(obstacles=(Obstacle((2.0, 0.0), 0.5, window=(0, 1)),))  # on x_2, but gone at step 2
    walker = _hand_problem(obstacles=(Obstacle.moving([[5.0, 5.0], [5.0, 5.0], [2.0, 0.0], [9.0, 9.0]], 0.5),))
    rng = np.random.default_rng(2)
    (c_on, c_walk), (v_on, v_walk) = evaluate_batch([on_path, walker], [x, x], Bucket(8, 8, 2), rng)
    assert v_on == pytest.approx(ref.max_violation(on_path, x), abs=1e-14) and v_on == 0.0
    assert v_walk == pytest.approx(0.6, rel=1e-12)  # the walker is on x_2 exactly at step 2
    assert c_on == pytest.approx(ref.cost(on_path, x), rel=1e-12)
    assert c_walk == pytest.approx(ref.cost(walker, x), rel=1e-12)


def test_holds_constrain_every_step_of_the_hold():
    p = _hand_problem(waypoints=(Waypoint(1, (0.0, 0.0), 1.0, t_end=2), Waypoint(3, (3.0, 0.0), 0.0)), obstacles=())
    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.3], [3.0, 0.0]])  # step 1 on the circle, step 2 0.3 m off
    cost, violation = evaluate_batch([p], [x], Bucket(8, 8, 2), np.random.default_rng(3))
    assert ref.max_violation(p, x) == pytest.approx(0.3, rel=1e-12)
    assert violation[0] == pytest.approx(0.3, rel=1e-12)
    assert cost[0] == pytest.approx(ref.cost(p, x), rel=1e-12)


def test_initial_path_follows_its_definition():
    """Straight segments to the nearest point of each circle, at constant speed; holds stay at that point."""
    p = _hand_problem(T=12, waypoints=(Waypoint(4, (2.0, 2.0), 1.0, t_end=6), Waypoint(12, (-2.0, 0.0), 0.5)))
    path = initial_path(p)
    p1 = np.array([2.0, 2.0]) - np.array([2.0, 2.0]) / np.hypot(2.0, 2.0)  # nearest point to x_0 on circle 1
    v = p1 - np.array([-2.0, 0.0])  # p2: the point of circle 2 nearest to p1
    p2 = np.array([-2.0, 0.0]) + 0.5 * v / np.linalg.norm(v)
    np.testing.assert_allclose(path[:4], np.outer(np.arange(1, 5) / 4, p1), atol=1e-12)
    np.testing.assert_allclose(path[3:6], np.tile(p1, (3, 1)), atol=1e-12)
    np.testing.assert_allclose(path[6:], p1 + np.outer(np.arange(1, 7) / 6, p2 - p1), atol=1e-12)


def test_ranking_costs_are_the_numpy_cost_of_the_initial_paths():
    rng = np.random.default_rng(5)
    problems = [instances.random_instance(rng, n_objects=1, humans=kinds, problem_id=f"r{k}")
                for k, kinds in enumerate([("static",), ("window", "moving"), ("moving",)])]
    problems.append(_hand_problem())  # no init: the default straight path
    got = ranking_costs(problems)
    want = [ref.cost(p, p.init if p.init is not None else initial_path(p)) for p in problems]
    np.testing.assert_allclose(got, want, rtol=1e-11)
    np.testing.assert_allclose(ranking_costs(problems, bucket=Bucket(128, 16, 2), batch_size=8), got, rtol=1e-13)


def test_ranking_costs_too_small_batch_is_a_project_error():
    with pytest.raises(LgpjaxError, match="batch_size"):
        ranking_costs([_hand_problem(id="a"), _hand_problem(id="b")], batch_size=1)
