"""A plain numpy transcription of the trajectory NLP, the independent reference of the NLP tests.

Written from the formulation alone (not from ``lgpjax.nlp``): free variables ``x_1..x_T``
in R^2, ``x_0`` fixed, ``x_{-1} = x_prev`` (default ``x_0``), ``dt`` the step.

* discs present at step ``t``: a disc with no window exists at every step, one with the
  inclusive window ``(a, b)`` only at ``a <= t <= b``; a static disc sits at ``center``,
  a moving one at ``centers[t]``;
* ``d_i(x, t) = ||x - c_i(t)|| - r_i - rho`` and the soft-min
  ``d(x, t) = -(1/gamma) log sum_{i present at t} exp(-gamma d_i(x, t))`` (no value where
  no disc is present);
* cost ``f = w_acc dt sum_{t=0}^{T-1} ||x_{t+1} - 2x_t + x_{t-1}||^2 / dt^4
  + w_vel dt sum_{t=0}^{T-1} ||x_{t+1} - x_t||^2 / dt^2
  + w_obs dt sum_{t=0}^{T-1, a disc present at t} exp(-alpha d(x_t, t)) ||x_{t+1} - x_t||^2 / dt^2``;
* equalities ``h = ||x_s - c_k|| - r_k`` at every step ``s = t_k..t_end_k`` of every waypoint;
* inequalities ``g = margin - d(x_t, t) <= 0`` at the steps ``t = 1..T`` with a disc present;
* ``max_violation = max(max |h|, max max(0, g))``;
* the augmented-Lagrangian merit (per-step multipliers and penalties, arrays ``[T]``
  indexed by step ``s - 1``):
  ``m = f + sum_eq mu'_s/2 (h_s + lam'_s/mu'_s)^2 + sum_ineq mu_s/2 max(0, g_s + lam_s/mu_s)^2``.

Trajectories are ``[T + 1, 2]`` arrays ``x_0..x_T``.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache

import numpy as np

from lgpjax.nlp import Bucket, Multipliers, NLPProblem, Obstacle, SolverOptions, Waypoint, Weights


def disc_present(ob: Obstacle, t: int) -> bool:
    """The disc exists at step ``t``."""
    return ob.window is None or (ob.window[0] <= t <= ob.window[1])


def disc_center(ob: Obstacle, t: int) -> np.ndarray:
    """The disc's centre at step ``t``."""
    if ob.centers is not None:
        return np.asarray(ob.centers, dtype=float)[t]
    return np.asarray(ob.center, dtype=float)


def soft_distance(problem: NLPProblem, point: np.ndarray, t: int) -> float | None:
    """``d(point, t)`` (None when no disc is present at ``t``), a shifted log-sum-exp."""
    d = [
        math.hypot(*(np.asarray(point, float) - disc_center(ob, t))) - ob.radius - problem.robot_radius
        for ob in problem.obstacles
        if disc_present(ob, t)
    ]
    if not d:
        return None
    d = np.asarray(d)
    g = problem.weights.gamma
    m = d.min()
    return float(m - math.log(np.sum(np.exp(-g * (d - m)))) / g)


def _full(problem: NLPProblem, trajectory: np.ndarray) -> np.ndarray:
    x = np.asarray(trajectory, dtype=float)
    if x.shape == (problem.T, 2):
        x = np.vstack([np.asarray(problem.x0, float)[None], x])
    assert x.shape == (problem.T + 1, 2), x.shape
    return x


def cost(problem: NLPProblem, trajectory: np.ndarray) -> float:
    """``f`` at ``trajectory`` (``[T + 1, 2]`` including ``x_0``, or ``[T, 2]``)."""
    x = _full(problem, trajectory)
    T, dt, w = problem.T, problem.dt, problem.weights
    x_prev = np.asarray(problem.x0 if problem.x_prev is None else problem.x_prev, float)
    ext = np.vstack([x_prev[None], x])  # x_{-1}, x_0, ..., x_T
    total = 0.0
    for t in range(T):
        acc = ext[t + 2] - 2.0 * ext[t + 1] + ext[t]
        vel = x[t + 1] - x[t]
        total += w.acceleration * dt * float(acc @ acc) / dt**4
        total += w.velocity * dt * float(vel @ vel) / dt**2
        d = soft_distance(problem, x[t], t)
        if d is not None:
            total += w.obstacle * dt * math.exp(-w.alpha * d) * float(vel @ vel) / dt**2
    return total


def equalities(problem: NLPProblem, trajectory: np.ndarray) -> dict[int, float]:
    """``{step s: h_s}`` for every constrained step."""
    x = _full(problem, trajectory)
    out = {}
    for wp in problem.waypoints:
        last = wp.t if wp.t_end is None else wp.t_end
        for s in range(wp.t, last + 1):
            out[s] = math.hypot(*(x[s] - np.asarray(wp.center, float))) - wp.radius
    return out


def inequalities(problem: NLPProblem, trajectory: np.ndarray) -> dict[int, float]:
    """``{step t: g_t = margin - d(x_t, t)}`` for ``t = 1..T`` with a disc present."""
    x = _full(problem, trajectory)
    out = {}
    for t in range(1, problem.T + 1):
        d = soft_distance(problem, x[t], t)
        if d is not None:
            out[t] = problem.margin - d
    return out


def max_violation(problem: NLPProblem, trajectory: np.ndarray) -> float:
    """``max(max |h|, max max(0, g))`` (0 without constraints)."""
    h = list(equalities(problem, trajectory).values())
    g = list(inequalities(problem, trajectory).values())
    return max([0.0] + [abs(v) for v in h] + [max(0.0, v) for v in g])


def merit(problem: NLPProblem, trajectory: np.ndarray, lam_eq, mu_eq, lam_in, mu_in) -> float:
    """The augmented-Lagrangian merit of the module docstring (multiplier arrays ``[T]``, step ``s`` at ``s - 1``)."""
    total = cost(problem, trajectory)
    for s, h in equalities(problem, trajectory).items():
        total += 0.5 * mu_eq[s - 1] * (h + lam_eq[s - 1] / mu_eq[s - 1]) ** 2
    for s, g in inequalities(problem, trajectory).items():
        total += 0.5 * mu_in[s - 1] * max(0.0, g + lam_in[s - 1] / mu_in[s - 1]) ** 2
    return total


# --- problem builders shared by the test files -----------------------------------------------


def random_problem(rng: np.random.Generator, T: int, *, n_static: int = 3, n_window: int = 1, n_moving: int = 1,
                   n_moving_window: int = 0, holds: bool = True, x_prev: bool = True, pid: str = "random",
                   gamma: float | None = None, alpha: float | None = None, velocity: float = 0.0) -> NLPProblem:
    """A random NLP in a 4 m box: static / windowed / moving discs, waypoints (with holds), optional ``x_prev``."""
    x0 = rng.uniform(-1.5, 1.5, 2)
    obstacles = []
    for _ in range(n_static):
        obstacles.append(Obstacle(tuple(rng.uniform(-2, 2, 2)), float(rng.uniform(0.1, 0.6))))
    for _ in range(n_window):
        a = int(rng.integers(0, T))
        b = int(rng.integers(a, T + 3))  # may run past T
        obstacles.append(Obstacle(tuple(rng.uniform(-2, 2, 2)), float(rng.uniform(0.1, 0.5)), window=(a, b)))
    for k in range(n_moving + n_moving_window):
        a, b = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        frac = np.linspace(0.0, 1.0, T + 1)[:, None]
        path = a + frac * (b - a) + 0.1 * np.sin(np.arange(T + 1) / 3.0)[:, None]
        window = None
        if k >= n_moving:
            lo = int(rng.integers(0, max(1, T // 2)))
            window = (lo, int(rng.integers(lo, T + 1)))
        obstacles.append(Obstacle.moving(path, float(rng.uniform(0.1, 0.4)), window=window, name=f"walker{k}"))
    rng.shuffle(obstacles)
    waypoints = []
    t = 0
    while True:
        step = int(rng.integers(max(2, T // 4), max(3, T // 2)))
        t_wp = t + step
        if t_wp >= T:
            break
        t_end = min(T - 1, t_wp + int(rng.integers(1, 4))) if holds and rng.random() < 0.6 else None
        waypoints.append(Waypoint(t_wp, tuple(rng.uniform(-2, 2, 2)), float(rng.uniform(0.2, 1.0)), t_end))
        t = t_wp if t_end is None else t_end
        if t >= T - 2:
            break
    waypoints.append(Waypoint(T, tuple(rng.uniform(-2, 2, 2)), float(rng.uniform(0.2, 1.0))))
    w = Weights(
        acceleration=float(rng.uniform(5, 30)), velocity=velocity, obstacle=float(rng.uniform(100, 2000)),
        alpha=float(rng.uniform(2, 9)) if alpha is None else alpha,
        gamma=float(rng.uniform(20, 80)) if gamma is None else gamma,
    )
    return NLPProblem(
        id=pid, x0=(float(x0[0]), float(x0[1])), T=T, waypoints=tuple(waypoints), obstacles=tuple(obstacles),
        dt=float(rng.uniform(0.05, 0.15)), robot_radius=float(rng.uniform(0.0, 0.15)), weights=w,
        margin=float(rng.uniform(-0.05, 0.05)),
        x_prev=tuple(x0 + rng.normal(0, 0.05, 2)) if x_prev else None,
    )


def random_trajectory(rng: np.random.Generator, problem: NLPProblem) -> np.ndarray:
    """``[T + 1, 2]``: a smooth random walk from ``x_0`` (crosses discs now and then)."""
    steps = np.cumsum(rng.normal(0, 0.08, (problem.T, 2)), axis=0)
    return np.vstack([np.asarray(problem.x0, float)[None], np.asarray(problem.x0, float) + steps])


def shifted_problem(problem: NLPProblem, trajectory: np.ndarray, tau: int, pid: str | None = None) -> NLPProblem:
    """The re-solve ``tau`` steps later, from its definition: ``x_0' = x_tau``, ``x_prev' = x_{tau-1}``,
    ``T' = T - tau``, old step ``s`` is new step ``s - tau`` (waypoints, windows, moving centres)."""
    T2 = problem.T - tau
    waypoints = []
    for wp in problem.waypoints:
        last = wp.t if wp.t_end is None else wp.t_end
        if last <= tau:
            continue
        t_new = max(wp.t - tau, 1)
        t_end = last - tau
        waypoints.append(Waypoint(t_new, wp.center, wp.radius, None if t_end == t_new else t_end))
    obstacles = []
    for ob in problem.obstacles:
        window = ob.window
        if window is not None:
            if window[1] < tau:
                continue
            window = (max(window[0] - tau, 0), window[1] - tau)
        if ob.centers is not None:
            obstacles.append(Obstacle.moving(np.asarray(ob.centers)[tau:], ob.radius, window=window, name=ob.name))
        else:
            obstacles.append(Obstacle(ob.center, ob.radius, window=window, name=ob.name))
    x = np.asarray(trajectory, float)
    return replace(problem, id=pid or f"{problem.id}+{tau}", x0=tuple(map(float, x[tau])), T=T2,
                   waypoints=tuple(waypoints), obstacles=tuple(obstacles), init=None, init_multipliers=None,
                   x_prev=tuple(map(float, x[tau - 1])))


def multipliers_zero(T: int) -> Multipliers:
    return Multipliers(np.zeros(T), np.zeros(T))


# --- shared solver shapes (one compile each for the whole NLP test run) ------------------------

SMALL = Bucket(128, 8, 1)
"""Bucket of the one-problem solves (batch width 1): T <= 128, 8 static discs, 1 moving-disc slot."""
BIG = Bucket(160, 9, 2)
"""Bucket of the batched solves (batch width 8): more steps, static and moving slots than any test problem uses."""
FAST = SolverOptions(chunk_iterations=None, penalty_starts=())
"""Default solver settings, one jitted call (no compaction: fewer compiled shapes), one penalty (the
default second solve at another penalty, ``penalty_starts``, is tested on its own and against IPOPT)."""

INSTANCE_KINDS = (
    (("static",), False), (("window",), True), (("moving",), False), (("static", "moving"), True),
    (("window", "static"), False), (("moving", "window"), True), (("static", "static"), False), (("window",), False),
)


def solve_alone(problem: NLPProblem, options: SolverOptions = FAST):
    """One problem alone: bucket :data:`SMALL`, batch width 1."""
    from lgpjax.nlp import solve_problems

    return solve_problems([problem], options, bucket=SMALL, batch_size=1)[0]


def solve_batch(problems, options: SolverOptions = FAST):
    """Up to 8 problems in one batch of width 8 in bucket :data:`BIG`."""
    from lgpjax.nlp import solve_problems

    return solve_problems(problems, options, bucket=BIG, batch_size=8)


@lru_cache(maxsize=1)
def skeleton_instances() -> tuple[NLPProblem, ...]:
    """Eight one-object skeleton NLPs (T 70 / 100) with static, windowed and moving human discs."""
    from lgpjax.lgp import instances

    rng = np.random.default_rng(1)
    return tuple(
        instances.random_instance(rng, n_objects=1, humans=kinds, final_move=final, problem_id=f"inst{k}")
        for k, (kinds, final) in enumerate(INSTANCE_KINDS)
    )


@lru_cache(maxsize=1)
def skeleton_batch_solutions():
    """:func:`solve_batch` of :func:`skeleton_instances` (computed once per test run)."""
    return tuple(solve_batch(list(skeleton_instances())))
