"""Rotations, quaternions and the human's own frame (numpy and traced versions) against plain references."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from predict.poses import (
    canonicalise,
    euler_xyz,
    frame_of,
    from_frame,
    heading,
    point_in_own_frame,
    point_to_frame,
    quaternions,
    rotation_matrix,
    to_frame,
    uncanonicalise,
    wrap_angle,
)


def _axis_rotation(axis: int, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    m = np.eye(3)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _poses(rng, n, t=None, tilt=0.3):
    shape = (n,) if t is None else (n, t)
    p = rng.uniform(-1.2, 1.2, shape + (66,))
    p[..., 0:2] = rng.uniform(-2, 2, shape + (2,))
    p[..., 2] = rng.uniform(0.6, 1.0, shape)
    p[..., 3:5] = rng.uniform(-tilt, tilt, shape + (2,))
    p[..., 5] = rng.uniform(-20, 20, shape)
    return p


def test_rotation_matrix_euler_angles_and_quaternions_agree_with_plain_products():
    rng = np.random.default_rng(0)
    poses = _poses(rng, 20)
    angles = poses[:, 3:66].reshape(20, 21, 3)
    angles[..., 1] = np.clip(angles[..., 1], -1.4, 1.4)
    poses[:, 3:66] = angles.reshape(20, 63)
    R = rotation_matrix(angles)
    q = quaternions(poses)
    for n in range(3):
        for j in range(21):
            a, b, c = angles[n, j]
            ref = _axis_rotation(0, a) @ _axis_rotation(1, b) @ _axis_rotation(2, c)
            np.testing.assert_allclose(R[n, j], ref, atol=1e-12)
            np.testing.assert_allclose(_quat_to_matrix(q[n, j]), ref, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(rotation_matrix(euler_xyz(R)), R, atol=1e-12)
    np.testing.assert_allclose(wrap_angle(euler_xyz(R) - angles), 0.0, atol=1e-9)  # equal up to whole turns
    # the heading is the direction of the body's x axis in the floor plane
    Rb = rotation_matrix(poses[:, 3:6])
    np.testing.assert_allclose(heading(poses), np.arctan2(Rb[:, 1, 0], Rb[:, 0, 0]), atol=1e-12)


def test_canonical_frame_round_trip_and_point_transform():
    rng = np.random.default_rng(1)
    window = _poses(rng, 1, 8)[0]
    window[:, 5] = 7.0 + np.cumsum(rng.normal(0, 0.5, 8))  # continuous, several turns off zero
    origin, phi = frame_of(window[5])
    local = canonicalise(window, origin, phi, 5)
    assert np.allclose(local[5, 0:2], 0.0) and -np.pi <= local[5, 5] < np.pi
    assert np.all(np.abs(np.diff(local[:, 5])) < np.pi)  # unwrapped
    np.testing.assert_allclose(local[:, 6:], window[:, 6:])
    np.testing.assert_allclose(local[:, 2], window[:, 2])
    back = uncanonicalise(local, origin, phi, previous_c=window[0, 5] - 0.1)
    np.testing.assert_allclose(rotation_matrix(back[:, 3:6]), rotation_matrix(window[:, 3:6]), atol=1e-10)
    np.testing.assert_allclose(back[:, [0, 1, 2]], window[:, [0, 1, 2]], atol=1e-12)
    np.testing.assert_allclose(back[:, 5], window[:, 5], atol=1e-9)  # the same turn count, continuous
    # a world point seen from the frame equals the frame change applied to it
    g = np.array([0.3, -1.2, 1.1])
    seen = point_in_own_frame(g, window[5])
    c, s = math.cos(phi), math.sin(phi)
    d = g[:2] - origin
    np.testing.assert_allclose(seen, [c * d[0] + s * d[1], -s * d[0] + c * d[1], g[2] - window[5, 2]], atol=1e-12)


def test_traced_frame_change_matches_numpy_and_inverts():
    rng = np.random.default_rng(2)
    windows = _poses(rng, 4, 6)
    windows[..., 5] = rng.uniform(-5, 5, (4, 1)) + np.cumsum(rng.normal(0, 0.3, (4, 6)), axis=1)
    ref = windows[:, -1]
    with jax.enable_x64(True):
        local = np.asarray(to_frame(jnp.asarray(windows), jnp.asarray(ref)))
        back = np.asarray(from_frame(jnp.asarray(local), jnp.asarray(ref)))
        g = rng.normal(size=(4, 3))
        g_local = np.asarray(point_to_frame(jnp.asarray(g), jnp.asarray(ref)))
    for i in range(4):
        origin, phi = frame_of(ref[i])
        expect = canonicalise(windows[i], origin, phi, 5)
        np.testing.assert_allclose(local[i], expect, atol=1e-9)
        c, s = math.cos(phi), math.sin(phi)
        d = g[i, :2] - origin
        np.testing.assert_allclose(g_local[i], [c * d[0] + s * d[1], -s * d[0] + c * d[1], g[i, 2]], atol=1e-12)
    np.testing.assert_allclose(back[..., :3], windows[..., :3], atol=1e-9)
    np.testing.assert_allclose(rotation_matrix(back[..., 3:6]), rotation_matrix(windows[..., 3:6]), atol=1e-9)
    np.testing.assert_allclose(back[..., 6:], windows[..., 6:])
