"""IPOPT baseline: the very same trajectory NLP built with CasADi and solved by IPOPT.

For tests and benchmarks of the JAX solver. The NLP (issue 3, ``lgpjax.nlp.problem``)
is written once here as CasADi SX expressions of the stacked free variables
``X = [x_1 .. x_T]`` (2 x T), with ``x_0`` fixed and ``x_{-1} = x_0``:

* ``f(X) = w_acc dt sum_{t=0}^{T-1} ||x_{t+1} - 2x_t + x_{t-1}||^2 / dt^4
  + w_vel dt sum_{t=0}^{T-1} ||x_{t+1} - x_t||^2 / dt^2 + w_obs dt sum_{t=1}^T exp(-alpha d(x_t))``
* ``h_k(X) = ||x_{t_k} - c_k|| - r_k = 0`` for every waypoint,
* ``d(x_t) - margin >= 0`` for ``t = 1..T``, where ``d`` is the soft-min
  ``-(1/gamma) log sum_i exp(-gamma d_i)`` of ``d_i = ||x - c_i|| - r_i - rho``, evaluated
  with the usual shift by ``m = min_i d_i`` (``d = m - (1/gamma) log sum_i exp(-gamma (d_i - m))``,
  the same value, no underflow).

IPOPT uses the exact Hessian of the Lagrangian (CasADi's AD) and MUMPS. The
baseline settings (:class:`IpoptOptions`) make IPOPT converge tightly on this NLP
(``tol 1e-8``), which is stricter than the paper's (DESIGN.md section 4: tol 9e-3,
200 iterations), so the baseline's cost is a reference optimum for the accuracy tests.

Both backends start from the same point: ``problem.init`` when given, else
:func:`lgpjax.nlp.ranking.initial_path`.

CasADi is an optional dependency (the ``ipopt`` extra); it is imported inside the
functions and a missing install raises :class:`IpoptUnavailableError`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lgpjax.errors import LgpjaxError
from lgpjax.nlp.problem import DEFAULT_TOL, NLPProblem, NLPSolution


class IpoptUnavailableError(LgpjaxError):
    """CasADi (which ships IPOPT) is not installed."""


@dataclass(frozen=True)
class IpoptOptions:
    """Settings of the IPOPT baseline.

    Attributes:
      tol: IPOPT's convergence tolerance on the scaled NLP error (``ipopt.tol``).
      constr_viol_tol: absolute constraint-violation tolerance for convergence (m).
      acceptable_tol: IPOPT's "acceptable" tolerance (used after ``acceptable_iter`` stalled steps).
      max_iter: iteration limit; hitting it gives status ``max_iter``.
      mu_strategy: barrier-parameter update rule (``"adaptive"`` or ``"monotone"``).
      linear_solver: IPOPT's sparse linear solver (MUMPS is the one CasADi ships).
      print_level: IPOPT's verbosity (0: silent).
    """

    tol: float = 1e-8
    constr_viol_tol: float = 1e-8
    acceptable_tol: float = 1e-6
    max_iter: int = 500
    mu_strategy: str = "adaptive"
    linear_solver: str = "mumps"
    print_level: int = 0

    def casadi_options(self) -> dict[str, Any]:
        """The ``nlpsol`` option dictionary."""
        return {
            "print_time": False,
            "error_on_fail": False,  # a failed solve is a verdict (status), not an exception
            "ipopt.sb": "yes",
            "ipopt.print_level": int(self.print_level),
            "ipopt.tol": float(self.tol),
            "ipopt.constr_viol_tol": float(self.constr_viol_tol),
            "ipopt.acceptable_tol": float(self.acceptable_tol),
            "ipopt.max_iter": int(self.max_iter),
            "ipopt.mu_strategy": self.mu_strategy,
            "ipopt.hessian_approximation": "exact",
            "ipopt.linear_solver": self.linear_solver,
        }


# IPOPT return statuses meaning "converged" (to tol, or to the acceptable level).
_CONVERGED = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
# Statuses meaning "stopped by a budget" (iterations or time).
_BUDGET = frozenset({"Maximum_Iterations_Exceeded", "Maximum_CpuTime_Exceeded", "Maximum_WallTime_Exceeded"})


def _casadi():
    try:
        import casadi
    except ImportError:
        raise IpoptUnavailableError(
            "the IPOPT backend needs CasADi; install the ipopt extra: pip install -e '.[ipopt]'"
        ) from None
    return casadi


def _expressions(problem: NLPProblem, ca) -> tuple[Any, Any, Any, Any]:
    """SX expressions ``(X, f, h, d)``: variables 2 x T, cost, waypoint residuals [K], smooth distances [T]."""
    T = problem.T
    w = problem.weights
    dt = float(problem.dt)
    X = ca.SX.sym("x", 2, T)
    x0 = ca.DM(np.asarray(problem.x0, dtype=float).reshape(2, 1))
    P = ca.horzcat(x0, x0, X)  # column j holds x_{j-1}: x_{-1}, x_0, x_1, ..., x_T
    acc = P[:, 2 : T + 2] - 2 * P[:, 1 : T + 1] + P[:, 0:T]  # x_{t+1} - 2x_t + x_{t-1}, t = 0..T-1
    vel = P[:, 2 : T + 2] - P[:, 1 : T + 1]  # x_{t+1} - x_t, t = 0..T-1
    f = w.acceleration * dt / dt**4 * ca.sumsqr(acc)
    if w.velocity != 0.0:
        f = f + w.velocity * dt / dt**2 * ca.sumsqr(vel)
    rho = float(problem.robot_radius)
    if problem.obstacles:
        dists = [
            ca.sqrt((X[0, :] - o.center[0]) ** 2 + (X[1, :] - o.center[1]) ** 2) - o.radius - rho
            for o in problem.obstacles
        ]
        m = dists[0]
        for di in dists[1:]:
            m = ca.fmin(m, di)
        total = 0
        for di in dists:
            total = total + ca.exp(-w.gamma * (di - m))
        d = m - ca.log(total) / w.gamma  # 1 x T
        f = f + w.obstacle * dt * ca.sum2(ca.exp(-w.alpha * d))
    else:
        d = ca.SX.zeros(1, 0)
    h = ca.vertcat(
        *[
            ca.sqrt((X[0, wp.t - 1] - wp.center[0]) ** 2 + (X[1, wp.t - 1] - wp.center[1]) ** 2) - wp.radius
            for wp in problem.waypoints
        ]
    ) if problem.waypoints else ca.SX.zeros(0, 1)
    return X, f, h, d.T


def _evaluate(problem: NLPProblem, function, trajectory: np.ndarray) -> tuple[float, float]:
    """``(f, max_violation)`` from the CasADi function ``x -> (f, h, d)`` at ``trajectory``."""
    x = np.asarray(trajectory, dtype=float)
    if x.shape == (problem.T + 1, 2):
        x = x[1:]
    if x.shape != (problem.T, 2):
        raise LgpjaxError(f"trajectory of shape {x.shape} for a problem with T={problem.T}")
    f, h, d = function(x.reshape(-1))
    h = np.asarray(h, dtype=float).ravel()
    d = np.asarray(d, dtype=float).ravel()
    violation = 0.0
    if h.size:
        violation = max(violation, float(np.max(np.abs(h))))
    if d.size:
        violation = max(violation, float(np.max(np.maximum(0.0, problem.margin - d))))
    return float(f), violation


def _start_point(problem: NLPProblem) -> np.ndarray:
    """``[T, 2]`` initial guess shared with the JAX backend."""
    if problem.init is not None:
        return np.asarray(problem.init, dtype=float).reshape(problem.T, 2)
    from lgpjax.nlp.ranking import initial_path

    return np.asarray(initial_path(problem), dtype=float).reshape(problem.T, 2)


class IpoptNLP:
    """One problem's NLP compiled into a CasADi ``nlpsol`` (build once, solve from any start).

    Attributes:
      problem: the problem.
      build_time_s: seconds spent building the expressions and the solver object.
    """

    def __init__(self, problem: NLPProblem, options: IpoptOptions | None = None) -> None:
        ca = _casadi()
        start = time.perf_counter()
        self.problem = problem
        self.options = options or IpoptOptions()
        X, f, h, d = _expressions(problem, ca)
        x = ca.vec(X)  # column-major: x_1x, x_1y, x_2x, ... == row-major flattening of [T, 2]
        self._n_eq = int(h.numel())
        self._n_ineq = int(d.numel())
        g = ca.vertcat(h, d)
        self._lbg = np.concatenate([np.zeros(self._n_eq), np.full(self._n_ineq, float(problem.margin))])
        self._ubg = np.concatenate([np.zeros(self._n_eq), np.full(self._n_ineq, np.inf)])
        self._solver = ca.nlpsol("lgpjax_nlp", "ipopt", {"x": x, "f": f, "g": g}, self.options.casadi_options())
        self._evaluate = ca.Function("evaluate", [x], [f, h, d])
        self.build_time_s = time.perf_counter() - start

    def evaluate(self, trajectory: np.ndarray) -> tuple[float, float]:
        """``(f, max_violation)`` at ``trajectory`` (``[T+1, 2]`` including ``x_0``, or ``[T, 2]``)."""
        return _evaluate(self.problem, self._evaluate, trajectory)

    def solve(self, init: np.ndarray | None = None, *, tol: float = DEFAULT_TOL) -> NLPSolution:
        """Solve from ``init`` (``[T, 2]``; None: the shared initial path); feasibility judged at ``tol``.

        Status: ``solved`` when IPOPT converged and ``max_violation <= tol``; ``max_iter``
        when IPOPT stopped at its iteration (or time) limit; ``infeasible`` otherwise
        (converged to an infeasible point, local infeasibility detected, restoration failed).
        ``time_s`` is the wall time of the IPOPT call alone (not the build).
        """
        x_init = _start_point(self.problem) if init is None else np.asarray(init, dtype=float).reshape(self.problem.T, 2)
        start = time.perf_counter()
        result = self._solver(x0=x_init.reshape(-1), lbg=self._lbg, ubg=self._ubg)
        elapsed = time.perf_counter() - start
        stats = self._solver.stats()
        x = np.asarray(result["x"], dtype=float).reshape(self.problem.T, 2)
        trajectory = np.vstack([np.asarray(self.problem.x0, dtype=float)[None, :], x])
        cost, violation = self.evaluate(trajectory)
        feasible = bool(np.isfinite(violation) and violation <= tol)
        return_status = str(stats.get("return_status", ""))
        if return_status in _CONVERGED and feasible:
            status = "solved"
        elif return_status in _BUDGET:
            status = "max_iter"
        else:
            status = "infeasible"
        return NLPSolution(
            id=self.problem.id,
            status=status,
            feasible=feasible,
            cost=cost,
            max_violation=violation,
            trajectory=trajectory,
            iterations=int(stats.get("iter_count", 0)),
            time_s=elapsed,
        )

    @property
    def last_return_status(self) -> str:
        """IPOPT's return status of the last :meth:`solve`."""
        return str(self._solver.stats().get("return_status", ""))


def solve_problems_ipopt(
    problems: Sequence[NLPProblem],
    *,
    tol: float = DEFAULT_TOL,
    options: IpoptOptions | None = None,
) -> list[NLPSolution]:
    """Solve each problem with IPOPT, one after the other (input order kept).

    Args:
      problems: the NLPs.
      tol: feasibility tolerance of the verdict (``max_violation <= tol``), not IPOPT's own tol.
      options: IPOPT settings (default :class:`IpoptOptions`).

    Returns:
      One :class:`NLPSolution` per problem; ``time_s`` is the IPOPT solve time (build excluded).
    """
    options = options or IpoptOptions()
    return [IpoptNLP(p, options).solve(tol=tol) for p in problems]


def evaluate_trajectory(problem: NLPProblem, trajectory: np.ndarray) -> tuple[float, float]:
    """Reference ``(f, max_violation)`` of ``trajectory`` (``[T+1, 2]`` or ``[T, 2]``) from the CasADi expressions.

    Independent of the JAX implementation; used by the tests to check the JAX solver's
    reported cost and violation.
    """
    ca = _casadi()
    X, f, h, d = _expressions(problem, ca)
    return _evaluate(problem, ca.Function("evaluate", [ca.vec(X)], [f, h, d]), trajectory)


__all__ = [
    "IpoptNLP",
    "IpoptOptions",
    "IpoptUnavailableError",
    "evaluate_trajectory",
    "solve_problems_ipopt",
]
