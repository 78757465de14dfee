"""Host-side description of one trajectory NLP (the exact definition of issue 3).

Free variables ``x_1..x_T`` in R^2; ``x_0`` is the fixed start and ``x_{-1} = x_0``
(the robot starts at rest). Obstacles are discs ``(c_i, r_i)``; the robot is a disc of
radius ``rho``. With ``d_i(x) = ||x - c_i|| - r_i - rho`` and the soft-min
``d(x) = -(1/gamma) log sum_i exp(-gamma d_i(x))``:

* cost ``f(x) = w_acc dt sum_{t=0}^{T-1} ||x_{t+1} - 2x_t + x_{t-1}||^2 / dt^4
  + w_vel dt sum_{t=0}^{T-1} ||x_{t+1} - x_t||^2 / dt^2
  + w_obs dt sum_{t=1}^{T} exp(-alpha d(x_t))``;
* equalities ``h_k = ||x_{t_k} - c_k|| - r_k = 0`` for every waypoint k;
* inequalities ``d(x_t) >= margin`` for ``t = 1..T``.

A solution is feasible when ``max(max_k |h_k|, max_t max(0, margin - d(x_t))) <= tol``.

This module is plain Python / numpy (static, validated on the host); the traced,
padded batch is built from a list of these by ``lgpjax.nlp.batch``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DEFAULT_TOL = 1e-3


@dataclass(frozen=True)
class Weights:
    """Cost weights and smoothing constants.

    Attributes:
      acceleration: ``w_acc``, weight of the squared acceleration term.
      velocity: ``w_vel``, weight of the squared velocity term.
      obstacle: ``w_obs``, weight of the obstacle potential ``exp(-alpha d)``.
      alpha: decay rate of the obstacle potential (1/m).
      gamma: sharpness of the soft-min over obstacles (1/m).
    """

    acceleration: float = 20.0
    velocity: float = 0.0
    obstacle: float = 1e3
    alpha: float = 7.0
    gamma: float = 60.0


@dataclass(frozen=True)
class Waypoint:
    """Equality ``||x_t - center|| - radius = 0`` at step ``t`` (1 <= t <= T)."""

    t: int
    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class Obstacle:
    """A disc obstacle ``(center, radius)``."""

    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class NLPProblem:
    """One trajectory NLP.

    Attributes:
      id: identifier echoed in the solution.
      x0: fixed start position ``x_0``.
      T: number of free steps.
      waypoints: waypoint equalities; the last one, at ``t = T``, is the goal manifold.
      obstacles: disc obstacles.
      dt: time step (s).
      robot_radius: ``rho``.
      weights: cost weights.
      margin: inequality margin on the smooth distance.
      init: optional initial trajectory ``[T, 2]`` for ``x_1..x_T`` (None: straight-line path).
    """

    id: str
    x0: tuple[float, float]
    T: int
    waypoints: tuple[Waypoint, ...]
    obstacles: tuple[Obstacle, ...]
    dt: float = 0.1
    robot_radius: float = 0.1
    weights: Weights = field(default_factory=Weights)
    margin: float = 0.0
    init: np.ndarray | None = field(default=None, compare=False)


@dataclass(frozen=True)
class NLPSolution:
    """Result of one solve (the CLI's output record).

    Attributes:
      id: the problem's id.
      status: ``"solved"``, ``"infeasible"`` or ``"max_iter"``.
      feasible: ``max_violation <= tol``.
      cost: ``f`` at the returned trajectory.
      max_violation: largest equality / inequality violation (m).
      trajectory: ``[T+1, 2]`` including ``x_0``.
      iterations: inner iterations used.
      time_s: wall time attributed to this problem (batch time / batch size for batched solves).
    """

    id: str
    status: str
    feasible: bool
    cost: float
    max_violation: float
    trajectory: np.ndarray
    iterations: int
    time_s: float
