"""Padded, fixed-shape problem batches and their shape buckets.

A :class:`ProblemBatch` is a pytree (NamedTuple) of arrays whose leading axis is the
problem; inside ``jax.vmap`` the same type holds one problem (no leading axis). Three
sizes are padded (STYLE.md habit 3):

* steps ``S >= T``: padded steps have ``step number > n_steps`` and are frozen by the
  solver (identity block in the Gauss-Newton matrix, zero gradient);
* waypoints ``K``: ``wp_mask`` False for padding (their step index is 1, unused);
* obstacles ``M``: ``obs_mask`` False for padding; each obstacle also carries an
  activity window ``obs_from <= s <= obs_to`` (steps, inclusive; default ``1..T``), so
  a predicted human placement can exist only at the moments it is predicted.

:func:`bucket_for` rounds sizes up to a small set (steps to a multiple of
``step_multiple``, waypoints / obstacles to powers of two) so that one compiled solver
serves many batches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from lgpjax.errors import LgpjaxError
from lgpjax.nlp.problem import NLPProblem


class ProblemError(LgpjaxError):
    """A problem handed to the solver is malformed (the message names the problem id and field)."""


class Bucket(NamedTuple):
    """Static padded sizes of a batch.

    Attributes:
      steps: padded horizon ``S`` (>= every problem's ``T``).
      waypoints: padded waypoint count ``K``.
      obstacles: padded obstacle count ``M``.
    """

    steps: int
    waypoints: int
    obstacles: int


class ProblemBatch(NamedTuple):
    """Traced arrays of ``N`` padded problems (shapes with the leading ``N``; inside vmap without it).

    Attributes:
      x0: ``[N, 2]`` fixed start ``x_0``.
      n_steps: ``[N]`` int, the real horizon ``T``.
      dt: ``[N]`` time step.
      robot_radius: ``[N]`` ``rho``.
      margin: ``[N]`` inequality margin.
      w_acc, w_vel, w_obs, alpha, gamma: ``[N]`` weights (see :class:`lgpjax.nlp.problem.Weights`).
      wp_step: ``[N, K]`` int, 1-based step ``t_k`` of each waypoint.
      wp_center: ``[N, K, 2]``; wp_radius: ``[N, K]``; wp_mask: ``[N, K]`` bool.
      obs_center: ``[N, M, 2]``; obs_radius: ``[N, M]``; obs_mask: ``[N, M]`` bool.
      obs_from, obs_to: ``[N, M]`` int, inclusive activity window in steps.
      init: ``[N, S, 2]`` initial ``x_1..x_S`` (padded steps repeat ``x_T``).
    """

    x0: np.ndarray
    n_steps: np.ndarray
    dt: np.ndarray
    robot_radius: np.ndarray
    margin: np.ndarray
    w_acc: np.ndarray
    w_vel: np.ndarray
    w_obs: np.ndarray
    alpha: np.ndarray
    gamma: np.ndarray
    wp_step: np.ndarray
    wp_center: np.ndarray
    wp_radius: np.ndarray
    wp_mask: np.ndarray
    obs_center: np.ndarray
    obs_radius: np.ndarray
    obs_mask: np.ndarray
    obs_from: np.ndarray
    obs_to: np.ndarray
    init: np.ndarray

    @property
    def size(self) -> int:
        """Number of problems ``N``."""
        return int(self.x0.shape[0])

    @property
    def bucket(self) -> Bucket:
        """The padded sizes ``(S, K, M)``."""
        return Bucket(int(self.init.shape[-2]), int(self.wp_step.shape[-1]), int(self.obs_mask.shape[-1]))


def _pow2_at_least(n: int, minimum: int) -> int:
    return max(minimum, 1 << max(0, math.ceil(math.log2(max(n, 1)))))


def bucket_for(problems: Sequence[NLPProblem], step_multiple: int = 64) -> Bucket:
    """Smallest bucket holding every problem: ``S`` = max T rounded up to ``step_multiple``,
    ``K`` and ``M`` = max counts rounded up to powers of two (at least 4 and 8)."""
    if not problems:
        raise ProblemError("no problems given")
    t_max = max(int(p.T) for p in problems)
    k_max = max(len(p.waypoints) for p in problems)
    m_max = max(len(p.obstacles) for p in problems)
    steps = step_multiple * math.ceil(max(t_max, 1) / step_multiple)
    return Bucket(steps, _pow2_at_least(k_max, 4), _pow2_at_least(m_max, 8))


def _finite(value, what: str, pid: str) -> None:
    if not np.all(np.isfinite(np.asarray(value, dtype=float))):
        raise ProblemError(f"problem {pid!r}: {what} must be finite, got {value!r}")


def validate_problem(p: NLPProblem) -> None:
    """Host-side checks before tracing; raises :class:`ProblemError` naming the id and field."""
    pid = p.id
    if not isinstance(p.T, (int, np.integer)) or p.T < 1:
        raise ProblemError(f"problem {pid!r}: T must be an integer >= 1, got {p.T!r}")
    if np.shape(p.x0) != (2,):
        raise ProblemError(f"problem {pid!r}: x0 must be [x, y], got {p.x0!r}")
    _finite(p.x0, "x0", pid)
    for name in ("dt", "robot_radius", "margin"):
        _finite(getattr(p, name), name, pid)
    if p.dt <= 0:
        raise ProblemError(f"problem {pid!r}: dt must be > 0, got {p.dt}")
    if p.robot_radius < 0:
        raise ProblemError(f"problem {pid!r}: robot_radius must be >= 0, got {p.robot_radius}")
    w = p.weights
    for name in ("acceleration", "velocity", "obstacle", "alpha", "gamma"):
        value = getattr(w, name)
        _finite(value, f"weights.{name}", pid)
        if value < 0 or (name == "gamma" and value <= 0):
            raise ProblemError(f"problem {pid!r}: weights.{name} must be {'> 0' if name == 'gamma' else '>= 0'}, got {value}")
    if w.acceleration <= 0 and w.velocity <= 0:
        raise ProblemError(f"problem {pid!r}: weights.acceleration or weights.velocity must be > 0")
    if not p.waypoints:
        raise ProblemError(f"problem {pid!r}: needs at least one waypoint (the goal at t = T)")
    for k, wp in enumerate(p.waypoints):
        if not isinstance(wp.t, (int, np.integer)) or not 1 <= wp.t <= p.T:
            raise ProblemError(f"problem {pid!r}: waypoints[{k}].t must be an integer in 1..{p.T}, got {wp.t!r}")
        if np.shape(wp.center) != (2,):
            raise ProblemError(f"problem {pid!r}: waypoints[{k}].center must be [x, y], got {wp.center!r}")
        _finite(wp.center, f"waypoints[{k}].center", pid)
        _finite(wp.radius, f"waypoints[{k}].radius", pid)
        if wp.radius < 0:
            raise ProblemError(f"problem {pid!r}: waypoints[{k}].radius must be >= 0, got {wp.radius}")
    for i, ob in enumerate(p.obstacles):
        if np.shape(ob.center) != (2,):
            raise ProblemError(f"problem {pid!r}: obstacles[{i}].center must be [x, y], got {ob.center!r}")
        _finite(ob.center, f"obstacles[{i}].center", pid)
        _finite(ob.radius, f"obstacles[{i}].radius", pid)
        if ob.radius < 0:
            raise ProblemError(f"problem {pid!r}: obstacles[{i}].radius must be >= 0, got {ob.radius}")
    if p.init is not None:
        init = np.asarray(p.init, dtype=float)
        if init.shape != (p.T, 2):
            raise ProblemError(f"problem {pid!r}: init must have shape [T, 2] = [{p.T}, 2], got {list(init.shape)}")
        _finite(init, "init", pid)


def build_batch(
    problems: Sequence[NLPProblem],
    bucket: Bucket | None = None,
    obstacle_windows: Sequence[Sequence[tuple[int, int]] | None] | None = None,
    step_multiple: int = 64,
) -> ProblemBatch:
    """Validate and pad ``problems`` into one host-side (numpy float64) :class:`ProblemBatch`.

    Args:
      problems: the NLPs; their order is the batch order.
      bucket: padded sizes (default :func:`bucket_for`); must hold every problem.
      obstacle_windows: optional, per problem, one inclusive ``(t_from, t_to)`` step window
        per obstacle (None: every obstacle present at all steps ``1..T``).
      step_multiple: step rounding used when ``bucket`` is None.

    Returns:
      The batch; ``init`` is ``problem.init`` or :func:`lgpjax.nlp.ranking.initial_path`.
    """
    from lgpjax.nlp.ranking import initial_path

    for p in problems:
        validate_problem(p)
    if bucket is None:
        bucket = bucket_for(problems, step_multiple)
    S, K, M = bucket
    n = len(problems)
    for p in problems:
        if p.T > S or len(p.waypoints) > K or len(p.obstacles) > M:
            raise ProblemError(
                f"problem {p.id!r}: (T, waypoints, obstacles) = ({p.T}, {len(p.waypoints)}, "
                f"{len(p.obstacles)}) does not fit bucket {tuple(bucket)}"
            )
    if obstacle_windows is not None and len(obstacle_windows) != n:
        raise ProblemError(f"obstacle_windows has {len(obstacle_windows)} entries for {n} problems")

    f = np.float64
    out = dict(
        x0=np.zeros((n, 2), f),
        n_steps=np.zeros((n,), np.int32),
        dt=np.zeros((n,), f),
        robot_radius=np.zeros((n,), f),
        margin=np.zeros((n,), f),
        w_acc=np.zeros((n,), f),
        w_vel=np.zeros((n,), f),
        w_obs=np.zeros((n,), f),
        alpha=np.zeros((n,), f),
        gamma=np.ones((n,), f),
        wp_step=np.ones((n, K), np.int32),
        wp_center=np.zeros((n, K, 2), f),
        wp_radius=np.zeros((n, K), f),
        wp_mask=np.zeros((n, K), bool),
        obs_center=np.zeros((n, M, 2), f),
        obs_radius=np.zeros((n, M), f),
        obs_mask=np.zeros((n, M), bool),
        obs_from=np.ones((n, M), np.int32),
        obs_to=np.zeros((n, M), np.int32),
        init=np.zeros((n, S, 2), f),
    )
    for i, p in enumerate(problems):
        out["x0"][i] = p.x0
        out["n_steps"][i] = p.T
        out["dt"][i] = p.dt
        out["robot_radius"][i] = p.robot_radius
        out["margin"][i] = p.margin
        out["w_acc"][i] = p.weights.acceleration
        out["w_vel"][i] = p.weights.velocity
        out["w_obs"][i] = p.weights.obstacle
        out["alpha"][i] = p.weights.alpha
        out["gamma"][i] = p.weights.gamma
        for k, wp in enumerate(p.waypoints):
            out["wp_step"][i, k] = wp.t
            out["wp_center"][i, k] = wp.center
            out["wp_radius"][i, k] = wp.radius
            out["wp_mask"][i, k] = True
        windows = None if obstacle_windows is None else obstacle_windows[i]
        if windows is not None and len(windows) != len(p.obstacles):
            raise ProblemError(
                f"problem {p.id!r}: obstacle_windows has {len(windows)} windows for {len(p.obstacles)} obstacles"
            )
        for j, ob in enumerate(p.obstacles):
            out["obs_center"][i, j] = ob.center
            out["obs_radius"][i, j] = ob.radius
            out["obs_mask"][i, j] = True
            t_from, t_to = (1, p.T) if windows is None else windows[j]
            if not (isinstance(t_from, (int, np.integer)) and isinstance(t_to, (int, np.integer))):
                raise ProblemError(f"problem {p.id!r}: obstacle_windows[{j}] must be two integers, got {windows[j]!r}")
            out["obs_from"][i, j] = t_from
            out["obs_to"][i, j] = t_to
        init = initial_path(p) if p.init is None else np.asarray(p.init, dtype=f)
        out["init"][i, : p.T] = init
        out["init"][i, p.T :] = init[-1]
    return ProblemBatch(**out)


def take(batch: ProblemBatch, index: np.ndarray) -> ProblemBatch:
    """The sub-batch (or re-ordered / repeated batch) ``batch[index]`` (host side)."""
    return ProblemBatch(*(np.asarray(a)[index] for a in batch))
