"""The trajectory NLP of one skeleton (DESIGN.md sections 3-4).

A skeleton ``a_1 .. a_n`` becomes consecutive phases of fixed length (``move`` 30
steps, ``pick`` / ``place`` 5 steps at 10 Hz). At the end of every phase the robot
must be on the limit circle of the location it is at (``move L``: L; ``pick X L`` /
``place X L``: L), ``||x_{t_k} - c_L|| - r_lim(L) = 0``; the last phase ends at
``t = T``, so its waypoint is the goal manifold.

Initial path: straight segments between one target point per phase, chosen by the
path-initialisation mode, each over its phase: ``outer`` takes the fixed landmark
of each limit circle; ``nearest`` takes the point of the circle nearest to the
previous target (the start first). Pick / place phases hold the point.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from lgpjax.errors import LgpjaxError
from lgpjax.nlp.problem import NLPProblem, Obstacle, Waypoint, Weights
from lgpjax.scene import Scene

InitMode = Literal["outer", "nearest"]


@dataclass(frozen=True)
class PhaseDurations:
    """Phase lengths in steps of ``dt`` (the paper's: move 30, pick 5, place 5 at 10 Hz)."""

    move: int = 30
    pick: int = 5
    place: int = 5

    def of(self, action: str) -> int:
        try:
            return int(getattr(self, action))
        except AttributeError:
            raise LgpjaxError(f"no phase duration for action {action!r} (known: move, pick, place)") from None


def _action_location(action: Sequence[str]) -> str:
    """The location an action happens at: ``move L`` -> L, ``pick X L`` / ``place X L`` -> L."""
    name = action[0]
    if name == "move" and len(action) == 2:
        return action[1]
    if name in ("pick", "place") and len(action) == 3:
        return action[2]
    raise LgpjaxError(f"cannot place action {list(action)} in the scene (expected move L, pick X L, place X L)")


def skeleton_nlp(
    skeleton: Sequence[Sequence[str]],
    scene: Scene,
    x0: Sequence[float],
    *,
    problem_id: str = "skeleton",
    durations: PhaseDurations = PhaseDurations(),
    init_mode: InitMode = "outer",
    extra_obstacles: Sequence[Obstacle] = (),
    weights: Weights = Weights(),
    dt: float = 0.1,
    margin: float = 0.0,
) -> NLPProblem:
    """The NLP of ``skeleton`` from ``x0`` with the scene's static obstacles plus ``extra_obstacles``."""
    if not skeleton:
        raise LgpjaxError("an empty skeleton has no trajectory")
    if init_mode not in ("outer", "nearest"):
        raise LgpjaxError(f"unknown path-initialisation mode {init_mode!r} (outer or nearest)")
    start = np.asarray(x0, dtype=float)
    waypoints: list[Waypoint] = []
    targets: list[np.ndarray] = []
    steps: list[int] = []
    t, target = 0, start
    for action in skeleton:
        location = scene.location(_action_location(action))
        n = durations.of(action[0])
        if n < 1:
            raise LgpjaxError(f"phase of {list(action)} has {n} steps; need at least 1")
        if action[0] == "move":
            target = location.landmark() if init_mode == "outer" else location.nearest_limit_point(target)
        t += n
        waypoints.append(Waypoint(t, (float(location.center[0]), float(location.center[1])), location.limit_radius))
        targets.append(np.asarray(target, dtype=float))
        steps.append(n)
    path, previous = [], start
    for target, n in zip(targets, steps):
        s = np.arange(1, n + 1)[:, None] / n
        path.append(previous + s * (target - previous))
        previous = target
    obstacles = tuple(Obstacle((float(x), float(y)), float(r)) for x, y, r in scene.static_obstacles())
    return NLPProblem(
        id=problem_id,
        x0=(float(start[0]), float(start[1])),
        T=t,
        waypoints=tuple(waypoints),
        obstacles=obstacles + tuple(extra_obstacles),
        dt=dt,
        robot_radius=scene.robot_radius,
        weights=weights,
        margin=margin,
        init=np.concatenate(path, axis=0),
    )
