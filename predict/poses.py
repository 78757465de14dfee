"""Pose vectors, rotations and the human's own frame.

A pose is one row of the 66 MoGaze columns (``lgpjax.data.format.HUMAN_COLUMNS``): base
translation ``p = (x, y, z)`` (columns 0:3), base rotation ``(a, b, c)`` (3:6) and 20 joints x 3
angles (6:66), radians; every rotation is ``R = Rx(a) Ry(b) Rz(c)``.

The human's own frame at a pose is the planar frame at the base position with the base's
heading ``phi = atan2(R[1, 0], R[0, 0])`` (the direction of the body's x axis in the floor
plane; ``phi = c`` when the base is upright, ``a = b = 0``). A point ``g`` seen from it is
``Rz(-phi) (g - p)``. A window of poses is *canonicalised* at a reference pose: translations
``(x - x_ref, y - y_ref)`` rotated by ``-phi_ref`` (heights kept), base rotations
``R' = Rz(-phi_ref) R`` re-expressed as X-Y-Z angles (exact, no upright assumption; the
``c`` angle is unwrapped along time so it stays continuous), joint angles unchanged.

Functions taking ``xp`` work with ``numpy`` (host, float64) and ``jax.numpy`` (traced).
"""

from __future__ import annotations

import numpy as np

from lgpjax.data.timelines import pelvis_from_base

N_COLUMNS = 66
N_ROTATIONS = 21  # the base rotation and 20 joints
JOINT_ANGLES = slice(6, 66)


def rotation_matrix(angles, xp=np):
    """``Rx(a) Ry(b) Rz(c)`` for ``angles [..., 3]``: ``[..., 3, 3]``."""
    a, b, c = angles[..., 0], angles[..., 1], angles[..., 2]
    ca, sa, cb, sb, cc, sc = xp.cos(a), xp.sin(a), xp.cos(b), xp.sin(b), xp.cos(c), xp.sin(c)
    rows = [
        [cb * cc, -cb * sc, sb],
        [ca * sc + sa * sb * cc, ca * cc - sa * sb * sc, -sa * cb],
        [sa * sc - ca * sb * cc, sa * cc + ca * sb * sc, ca * cb],
    ]
    return xp.stack([xp.stack(r, axis=-1) for r in rows], axis=-2)


def euler_xyz(rot, xp=np):
    """Angles ``(a, b, c)`` with ``Rx(a) Ry(b) Rz(c) = rot [..., 3, 3]`` (``|b| < pi / 2``)."""
    b = xp.arcsin(xp.clip(rot[..., 0, 2], -1.0, 1.0))
    a = xp.arctan2(-rot[..., 1, 2], rot[..., 2, 2])
    c = xp.arctan2(-rot[..., 0, 1], rot[..., 0, 0])
    return xp.stack([a, b, c], axis=-1)


def heading(poses, xp=np):
    """``phi = atan2(R[1, 0], R[0, 0])`` of the base rotation of ``poses [..., 66]``: ``[...]``."""
    a, b, c = poses[..., 3], poses[..., 4], poses[..., 5]
    r10 = xp.cos(a) * xp.sin(c) + xp.sin(a) * xp.sin(b) * xp.cos(c)
    r00 = xp.cos(b) * xp.cos(c)
    return xp.arctan2(r10, r00)


def point_in_own_frame(point, poses, xp=np):
    """``Rz(-phi) (point - p)`` for points ``[..., 3]`` and poses ``[..., 66]`` (broadcast): ``[..., 3]``."""
    phi = heading(poses, xp)
    d = point - poses[..., 0:3]
    cos, sin = xp.cos(phi), xp.sin(phi)
    return xp.stack([cos * d[..., 0] + sin * d[..., 1], -sin * d[..., 0] + cos * d[..., 1], d[..., 2]], axis=-1)


def quaternions(poses, xp=np):
    """Unit quaternions ``(w, x, y, z)`` of the 21 rotations of ``poses [..., 66]``: ``[..., 21, 4]``.

    ``q = qx(a) qy(b) qz(c)`` (Hamilton product), the quaternion of ``Rx(a) Ry(b) Rz(c)``.
    """
    angles = poses[..., 3:66].reshape(poses.shape[:-1] + (N_ROTATIONS, 3))
    h = angles / 2
    ca, sa = xp.cos(h[..., 0]), xp.sin(h[..., 0])
    cb, sb = xp.cos(h[..., 1]), xp.sin(h[..., 1])
    cc, sc = xp.cos(h[..., 2]), xp.sin(h[..., 2])
    # qx qy = (ca cb, sa cb, ca sb, sa sb); then times qz = (cc, 0, 0, sc)
    w0, x0, y0, z0 = ca * cb, sa * cb, ca * sb, sa * sb
    w = w0 * cc - z0 * sc
    x = x0 * cc + y0 * sc
    y = y0 * cc - x0 * sc
    z = z0 * cc + w0 * sc
    return xp.stack([w, x, y, z], axis=-1)


def wrap_angle(x, xp=np):
    """``x`` wrapped into ``[-pi, pi)``."""
    return (x + np.pi) % (2 * np.pi) - np.pi


def pelvis_positions(poses: np.ndarray, offsets: dict[str, float]) -> np.ndarray:
    """Pelvis ``(x, y)`` ``[N, 2]`` of poses ``[N, 66]``: :func:`lgpjax.data.timelines.pelvis_from_base` of
    the base columns (``baseTransX``, ``baseTransY``, ``baseRotZ`` = columns 0, 1, 5)."""
    poses = np.asarray(poses, np.float64)
    return pelvis_from_base(poses[:, 0], poses[:, 1], poses[:, 5], offsets)


def frame_of(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(origin [..., 2], phi [...])`` of the own frames at ``poses [..., 66]``."""
    poses = np.asarray(poses, np.float64)
    return poses[..., 0:2].copy(), heading(poses)


def _rot_z(phi: np.ndarray) -> np.ndarray:
    c, s = np.cos(phi), np.sin(phi)
    o, z = np.ones_like(phi), np.zeros_like(phi)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def _rebase(poses: np.ndarray, origin_in, rot_phi, origin_out) -> np.ndarray:
    """``p -> Rz(rot_phi) (p - origin_in) + origin_out`` (xy), ``R -> Rz(rot_phi) R``, for ``poses [..., T, 66]``
    and per-window ``origin_in / origin_out [..., 2]``, ``rot_phi [...]``."""
    out = np.array(poses, dtype=np.float64, copy=True)
    rz = _rot_z(np.asarray(rot_phi, np.float64))[..., None, :, :]  # [..., 1, 3, 3]
    d = out[..., 0:2] - np.asarray(origin_in, np.float64)[..., None, :]
    out[..., 0:2] = np.einsum("...ij,...j->...i", rz[..., :2, :2], d) + np.asarray(origin_out, np.float64)[..., None, :]
    out[..., 3:6] = euler_xyz(rz @ rotation_matrix(out[..., 3:6]))
    return out


def canonicalise(poses: np.ndarray, origin, phi, ref_index: int) -> np.ndarray:
    """``poses [..., T, 66]`` in the own frames ``(origin [..., 2], phi [...])``; the base ``c`` angle
    unwrapped along T and shifted by whole turns so that the reference step lies in ``[-pi, pi)``."""
    out = _rebase(poses, origin, -np.asarray(phi, np.float64), np.zeros(2))
    c = np.unwrap(out[..., 5], axis=-1)
    ref = c[..., ref_index:ref_index + 1]
    out[..., 5] = c - (ref - wrap_angle(ref))
    return out


def uncanonicalise(poses: np.ndarray, origin, phi, previous_c: float) -> np.ndarray:
    """Inverse of :func:`canonicalise` for one window ``poses [T, 66]``: world poses whose base ``c``
    angle continues ``previous_c`` (the world value of the step before them) without a jump of whole turns."""
    out = _rebase(poses, np.zeros(2), np.asarray(phi, np.float64), origin)
    c = np.unwrap(np.concatenate([[previous_c], out[:, 5]]))
    out[:, 5] = c[1:]
    return out


# ---------------------------------------------------------------- traced (jax.numpy) frame changes

def to_frame(poses, ref):
    """Traced :func:`canonicalise` at the last step: ``poses [B, T, 66]`` in the own frames of ``ref = poses[:, -1]``
    (passed separately so that it can be a ``stop_gradient``); base ``c`` unwrapped along T, last step in ``[-pi, pi)``."""
    import jax.numpy as jnp

    phi = heading(ref, jnp)
    cos, sin = jnp.cos(phi)[:, None], jnp.sin(phi)[:, None]
    dx = poses[..., 0] - ref[:, None, 0]
    dy = poses[..., 1] - ref[:, None, 1]
    x, y = cos * dx + sin * dy, -sin * dx + cos * dy
    rz = _rot_z_traced(-phi)[:, None]
    angles = euler_xyz(rz @ rotation_matrix(poses[..., 3:6], jnp), jnp)
    c = jnp.unwrap(angles[..., 2], axis=1)
    c = c - (c[:, -1:] - wrap_angle(c[:, -1:]))
    return jnp.concatenate([x[..., None], y[..., None], poses[..., 2:3], angles[..., :2], c[..., None],
                            poses[..., 6:]], axis=-1)


def from_frame(poses, ref):
    """Inverse of :func:`to_frame` (the base ``c`` angle within ``[-pi, pi)`` per step; wrap-free losses only)."""
    import jax.numpy as jnp

    phi = heading(ref, jnp)
    cos, sin = jnp.cos(phi)[:, None], jnp.sin(phi)[:, None]
    x = cos * poses[..., 0] - sin * poses[..., 1] + ref[:, None, 0]
    y = sin * poses[..., 0] + cos * poses[..., 1] + ref[:, None, 1]
    rz = _rot_z_traced(phi)[:, None]
    angles = euler_xyz(rz @ rotation_matrix(poses[..., 3:6], jnp), jnp)
    return jnp.concatenate([x[..., None], y[..., None], poses[..., 2:3], angles, poses[..., 6:]], axis=-1)


def point_to_frame(points, ref):
    """Traced ``Rz(-phi)(g - (x, y, 0))`` for points ``[B, 3]`` in the own frames of ``ref [B, 66]`` (heights kept)."""
    import jax.numpy as jnp

    phi = heading(ref, jnp)
    dx, dy = points[:, 0] - ref[:, 0], points[:, 1] - ref[:, 1]
    return jnp.stack([jnp.cos(phi) * dx + jnp.sin(phi) * dy, -jnp.sin(phi) * dx + jnp.cos(phi) * dy, points[:, 2]],
                     axis=-1)


def _rot_z_traced(phi):
    import jax.numpy as jnp

    c, s = jnp.cos(phi), jnp.sin(phi)
    o, z = jnp.ones_like(phi), jnp.zeros_like(phi)
    return jnp.stack([jnp.stack([c, -s, z], -1), jnp.stack([s, c, z], -1), jnp.stack([z, z, o], -1)], -2)
