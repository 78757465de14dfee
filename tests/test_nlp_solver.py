"""The batched AL Newton solver (lgpjax.nlp.solver) on hand-checkable instances vs independent numpy references."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from lgpjax.errors import ConfigError
from lgpjax.nlp import solver
from lgpjax.nlp.batch import build_batch
from lgpjax.nlp.problem import NLPProblem, Obstacle, Waypoint, Weights
from lgpjax.nlp.solver import SolverOptions, solve, solve_problems

OPTS = SolverOptions(step_multiple=32)


# --- plain numpy reference of issue 3's NLP ------------------------------------------------


def np_distance(prob: NLPProblem, X: np.ndarray) -> np.ndarray:
    if not prob.obstacles:
        return np.full(len(X), np.inf)
    c = np.array([o.center for o in prob.obstacles])
    r = np.array([o.radius for o in prob.obstacles])
    d = np.linalg.norm(X[:, None, :] - c[None], axis=-1) - r - prob.robot_radius
    g = prob.weights.gamma
    return -np.log(np.sum(np.exp(-g * d), axis=1)) / g


def np_cost(prob: NLPProblem, X: np.ndarray) -> float:
    x0 = np.asarray(prob.x0, float)
    ext = np.vstack([x0, x0, X])
    w, dt = prob.weights, prob.dt
    acc = ext[2:] - 2 * ext[1:-1] + ext[:-2]
    vel = ext[2:] - ext[1:-1]
    f = w.acceleration * dt * np.sum(acc**2) / dt**4 + w.velocity * dt * np.sum(vel**2) / dt**2
    return float(f + w.obstacle * dt * np.sum(np.exp(-w.alpha * np_distance(prob, X))))


def np_h(prob: NLPProblem, X: np.ndarray) -> np.ndarray:
    return np.array([np.linalg.norm(X[wp.t - 1] - np.asarray(wp.center)) - wp.radius for wp in prob.waypoints])


def np_g(prob: NLPProblem, X: np.ndarray) -> np.ndarray:
    return prob.margin - np_distance(prob, X)


def fd_gradient(fn, X: np.ndarray, h: float = 1e-6) -> np.ndarray:
    grad = np.zeros(X.size)
    flat = X.ravel()
    for i in range(X.size):
        e = np.zeros(X.size)
        e[i] = h
        grad[i] = (fn((flat + e).reshape(X.shape)) - fn((flat - e).reshape(X.shape))) / (2 * h)
    return grad


def min_accel_on_circle(prob: NLPProblem) -> tuple[float, np.ndarray]:
    """Dense reference without obstacles, one goal circle at T: min over the goal angle of the
    equality-constrained least squares (x_T fixed on the circle), by grid + golden section."""
    T = prob.T
    (wp,) = prob.waypoints
    c, r = np.asarray(wp.center), wp.radius
    base = np.zeros((T, 2))

    def res(X):
        x0 = np.asarray(prob.x0, float)
        ext = np.vstack([x0, x0, X])
        w, dt = prob.weights, prob.dt
        acc = np.sqrt(w.acceleration * dt) / dt**2 * (ext[2:] - 2 * ext[1:-1] + ext[:-2])
        vel = np.sqrt(w.velocity * dt) / dt * (ext[2:] - ext[1:-1])
        return np.concatenate([acc.ravel(), vel.ravel()])

    r0 = res(base)
    M = np.stack([res(e.reshape(T, 2)) - r0 for e in np.eye(2 * T)], axis=1)  # linear map
    free, fixed = M[:, : 2 * (T - 1)], M[:, 2 * (T - 1) :]

    def best(theta):
        q = c + r * np.array([np.cos(theta), np.sin(theta)])
        z, *_ = np.linalg.lstsq(free, -(r0 + fixed @ q), rcond=None)
        X = np.vstack([z.reshape(T - 1, 2), q])
        return np.sum(res(X) ** 2), X

    grid = np.linspace(0, 2 * np.pi, 721)
    k = int(np.argmin([best(t)[0] for t in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, 720)]
    for _ in range(80):
        m1, m2 = lo + (hi - lo) * 0.382, lo + (hi - lo) * 0.618
        if best(m1)[0] < best(m2)[0]:
            hi = m2
        else:
            lo = m1
    return best(0.5 * (lo + hi))


# --- instances -----------------------------------------------------------------------------


def corridor_problem(pid: str = "corridor", T: int = 40, w_obs: float = 1e3) -> NLPProblem:
    return NLPProblem(
        pid,
        (0.0, -1.5),
        T,
        (Waypoint(T // 2, (1.6, 0.2), 0.6), Waypoint(T, (-1.2, 1.3), 0.5)),
        (Obstacle((0.0, 0.0), 0.8), Obstacle((1.1, -1.0), 0.25), Obstacle((-1.0, -0.6), 0.3), Obstacle((0.3, 1.5), 0.3)),
        weights=Weights(obstacle=w_obs),
    )


def small_problems() -> list[NLPProblem]:
    rng = np.random.default_rng(0)
    out = [corridor_problem("c40"), corridor_problem("c31", T=31), corridor_problem("c50", T=50)]
    for i in range(3):
        p = corridor_problem(f"shift{i}", T=int(rng.integers(25, 60)))
        out.append(dataclasses.replace(p, x0=tuple(np.asarray(p.x0) + rng.uniform(-0.3, 0.3, 2))))
    return out


# --- tests ---------------------------------------------------------------------------------


def test_no_obstacles_one_goal_matches_dense_reference():
    prob = NLPProblem("free", (0.3, -1.0), 30, (Waypoint(30, (1.0, 1.5), 0.6),), (), weights=Weights(velocity=0.5))
    (sol,) = solve_problems([prob], OPTS)
    ref_cost, ref_X = min_accel_on_circle(prob)
    assert sol.status == "solved" and sol.feasible
    assert sol.max_violation <= 1e-4
    assert sol.cost == pytest.approx(ref_cost, rel=2e-4)
    assert sol.cost == pytest.approx(np_cost(prob, sol.trajectory[1:]), rel=1e-10)
    np.testing.assert_allclose(sol.trajectory[1:], ref_X, atol=5e-3)
    np.testing.assert_array_equal(sol.trajectory[0], prob.x0)


@pytest.mark.parametrize("w_obs", [1e3, 1.0])
def test_kkt_stationarity_with_obstacles(w_obs):
    """grad f + sum lam_k grad h_k + sum lam_s grad g_s = 0 (numpy finite differences), lam_s >= 0, complementarity.

    The straight path crosses the table; with w_obs = 1 the potential is too weak to keep
    the path off it, so inequalities are active."""
    prob = NLPProblem(
        f"across-{w_obs}",
        (0.05, -1.5),
        40,
        (Waypoint(40, (0.0, 1.7), 0.3),),
        (Obstacle((0.0, 0.0), 0.8), Obstacle((1.2, 0.9), 0.25)),
        weights=Weights(obstacle=w_obs),
    )
    batch = build_batch([prob], step_multiple=32)
    out = jax.device_get(solve(batch, OPTS))
    T = prob.T
    X = np.asarray(out.x[0, :T])
    assert solver.STATUS_NAMES[int(out.status[0])] == "solved"
    lam_eq = np.asarray(out.lam_eq[0, : len(prob.waypoints)])
    lam_in = np.asarray(out.lam_in[0, :T])
    if w_obs == 1.0:
        assert np.sum(lam_in > 1e-6) >= 1  # inequality constraints are active
    assert np.all(lam_in >= 0)
    g = np_g(prob, X)
    assert np.max(g) <= 1e-3 and np.max(np.abs(np_h(prob, X))) <= 1e-3
    assert np.max(np.abs(lam_in * g)) <= 1e-3 * max(1.0, lam_in.max())
    grad_f = fd_gradient(lambda Y: np_cost(prob, Y), X)
    grad_L = grad_f.copy()
    for k in range(len(prob.waypoints)):
        grad_L += lam_eq[k] * fd_gradient(lambda Y, k=k: np_h(prob, Y)[k], X)
    for s in np.nonzero(lam_in)[0]:
        grad_L += lam_in[s] * fd_gradient(lambda Y, s=s: np_g(prob, Y)[s], X)
    assert np.max(np.abs(grad_L)) <= 1e-2 * np.max(np.abs(grad_f))


def test_batched_equals_one_by_one():
    problems = small_problems()
    together = solve_problems(problems, OPTS)
    for prob, sol in zip(problems, together):
        (alone,) = solve_problems([prob], OPTS)
        assert alone.id == sol.id == prob.id
        assert alone.status == sol.status
        assert alone.iterations == sol.iterations
        assert alone.cost == pytest.approx(sol.cost, rel=1e-9)
        np.testing.assert_allclose(alone.trajectory, sol.trajectory, atol=1e-9)


def test_compaction_gives_the_uncompacted_results():
    problems = small_problems()
    plain = solve_problems(problems, dataclasses.replace(OPTS, chunk_iterations=None))
    # chunks of 3 steps: each batch shrinks (to 4, 2, 1 lanes) as its problems stop
    chunked = solve_problems(problems, dataclasses.replace(OPTS, chunk_iterations=3))
    assert len({sol.iterations for sol in plain}) > 2
    for a, b in zip(plain, chunked):
        assert a.id == b.id
        assert a.status == b.status
        # XLA's CPU code for another batch width may round differently (FMA contraction,
        # fusion), which can move an inner-loop stop (a 1e-10 relative decrease test) by
        # a step at a converged point; the solutions agree to rounding
        assert abs(a.iterations - b.iterations) <= 2
        assert a.cost == pytest.approx(b.cost, rel=1e-9)
        np.testing.assert_allclose(a.trajectory, b.trajectory, atol=1e-8)


def test_goal_inside_obstacle_is_infeasible_never_solved():
    table = Obstacle((0.0, 0.0), 0.8)
    bad = NLPProblem("bad", (0.0, -1.5), 40, (Waypoint(40, (0.0, 0.0), 0.5),), (table,))
    good = dataclasses.replace(bad, id="good", waypoints=(Waypoint(40, (0.0, 0.0), 1.0),))
    sol_bad, sol_good = solve_problems([bad, good], OPTS)
    assert sol_bad.status == "infeasible" and not sol_bad.feasible
    assert sol_bad.max_violation > 0.1  # the circle is 0.4 m inside the inflated disc
    assert sol_good.status == "solved" and sol_good.feasible


def test_second_call_with_the_same_bucket_does_not_recompile():
    problems = small_problems()
    solve_problems(problems[:2], OPTS)
    before = solver.solve_bucket_count()
    shifted = [dataclasses.replace(p, id=p.id + "-b", x0=(p.x0[0] + 0.05, p.x0[1])) for p in problems[:2]]
    solve_problems(shifted, OPTS)
    assert solver.solve_bucket_count() == before


def test_float32_agrees_with_float64():
    problems = small_problems()[:3]
    s64 = solve_problems(problems, OPTS)
    s32 = solve_problems(problems, dataclasses.replace(OPTS, dtype="float32"))
    for a, b in zip(s64, s32):
        assert b.feasible and b.max_violation <= 1e-3
        assert b.cost == pytest.approx(a.cost, rel=1e-2)


@pytest.mark.parametrize("hessian", ["newton", "gauss_newton"])
def test_other_hessian_models_reach_the_same_solution(hessian):
    prob = corridor_problem(T=40)
    (a,) = solve_problems([prob], OPTS)
    (b,) = solve_problems([prob], dataclasses.replace(OPTS, hessian=hessian, outer_iterations=30))
    assert b.feasible
    assert b.cost == pytest.approx(a.cost, rel=2e-3)


def test_padded_steps_do_not_change_the_solution():
    prob = corridor_problem(T=40)
    (a,) = solve_problems([prob], OPTS)
    (b,) = solve_problems([prob], dataclasses.replace(OPTS, step_multiple=64))
    assert a.cost == pytest.approx(b.cost, rel=1e-6)
    np.testing.assert_allclose(a.trajectory, b.trajectory, atol=1e-5)


@pytest.mark.parametrize(
    "field, value",
    [("dtype", "float16"), ("block_size", 3), ("linear_solver", "dense"), ("violation_target", 2.0), ("block_size", 1), ("hessian", "bfgs"), ("tol", 0.0), ("outer_iterations", 0), ("chunk_iterations", 0)],
)
def test_bad_options_are_config_errors(field, value):
    with pytest.raises(ConfigError, match=field):
        SolverOptions(**{field: value})
