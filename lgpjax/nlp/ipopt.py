"""IPOPT baseline: the very same trajectory NLP built with CasADi and solved by IPOPT.

For tests and benchmarks of the JAX solver. The NLP (:mod:`lgpjax.nlp.problem`) is
written once here as CasADi SX expressions of the stacked free variables
``X = [x_1 .. x_T]`` (2 x T), with ``x_0`` fixed and ``x_{-1} = x_prev`` (default ``x_0``):

* ``f(X) = w_acc dt sum_{t=0}^{T-1} ||x_{t+1} - 2x_t + x_{t-1}||^2 / dt^4
  + w_vel dt sum_{t=0}^{T-1} ||x_{t+1} - x_t||^2 / dt^2
  + w_obs dt sum_{t=0}^{T-1} exp(-alpha d(x_t, t)) ||x_{t+1} - x_t||^2 / dt^2``
  (only at steps where some disc is present);
* ``h_s(X) = ||x_s - c_k|| - r_k = 0`` at every step ``s = t_k .. t_end_k`` of every waypoint;
* ``d(x_t, t) - margin >= 0`` for ``t = 1..T`` (steps where some disc is present), where
  ``d`` is the soft-min ``-(1/gamma) log sum_{i present at t} exp(-gamma d_i)`` of
  ``d_i = ||x - c_i(t)|| - r_i - rho``, evaluated with the usual shift by
  ``m = min_i d_i`` (the same value, no underflow). Built step by step, so windows and
  moving discs enter exactly as in the JAX backend.

IPOPT uses the exact Hessian of the Lagrangian (CasADi's AD) and MUMPS. The
baseline settings (:class:`IpoptOptions`) make IPOPT converge tightly on this NLP
(``tol 1e-8``), stricter than the reference optimiser's (tol 9e-3, 200 iterations),
so the baseline's cost is a reference optimum for the accuracy tests;
:meth:`IpoptOptions.reference` gives the reference optimiser's settings.

Both backends start from the same point: ``problem.init`` when given, else
:func:`lgpjax.nlp.init_path.initial_path`.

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
from lgpjax.nlp.problem import DEFAULT_TOL, NLPProblem, NLPSolution, problem_warnings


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

    @staticmethod
    def reference() -> "IpoptOptions":
        """The reference optimiser's settings: tol 9e-3, acceptable 1e-2, constraint violation 2e-2, 200 iterations."""
        return IpoptOptions(tol=9e-3, constr_viol_tol=2e-2, acceptable_tol=1e-2, max_iter=200)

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
    """SX expressions ``(X, f, h, d)``: variables 2 x T, cost, equality residuals, constrained smooth distances."""
    T = problem.T
    w = problem.weights
    dt = float(problem.dt)
    X = ca.SX.sym("x", 2, T)
    x0 = ca.DM(np.asarray(problem.x0, dtype=float).reshape(2, 1))
    xp = x0 if problem.x_prev is None else ca.DM(np.asarray(problem.x_prev, dtype=float).reshape(2, 1))
    P = ca.horzcat(xp, x0, X)  # column j holds x_{j-1}: x_{-1}, x_0, x_1, ..., x_T
    acc = P[:, 2 : T + 2] - 2 * P[:, 1 : T + 1] + P[:, 0:T]  # x_{t+1} - 2x_t + x_{t-1}, t = 0..T-1
    vel = P[:, 2 : T + 2] - P[:, 1 : T + 1]  # x_{t+1} - x_t, t = 0..T-1
    f = w.acceleration * dt / dt**4 * ca.sumsqr(acc)
    if w.velocity != 0.0:
        f = f + w.velocity * dt / dt**2 * ca.sumsqr(vel)
    rho = float(problem.robot_radius)
    distances: list[Any] = []  # d(x_t, t) for t = 0..T (None where no disc is present)
    for t in range(T + 1):
        discs = [(ob.center_at(t), ob.radius) for ob in problem.obstacles if ob.active_at(t)]
        if not discs:
            distances.append(None)
            continue
        point = P[:, t + 1]
        centers = np.array([c for c, _ in discs])
        reach = np.array([r + rho for _, r in discs])
        di = ca.sqrt((point[0] - ca.DM(centers[:, 0])) ** 2 + (point[1] - ca.DM(centers[:, 1])) ** 2) - ca.DM(reach)
        m = ca.mmin(di)
        distances.append(m - ca.log(ca.sum1(ca.exp(-w.gamma * (di - m)))) / w.gamma)
    potential = [ca.exp(-w.alpha * distances[t]) * ca.sumsqr(vel[:, t]) for t in range(T) if distances[t] is not None]
    if potential:
        f = f + w.obstacle * dt / dt**2 * ca.sum1(ca.vertcat(*potential))
    d = ca.vertcat(*[distances[t] for t in range(1, T + 1) if distances[t] is not None])
    if d.numel() == 0:
        d = ca.SX.zeros(0, 1)
    rows = []
    for wp in problem.waypoints:
        for step in range(wp.t, wp.last + 1):
            rows.append(ca.sqrt((X[0, step - 1] - wp.center[0]) ** 2 + (X[1, step - 1] - wp.center[1]) ** 2) - wp.radius)
    h = ca.vertcat(*rows) if rows else ca.SX.zeros(0, 1)
    return X, f, h, d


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
    from lgpjax.nlp.init_path import initial_path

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
            warnings=problem_warnings(self.problem),
        )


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
