"""The human as NLP obstacles: :class:`HumanForecast` -> discs of a planning problem.

The forecast's step 0 is the planning moment (the NLP's ``x_0``); an NLP of horizon
``T`` covers steps ``0 .. T``. Kinds (:class:`HumanObstacles.kind`):

* ``placements`` (the reference's single planning): a static disc at the human's
  position at every ``human-at`` onset of the forecast, present over the whole
  horizon. ``human-at`` holds at step ``k`` when the human lies inside some location's
  area circle, ``||p_k - c_L|| <= r_area(L)``; an onset is a step where it holds and did
  not hold at the step before (step 0 counts when it holds there);
* ``current`` (the reference's dynamic planning): one static disc at the human's
  position now (step 0), present over the whole horizon;
* ``moving``: one disc moving along the forecast path, centre ``p_k`` at step ``k``,
  present at the steps with a human (window ``0 .. n - 1`` when the forecast ends
  before ``T``);
* ``sampled``: a static disc at every ``stride``-th forecast position ``p_k``, present in
  the window ``k - half_window .. k + half_window`` only (time-windowed discs);
* ``none``: no human disc.

The disc radius is the forecast's (0.2 m by default); the solver adds the robot's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from lgpjax.errors import ConfigError
from lgpjax.geometry.forecast import HumanForecast
from lgpjax.geometry.regions import location_index
from lgpjax.nlp.problem import Obstacle
from lgpjax.geometry.scene import Scene

HumanDiscKind = Literal["placements", "current", "moving", "sampled", "none"]


@dataclass(frozen=True)
class HumanObstacles:
    """How the human enters an NLP.

    Attributes:
      kind: ``placements``, ``current``, ``moving``, ``sampled`` or ``none`` (module docstring).
      stride: ``sampled``: steps between two discs.
      half_window: ``sampled``: a disc at step ``k`` exists at steps ``k - half_window .. k + half_window``.
      radius: disc radius override (m); None: the forecast's radius.
    """

    kind: HumanDiscKind = "current"
    stride: int = 10
    half_window: int = 10
    radius: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("placements", "current", "moving", "sampled", "none"):
            raise ConfigError(f"human_obstacles.kind must be placements, current, moving, sampled or none, got {self.kind!r}")
        if not isinstance(self.stride, int) or self.stride < 1:
            raise ConfigError(f"human_obstacles.stride must be an integer >= 1, got {self.stride!r}")
        if not isinstance(self.half_window, int) or self.half_window < 0:
            raise ConfigError(f"human_obstacles.half_window must be an integer >= 0, got {self.half_window!r}")
        if self.radius is not None and not self.radius >= 0:
            raise ConfigError(f"human_obstacles.radius must be >= 0 or null, got {self.radius!r}")


def human_at(forecast: HumanForecast, scene: Scene) -> np.ndarray:
    """``bool [n]``: ``human-at L`` holds for some location ``L`` at each forecast step."""
    if forecast.n_steps == 0:
        return np.zeros((0,), bool)
    return location_index(forecast.positions, scene) >= 0


def human_at_onsets(forecast: HumanForecast, scene: Scene) -> np.ndarray:
    """Steps ``k`` where ``human-at`` starts to hold (``at[k]`` and not ``at[k - 1]``; ``at[-1]`` is False)."""
    at = human_at(forecast, scene)
    before = np.concatenate([[False], at[:-1]])
    return np.flatnonzero(at & ~before)


def human_obstacles(
    forecast: HumanForecast, scene: Scene, config: HumanObstacles, horizon: int
) -> tuple[Obstacle, ...]:
    """The human's discs for an NLP of ``horizon`` steps that starts at the forecast's step 0."""
    if horizon < 1:
        raise ConfigError(f"human_obstacles: horizon must be >= 1, got {horizon}")
    n = forecast.n_steps
    if config.kind == "none" or n == 0:
        return ()
    radius = float(forecast.radius if config.radius is None else config.radius)
    p = forecast.positions
    if config.kind == "current":
        return (Obstacle((float(p[0, 0]), float(p[0, 1])), radius, name="human@0"),)
    if config.kind == "placements":
        return tuple(
            Obstacle((float(p[k, 0]), float(p[k, 1])), radius, name=f"human@{int(k)}")
            for k in human_at_onsets(forecast, scene)
        )
    last = min(horizon, n - 1)
    if config.kind == "moving":
        idx = np.minimum(np.arange(horizon + 1), n - 1)
        window = None if n - 1 >= horizon else (0, n - 1)
        return (Obstacle.moving(p[idx], radius, window=window, name="human(t)"),)
    # sampled
    return tuple(
        Obstacle((float(p[k, 0]), float(p[k, 1])), radius,
                 window=(max(0, k - config.half_window), min(horizon, k + config.half_window)), name=f"human@{k}")
        for k in range(0, last + 1, config.stride)
    )
