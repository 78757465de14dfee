"""``lgpjax.geometry.regions`` against plain loops over the locations, one point at a time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lgpjax.errors import LgpjaxError
from lgpjax.geometry.regions import location_index, location_mask, nearest_circle_point
from lgpjax.geometry.scene import Scene, make_location, reference_scene


def _brute_index(point, scene: Scene, radius: str) -> int:
    """The nearest-centred location whose circle holds ``point``, first on a tie; -1 for none."""
    best, best_d = -1, math.inf
    for i, loc in enumerate(scene.locations):
        d = math.hypot(point[0] - loc.center[0], point[1] - loc.center[1])
        if d <= getattr(loc, f"{radius}_radius") and d < best_d:
            best, best_d = i, d
    return best


def _overlapping_scene() -> Scene:
    # the table's area circle (1.2) overlaps both shelves' (0.75, 0.85): points in two areas at once
    return Scene((make_location("table", (0.0, 0.0)), make_location("small_shelf", (1.5, 0.2)),
                  make_location("big_shelf", (-1.6, -0.4), yaw=0.3)))


@pytest.mark.parametrize("radius", ["area", "limit", "obstacle"])
@pytest.mark.parametrize("scene", [reference_scene(), _overlapping_scene()], ids=["reference", "overlapping"])
def test_location_index_and_mask_match_a_loop_over_locations(scene, radius):
    rng = np.random.default_rng(3)
    points = np.concatenate([rng.uniform(-3.0, 3.0, (4000, 3)),
                             # points on the circles themselves (the <= boundary) and at the centres
                             np.array([[*loc.center, 0.0] for loc in scene.locations]),
                             np.array([[loc.center[0] + getattr(loc, f"{radius}_radius"), loc.center[1], 1.0]
                                       for loc in scene.locations])])
    index = location_index(points, scene, radius)
    mask = location_mask(points, scene, radius)
    assert index.shape == (len(points),) and mask.shape == (len(points), len(scene.locations))
    expected = [_brute_index(p, scene, radius) for p in points]
    np.testing.assert_array_equal(index, expected)
    for j, loc in enumerate(scene.locations):
        r = getattr(loc, f"{radius}_radius")
        np.testing.assert_array_equal(mask[:, j], [math.hypot(p[0] - loc.center[0], p[1] - loc.center[1]) <= r
                                                   for p in points])
    # both outcomes occur, and in the overlapping scene some point lies in two circles
    assert (index == -1).any() and (index >= 0).any()
    if scene.locations[1].center == (1.5, 0.2) and radius == "area":
        assert (mask.sum(axis=1) >= 2).any()


def test_location_index_keeps_the_batch_shape_and_handles_nan():
    scene = reference_scene()
    rng = np.random.default_rng(0)
    points = rng.uniform(-3.0, 3.0, (7, 5, 2))
    points[2, 3] = np.nan
    index = location_index(points, scene)
    assert index.shape == (7, 5) and index[2, 3] == -1
    for i in range(7):
        for j in range(5):
            if i == 2 and j == 3:
                continue
            assert index[i, j] == _brute_index(points[i, j], scene, "area")
    assert location_index(np.zeros(2), Scene(())) == -1


def test_scene_location_at_names_the_location_of_location_index():
    scene = _overlapping_scene()
    rng = np.random.default_rng(1)
    for p in rng.uniform(-3.0, 3.0, (500, 2)):
        i = _brute_index(p, scene, "area")
        assert scene.location_at(p) == (None if i < 0 else scene.locations[i].name)


def test_bad_radius_kind_and_point_shape_are_errors():
    with pytest.raises(LgpjaxError, match="radius"):
        location_index(np.zeros(2), reference_scene(), "outer")
    with pytest.raises(LgpjaxError, match="shape"):
        location_index(np.zeros((3, 1)), reference_scene())


def test_nearest_circle_point_is_the_closest_point_of_a_fine_sampled_circle():
    rng = np.random.default_rng(2)
    angles = np.linspace(0.0, 2.0 * np.pi, 200001)
    for _ in range(20):
        c, r, p = rng.uniform(-2, 2, 2), rng.uniform(0.2, 1.5), rng.uniform(-3, 3, 2)
        circle = c + r * np.stack([np.cos(angles), np.sin(angles)], 1)
        best = circle[np.argmin(np.linalg.norm(circle - p, axis=1))]
        np.testing.assert_allclose(nearest_circle_point(p, c, r), best, atol=1e-4)
    # at the centre: the fallback, (r, 0) from the centre by default
    np.testing.assert_allclose(nearest_circle_point([1.0, 2.0], [1.0, 2.0], 0.5), [1.5, 2.0])
    np.testing.assert_allclose(nearest_circle_point([1.0, 2.0], [1.0, 2.0], 0.5, fallback=[0.0, 9.0]), [0.0, 9.0])
    loc = make_location("big_shelf", (0.5, 0.5))
    np.testing.assert_allclose(loc.nearest_limit_point(np.array([0.5, 0.5])), loc.landmark())
