"""The planner's 2-D scene: locations with obstacle, area and limit circles, chairs, agents.

The sizes are those of the reference planner's set-table scene. A location ``L`` is described by three
circles around its centre ``c_L``:

* obstacle circle ``(c_L, r_obs)``: the robot disc must stay outside it;
* area circle ``(c_L, r_area)``: ``(on X L)`` holds when object X rests inside it and
  ``(agent-at L)`` when the robot centre is inside it;
* limit circle ``(c_L, r_lim)``: the manifold the robot must reach at the end of a
  ``move L`` phase, ``||x - c_L|| - r_lim = 0``.

Positions are per-scene data (built from a recording's first frame by
``lgpjax.data``); :func:`reference_scene` gives a fixed default layout for
built-in problems and tests. Everything here is host-side numpy / plain Python:
the static description from which traced problem arrays are built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lgpjax.errors import LgpjaxError
from lgpjax.geometry.regions import location_index, nearest_circle_point

WORLD_HALF_EXTENT = 3.5  # world box 7 m x 7 m centred at the origin
ROBOT_RADIUS = 0.1
HUMAN_RADIUS = 0.2
ROBOT_START = (0.0, -1.5)
CHAIR_RADIUS = 0.25


@dataclass(frozen=True)
class LocationSpec:
    """Size constants of one kind of location (the reference planner's values).

    Attributes:
      body: MoGaze body name of the furniture (``laiva_shelf`` is the big shelf).
      footprint: (width, depth) of the furniture in metres.
      obstacle_radius: radius of the obstacle circle.
      area_radius: radius of the area circle used by symbol deduction.
      limit_radius: radius of the waypoint manifold.
      landmark_angle: angle (rad, world frame) of the fixed ``outer`` initial point on the limit circle.
    """

    body: str
    footprint: tuple[float, float]
    obstacle_radius: float
    area_radius: float
    limit_radius: float
    landmark_angle: float


LOCATION_SPECS: dict[str, LocationSpec] = {
    "table": LocationSpec("table", (0.8, 0.8), 0.8, 1.2, 1.0, math.pi / 2),
    "small_shelf": LocationSpec("vesken_shelf", (0.36, 0.22), 0.4, 0.75, 0.7, 0.0),
    "big_shelf": LocationSpec("laiva_shelf", (0.24, 0.59), 0.5, 0.85, 0.8, math.pi),
}
BODY_TO_LOCATION: dict[str, str] = {spec.body: name for name, spec in LOCATION_SPECS.items()}

# Reference layout used when no recording is given (table in the middle, shelves to the sides).
REFERENCE_CENTERS: dict[str, tuple[float, float]] = {
    "table": (0.0, 0.0),
    "small_shelf": (2.2, 0.6),
    "big_shelf": (-2.2, 0.3),
}
REFERENCE_CHAIRS: dict[str, tuple[float, float]] = {
    "red_chair": (1.13, -0.65),
    "blue_chair": (-1.13, -0.65),
}


@dataclass(frozen=True)
class Location:
    """A symbolic location placed in the plane.

    Attributes:
      name: symbolic name (``table``, ``small_shelf``, ``big_shelf``).
      center: (x, y) centre in metres.
      spec: the size constants of this location.
      yaw: furniture heading (rad); only used for drawing.
    """

    name: str
    center: tuple[float, float]
    spec: LocationSpec
    yaw: float = 0.0

    @property
    def obstacle_radius(self) -> float:
        return self.spec.obstacle_radius

    @property
    def area_radius(self) -> float:
        return self.spec.area_radius

    @property
    def limit_radius(self) -> float:
        return self.spec.limit_radius

    def landmark(self) -> np.ndarray:
        """The ``outer`` initial point: ``c + r_lim (cos a, sin a)`` with ``a`` the landmark angle."""
        a = self.spec.landmark_angle
        return np.asarray(self.center) + self.limit_radius * np.array([math.cos(a), math.sin(a)])

    def nearest_limit_point(self, previous: np.ndarray) -> np.ndarray:
        """The ``nearest`` initial point: ``c + r_lim (p - c)/||p - c||`` for the previous waypoint ``p``
        (the landmark where ``p = c``)."""
        return nearest_circle_point(previous, self.center, self.limit_radius, fallback=self.landmark())

    def contains(self, point: np.ndarray) -> bool:
        """True when ``||point - c|| <= r_area`` (2-D, extra coordinates ignored)."""
        p = np.asarray(point, dtype=float)[:2]
        return bool(np.linalg.norm(p - np.asarray(self.center)) <= self.area_radius)


@dataclass(frozen=True)
class Circle:
    """A disc obstacle ``(center, radius)`` with a name for messages and plots."""

    name: str
    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class Scene:
    """The static 2-D scene of one planning problem.

    Attributes:
      locations: the symbolic locations, in a fixed order.
      chairs: chair obstacle discs.
      robot_radius: radius of the robot disc.
      human_radius: radius of the human disc.
      robot_start: initial robot position.
      half_extent: half side of the square world box.
    """

    locations: tuple[Location, ...]
    chairs: tuple[Circle, ...] = ()
    robot_radius: float = ROBOT_RADIUS
    human_radius: float = HUMAN_RADIUS
    robot_start: tuple[float, float] = ROBOT_START
    half_extent: float = WORLD_HALF_EXTENT
    _by_name: dict[str, Location] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [loc.name for loc in self.locations]
        if len(set(names)) != len(names):
            raise LgpjaxError(f"scene has duplicate location names: {names}")
        object.__setattr__(self, "_by_name", {loc.name: loc for loc in self.locations})

    @property
    def location_names(self) -> tuple[str, ...]:
        return tuple(loc.name for loc in self.locations)

    def location(self, name: str) -> Location:
        """The location called ``name``; unknown names raise an error listing the known ones."""
        try:
            return self._by_name[name]
        except KeyError:
            raise LgpjaxError(
                f"unknown location {name!r}; the scene has {', '.join(self.location_names)}"
            ) from None

    def static_obstacles(self) -> np.ndarray:
        """Obstacle discs of furniture and chairs as an array ``[n, 3]`` of (x, y, radius)."""
        rows = [(*loc.center, loc.obstacle_radius) for loc in self.locations]
        rows += [(*c.center, c.radius) for c in self.chairs]
        return np.asarray(rows, dtype=float).reshape(-1, 3)

    def location_at(self, point: np.ndarray) -> str | None:
        """Name of the location whose area contains ``point`` (the nearest centre wins), else None."""
        i = int(location_index(point, self))
        return None if i < 0 else self.locations[i].name


def make_location(name: str, center: tuple[float, float], yaw: float = 0.0) -> Location:
    """A location of the reference kind ``name`` placed at ``center``."""
    if name not in LOCATION_SPECS:
        raise LgpjaxError(f"unknown location kind {name!r}; known: {', '.join(LOCATION_SPECS)}")
    return Location(name, (float(center[0]), float(center[1])), LOCATION_SPECS[name], float(yaw))


def reference_scene() -> Scene:
    """The built-in default layout (table at the origin, big shelf left, small shelf right, two chairs)."""
    locations = tuple(make_location(n, c) for n, c in REFERENCE_CENTERS.items())
    chairs = tuple(Circle(n, c, CHAIR_RADIUS) for n, c in REFERENCE_CHAIRS.items())
    return Scene(locations=locations, chairs=chairs)
