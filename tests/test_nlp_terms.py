"""NLP terms (lgpjax.nlp.terms), the assembled Newton system and ranking costs vs plain numpy / finite differences."""

from __future__ import annotations

from dataclasses import replace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lgpjax.nlp import banded, solver, terms
from lgpjax.nlp.batch import ProblemError, build_batch
from lgpjax.nlp.problem import NLPProblem, Obstacle, Waypoint, Weights
from lgpjax.nlp.ranking import initial_path, ranking_costs


# --- plain numpy reference of issue 3's NLP -----------------------------------------------


def np_distance(prob: NLPProblem, X: np.ndarray, windows=None) -> np.ndarray:
    """Soft-min distance d(x_t), t = 1..T (inf when no obstacle is active)."""
    out = np.full(prob.T, np.inf)
    for t in range(1, prob.T + 1):
        ds = []
        for i, ob in enumerate(prob.obstacles):
            if windows is not None and not windows[i][0] <= t <= windows[i][1]:
                continue
            ds.append(np.hypot(*(X[t - 1] - np.asarray(ob.center))) - ob.radius - prob.robot_radius)
        if ds:
            ds = np.asarray(ds)
            out[t - 1] = -np.log(np.sum(np.exp(-prob.weights.gamma * ds))) / prob.weights.gamma
    return out


def np_cost(prob: NLPProblem, X: np.ndarray, windows=None) -> float:
    x0 = np.asarray(prob.x0, float)
    ext = np.vstack([x0, x0, X])
    acc = ext[2:] - 2 * ext[1:-1] + ext[:-2]
    vel = ext[2:] - ext[1:-1]
    w, dt = prob.weights, prob.dt
    f = w.acceleration * dt * np.sum(acc**2) / dt**4 + w.velocity * dt * np.sum(vel**2) / dt**2
    return float(f + w.obstacle * dt * np.sum(np.exp(-w.alpha * np_distance(prob, X, windows))))


def np_equalities(prob: NLPProblem, X: np.ndarray) -> np.ndarray:
    return np.array([np.hypot(*(X[wp.t - 1] - np.asarray(wp.center))) - wp.radius for wp in prob.waypoints])


def np_max_violation(prob: NLPProblem, X: np.ndarray, windows=None) -> float:
    g = prob.margin - np_distance(prob, X, windows)
    return float(max(np.max(np.abs(np_equalities(prob, X))), np.max(np.maximum(g, 0.0))))


def random_problem(rng: np.random.Generator, T: int, n_obs: int, n_wp: int, pid: str = "p") -> NLPProblem:
    obstacles = tuple(Obstacle(tuple(rng.uniform(-2, 2, 2)), float(rng.uniform(0.1, 0.6))) for _ in range(n_obs))
    ts = sorted(rng.choice(np.arange(1, T), size=n_wp - 1, replace=False).tolist()) + [T]
    waypoints = tuple(Waypoint(int(t), tuple(rng.uniform(-2, 2, 2)), float(rng.uniform(0.2, 1.0))) for t in ts)
    weights = Weights(acceleration=20.0, velocity=float(rng.uniform(0, 2)), obstacle=1e3, alpha=7.0, gamma=60.0)
    return NLPProblem(pid, tuple(rng.uniform(-2, 2, 2)), T, waypoints, obstacles, weights=weights, margin=0.02)


def one(batch, i=0):
    return jax.tree.map(lambda a: jnp.asarray(a[i]), batch)


@pytest.fixture(autouse=True)
def _x64():
    with jax.enable_x64(True):
        yield


# --- terms vs numpy -----------------------------------------------------------------------


def test_cost_distance_violation_match_numpy_with_padding_and_windows():
    rng = np.random.default_rng(0)
    problems = [random_problem(rng, T, n_obs, n_wp, f"p{T}") for T, n_obs, n_wp in [(23, 3, 2), (40, 5, 3), (7, 0, 1)]]
    windows = [[(1, 23), (5, 12), (30, 40)], [(1, 40)] * 5, []]
    batch = build_batch(problems, obstacle_windows=windows)
    assert batch.bucket.steps == 64
    cost = jax.jit(jax.vmap(lambda p, x: terms.cost(x, p)))
    viol = jax.jit(jax.vmap(lambda p, x: terms.max_violation(x, p)))
    dist = jax.jit(jax.vmap(lambda p, x: terms.smooth_distances(x, p)))
    X = batch.init + rng.normal(0, 0.3, batch.init.shape)
    f, v, d = (np.asarray(fn(solver.to_device(batch), jnp.asarray(X))) for fn in (cost, viol, dist))
    for i, (p, w) in enumerate(zip(problems, windows)):
        Xi = X[i, : p.T]
        assert f[i] == pytest.approx(np_cost(p, Xi, w), rel=1e-12)
        assert v[i] == pytest.approx(np_max_violation(p, Xi, w), rel=1e-12, abs=1e-14)
        ref = np_distance(p, Xi, w)
        finite = np.isfinite(ref)
        np.testing.assert_allclose(d[i, : p.T][finite], ref[finite], rtol=1e-12, atol=1e-12)
        assert np.all(d[i, : p.T][~finite] == terms.FAR)
    assert not np.isfinite(np_distance(problems[2], X[2, :7], windows[2])).any()  # the FAR branch is exercised


def test_soft_min_never_exceeds_true_min_and_is_nan_free():
    centers = jnp.array([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]])
    radii = jnp.array([0.3, 0.2, 0.1])
    rng = np.random.default_rng(1)
    for x in rng.uniform(-1, 2, (20, 2)):
        active = jnp.array([True, True, False])
        d = terms.smooth_distance(jnp.asarray(x), centers, radii, active, 0.1, 60.0)
        true = np.min(np.hypot(*(x[None] - np.asarray(centers[:2])).T) - np.asarray(radii[:2]) - 0.1)
        assert float(d) <= true + 1e-12
        assert float(d) >= true - np.log(2) / 60 - 1e-12
    # the robot exactly on an (inactive and an active) obstacle centre: finite value and gradient
    grad = jax.grad(terms.smooth_distance)(jnp.array([5.0, 5.0]), centers, radii, jnp.array([False, True, False]), 0.1, 60.0)
    assert np.all(np.isfinite(grad))
    g0 = jax.grad(terms.smooth_distance)(jnp.array([0.0, 0.0]), centers, radii, jnp.array([True, True, True]), 0.1, 60.0)
    assert np.all(np.isfinite(g0))
    none = terms.smooth_distance(jnp.array([0.0, 0.0]), centers, radii, jnp.zeros(3, bool), 0.1, 60.0)
    assert float(none) == pytest.approx(terms.FAR)


# --- Jacobians vs central finite differences ---------------------------------------------


def central_jacobian(fn, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    x = np.asarray(x, float)
    cols = []
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = h
        plus = np.asarray(fn(jnp.asarray((x.ravel() + e).reshape(x.shape))))
        minus = np.asarray(fn(jnp.asarray((x.ravel() - e).reshape(x.shape))))
        cols.append(((plus - minus) / (2 * h)).ravel())
    return np.stack(cols, axis=-1)


RESIDUALS = {
    "temporal": (lambda w: terms.temporal_residual(w, 447.2, 1.3), (3, 2)),
    "acceleration": (lambda w: terms.acceleration_residual(w[0], w[1], w[2], 447.2), (3, 2)),
    "velocity": (lambda w: terms.velocity_residual(w[0], w[1], 1.3), (2, 2)),
    "obstacle": (
        lambda x: terms.obstacle_residual(
            terms.smooth_distance(x, jnp.array([[0.3, 0.1], [-0.5, 0.4]]), jnp.array([0.2, 0.3]), jnp.array([True, True]), 0.1, 60.0),
            10.0,
            7.0,
        ),
        (2,),
    ),
    "waypoint": (lambda x: terms.waypoint_residual(x, jnp.array([0.4, -0.2]), 0.7), (2,)),
    "inequality": (
        lambda x: terms.inequality_residual(
            terms.smooth_distance(x, jnp.array([[0.3, 0.1], [-0.5, 0.4]]), jnp.array([0.2, 0.3]), jnp.array([True, True]), 0.1, 60.0),
            0.05,
        ),
        (2,),
    ),
}


@pytest.mark.parametrize("name", sorted(RESIDUALS))
def test_residual_jacobian_matches_central_differences(name):
    fn, shape = RESIDUALS[name]
    rng = np.random.default_rng(2)
    for _ in range(3):
        x = rng.uniform(-1, 1, shape)
        auto = np.asarray(jax.jit(jax.jacfwd(fn))(jnp.asarray(x))).reshape(-1, x.size)
        fd = central_jacobian(jax.jit(fn), x).reshape(-1, x.size)
        np.testing.assert_allclose(auto, fd, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(fd).max()))


def _full_residuals(prob: NLPProblem, X: np.ndarray, lam_eq, mu_eq, lam_in, mu_in) -> np.ndarray:
    """Every residual of the merit, in numpy: sum of squares = f + AL terms (+ const)."""
    x0 = np.asarray(prob.x0, float)
    ext = np.vstack([x0, x0, X])
    w, dt = prob.weights, prob.dt
    acc = np.sqrt(w.acceleration * dt) / dt**2 * (ext[2:] - 2 * ext[1:-1] + ext[:-2])
    vel = np.sqrt(w.velocity * dt) / dt * (ext[2:] - ext[1:-1])
    d = np_distance(prob, X)
    obs = np.sqrt(w.obstacle * dt) * np.exp(-w.alpha * d / 2)
    h = np_equalities(prob, X)
    eq = np.sqrt(mu_eq / 2) * (h + lam_eq / mu_eq)
    g = prob.margin - d
    ineq = np.sqrt(mu_in / 2) * np.maximum(0.0, g + lam_in / mu_in)
    return np.concatenate([acc.ravel(), vel.ravel(), obs, eq, ineq])


@pytest.mark.parametrize("block_size", [2, 4])
def test_gauss_newton_system_equals_dense_fd_jacobian(block_size):
    """Assembled bands (gauss_newton) == 2 J^T J and gradient == 2 J^T r with J from finite differences."""
    rng = np.random.default_rng(3)
    prob = random_problem(rng, 13, 3, 2)
    batch = build_batch([prob], step_multiple=16)
    p = one(solver.to_device(batch))
    S, K = batch.bucket.steps, batch.bucket.waypoints
    opts = solver.SolverOptions(block_size=block_size, step_multiple=16)
    st = solver._init_state(p, opts)
    lam_eq = rng.uniform(-5, 5, K) * batch.wp_mask[0]
    lam_in = rng.uniform(0, 5, S) * (np.arange(1, S + 1) <= prob.T)
    mu_eq, mu_in = np.full(K, 300.0), np.full(S, 50.0)
    st = st._replace(lam_eq=jnp.asarray(lam_eq), lam_in=jnp.asarray(lam_in), mu_eq=jnp.asarray(mu_eq), mu_in=jnp.asarray(mu_in))
    X = batch.init[0] + rng.normal(0, 0.2, (S, 2))
    D, L1, L2, grad, value = jax.jit(solver.newton_system, static_argnums=3)(jnp.asarray(X), st, p, "gauss_newton")
    A, C = banded.bands_to_blocks(D, L1, L2, block_size)
    H = banded.blocks_to_dense(A, C)

    T = prob.T
    k = len(prob.waypoints)
    res = lambda flat: _full_residuals(prob, flat.reshape(T, 2), lam_eq[:k], mu_eq[:k], lam_in[:T], mu_in[:T])  # noqa: E731
    x = X[:T].ravel()
    r = res(x)
    J = np.stack([(res(x + e) - res(x - e)) / 2e-6 for e in np.eye(2 * T) * 1e-6], axis=1)
    n = 2 * T
    np.testing.assert_allclose(H[:n, :n], 2 * J.T @ J, rtol=1e-5, atol=1e-5 * np.abs(H).max())
    np.testing.assert_allclose(H[n:, n:], np.eye(2 * S - n))  # frozen padded steps
    np.testing.assert_allclose(H[:n, n:], 0.0, atol=0)
    np.testing.assert_allclose(np.asarray(grad)[:T].ravel(), 2 * J.T @ r, rtol=1e-6, atol=1e-6 * np.abs(2 * J.T @ r).max())
    np.testing.assert_allclose(np.asarray(grad)[T:], 0.0)
    assert float(value) == pytest.approx(float(r @ r), rel=1e-12)
    assert float(jax.jit(solver.merit)(jnp.asarray(X), st, p)) == pytest.approx(float(r @ r), rel=1e-12)


def test_newton_system_hessian_is_psd_and_gradient_matches_fd_of_merit():
    rng = np.random.default_rng(4)
    prob = random_problem(rng, 11, 4, 2)
    batch = build_batch([prob], step_multiple=16)
    p = one(solver.to_device(batch))
    st = solver._init_state(p, solver.SolverOptions(step_multiple=16))
    X = batch.init[0] + rng.normal(0, 0.2, batch.init.shape[1:])
    D, L1, L2, grad, _ = jax.jit(solver.newton_system, static_argnums=3)(jnp.asarray(X), st, p, "newton")
    H = banded.blocks_to_dense(*banded.bands_to_blocks(D, L1, L2, 4))
    assert np.linalg.eigvalsh(H).min() > -1e-8 * np.abs(H).max()
    fd = central_jacobian(jax.jit(lambda x: solver.merit(x, st, p)), X, h=1e-6)
    np.testing.assert_allclose(np.asarray(grad).ravel(), fd.ravel(), rtol=1e-5, atol=1e-5 * np.abs(fd).max())


def test_closed_form_exact_step_hessians_match_autodiff_of_the_merit():
    """step/waypoint derivatives ("exact") == jax.grad / jax.hessian of the per-step merit terms (autodiff)."""
    rng = np.random.default_rng(5)
    prob = random_problem(rng, 13, 3, 2)
    batch = build_batch([prob], step_multiple=16)
    p = one(solver.to_device(batch))
    S, K = batch.bucket.steps, batch.bucket.waypoints
    st = solver._init_state(p, solver.SolverOptions(step_multiple=16))
    st = st._replace(
        lam_in=jnp.asarray(rng.uniform(0, 5, S)), mu_in=jnp.full(S, 50.0),
        lam_eq=jnp.asarray(rng.uniform(-5, 5, K)), mu_eq=jnp.full(K, 300.0),
    )
    X = jnp.asarray(batch.init[0] + rng.normal(0, 0.2, (S, 2)))
    _, _, obs = terms.residual_scales(p)
    active = terms.active_obstacles(p)
    valid = terms.step_mask(p)

    def phi_step(xs, a, lam, mu, v):
        d = terms.smooth_distance(xs, p.obs_center, p.obs_radius, a, p.robot_radius, p.gamma)
        q = jnp.maximum(0.0, p.margin - d + lam / mu)
        return jnp.where(v, obs**2 * jnp.exp(-p.alpha * d) + 0.5 * mu * q * q, 0.0)

    args = (X, active, st.lam_in, st.mu_in, valid)
    v, g, H = jax.jit(solver.step_derivatives, static_argnums=3)(X, st, p, "exact")
    np.testing.assert_allclose(v, jax.jit(jax.vmap(phi_step))(*args), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(g, jax.jit(jax.vmap(jax.grad(phi_step)))(*args), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(H, jax.jit(jax.vmap(jax.hessian(phi_step)))(*args), rtol=1e-8, atol=1e-8 * np.abs(H).max())

    def phi_wp(xk, c, r, lam, mu, m):
        e = terms.waypoint_residual(xk, c, r) + lam / mu
        return jnp.where(m, 0.5 * mu * e * e, 0.0)

    wargs = (terms.waypoint_points(X, p), p.wp_center, p.wp_radius, st.lam_eq, st.mu_eq, p.wp_mask)
    v, g, H = jax.jit(solver.waypoint_derivatives, static_argnums=3)(X, st, p, "exact")
    np.testing.assert_allclose(v, jax.jit(jax.vmap(phi_wp))(*wargs), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(g, jax.jit(jax.vmap(jax.grad(phi_wp)))(*wargs), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(H, jax.jit(jax.vmap(jax.hessian(phi_wp)))(*wargs), rtol=1e-8, atol=1e-8 * np.abs(H).max())

    # the line search's merit (quadratic temporal part) == the merit at each candidate
    dx = jnp.asarray(rng.normal(0, 0.05, (S, 2)))
    alphas = jnp.asarray([1.0, 0.5, 0.25])
    got = jax.jit(solver.line_merits)(st._replace(x=X), p, dx, alphas)
    merit = jax.jit(solver.merit)
    ref = [float(merit(X + a * dx, st, p)) for a in (1.0, 0.5, 0.25)]
    np.testing.assert_allclose(got, ref, rtol=1e-12)


# --- ranking ------------------------------------------------------------------------------


def test_initial_path_hand_example():
    prob = NLPProblem(
        "r", (0.0, 0.0), 6, (Waypoint(2, (3.0, 0.0), 1.0), Waypoint(5, (2.0, 3.0), 1.0)), ()
    )
    path = initial_path(prob)
    p1 = np.array([2.0, 0.0])  # nearest point of circle 1 to x0
    p2 = np.array([2.0, 2.0])  # nearest point of circle 2 to p1
    expected = np.array([p1 / 2, p1, p1 + (p2 - p1) / 3, p1 + 2 * (p2 - p1) / 3, p2, p2])
    np.testing.assert_allclose(path, expected, atol=1e-15)


def test_ranking_costs_match_numpy_cost_on_initial_path():
    rng = np.random.default_rng(5)
    problems = [random_problem(rng, T, 4, 3, f"r{T}") for T in (20, 33, 70)]
    costs = ranking_costs(problems)
    for p, c in zip(problems, costs):
        assert c == pytest.approx(np_cost(p, initial_path(p)), rel=1e-12)
    c32 = ranking_costs(problems, dtype="float32")
    np.testing.assert_allclose(c32, costs, rtol=1e-4)
    # a given init (another path-initialisation mode) is the path that is ranked
    given = [replace(p, init=initial_path(p) + rng.normal(0, 0.05, (p.T, 2))) for p in problems]
    for p, c in zip(given, ranking_costs(given)):
        assert c == pytest.approx(np_cost(p, p.init), rel=1e-12)


def test_bad_problem_is_rejected_with_its_id_and_field():
    good = NLPProblem("bad-one", (0.0, 0.0), 5, (Waypoint(5, (1.0, 0.0), 0.5),), ())
    with pytest.raises(ProblemError, match=r"bad-one.*waypoints\[0\]\.t"):
        build_batch([NLPProblem("bad-one", (0.0, 0.0), 5, (Waypoint(6, (1.0, 0.0), 0.5),), ())])
    with pytest.raises(ProblemError, match=r"bad-one.*obstacles\[0\]\.radius"):
        build_batch([NLPProblem("bad-one", (0.0, 0.0), 5, good.waypoints, (Obstacle((0.0, 1.0), -1.0),))])
    with pytest.raises(ProblemError, match=r"bad-one.*x0"):
        build_batch([NLPProblem("bad-one", (np.nan, 0.0), 5, good.waypoints, ())])
