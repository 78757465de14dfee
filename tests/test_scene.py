"""The 2-D scene against direct geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lgpjax.errors import LgpjaxError
from lgpjax.geometry.scene import LOCATION_SPECS, make_location, reference_scene


def test_reference_values_match_the_design():
    table, small, big = (LOCATION_SPECS[n] for n in ("table", "small_shelf", "big_shelf"))
    assert (table.obstacle_radius, table.area_radius, table.limit_radius) == (0.8, 1.2, 1.0)
    assert (small.obstacle_radius, small.area_radius, small.limit_radius) == (0.4, 0.75, 0.7)
    assert (big.obstacle_radius, big.area_radius, big.limit_radius) == (0.5, 0.85, 0.8)
    assert (small.body, big.body) == ("vesken_shelf", "laiva_shelf")


def test_landmarks_lie_on_the_limit_circles_at_the_design_angles():
    scene = reference_scene()
    for name, angle in (("table", math.pi / 2), ("big_shelf", math.pi), ("small_shelf", 0.0)):
        loc = scene.location(name)
        p = loc.landmark()
        assert np.linalg.norm(p - loc.center) == pytest.approx(loc.limit_radius)
        assert math.atan2(p[1] - loc.center[1], p[0] - loc.center[0]) == pytest.approx(
            math.atan2(math.sin(angle), math.cos(angle))
        )


def test_nearest_limit_point_minimises_distance_on_the_circle():
    loc = make_location("table", (0.3, -0.2))
    previous = np.array([2.0, 1.5])
    p = loc.nearest_limit_point(previous)
    angles = np.linspace(0, 2 * np.pi, 20001)
    circle = np.asarray(loc.center) + loc.limit_radius * np.stack([np.cos(angles), np.sin(angles)], 1)
    best = circle[np.argmin(np.linalg.norm(circle - previous, axis=1))]
    np.testing.assert_allclose(p, best, atol=1e-3)


def test_location_at_and_obstacles():
    scene = reference_scene()
    assert scene.location_at(scene.location("big_shelf").center) == "big_shelf"
    assert scene.location_at((0.0, 1.1)) == "table"
    assert scene.location_at((0.0, -3.0)) is None
    obstacles = scene.static_obstacles()
    assert obstacles.shape == (5, 3)
    assert set(obstacles[:, 2]) == {0.8, 0.4, 0.5, 0.25}


def test_unknown_location_names_the_known_ones():
    with pytest.raises(LgpjaxError, match="unknown location 'kitchen'.*table"):
        reference_scene().location("kitchen")
