"""The JAX solver against reference solvers: IPOPT (the very same NLP through CasADi) and a dense numpy least squares.

IPOPT runs with the baseline settings (tol 1e-8), so its cost is a reference optimum; the
JAX solver must reach it within 1 % (or lower), with the same feasibility verdict and a
violation of at most 1e-3 m, and report exactly what its trajectory gives.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import nlp_reference as ref
from lgpjax.lgp import instances
from lgpjax.nlp import NLPProblem, Waypoint, Weights
from lgpjax.nlp.problem import DEFAULT_TOL

pytest.importorskip("casadi")
from lgpjax.nlp.ipopt import IpoptNLP, IpoptOptions, solve_problems_ipopt  # noqa: E402


@pytest.fixture(scope="module")
def ipopt_solutions():
    return solve_problems_ipopt(list(ref.skeleton_instances()), tol=DEFAULT_TOL)


def test_jax_matches_ipopt_on_skeleton_instances(ipopt_solutions):
    problems = ref.skeleton_instances()
    kinds = {("static" if o.window is None else "window") if o.centers is None else "moving"
             for p in problems for o in p.obstacles if o.name}
    assert kinds == {"static", "window", "moving"}
    for p, jax_s, ip in zip(problems, ref.skeleton_batch_solutions(), ipopt_solutions):
        assert jax_s.feasible == ip.feasible, p.id
        if ip.feasible:
            assert jax_s.status == "solved", p.id
            assert jax_s.max_violation <= DEFAULT_TOL
            assert jax_s.cost <= 1.01 * ip.cost, (p.id, jax_s.cost, ip.cost)
    assert sum(s.feasible for s in ipopt_solutions) >= 6  # the comparison is not vacuous


def test_both_backends_report_what_their_trajectories_give(ipopt_solutions):
    for p, jax_s, ip in zip(ref.skeleton_instances(), ref.skeleton_batch_solutions(), ipopt_solutions):
        for s in (jax_s, ip):
            assert s.cost == pytest.approx(ref.cost(p, s.trajectory), rel=1e-10), (p.id, s.status)
            assert s.max_violation == pytest.approx(ref.max_violation(p, s.trajectory), rel=1e-8, abs=1e-12)
            assert s.feasible == (ref.max_violation(p, s.trajectory) <= DEFAULT_TOL)
            np.testing.assert_array_equal(s.trajectory[0], p.x0)


@pytest.mark.slow
def test_jax_matches_ipopt_on_longer_mixed_instances():
    """Broader variant: 2-3 objects (T 140-240), three human discs of every kind, one default batch."""
    from lgpjax.nlp import solve_problems

    rng = np.random.default_rng(21)
    problems = [instances.random_instance(rng, n_objects=2 + k % 2, humans=("static", "window", "moving"),
                                          final_move=bool(k % 3 == 0), problem_id=f"long{k}") for k in range(6)]
    for p, jax_s, ip in zip(problems, solve_problems(problems), solve_problems_ipopt(problems)):
        assert jax_s.feasible == ip.feasible, p.id
        assert jax_s.cost == pytest.approx(ref.cost(p, jax_s.trajectory), rel=1e-10)
        if ip.feasible:
            assert jax_s.max_violation <= DEFAULT_TOL and jax_s.cost <= 1.01 * ip.cost, (p.id, jax_s.cost, ip.cost)


def test_a_goal_inside_a_disc_is_infeasible_for_both_backends():
    p = instances.infeasible_problem(T=40)
    for s in (ref.solve_alone(p), solve_problems_ipopt([p])[0]):
        assert not s.feasible and s.status != "solved"
        assert ref.max_violation(p, s.trajectory) >= 0.25 - 1e-9  # the goal circle lies 0.25 m deep at least
        assert s.max_violation == pytest.approx(ref.max_violation(p, s.trajectory), rel=1e-8)


def _free_problem() -> NLPProblem:
    """No disc; one waypoint circle at T; a moving start (x_prev); acceleration and velocity terms."""
    return NLPProblem(
        id="free", x0=(0.3, -1.0), x_prev=(0.22, -1.04), T=40, waypoints=(Waypoint(40, (2.0, 1.2), 0.6),),
        obstacles=(), weights=Weights(acceleration=20.0, velocity=1.5),
    )


def least_squares_reference(p: NLPProblem) -> np.ndarray:
    """``[T + 1, 2]`` optimum of the disc-free problem, in dense numpy.

    The cost is a sum of squared affine residuals, the same in x and y: per coordinate
    ``||A u + b||^2`` over ``u = (x_1..x_T)``. With ``x_T = z`` fixed the rest is a linear least
    squares, and its optimal value is an exact quadratic ``q z^2 + l z + k`` per coordinate (same
    ``q``), so over the plane the cost is ``q ||z - z*||^2 + const`` with ``z* = -l / (2q)``: the optimum
    on the goal circle is the point of the circle nearest to ``z*``.
    """
    T, dt, w = p.T, p.dt, p.weights
    a, v = np.sqrt(w.acceleration * dt) / dt**2, np.sqrt(w.velocity * dt) / dt
    x0, xp = np.asarray(p.x0), np.asarray(p.x_prev)

    def system(c: int):
        A, b = np.zeros((2 * T, T)), np.zeros(2 * T)
        known = {-1: xp[c], 0: x0[c]}
        for t in range(T):  # residuals of window t: x_{t+1} - 2x_t + x_{t-1} and x_{t+1} - x_t
            for row, coeffs in ((t, ((t + 1, a), (t, -2 * a), (t - 1, a))), (T + t, ((t + 1, v), (t, -v)))):
                for s, coef in coeffs:
                    if s in known:
                        b[row] += coef * known[s]
                    else:
                        A[row, s - 1] += coef
        return A, b

    def best_rest(A, b, z):
        rhs = -(b + A[:, -1] * z)
        u, *_ = np.linalg.lstsq(A[:, :-1], rhs, rcond=None)
        r = A[:, :-1] @ u - rhs
        return float(r @ r), u

    zstar = np.zeros(2)
    for c in range(2):
        A, b = system(c)
        f_m, f_0, f_p = (best_rest(A, b, z)[0] for z in (-1.0, 0.0, 1.0))
        q, lin = 0.5 * (f_p + f_m) - f_0, 0.5 * (f_p - f_m)
        zstar[c] = -lin / (2 * q)
    center, radius = np.asarray(p.waypoints[0].center), p.waypoints[0].radius
    zT = center + radius * (zstar - center) / np.linalg.norm(zstar - center)
    traj = np.zeros((T + 1, 2))
    traj[0] = x0
    for c in range(2):
        A, b = system(c)
        traj[1:T, c] = best_rest(A, b, zT[c])[1]
        traj[T, c] = zT[c]
    return traj


def test_an_obstacle_free_problem_matches_dense_least_squares():
    p = _free_problem()
    want = least_squares_reference(p)
    f_ref = ref.cost(p, want)
    center = np.asarray(p.waypoints[0].center)
    angles = np.linspace(0, 2 * np.pi, 73)[:-1]  # the reference beats every other point of the circle
    for angle in angles:
        z = center + p.waypoints[0].radius * np.array([np.cos(angle), np.sin(angle)])
        moved = least_squares_reference(replace(p, waypoints=(Waypoint(p.T, tuple(z), 0.0),)))
        assert ref.cost(p, moved) >= f_ref * (1 - 1e-12)
    ip = solve_problems_ipopt([p])[0]
    assert ip.status == "solved"
    np.testing.assert_allclose(ip.trajectory, want, atol=1e-6)
    s = ref.solve_alone(p)
    assert s.status == "solved" and s.feasible
    # the JAX solver stops at violation <= 1e-4 m and a settled cost (relative change 1e-4)
    assert s.cost == pytest.approx(f_ref, rel=2e-4)
    np.testing.assert_allclose(s.trajectory, want, atol=5e-4)


def test_ipopt_starts_from_the_given_init():
    """With no iteration allowed IPOPT returns its start: ``problem.init`` or the ``init`` argument."""
    p = ref.skeleton_instances()[2]
    start = p.init + 0.05
    frozen = IpoptOptions(max_iter=0)
    (s,) = solve_problems_ipopt([replace(p, init=start)], options=frozen)
    np.testing.assert_allclose(s.trajectory[1:], start, atol=1e-12)
    other = start[::-1].copy()
    s2 = IpoptNLP(p, frozen).solve(init=other)
    np.testing.assert_allclose(s2.trajectory[1:], other, atol=1e-12)
    assert s2.status == "max_iter"


def _gap_instance(pid: str, y_table: float, y_chair: float) -> NLPProblem:
    """A straight path from (-2, 0) to the circle round (2, 0) that threads the 0.2-0.3 m gap between
    a table and a chair (robot radius 0.1): the narrow basin, where the isometric potential
    charges every step, against the wide ones round either disc."""
    from lgpjax.nlp import Obstacle

    return NLPProblem(pid, (-2.0, 0.0), 60, (Waypoint(60, (2.0, 0.0), 0.2),),
                      (Obstacle((0.0, y_table), 0.45, name="table"), Obstacle((0.1, y_chair), 0.3, name="chair")))


def test_homotopy_starts_leave_the_narrow_gap_like_the_best_ipopt_start():
    from lgpjax.nlp import SolverOptions
    from lgpjax.nlp.multistart import homotopy_paths

    problems = [_gap_instance("gap-a", 0.6, -0.42), _gap_instance("gap-b", 0.5, -0.5)]
    default = ref.solve_batch(problems)
    for p, jax_s in zip(problems, default):
        paths = homotopy_paths(p)
        assert len(paths) == 2, p.id  # the straight path threads a gap: two more starts
        straight, *round_ = solve_problems_ipopt([p] + [replace(p, init=x) for x in paths])
        best = min(s.cost for s in round_ if s.feasible)
        assert straight.feasible and straight.cost > 3 * best, (p.id, straight.cost, best)  # a real bad basin
        assert jax_s.feasible and jax_s.max_violation <= DEFAULT_TOL
        assert jax_s.cost <= 1.03 * best, (p.id, jax_s.cost, best)
        assert jax_s.cost == pytest.approx(ref.cost(p, jax_s.trajectory), rel=1e-9)
    # without the homotopy starts the JAX solver stays in the gap (what the starts are for)
    narrow = ref.solve_batch(problems, replace(ref.FAST, homotopy=False))
    assert any(s.cost > 3 * j.cost for s, j in zip(narrow, default))


def test_homotopy_starts_pass_a_crossing_human_on_the_side_ipopt_takes():
    """``lgpjax nlp example --seed 303`` instance 10: between two holds the straight path walks into a
    human disc crossing the room. From it the JAX solver squeezes past between the human and the
    table at over 2x IPOPT's cost; the homotopy starts round the moving disc (there is no gap between
    static discs here) reach IPOPT's basin."""
    from lgpjax.nlp import SolverOptions, solve_problems
    from lgpjax.nlp.multistart import homotopy_paths

    p = instances.example_problems(11, 303)[10]
    assert any(o.centers is not None for o in p.obstacles)
    paths = homotopy_paths(p)
    assert len(paths) == 2
    static_only = replace(p, obstacles=tuple(o for o in p.obstacles if o.centers is None))
    assert homotopy_paths(static_only) == []  # the moving disc alone makes the starts
    ipopt = solve_problems_ipopt([p] + [replace(p, init=x) for x in paths])
    best = min(s.cost for s in ipopt if s.feasible)
    (one,) = solve_problems([p], SolverOptions(homotopy=False, penalty_starts=()))
    (rounded,) = solve_problems([p], SolverOptions(penalty_starts=()))  # the homotopy starts alone
    (default,) = solve_problems([p], SolverOptions())
    assert one.feasible and one.cost > 2 * best, (one.cost, best)  # a real bad basin
    for s in (rounded, default):
        assert s.feasible and s.max_violation <= DEFAULT_TOL
        assert s.cost <= 1.03 * best, (s.cost, best)
        assert s.cost == pytest.approx(ref.cost(p, s.trajectory), rel=1e-9)


def test_second_order_correction_puts_a_tangent_step_back_on_its_circle():
    """A point on a waypoint circle moved along the tangent lands, corrected, on the circle again
    (the linearised residual of a tangent step is 0), at the same angle as the uncorrected point; an
    off-circle point keeps its linearised residual; steps without an equality do not move."""
    import jax
    import jax.numpy as jnp

    from lgpjax.nlp import derivatives
    from lgpjax.nlp.batch import build_batch, to_device
    from lgpjax.nlp.newton import second_order_correction

    p = _free_problem()
    with jax.enable_x64(True):
        b = jax.tree.map(lambda a: a[0], to_device(build_batch([p], ref.SMALL), "float64"))
        c, r, T = np.asarray(p.waypoints[0].center), p.waypoints[0].radius, p.T
        x_old = np.array(b.init)
        x_old[T - 1] = c + r * np.array([np.cos(0.3), np.sin(0.3)])  # on the circle
        x_old[T - 2] = c + (r + 0.05) * np.array([np.cos(1.0), np.sin(1.0)])  # not on it (no equality here)
        tangent = np.array([-np.sin(0.3), np.cos(0.3)])
        x_new = x_old.copy()
        x_new[T - 1] += 0.2 * tangent
        x_new[: T - 1] += 0.01
        geom = derivatives.geometry(jnp.asarray(x_old), b, derivatives.disc_planes(b))
        out = np.asarray(second_order_correction(jnp.asarray(x_old), geom, jnp.asarray(x_new), b))
    assert np.hypot(*(out[T - 1] - c)) == pytest.approx(r, abs=1e-12)
    ang = lambda z: np.arctan2(*(z - c)[::-1])  # noqa: E731
    assert ang(out[T - 1]) == pytest.approx(ang(x_new[T - 1]), abs=1e-12)
    np.testing.assert_array_equal(out[: T - 1], x_new[: T - 1])


def test_second_order_correction_cuts_the_newton_steps_of_an_obstacle_free_problem():
    """The disc-free problem: with the correction (default) the solver needs fewer Newton steps than
    without it and lands as close to the dense least-squares optimum."""
    from lgpjax.nlp import SolverOptions

    p = _free_problem()
    want = least_squares_reference(p)
    with_c = ref.solve_alone(p)
    without = ref.solve_alone(p, replace(ref.FAST, correction_from_outer=10_000))
    assert with_c.feasible and without.feasible
    assert with_c.iterations < 0.8 * without.iterations, (with_c.iterations, without.iterations)
    np.testing.assert_allclose(with_c.trajectory, want, atol=5e-4)
    assert SolverOptions().correction_from_outer == ref.FAST.correction_from_outer


def test_penalty_starts_leave_a_bad_basin_that_one_penalty_settles_in():
    """``lgpjax nlp example --seed 606`` instance 62 (no homotopy start applies to it): with
    the one penalty 3e4 the JAX path settles in a basin about 2.9x IPOPT's cost; the default second
    solve at the soft penalty 1e3 reaches a basin at or below IPOPT's."""
    from lgpjax.nlp import SolverOptions, solve_problems

    p = instances.example_problems(63, 606)[62]
    (ipopt,) = solve_problems_ipopt([p])
    (one,) = solve_problems([p], SolverOptions(penalty_starts=()))
    (default,) = solve_problems([p], SolverOptions())
    assert ipopt.feasible and one.feasible and one.cost > 2 * ipopt.cost, (one.cost, ipopt.cost)
    assert default.feasible and default.max_violation <= DEFAULT_TOL
    assert default.cost <= 1.01 * ipopt.cost, (default.cost, ipopt.cost)
    assert default.cost == pytest.approx(ref.cost(p, default.trajectory), rel=1e-9)
