"""Human model: numpy FK against an independent per-frame reference, MuJoCo C, and mjx batched FK."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.human_model import (
    CHAIN, CHAIN_JOINTS, forward_kinematics_numpy, make_body, offset_vector,
    rotation_to_quat_xyzw, standing_base_height,
)
from lgpjax.data.mjcf import human_mjcf, room_mjcf


def _rodrigues(axis: np.ndarray, angle: float) -> np.ndarray:
    """exp(angle [axis]x): the rotation about a unit axis (reference, independent of human_model)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _reference_fk(row: np.ndarray, offsets: dict[str, float]) -> dict[str, np.ndarray]:
    """One frame, 4x4 homogeneous matrices, joints by column name, a plain loop."""
    col = {c: i for i, c in enumerate(fmt.HUMAN_COLUMNS)}
    axes = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}

    def hom(r=np.eye(3), p=np.zeros(3)):
        t = np.eye(4)
        t[:3, :3], t[:3, 3] = r, p
        return t

    base = hom(p=row[[col["baseTransX"], col["baseTransY"], col["baseTransZ"]]])
    for a in "XYZ":
        base = base @ hom(_rodrigues(axes[a], row[col[f"baseRot{a}"]]))
    frames = {None: base}
    for joint, parent in CHAIN:
        t = frames[parent] @ hom(p=np.array([offsets.get(f"{joint}Trans{a}", 0.0) for a in "XYZ"]))
        for a in "XYZ":
            t = t @ hom(_rodrigues(axes[a], row[col[f"{joint}Rot{a}"]]))
        frames[joint] = t
    return frames


@pytest.fixture(scope="module")
def body():
    return make_body(np.random.default_rng(3), 1.72)


@pytest.fixture(scope="module")
def rows():
    rng = np.random.default_rng(7)
    q = rng.uniform(-1.2, 1.2, (16, 66))
    q[:, :3] = rng.uniform(-2.0, 2.0, (16, 3))
    return q


def test_make_body_is_seeded_complete_and_plausible(body):
    again = make_body(np.random.default_rng(3), 1.72)
    assert again.offsets == body.offsets
    assert set(body.offsets) == set(fmt.FIXED_KEYS)
    assert standing_base_height(body.offsets) == pytest.approx(0.49 * 1.72)
    # left / right mirrored
    assert body.offsets["lShoulderTransX"] == -body.offsets["rShoulderTransX"] > 0.1
    other = make_body(np.random.default_rng(4), 1.72)
    assert other.offsets != body.offsets
    with pytest.raises(DataError, match="height"):
        make_body(np.random.default_rng(0), 0.5)


def test_zero_pose_positions_are_summed_offsets(body):
    row = np.zeros(66)
    row[:3] = (0.3, -0.2, 0.9)
    fk = forward_kinematics_numpy(row, body.offsets)
    for joint in CHAIN_JOINTS:
        expect = row[:3].copy()
        j = joint
        while j is not None:
            expect += offset_vector(body.offsets, j)
            j = dict(CHAIN)[j]
        np.testing.assert_allclose(fk[joint][:3, 3], expect, atol=1e-12)
    # standing: toes on the floor, arms horizontal (T-pose), left arm along +x
    row[:3] = (0.0, 0.0, standing_base_height(body.offsets))
    fk = forward_kinematics_numpy(row, body.offsets)
    assert fk["rToe"][2, 3] == pytest.approx(0.0, abs=1e-12)
    assert fk["lWrist"][0, 3] > fk["lShoulder"][0, 3] > 0 > fk["rShoulder"][0, 3] > fk["rWrist"][0, 3]


def test_numpy_fk_matches_per_frame_reference(body, rows):
    fk = forward_kinematics_numpy(rows, body.offsets)
    for n in (0, 5, 15):
        ref = _reference_fk(rows[n], body.offsets)
        for joint in CHAIN_JOINTS:
            np.testing.assert_allclose(fk[joint][n], ref[joint], atol=1e-12)
    sub = forward_kinematics_numpy(rows, body.offsets, ("rWrist", "head"))
    assert set(sub) == {"rWrist", "head"}
    np.testing.assert_array_equal(sub["rWrist"], fk["rWrist"])
    with pytest.raises(DataError, match="columns"):
        forward_kinematics_numpy(rows[:, :60], body.offsets)


def test_heading_convention_yaw_plus_half_pi_faces_walking_direction(body):
    row = np.zeros(66)
    row[2] = 0.85
    theta = 0.7
    row[5] = theta + math.pi / 2
    fk = forward_kinematics_numpy(row, body.offsets)
    toe = fk["rToe"][:2, 3] - fk["rAnkle"][:2, 3]
    assert toe @ np.array([math.cos(theta), math.sin(theta)]) > 0.9 * np.linalg.norm(toe)


def test_mujoco_c_kinematics_matches_numpy(body, rows):
    import mujoco

    model = mujoco.MjModel.from_xml_string(human_mjcf(body))
    assert model.nq == 66
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    assert [names[list(model.jnt_qposadr).index(k)] for k in range(66)] == list(fmt.HUMAN_COLUMNS)
    data = mujoco.MjData(model)
    fk = forward_kinematics_numpy(rows, body.offsets)
    for n in range(4):
        data.qpos[:] = rows[n]
        mujoco.mj_kinematics(model, data)
        for joint in CHAIN_JOINTS:
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, joint)
            np.testing.assert_allclose(data.xpos[bid], fk[joint][n, :3, 3], atol=1e-9)
            np.testing.assert_allclose(data.xmat[bid].reshape(3, 3), fk[joint][n, :3, :3], atol=1e-9)
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, data.xmat[bid])  # w x y z
            ours = rotation_to_quat_xyzw(fk[joint][n, :3, :3])
            ref = np.roll(quat, -1) * np.sign(quat[0] if quat[0] != 0 else 1.0)
            np.testing.assert_allclose(ours, ref, atol=1e-9)


def test_mjx_batched_fk_matches_numpy_float64(body, rows):
    import jax

    from lgpjax.data.mjx_fk import human_positions, make_human_fk

    fk = make_human_fk(body)
    np.testing.assert_array_equal(fk.qpos_from_columns, np.arange(66))
    ref = forward_kinematics_numpy(rows, body.offsets)
    with jax.enable_x64(True):
        out = human_positions(fk, rows)
    for name in ("pelvis", "head", "lWrist", "rWrist"):
        assert out[name].shape == (len(rows), 3)
        np.testing.assert_allclose(out[name], ref[name][:, :3, 3], atol=1e-6)
    with pytest.raises(DataError, match="shape"):
        human_positions(fk, rows[:, :65])


def test_room_mjcf_compiles_and_rejects_unknown_bodies(body):
    import mujoco

    furniture = {"table": (0.0, 0.0, 0.1), "laiva_shelf": (-2.2, 0.3, 0.0), "red_chair": (1.1, -0.6, 2.6)}
    model = mujoco.MjModel.from_xml_string(room_mjcf(furniture, {"cup_red": (0.1, 0.2, 0.77)}, body))
    assert model.nq == 66 and model.nmocap == 1
    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "table")
    np.testing.assert_allclose(model.body_quat[tid], [math.cos(0.05), 0, 0, math.sin(0.05)], atol=1e-12)
    with pytest.raises(DataError, match="sofa"):
        room_mjcf({"sofa": (0, 0, 0)})
    with pytest.raises(DataError, match="spoon"):
        room_mjcf({}, {"spoon": (0, 0, 0)})
