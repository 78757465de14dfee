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

**Forecast-uncertainty margin** (:attr:`HumanObstacles.margin`, ``moving`` and ``sampled``
only): a schedule ``((s_0 = 0, m_0), (s_1, m_1), ..)`` of lead times ``s_i`` (s, strictly
increasing) and extra radii ``m_i >= 0`` (m). A disc centred at forecast step ``k`` (lead
``k dt``, ``dt`` the forecast's step) gets radius ``r + m_i`` with ``i`` the last entry whose
``s_i <= k dt`` (piecewise constant, from lead 0 on). ``moving`` becomes one moving disc per
entry whose window ``ceil(s_i / dt) .. ceil(s_{i+1} / dt) - 1`` meets the forecast (the last
window up to the forecast's end), so the NLP keeps ``r + rho + m_i`` from the forecast centre
during that window: while the real human is within ``m_i`` of its forecast the robot keeps
``r + rho`` from it (triangle inequality). With the default empty schedule the discs are
those above, unchanged.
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
      margin: forecast-uncertainty schedule ``((lead_s, extra_m), ...)`` (module docstring);
        ``()``: none. Only ``moving`` and ``sampled`` take one.
    """

    kind: HumanDiscKind = "current"
    stride: int = 10
    half_window: int = 10
    radius: float | None = None
    margin: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in ("placements", "current", "moving", "sampled", "none"):
            raise ConfigError(f"human_obstacles.kind must be placements, current, moving, sampled or none, got {self.kind!r}")
        if not isinstance(self.stride, int) or self.stride < 1:
            raise ConfigError(f"human_obstacles.stride must be an integer >= 1, got {self.stride!r}")
        if not isinstance(self.half_window, int) or self.half_window < 0:
            raise ConfigError(f"human_obstacles.half_window must be an integer >= 0, got {self.half_window!r}")
        if self.radius is not None and not self.radius >= 0:
            raise ConfigError(f"human_obstacles.radius must be >= 0 or null, got {self.radius!r}")
        margin = tuple(tuple(entry) for entry in self.margin)
        object.__setattr__(self, "margin", margin)
        if margin:
            check_margin(margin)
            if self.kind not in ("moving", "sampled"):
                raise ConfigError(f"human_obstacles.margin needs kind moving or sampled (a disc per forecast step), "
                                  f"got kind {self.kind!r}")


def check_margin(margin: tuple[tuple[float, float], ...]) -> None:
    """Raise :class:`ConfigError` unless ``margin`` is ``((0, m_0), (s_1, m_1), ..)`` with finite
    ``0 < s_1 < s_2 < ..`` and finite ``m_i >= 0``."""
    where = "human_obstacles.margin"
    for i, entry in enumerate(margin):
        if len(entry) != 2:
            raise ConfigError(f"{where}[{i}] must be a pair [lead_s, extra_m], got {list(entry)!r}")
        lead, extra = entry
        for name, value in (("lead_s", lead), ("extra_m", extra)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
                raise ConfigError(f"{where}[{i}]: {name} must be a finite number, got {value!r}")
        if extra < 0:
            raise ConfigError(f"{where}[{i}]: extra_m must be >= 0, got {extra!r}")
    if margin[0][0] != 0:
        raise ConfigError(f"{where} must start at lead 0 (its first entry [0, extra_m]), got lead {margin[0][0]!r}")
    leads = [entry[0] for entry in margin]
    if any(b <= a for a, b in zip(leads, leads[1:])):
        raise ConfigError(f"{where}: the leads must be strictly increasing, got {leads}")


def margin_at(margin: tuple[tuple[float, float], ...], lead_s: np.ndarray) -> np.ndarray:
    """The extra radius (m) at each lead time in ``lead_s`` (0 without a schedule; module docstring)."""
    lead_s = np.asarray(lead_s, float)
    if not margin:
        return np.zeros(lead_s.shape)
    leads = np.array([entry[0] for entry in margin], float)
    extras = np.array([entry[1] for entry in margin], float)
    index = np.searchsorted(leads, lead_s + 1e-9, side="right") - 1
    return extras[np.clip(index, 0, len(extras) - 1)]


def margin_windows(margin: tuple[tuple[float, float], ...], dt: float, last: int) -> list[tuple[int, int, float]]:
    """``(from, to, extra_m)`` step windows of the schedule over steps ``0 .. last`` (empty windows dropped)."""
    if not margin:
        return [(0, last, 0.0)]
    starts = [int(np.ceil(entry[0] / dt - 1e-9)) for entry in margin] + [last + 1]
    windows = [(a, min(b - 1, last), float(entry[1])) for entry, a, b in zip(margin, starts, starts[1:])]
    return [(a, b, extra) for a, b, extra in windows if a <= b]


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
        if not config.margin:
            window = None if n - 1 >= horizon else (0, n - 1)
            return (Obstacle.moving(p[idx], radius, window=window, name="human(t)"),)
        return tuple(Obstacle.moving(p[idx], radius + extra, window=(a, b), name=f"human(t)+{extra:g}")
                     for a, b, extra in margin_windows(config.margin, float(forecast.dt), last))
    # sampled
    steps = np.arange(0, last + 1, config.stride)
    extras = margin_at(config.margin, steps * float(forecast.dt))
    return tuple(
        Obstacle((float(p[k, 0]), float(p[k, 1])), radius + float(extra),
                 window=(max(0, k - config.half_window), min(horizon, k + config.half_window)), name=f"human@{k}")
        for k, extra in zip(steps.tolist(), extras)
    )
