"""The MoGaze human model: kinematic chain, body sizes from height, plain-numpy forward kinematics.

The chain follows the human URDF of MoGaze's playback library (humoro,
``humoro/data/human.urdf``):

* the base: prismatic ``baseTransX/Y/Z`` along the world axes, then revolute
  ``baseRotX/Y/Z``;
* every joint ``j``: a fixed translation ``(jTransX, jTransY, jTransZ)`` in its
  parent's frame, then revolute ``jRotX``, ``jRotY``, ``jRotZ`` about the
  successive local axes, so the joint frame is

  ``T_j = T_parent · Trans(o_j) · Rx(a) · Ry(b) · Rz(c)``;

* parents as in the URDF (``lgpjax.data.format.JOINT_PARENTS``): the hips hang
  from the *base* frame, not from the pelvis joint.
* body axes at zero angles: x = the person's left, y = backwards, z = up
  (left arm along +x, right arm along -x, legs along -z, toes towards -y).
  A person walking in world direction ``theta`` has ``baseRotZ = theta + pi/2``.

Only some offsets exist in the URDF (``format.OFFSET_AXES``, 37 keys =
``format.FIXED_KEYS``); the others are zero by construction.
"""

from __future__ import annotations

import math

import numpy as np

from lgpjax.data.errors import DataError
from lgpjax.data.format import FIXED_KEYS, HUMAN_COLUMNS, JOINT_PARENTS
from lgpjax.data.records import BodyParams

# (joint, parent); parent None = the base frame (after baseRotZ). Order = column order.
CHAIN: tuple[tuple[str, str | None], ...] = JOINT_PARENTS
CHAIN_JOINTS: tuple[str, ...] = tuple(j for j, _ in CHAIN)
PARENT: dict[str, str | None] = dict(CHAIN)


# Hand point (where a carried object is held) in the right wrist frame: along the forearm (-x).
RIGHT_HAND_POINT = np.array([-0.07, 0.0, 0.0])
# Eye point (goggles) in the head frame: forward (-y) and up.
EYE_POINT = np.array([0.0, -0.09, 0.10])

_COLUMN_INDEX = {name: i for i, name in enumerate(HUMAN_COLUMNS)}
assert set(CHAIN_JOINTS) == {c[: -4] for c in HUMAN_COLUMNS[6:]}


def column(name: str) -> int:
    """Index of a ``HUMAN_COLUMNS`` name (``rElbowRotZ``)."""
    return _COLUMN_INDEX[name]


def joint_columns(joint: str) -> tuple[int, int, int]:
    """Column indices of ``jointRotX, jointRotY, jointRotZ``."""
    return tuple(_COLUMN_INDEX[f"{joint}Rot{a}"] for a in "XYZ")  # type: ignore[return-value]


def offset_vector(offsets: dict[str, float], joint: str) -> np.ndarray:
    """``(jTransX, jTransY, jTransZ)``; keys absent from ``offsets`` count as 0 (the URDF has no such joint)."""
    return np.array([float(offsets.get(f"{joint}Trans{a}", 0.0)) for a in "XYZ"])


def standing_base_height(offsets: dict[str, float]) -> float:
    """Base height when standing straight with both feet flat: ``-(kneeZ + ankleZ + toeZ)`` of the right leg."""
    return -float(
        offset_vector(offsets, "rKnee")[2] + offset_vector(offsets, "rAnkle")[2]
        + offset_vector(offsets, "rToe")[2]
    )


def make_body(rng: np.random.Generator | None, height: float) -> BodyParams:
    """Segment offsets of a person of standing ``height`` (m), anthropometric fractions of height.

    Segment lengths are fractions of ``height`` (Drillis-Contini style tables),
    each scaled by a personal factor ``1 + 0.025 N(0, 1)`` (clipped to +-6 %),
    equal left and right; ``rng=None`` gives the mean body (every factor 1). The
    standing base (hip) height is about ``0.49 height`` (0.80-0.90 m for 1.65-1.85 m).
    Every ``FIXED_KEYS`` entry is present.
    """
    if not math.isfinite(height) or not (1.2 <= height <= 2.2):
        raise DataError(f"body height {height!r} m is outside the plausible range [1.2, 2.2]")
    h = float(height)

    def f(frac: float) -> float:
        if rng is None:
            return frac * h
        return frac * h * float(np.clip(1.0 + 0.025 * rng.standard_normal(), 0.94, 1.06))

    thigh, shank, ankle_h = f(0.225), f(0.228), 0.0
    ankle_h = 0.49 * h - thigh - shank  # keeps the base at ~0.49 h, foot height absorbs noise
    upper_arm, forearm = f(0.186), f(0.146)
    shoulder_half, hip_half = f(0.105), f(0.052)
    values = {
        "pelvisTransZ": f(0.06),
        "torsoTransZ": f(0.10),
        "neckTransZ": f(0.165),
        "headTransZ": f(0.05),
        "headTransY": 0.0,
        "linnerShoulderTransX": f(0.02), "linnerShoulderTransZ": f(0.15),
        "rinnerShoulderTransZ": 0.0,
        "lShoulderTransX": shoulder_half,
        "lElbowTransX": upper_arm,
        "lWristTransX": forearm,
        "lHipTransX": hip_half,
        "lKneeTransZ": -thigh,
        "lAnkleTransZ": -shank,
        "lToeTransY": -f(0.075), "lToeTransZ": -ankle_h,
    }
    # Mirror the left side onto the right (x negated).
    values["rinnerShoulderTransX"] = -values["linnerShoulderTransX"]
    values["rinnerShoulderTransZ"] = values["linnerShoulderTransZ"]
    for seg in ("Shoulder", "Elbow", "Wrist", "Hip"):
        values[f"r{seg}TransX"] = -values[f"l{seg}TransX"]
    for key in ("KneeTransZ", "AnkleTransZ", "ToeTransY", "ToeTransZ"):
        values[f"r{key}"] = values[f"l{key}"]
    offsets = {k: float(values.get(k, 0.0)) for k in FIXED_KEYS}
    return BodyParams(height=h, offsets=offsets)


TEMPLATE_HEIGHT = 1.75
"""Height (m) of the template body."""
TEMPLATE_OFFSETS: dict[str, float] = dict(make_body(None, TEMPLATE_HEIGHT).offsets)
"""The model's template value of every prismatic joint (``FIXED_KEYS``): the mean body of
:data:`TEMPLATE_HEIGHT`. A MoGaze file whose ``keys_fixed`` lacks a joint keeps this value
for it (humoro's URDF would leave the joint at 0, which collapses the segment)."""


def _rot_x(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def _rot_y(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def _rot_z(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def rot_xyz(angles: np.ndarray) -> np.ndarray:
    """``Rx(a) Ry(b) Rz(c)`` for ``angles [..., 3] = (a, b, c)``; returns ``[..., 3, 3]``."""
    return _rot_x(angles[..., 0]) @ _rot_y(angles[..., 1]) @ _rot_z(angles[..., 2])


def _ancestors(joints: tuple[str, ...]) -> list[str]:
    needed: set[str] = set()
    for j in joints:
        while j is not None and j not in needed:
            needed.add(j)
            j = PARENT[j]
    return [j for j in CHAIN_JOINTS if j in needed]


def forward_kinematics_numpy(
    human_row_or_rows: np.ndarray,
    offsets: dict[str, float],
    joints: tuple[str, ...] | None = None,
) -> dict[str, np.ndarray]:
    """World transforms of the joint frames, ``joint -> [..., 4, 4]``.

    ``T_base = Trans(baseTransXYZ) Rx Ry Rz(baseRotXYZ)`` and, down :data:`CHAIN`,
    ``T_j = T_parent Trans(o_j) Rx(jRotX) Ry(jRotY) Rz(jRotZ)``. The joint
    position is ``T_j[..., :3, 3]``. Rows have the 66 ``HUMAN_COLUMNS``; any
    leading shape. ``joints`` restricts the output (their ancestors are computed
    anyway); None = all 20 joints plus ``"base"``.
    """
    q = np.asarray(human_row_or_rows, dtype=float)
    if q.shape[-1] != len(HUMAN_COLUMNS):
        raise DataError(f"human rows have {q.shape[-1]} columns, expected {len(HUMAN_COLUMNS)}")
    unknown = [j for j in (joints or ()) if j not in PARENT and j != "base"]
    if unknown:
        raise DataError(f"unknown joints {unknown}; known: {', '.join(CHAIN_JOINTS)}")
    rot = {None: rot_xyz(q[..., 3:6])}
    pos = {None: q[..., 0:3]}
    order = CHAIN_JOINTS if joints is None else _ancestors(tuple(j for j in joints if j != "base"))
    for j in order:
        parent = PARENT[j]
        r_p, p_p = rot[parent], pos[parent]
        pos[j] = p_p + r_p @ offset_vector(offsets, j)
        rot[j] = r_p @ rot_xyz(q[..., list(joint_columns(j))])
    wanted = (("base",) + CHAIN_JOINTS) if joints is None else joints
    out = {}
    for j in wanted:
        key = None if j == "base" else j
        t = np.zeros(q.shape[:-1] + (4, 4))
        t[..., :3, :3] = rot[key]
        t[..., :3, 3] = pos[key]
        t[..., 3, 3] = 1.0
        out[j] = t
    return out


def joint_positions(human_rows: np.ndarray, offsets: dict[str, float], joints: tuple[str, ...]) -> dict[str, np.ndarray]:
    """World positions ``joint -> [..., 3]`` (a thin view of :func:`forward_kinematics_numpy`)."""
    return {j: t[..., :3, 3] for j, t in forward_kinematics_numpy(human_rows, offsets, joints).items()}


def point_in_frame(transform: np.ndarray, point: np.ndarray) -> np.ndarray:
    """World position of a point given in a joint frame: ``R p + t`` for ``transform [..., 4, 4]``."""
    return transform[..., :3, :3] @ np.asarray(point, dtype=float) + transform[..., :3, 3]


def rotation_to_quat_xyzw(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions ``[..., 4]`` (x y z w, w >= 0) of rotation matrices ``[..., 3, 3]`` (Shepperd's method)."""
    r = np.asarray(rot, dtype=float)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    tr = m00 + m11 + m22
    cands = np.stack([
        np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1], 1 + tr], -1),
        np.stack([1 + m00 - m11 - m22, r[..., 0, 1] + r[..., 1, 0], r[..., 0, 2] + r[..., 2, 0], r[..., 2, 1] - r[..., 1, 2]], -1),
        np.stack([r[..., 0, 1] + r[..., 1, 0], 1 - m00 + m11 - m22, r[..., 1, 2] + r[..., 2, 1], r[..., 0, 2] - r[..., 2, 0]], -1),
        np.stack([r[..., 0, 2] + r[..., 2, 0], r[..., 1, 2] + r[..., 2, 1], 1 - m00 - m11 + m22, r[..., 1, 0] - r[..., 0, 1]], -1),
    ], -2)
    pick = np.argmax(np.stack([tr, m00, m11, m22], -1), axis=-1)
    quat = np.take_along_axis(cands, pick[..., None, None], axis=-2)[..., 0, :]
    quat = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    return np.where(quat[..., 3:4] < 0, -quat, quat)


def yaw_quat_xyzw(yaw: np.ndarray) -> np.ndarray:
    """Quaternions ``[..., 4]`` (x y z w) of rotations by ``yaw`` about the world z axis."""
    yaw = np.asarray(yaw, dtype=float)
    z = np.zeros_like(yaw)
    return np.stack([z, z, np.sin(yaw / 2), np.cos(yaw / 2)], -1)
