"""Initial paths and ranking costs (issue 3: the ranking cost of a skeleton is ``f`` on its initial path).

The initial path (DESIGN.md section 3, ``nearest`` mode) is a chain of straight
segments ``x_0 -> p_1 -> p_2 -> ...`` where ``p_k`` is the point of waypoint k's
circle nearest to ``p_{k-1}`` (``p_0 = x_0``); segment k is traversed at constant
speed over its phase ``t_{k-1} .. t_k`` (``t_0 = 0``):
``x_t = p_{k-1} + (t - t_{k-1}) / (t_k - t_{k-1}) (p_k - p_{k-1})`` for
``t_{k-1} < t <= t_k``. Steps after the last waypoint stay at its point. Both backends
(JAX and IPOPT) start from this path when ``problem.init`` is None.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial

import jax
import numpy as np

from lgpjax.nlp import terms
from lgpjax.nlp.problem import NLPProblem


def nearest_circle_point(point: np.ndarray, center: np.ndarray, radius: float) -> np.ndarray:
    """The point of the circle ``(center, radius)`` closest to ``point`` (``center + (r, 0)`` if they coincide)."""
    v = np.asarray(point, float) - np.asarray(center, float)
    n = float(np.hypot(v[0], v[1]))
    direction = np.array([1.0, 0.0]) if n == 0.0 else v / n
    return np.asarray(center, float) + radius * direction


def initial_path(problem: NLPProblem) -> np.ndarray:
    """``[T, 2]`` float64: the straight-segment initial path ``x_1..x_T`` described in the module docstring.

    Waypoints are taken in order of their step ``t`` (stable for equal steps; a
    zero-length phase just moves the target).
    """
    T = int(problem.T)
    path = np.empty((T, 2), dtype=np.float64)
    prev_point = np.asarray(problem.x0, dtype=np.float64)
    prev_t = 0
    for wp in sorted(problem.waypoints, key=lambda w: w.t):
        point = nearest_circle_point(prev_point, wp.center, wp.radius)
        if wp.t > prev_t:
            t = np.arange(prev_t + 1, wp.t + 1, dtype=np.float64)
            frac = ((t - prev_t) / (wp.t - prev_t))[:, None]
            path[prev_t : wp.t] = prev_point + frac * (point - prev_point)
        prev_point, prev_t = point, max(prev_t, wp.t)
    path[prev_t:] = prev_point
    return path


@partial(jax.jit)
def ranking_cost(batch) -> jax.Array:
    """``[N]``: issue 3's cost ``f`` of every problem of a padded batch at its ``init`` path (jitted, vmapped)."""
    return jax.vmap(lambda p: terms.cost(p.init, p))(batch)


def ranking_costs(problems: Sequence[NLPProblem], dtype: str = "float64") -> np.ndarray:
    """``[N]`` float: ``f`` on the initial path of every problem (one batched, jitted call per bucket).

    The initial path is ``problem.init`` when given (e.g. the ``outer`` landmark path that
    :func:`lgpjax.lgp.skeleton_nlp` builds), else :func:`initial_path` (``nearest`` mode):
    the ranking cost is ``f`` on the straight path the chosen path-initialisation mode gives.
    float64 by default (enabled in a scope with ``jax.enable_x64``); float32 agrees to
    about 1e-6 relative.
    """
    from lgpjax.nlp.batch import build_batch
    from lgpjax.nlp.solver import to_device

    problems = list(problems)
    if not problems:
        return np.zeros((0,), np.float64)
    batch = build_batch(problems)
    with jax.enable_x64(dtype == "float64"):
        return np.asarray(ranking_cost(to_device(batch, dtype)), dtype=np.float64)
