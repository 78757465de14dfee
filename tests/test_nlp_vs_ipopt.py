"""The IPOPT baseline against independent references, and the JAX solver against IPOPT.

* ``lgpjax.nlp.ipopt`` builds the NLP of issue 3 in CasADi: its cost is checked against a
  plain-numpy transcription of the formula written here, and its optimum on an
  obstacle-free problem against a brute-force reference (a dense least-squares solve
  for every goal angle on the circle).
* On small realistic instances (T 30..120, some with a human on the route and a
  weak obstacle potential, so the hard clearance constraint is active), the JAX
  solver's cost must be within 1% of IPOPT's (or lower), its violation <= 1e-3 and
  its feasibility verdict the same; an instance whose goal circle lies inside the
  table is infeasible for both, never solved.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("casadi")

from lgpjax.nlp.instances import infeasible_problem, skeleton_problem  # noqa: E402
from lgpjax.nlp.ipopt import IpoptNLP, evaluate_trajectory, solve_problems_ipopt  # noqa: E402
from lgpjax.nlp.problem import NLPProblem, Obstacle, Waypoint, Weights  # noqa: E402

TOL = 1e-3


def numpy_cost_and_violation(problem: NLPProblem, trajectory: np.ndarray) -> tuple[float, float]:
    """Issue 3's ``f`` and max violation, transcribed literally (loops, no shared code)."""
    x = np.asarray(trajectory, dtype=float)  # [T+1, 2], x[0] = x_0
    w, dt, T = problem.weights, problem.dt, problem.T

    def at(t: int) -> np.ndarray:  # x_{-1} = x_0
        return x[max(t, 0)]

    acc = sum(np.sum((at(t + 1) - 2 * at(t) + at(t - 1)) ** 2) for t in range(T)) / dt**4
    vel = sum(np.sum((at(t + 1) - at(t)) ** 2) for t in range(T)) / dt**2
    f = w.acceleration * dt * acc + w.velocity * dt * vel
    violation = max(abs(np.linalg.norm(at(wp.t) - wp.center) - wp.radius) for wp in problem.waypoints)
    if problem.obstacles:
        for t in range(1, T + 1):
            di = np.array([np.linalg.norm(at(t) - o.center) - o.radius - problem.robot_radius for o in problem.obstacles])
            d = -np.log(np.sum(np.exp(-w.gamma * di))) / w.gamma
            f += w.obstacle * dt * np.exp(-w.alpha * d)
            violation = max(violation, problem.margin - d)
    return float(f), float(max(violation, 0.0))


def _instances() -> list[NLPProblem]:
    """Small realistic instances, T 30..120; the last three have a human on the route."""
    problems = []
    for seed, n_actions in [(11, 1), (12, 2), (13, 4), (14, 5), (15, 6)]:
        rng = np.random.default_rng(seed)
        problems.append(
            skeleton_problem(rng, n_actions=n_actions, n_humans=2, humans_on_route=int(seed >= 14), problem_id=f"real-{seed}")
        )
    for seed, n_actions in [(23, 3), (22, 4)]:
        # A weak obstacle potential (w_obs = 1): the hard constraint d >= margin is what keeps the robot clear.
        rng = np.random.default_rng(seed)
        base = skeleton_problem(rng, n_actions=n_actions, n_humans=3, humans_on_route=2, problem_id=f"tight-{seed}")
        problems.append(replace(base, weights=Weights(obstacle=1.0), margin=0.02 if seed == 22 else 0.0))
    # Squeeze between two humans: the gap leaves 5 cm each side of the robot disc.
    problems.append(
        NLPProblem(
            id="gap",
            x0=(-1.5, -2.2),
            T=40,
            waypoints=(Waypoint(40, (1.6, -2.2), 0.3),),
            obstacles=(Obstacle((0.0, -1.85), 0.2), Obstacle((0.0, -2.55), 0.2), Obstacle((0.0, 0.0), 0.8)),
        )
    )
    return problems


@pytest.fixture(scope="module")
def instances() -> list[NLPProblem]:
    problems = _instances()
    assert all(30 <= p.T <= 120 for p in problems), [p.T for p in problems]
    return problems


@pytest.fixture(scope="module")
def ipopt_solutions(instances):
    return solve_problems_ipopt(instances, tol=TOL)


@pytest.fixture(scope="module")
def jax_solutions(instances):
    solver = pytest.importorskip("lgpjax.nlp.solver")
    # One batched call for all the instances plus the infeasible one.
    return solver.solve_problems([*instances, infeasible_problem()], solver.SolverOptions(tol=TOL))


# -- the baseline against independent references ---------------------------------------------


def test_casadi_expressions_match_the_numpy_transcription(instances):
    rng = np.random.default_rng(0)
    for problem in [*instances, infeasible_problem()]:
        problem = replace(problem, weights=replace(problem.weights, velocity=3.0))  # exercise every term
        trajectory = np.vstack([problem.x0, rng.uniform(-3, 3, size=(problem.T, 2))])
        expected = numpy_cost_and_violation(problem, trajectory)
        got = evaluate_trajectory(problem, trajectory)
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12, err_msg=problem.id)
        np.testing.assert_allclose(IpoptNLP(problem).evaluate(trajectory), expected, rtol=1e-10, atol=1e-12)


def _min_acceleration_to_fixed_goal(problem: NLPProblem, goal: np.ndarray) -> tuple[float, np.ndarray]:
    """Dense least squares: min f (acc + vel, no obstacles) with x_T = goal fixed."""
    T, dt, w = problem.T, problem.dt, problem.weights
    x0 = np.asarray(problem.x0, dtype=float)
    n = T - 1  # free x_1..x_{T-1}
    rows, rhs = [], []
    def coefficient(t: int) -> tuple[np.ndarray, np.ndarray]:  # x_t = A[t] @ z + b[t]  (per coordinate)
        a = np.zeros(n)
        if t <= 0:
            return a, x0
        if t == T:
            return a, goal
        a[t - 1] = 1.0
        return a, np.zeros(2)
    for t in range(T):
        (a1, b1), (a0, b0), (am, bm) = coefficient(t + 1), coefficient(t), coefficient(t - 1)
        s = np.sqrt(w.acceleration * dt) / dt**2
        rows.append(s * (a1 - 2 * a0 + am)); rhs.append(-s * (b1 - 2 * b0 + bm))
        s = np.sqrt(w.velocity * dt) / dt
        rows.append(s * (a1 - a0)); rhs.append(-s * (b1 - b0))
    A, B = np.array(rows), np.array(rhs)
    z, *_ = np.linalg.lstsq(A, B, rcond=None)
    cost = float(np.sum((A @ z - B) ** 2))
    return cost, np.vstack([x0, z, goal])


def test_ipopt_finds_the_brute_force_optimum_of_an_obstacle_free_problem():
    problem = NLPProblem(
        id="free", x0=(0.3, -1.2), T=35, waypoints=(Waypoint(35, (2.0, 0.5), 0.7),), obstacles=(),
        weights=Weights(velocity=2.0),
    )
    center, radius = np.array(problem.waypoints[0].center), problem.waypoints[0].radius
    def cost_at(theta: float) -> float:
        return _min_acceleration_to_fixed_goal(problem, center + radius * np.array([np.cos(theta), np.sin(theta)]))[0]
    grid = np.linspace(-np.pi, np.pi, 721)
    lo, hi = grid[np.argmin([cost_at(a) for a in grid])] + np.array([-0.01, 0.01])
    for _ in range(80):  # ternary search on the unimodal bracket
        a, b = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        lo, hi = (lo, b) if cost_at(a) < cost_at(b) else (a, hi)
    best = cost_at(0.5 * (lo + hi))
    (solution,) = solve_problems_ipopt([problem])
    assert solution.status == "solved" and solution.feasible
    assert solution.cost == pytest.approx(best, rel=1e-7)
    _, reference = _min_acceleration_to_fixed_goal(problem, solution.trajectory[-1])
    np.testing.assert_allclose(solution.trajectory, reference, atol=1e-5)


def test_ipopt_solves_every_instance_accurately(instances, ipopt_solutions):
    for problem, solution in zip(instances, ipopt_solutions):
        assert solution.id == problem.id
        assert solution.status == "solved", (problem.id, solution.status)
        assert solution.feasible and solution.max_violation <= 1e-6
        assert solution.trajectory.shape == (problem.T + 1, 2)
        np.testing.assert_array_equal(solution.trajectory[0], problem.x0)
        assert (solution.cost, solution.max_violation) == pytest.approx(
            numpy_cost_and_violation(problem, solution.trajectory), rel=1e-9, abs=1e-12
        )


def test_the_tight_instances_have_active_clearance_constraints(instances, ipopt_solutions):
    """Guard on the test set itself: the hard inequality binds in the weak-potential instances."""
    for problem, solution in zip(instances, ipopt_solutions):
        if problem.id.startswith("tight"):
            # Raising the margin by 1 mm makes the optimum violate it: some d(x_t) is within 0.5 mm of the margin.
            raised = replace(problem, margin=problem.margin + 1e-3)
            assert numpy_cost_and_violation(raised, solution.trajectory)[1] > 0.5e-3, problem.id


def test_ipopt_starts_from_the_given_init(instances, ipopt_solutions):
    problem, solution = instances[3], ipopt_solutions[3]
    (again,) = solve_problems_ipopt([replace(problem, init=solution.trajectory[1:])])
    assert again.iterations < solution.iterations / 2  # started at the optimum: almost nothing left to do
    assert again.cost == pytest.approx(solution.cost, rel=1e-6)


def test_ipopt_reports_the_goal_inside_an_obstacle_infeasible():
    (solution,) = solve_problems_ipopt([infeasible_problem()])
    assert solution.status == "infeasible" and not solution.feasible
    assert solution.max_violation >= 0.25 - 1e-6


def test_a_missing_casadi_is_a_clear_error(monkeypatch):
    import sys

    from lgpjax.errors import LgpjaxError

    monkeypatch.setitem(sys.modules, "casadi", None)  # makes `import casadi` raise ImportError
    with pytest.raises(LgpjaxError, match=r"pip install -e '\.\[ipopt\]'"):
        solve_problems_ipopt([infeasible_problem()])


# -- the JAX solver against IPOPT -----------------------------------------------------------


def test_jax_matches_ipopt_cost_within_one_percent(instances, ipopt_solutions, jax_solutions):
    rows = []
    for problem, reference, solution in zip(instances, ipopt_solutions, jax_solutions):
        gap = (solution.cost - reference.cost) / reference.cost
        rows.append(f"{problem.id}: jax {solution.cost:.4f} ({solution.status}, viol {solution.max_violation:.1e}) "
                    f"ipopt {reference.cost:.4f} gap {100 * gap:+.3f}%")
    report = "\n".join(rows)
    for problem, reference, solution in zip(instances, ipopt_solutions, jax_solutions):
        assert solution.id == problem.id
        assert solution.max_violation <= TOL, report
        assert solution.feasible == reference.feasible, report
        assert solution.status != "infeasible", report
        assert solution.cost <= 1.01 * reference.cost, report


def test_jax_reports_cost_and_violation_of_its_own_trajectory(instances, jax_solutions):
    for problem, solution in zip(instances, jax_solutions):
        assert solution.trajectory.shape == (problem.T + 1, 2)
        np.testing.assert_allclose(solution.trajectory[0], problem.x0, atol=1e-12)
        cost, violation = evaluate_trajectory(problem, solution.trajectory)
        assert solution.cost == pytest.approx(cost, rel=1e-6)
        assert solution.max_violation == pytest.approx(violation, rel=1e-4, abs=1e-7)


def test_both_backends_report_the_goal_inside_an_obstacle_infeasible(jax_solutions):
    jax_verdict = jax_solutions[-1]
    (ipopt_verdict,) = solve_problems_ipopt([infeasible_problem()])
    for solution in (jax_verdict, ipopt_verdict):
        assert solution.id == "infeasible-goal-in-table"
        assert solution.status == "infeasible" and not solution.feasible
        assert solution.max_violation > TOL
