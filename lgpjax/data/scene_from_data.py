"""The planner's 2-D scene from one frame of a recording.

Table, ``laiva_shelf`` (big shelf) and ``vesken_shelf`` (small shelf) become
locations centred at their object-data position at ``frame``, with the yaw of
their quaternion (``yaw = atan2(2 (w z + x y), 1 - 2 (y^2 + z^2))``); chairs
become obstacle discs of radius ``CHAIR_RADIUS``; the robot starts at
``ROBOT_START``.
"""

from __future__ import annotations

import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.records import Recording
from lgpjax.geometry.scene import (
    BODY_TO_LOCATION, CHAIR_RADIUS, LOCATION_SPECS, ROBOT_START, Circle, Scene, make_location,
)


def quat_yaw(quat_xyzw: np.ndarray) -> np.ndarray:
    """Heading about world z of quaternions ``[..., 4]`` (x y z w)."""
    x, y, z, w = np.moveaxis(np.asarray(quat_xyzw, dtype=float), -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _pose(recording: Recording, body: str, frame: int) -> np.ndarray:
    if body not in recording.objects:
        raise DataError(
            f"recording {recording.name}: furniture body {body!r} is missing from the object data "
            f"(found: {', '.join(sorted(recording.objects))})"
        )
    data = np.asarray(recording.objects[body])
    if data.ndim != 2 or data.shape[1] != 7:
        raise DataError(f"recording {recording.name}: body {body!r} has shape {data.shape}, expected [T, 7]")
    row = data[frame]
    if not np.all(np.isfinite(row)):
        raise DataError(f"recording {recording.name}: body {body!r} has a non-finite pose at frame {frame}")
    return row


def scene_from_recording(recording: Recording, frame: int = 0) -> Scene:
    """Locations and chairs of ``recording`` at ``frame`` (120 Hz index); robot start ``ROBOT_START``.

    Raises :class:`DataError` naming the recording and body for unknown body
    names, missing furniture, bad shapes, non-finite poses or a frame out of range.
    """
    unknown = [b for b in recording.objects if b not in fmt.BODIES]
    if unknown:
        raise DataError(
            f"recording {recording.name}: unknown bodies {', '.join(map(repr, unknown))}; "
            f"known: {', '.join(fmt.BODIES)}"
        )
    n = recording.n_frames
    if not (0 <= frame < n):
        raise DataError(f"recording {recording.name}: frame {frame} is outside [0, {n})")
    locations = []
    for loc in LOCATION_SPECS:
        body = LOCATION_SPECS[loc].body
        row = _pose(recording, body, frame)
        yaw = float(quat_yaw(row[3:7]))
        locations.append(make_location(BODY_TO_LOCATION[body], (float(row[0]), float(row[1])), yaw))
    chairs = []
    for body in fmt.CHAIR_BODIES:
        row = _pose(recording, body, frame)
        chairs.append(Circle(body, (float(row[0]), float(row[1])), CHAIR_RADIUS))
    return Scene(locations=tuple(locations), chairs=tuple(chairs), robot_start=ROBOT_START)


def furniture_poses(recording: Recording, frame: int = 0) -> dict[str, tuple[float, float, float]]:
    """``furniture body -> (x, y, yaw)`` at ``frame`` (input of :func:`lgpjax.data.mjcf.room_mjcf`)."""
    out = {}
    for body in fmt.FURNITURE_BODIES:
        row = _pose(recording, body, frame)
        out[body] = (float(row[0]), float(row[1]), float(quat_yaw(row[3:7])))
    return out

