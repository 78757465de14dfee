"""Scene from a recording's frame: centres, yaw, chairs, robot start, and every error case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.records import Recording
from lgpjax.data.scene_from_data import furniture_poses, quat_yaw, scene_from_recording
from lgpjax.geometry.scene import CHAIR_RADIUS, LOCATION_SPECS, ROBOT_START

POSES = {
    "table": (0.1, -0.05, 0.3), "laiva_shelf": (-2.1, 0.35, -0.02), "vesken_shelf": (2.25, 0.55, math.pi - 0.01),
    "red_chair": (1.1, -0.7, 2.6), "blue_chair": (-1.2, -0.6, 0.5),
}


def _recording(poses=POSES, frames: int = 5, extra: dict | None = None) -> Recording:
    objects = {}
    for body, (x, y, yaw) in poses.items():
        row = np.array([x, y, 0.0, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])
        objects[body] = np.repeat(row[None], frames, 0)
    objects.update(extra or {})
    seg = np.zeros(1, dtype=[("start", "<i8"), ("end", "<i8"), ("label", "U32")])
    seg[0] = (0, frames, "null")
    return Recording(name="p1_1", human=np.zeros((frames, 66)), human_columns=fmt.HUMAN_COLUMNS,
                     fixed_offsets={}, startframe=0, objects=objects, segments=seg)


def test_scene_centres_yaw_chairs_and_robot_start():
    scene = scene_from_recording(_recording())
    assert scene.location_names == tuple(LOCATION_SPECS)
    for loc in scene.locations:
        x, y, yaw = POSES[LOCATION_SPECS[loc.name].body]
        assert loc.center == pytest.approx((x, y))
        assert math.remainder(loc.yaw - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
        assert loc.obstacle_radius == LOCATION_SPECS[loc.name].obstacle_radius
    assert [c.name for c in scene.chairs] == list(fmt.CHAIR_BODIES)
    assert all(c.radius == CHAIR_RADIUS for c in scene.chairs)
    assert scene.chairs[0].center == pytest.approx(POSES["red_chair"][:2])
    assert scene.robot_start == ROBOT_START
    assert furniture_poses(_recording())["table"] == pytest.approx(POSES["table"])


def test_scene_uses_the_requested_frame():
    rec = _recording()
    rec.objects["table"][3, :2] = (0.5, 0.4)
    assert scene_from_recording(rec, 3).location("table").center == pytest.approx((0.5, 0.4))
    assert scene_from_recording(rec, 0).location("table").center == pytest.approx(POSES["table"][:2])


def test_quat_yaw_against_rotation_matrix():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    # first column of the rotation matrix (x axis image), projected on the floor
    r00 = 1 - 2 * (y * y + z * z)
    r10 = 2 * (x * y + w * z)
    np.testing.assert_allclose(quat_yaw(q), np.arctan2(r10, r00), atol=1e-12)


@pytest.mark.parametrize("body", fmt.FURNITURE_BODIES)
def test_missing_furniture_body_names_recording_and_body(body):
    poses = {k: v for k, v in POSES.items() if k != body}
    with pytest.raises(DataError, match=rf"p1_1.*{body}"):
        scene_from_recording(_recording(poses))


def test_unknown_body_bad_frame_bad_shape_and_non_finite():
    with pytest.raises(DataError, match=r"p1_1.*'sofa'"):
        scene_from_recording(_recording(extra={"sofa": np.zeros((5, 7))}))
    with pytest.raises(DataError, match="frame 5"):
        scene_from_recording(_recording(), 5)
    with pytest.raises(DataError, match="frame -1"):
        scene_from_recording(_recording(), -1)
    rec = _recording()
    rec.objects["table"] = rec.objects["table"][:, :6]
    with pytest.raises(DataError, match=r"'table'.*shape"):
        scene_from_recording(rec)
    rec = _recording()
    rec.objects["laiva_shelf"][0, 0] = np.nan
    with pytest.raises(DataError, match=r"'laiva_shelf'.*non-finite"):
        scene_from_recording(rec)
