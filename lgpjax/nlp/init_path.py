"""The default initial path of an NLP (used by both backends when ``problem.init`` is None).

A chain of straight segments ``x_0 -> p_1 -> p_2 -> ...`` where ``p_k`` is the point of
waypoint k's circle nearest to ``p_{k-1}`` (``p_0 = x_0``; waypoints in order of their
first step ``t_k``). Segment k is traversed at constant speed from the end of the
previous waypoint's steps ``e_{k-1}`` (``e_0 = 0``) to ``t_k``:
``x_t = p_{k-1} + (t - e_{k-1}) / (t_k - e_{k-1}) (p_k - p_{k-1})`` for ``e_{k-1} < t <= t_k``;
during a hold (``t_k .. t_end_k``) and after the last waypoint the path stays at ``p_k``.
"""

from __future__ import annotations

import numpy as np

from lgpjax.geometry.regions import nearest_circle_point
from lgpjax.nlp.problem import NLPProblem


def initial_path(problem: NLPProblem) -> np.ndarray:
    """``[T, 2]`` float64: the straight-segment initial path ``x_1..x_T`` of the module docstring."""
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
        path[wp.t - 1 : wp.last] = point
        prev_point, prev_t = point, max(prev_t, wp.last)
    path[prev_t:] = prev_point
    return path
