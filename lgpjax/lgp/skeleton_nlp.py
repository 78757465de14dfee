"""The trajectory NLP of one skeleton: the only skeleton -> NLP builder.

A skeleton ``a_1 .. a_n`` becomes consecutive phases of fixed length (``move`` 30
steps, ``pick`` / ``place`` 5 steps at 10 Hz): phase ``i`` covers steps
``t_{i-1} + 1 .. t_i`` (``t_0 = 0``, ``t_n = T``).

Waypoint equalities ``||x_s - c_L|| - r_lim(L) = 0``:

* a ``move L`` phase ends on the limit circle of ``L`` (step ``t_i``);
* the pick / place phases after it keep the robot on that circle at every one of
  their steps: one waypoint holds from the end of the move through the end of the
  last pick / place at ``L`` (``Waypoint(t, c, r, t_end)``);
* pick / place phases at the start of a skeleton (the robot is already at ``L``)
  hold from step 1 to their end.

The last action ends on the goal manifold. Free phases (``wait`` before a move, ``park``
after the last action; :mod:`lgpjax.lgp.phases`) constrain nothing while they last: the
robot may move anywhere the obstacle inequalities allow. A park phase ends back on the
limit circle of its location (``Waypoint(T, c, r)``, so that ``agent-at`` holds when the
human is gone; an NLP also needs at least one waypoint).

Initial path: straight segments between one target point per phase, chosen by the
path-initialisation mode, each over its phase: ``outer`` takes the fixed landmark
of each limit circle; ``nearest`` takes the point of the circle nearest to the
previous target (the start first). Pick / place and free phases hold the point.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from lgpjax.errors import LgpjaxError
from lgpjax.lgp.phases import DEFAULT_DT, Action, Phase, PhaseDurations, action_location, skeleton_phases  # noqa: F401
from lgpjax.nlp.problem import Multipliers, NLPProblem, Obstacle, Waypoint, Weights
from lgpjax.geometry.scene import Scene

InitMode = Literal["outer", "nearest"]


def _waypoints(phases: Sequence[Phase], scene: Scene) -> list[Waypoint]:
    """Move ends and the holds through the pick / place phases that follow them (module docstring)."""
    waypoints: list[Waypoint] = []
    for phase in phases:
        if phase.free:
            if phase.action[0] == "park" and phase.location is not None:
                loc = scene.location(phase.location)
                waypoints.append(Waypoint(phase.end, (float(loc.center[0]), float(loc.center[1])), loc.limit_radius))
            continue
        loc = scene.location(phase.location)
        center, radius = (float(loc.center[0]), float(loc.center[1])), loc.limit_radius
        if phase.action[0] == "move":
            waypoints.append(Waypoint(phase.end, center, radius))
            continue
        last = waypoints[-1] if waypoints else None
        if last is not None and last.center == center and last.radius == radius and last.last == phase.start:
            waypoints[-1] = Waypoint(last.t, center, radius, phase.end)  # extend the hold
        else:
            waypoints.append(Waypoint(phase.start + 1, center, radius, phase.end))
    return [w if w.t_end != w.t else Waypoint(w.t, w.center, w.radius) for w in waypoints]


def initial_targets(phases: Sequence[Phase], scene: Scene, x0: np.ndarray, init_mode: InitMode) -> list[np.ndarray]:
    """One target point per phase: the landmark (``outer``) or nearest point (``nearest``) of each move."""
    if init_mode not in ("outer", "nearest"):
        raise LgpjaxError(f"unknown path-initialisation mode {init_mode!r} (outer or nearest)")
    targets, target = [], np.asarray(x0, dtype=float)
    for phase in phases:
        if phase.action[0] == "move":
            loc = scene.location(phase.location)
            target = loc.landmark() if init_mode == "outer" else loc.nearest_limit_point(target)
        elif phase.action[0] == "park" and phase.location is not None:
            target = scene.location(phase.location).nearest_limit_point(target)
        targets.append(np.asarray(target, dtype=float))
    return targets


def straight_path(x0: np.ndarray, phases: Sequence[Phase], targets: Sequence[np.ndarray]) -> np.ndarray:
    """``[T, 2]``: ``x_s = p_{i-1} + (s - t_{i-1}) / (t_i - t_{i-1}) (p_i - p_{i-1})`` in phase ``i``."""
    path, previous = [], np.asarray(x0, dtype=float)
    for phase, target in zip(phases, targets):
        n = phase.end - phase.start
        s = np.arange(1, n + 1)[:, None] / n
        path.append(previous + s * (target - previous))
        previous = target
    return np.concatenate(path, axis=0)


def skeleton_nlp(
    skeleton: Sequence[Action],
    scene: Scene,
    x0: Sequence[float],
    *,
    problem_id: str = "skeleton",
    durations: PhaseDurations = PhaseDurations(),
    init_mode: InitMode = "outer",
    extra_obstacles: Sequence[Obstacle] = (),
    weights: Weights = Weights(),
    dt: float = DEFAULT_DT,
    margin: float = 0.0,
    init: np.ndarray | None = None,
    init_multipliers: Multipliers | None = None,
) -> NLPProblem:
    """The NLP of ``skeleton`` from ``x0`` with the scene's furniture and chairs plus ``extra_obstacles``.

    Args:
      skeleton: actions ``("move", L)``, ``("pick", X, L)``, ``("place", X, L)``.
      scene: locations (limit circles, obstacle circles) and chairs.
      x0: the robot's current position.
      problem_id: the NLP's id.
      durations: phase lengths in steps.
      init_mode: ``outer`` or ``nearest`` straight initial path (ignored when ``init`` is given).
      extra_obstacles: e.g. human discs (static, windowed or moving).
      weights, dt, margin: NLP constants.
      init: optional warm-start trajectory ``[T, 2]`` (e.g. a shifted previous solution).
      init_multipliers: optional warm-start multipliers.
    """
    return phases_nlp(skeleton_phases(skeleton, durations), scene, x0, problem_id=problem_id, init_mode=init_mode,
                      extra_obstacles=extra_obstacles, weights=weights, dt=dt, margin=margin, init=init,
                      init_multipliers=init_multipliers)


def phases_nlp(
    phases: Sequence[Phase],
    scene: Scene,
    x0: Sequence[float],
    *,
    problem_id: str = "skeleton",
    init_mode: InitMode = "outer",
    extra_obstacles: Sequence[Obstacle] = (),
    weights: Weights = Weights(),
    dt: float = DEFAULT_DT,
    margin: float = 0.0,
    init: np.ndarray | None = None,
    init_multipliers: Multipliers | None = None,
) -> NLPProblem:
    """The NLP of timed ``phases`` (:mod:`lgpjax.lgp.phases`, first starting at 0): as :func:`skeleton_nlp`;
    a ``wait`` adds no waypoint, a ``park`` only its end (module docstring); in the initial path both hold
    the previous target (a park phase from off its circle goes to the circle's nearest point)."""
    start = np.asarray(x0, dtype=float)
    waypoints = _waypoints(phases, scene)
    if init is None:
        init = straight_path(start, phases, initial_targets(phases, scene, start, init_mode))
    obstacles = tuple(Obstacle((float(x), float(y)), float(r)) for x, y, r in scene.static_obstacles())
    return NLPProblem(
        id=problem_id,
        x0=(float(start[0]), float(start[1])),
        T=phases[-1].end,
        waypoints=tuple(waypoints),
        obstacles=obstacles + tuple(extra_obstacles),
        dt=dt,
        robot_radius=scene.robot_radius,
        weights=weights,
        margin=margin,
        init=np.asarray(init, dtype=float),
        init_multipliers=init_multipliers,
    )
