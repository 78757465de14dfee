"""MuJoCo MJCF models of the MoGaze human (66-DoF chain) and of the room.

:func:`human_mjcf` writes the chain of :mod:`lgpjax.data.human_model` as
nested bodies: a ``base`` body with slide joints ``baseTransX/Y/Z`` and hinges
``baseRotX/Y/Z``; one body per joint, placed at its fixed offset
(``pos = (jTransX, jTransY, jTransZ)``) with hinges ``jRotX``, ``jRotY``,
``jRotZ`` about the local x, y, z axes. MuJoCo composes the joints of one body
in the order they are written, so the body frame is
``T_parent Trans(o) Rx Ry Rz``, the same as the numpy reference. Joint names
are the ``HUMAN_COLUMNS`` names and the qpos order is the column order.

:func:`room_mjcf` writes the furniture (static boxes / cylinders at their floor
poses), the movable objects as mocap bodies, and optionally the human.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

from lgpjax.data.errors import DataError
from lgpjax.data.format import CHAIR_BODIES, FURNITURE_BODIES, MOVABLE_OBJECTS
from lgpjax.data.human_model import CHAIN, offset_vector
from lgpjax.data.records import BodyParams
from lgpjax.geometry.scene import BODY_TO_LOCATION, CHAIR_RADIUS, LOCATION_SPECS

# Furniture heights (m) for the drawing-level room model.
FURNITURE_HEIGHT: dict[str, float] = {"table": 0.72, "laiva_shelf": 1.65, "vesken_shelf": 1.05}
CHAIR_HEIGHT = 0.85


def _fmt(*values: float) -> str:
    return " ".join(f"{v:.17g}" for v in values)


def _human_bodies(body: BodyParams, indent: str) -> list[str]:
    children: dict[str | None, list[str]] = {}
    for joint, parent in CHAIN:
        children.setdefault(parent, []).append(joint)

    lines: list[str] = []

    def emit(joint: str, depth: int) -> None:
        pad = indent + "  " * depth
        pos = offset_vector(body.offsets, joint)
        lines.append(f'{pad}<body name="{joint}" pos="{_fmt(*pos)}">')
        for axis, vec in zip("XYZ", ("1 0 0", "0 1 0", "0 0 1")):
            lines.append(f'{pad}  <joint name="{joint}Rot{axis}" type="hinge" axis="{vec}"/>')
        lines.append(f'{pad}  <geom type="sphere" size="0.03" rgba="0.9 0.9 0.9 1"/>')
        for child in children.get(joint, []):
            emit(child, depth + 1)
        lines.append(f"{pad}</body>")

    pad = indent
    lines.append(f'{pad}<body name="base" pos="0 0 0">')
    for axis, vec in zip("XYZ", ("1 0 0", "0 1 0", "0 0 1")):
        lines.append(f'{pad}  <joint name="baseTrans{axis}" type="slide" axis="{vec}"/>')
    for axis, vec in zip("XYZ", ("1 0 0", "0 1 0", "0 0 1")):
        lines.append(f'{pad}  <joint name="baseRot{axis}" type="hinge" axis="{vec}"/>')
    lines.append(f'{pad}  <geom type="sphere" size="0.05" rgba="0.9 0.9 0.9 1"/>')
    for child in children[None]:
        emit(child, 1)
    lines.append(f"{pad}</body>")
    return lines


_HEADER = (
    '<mujoco model={name}>\n'
    '  <compiler angle="radian" autolimits="true"/>\n'
    '  <option gravity="0 0 0"/>\n'
    '  <default><geom contype="0" conaffinity="0"/></default>\n'
    '  <worldbody>\n'
)


def human_mjcf(body: BodyParams, name: str = "mogaze_human") -> str:
    """MJCF XML of the 66-DoF MoGaze human chain with ``body``'s fixed offsets (qpos order = ``HUMAN_COLUMNS``)."""
    lines = _human_bodies(body, "    ")
    return _HEADER.format(name=quoteattr(name)) + "\n".join(lines) + "\n  </worldbody>\n</mujoco>\n"


def room_mjcf(
    furniture: dict[str, tuple[float, float, float]],
    objects: dict[str, tuple[float, float, float]] | None = None,
    body: BodyParams | None = None,
    name: str = "mogaze_room",
) -> str:
    """MJCF XML of the room: furniture ``body -> (x, y, yaw)`` as static geoms, objects as mocap spheres, optional human.

    Shelves and table are boxes of their ``LOCATION_SPECS`` footprint and
    :data:`FURNITURE_HEIGHT`; chairs are cylinders of radius ``CHAIR_RADIUS``.
    Unknown body names raise :class:`~lgpjax.data.errors.DataError`.
    """
    lines: list[str] = []
    lines.append('    <geom name="floor" type="plane" size="3.5 3.5 0.05" rgba="0.8 0.8 0.8 1"/>')
    for fname, (x, y, yaw) in furniture.items():
        if fname not in FURNITURE_BODIES:
            raise DataError(f"room model: unknown furniture body {fname!r}; known: {', '.join(FURNITURE_BODIES)}")
        quat = _fmt(math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        if fname in CHAIR_BODIES:
            geom = f'<geom type="cylinder" size="{_fmt(CHAIR_RADIUS, CHAIR_HEIGHT / 2)}" pos="0 0 {CHAIR_HEIGHT / 2:.9g}"/>'
        else:
            w, d = LOCATION_SPECS[BODY_TO_LOCATION[fname]].footprint
            hgt = FURNITURE_HEIGHT[fname]
            geom = f'<geom type="box" size="{_fmt(w / 2, d / 2, hgt / 2)}" pos="0 0 {hgt / 2:.9g}"/>'
        lines.append(f'    <body name="{fname}" pos="{_fmt(x, y, 0.0)}" quat="{quat}">{geom}</body>')
    for oname, xyz in (objects or {}).items():
        if oname not in MOVABLE_OBJECTS:
            raise DataError(f"room model: unknown object body {oname!r}; known: {', '.join(MOVABLE_OBJECTS)}")
        lines.append(
            f'    <body name="{oname}" mocap="true" pos="{_fmt(*xyz)}"><geom type="sphere" size="0.04"/></body>'
        )
    if body is not None:
        lines += _human_bodies(body, "    ")
    return _HEADER.format(name=quoteattr(name)) + "\n".join(lines) + "\n  </worldbody>\n</mujoco>\n"
