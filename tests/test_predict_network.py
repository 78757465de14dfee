"""The motion network: shapes, the no-goal variant, training lowers the loss, the MJX goal loss and its gradient,
checkpoints (round trip, resume, corrupt and mismatched files)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from predict.checkpoint import load_checkpoint, save_checkpoint
from predict.config import (
    LossConfig,
    ModelConfig,
    PredictConfig,
    TrainConfig,
    WindowConfig,
)
from predict.data import Windows
from predict.errors import CheckpointError
from predict.fk import GoalFK
from predict.losses import goal_loss, rotation_loss
from predict.rnn import MotionGRU
from predict.train import NETWORK_BY_NAME, MotionTrainer, load_network

N_OBS, N_PRED = 4, 3


def _config(tmp_path, **train) -> PredictConfig:
    return PredictConfig(
        name="tiny", workdir=str(tmp_path),
        windows=WindowConfig(observed_steps=N_OBS, predicted_steps=N_PRED, train_chunks=2, max_train_windows=64),
        model=ModelConfig(hidden=16),
        loss=LossConfig(goal=0.0),  # the MJX term is tested on its own below
        train=TrainConfig(**{"steps": 30, "batch_size": 8, "learning_rate": 1e-2, "warmup_steps": 0,
                             "checkpoint_every": 10, **train}),
    )


def _windows(rng, n=48, chunks=2) -> Windows:
    """Smooth synthetic windows: people walking along -y of their frame with swinging joints."""
    L = 1 + N_OBS + chunks * N_PRED
    t = np.arange(L)[None, :] - (N_OBS)
    speed = rng.uniform(0.0, 0.12, (n, 1))
    poses = np.zeros((n, L, 66), np.float32)
    poses[:, :, 1] = -speed * t
    poses[:, :, 2] = 0.85
    poses[:, :, 5] = rng.normal(0, 0.05, (n, 1)) * t
    phase = rng.uniform(0, 2 * np.pi, (n, 1, 1))
    poses[:, :, 6:] = 0.3 * np.sin(0.8 * t[..., None] + phase + np.arange(60) / 7.0)
    goals = np.zeros((n, chunks, 3), np.float32)
    goals[:, :, :2] = poses[:, N_OBS + N_PRED::N_PRED, :2]
    goals[:, :, 2] = 0.95
    return Windows("pelvis", poses, goals, np.zeros(n, np.int32), np.full(n, "x", object), np.zeros(n, np.int64))


@pytest.fixture(scope="module")
def fk():
    return GoalFK.create()


def test_network_shapes_zero_velocity_start_and_goal_switch():
    model = MotionGRU(hidden=16, n_pred=N_PRED)
    rng = np.random.default_rng(0)
    history = jnp.asarray(rng.normal(size=(5, N_OBS + 1, 66)), jnp.float32)
    stats = {"pose_mean": jnp.zeros(66), "pose_std": jnp.ones(66), "vel_std": jnp.full(66, 0.1)}
    params = model.init(jax.random.key(0), history, jnp.zeros((5, 3)), jnp.ones(5), stats)
    on = model.apply(params, history, jnp.ones((5, 3)), jnp.ones(5), stats)
    assert on.shape == (5, N_PRED, 66)
    # the output layer starts near zero: the untrained network is almost the zero-velocity baseline
    assert float(jnp.max(jnp.abs(on - history[:, -1:]))) < 0.05
    off_a = model.apply(params, history, jnp.ones((5, 3)), jnp.zeros(5), stats)
    off_b = model.apply(params, history, -3 * jnp.ones((5, 3)), jnp.zeros(5), stats)
    np.testing.assert_array_equal(off_a, off_b)  # goal_on = 0: the goal does not enter
    assert not np.allclose(on, off_a)


def test_training_steps_lower_the_loss_on_a_tiny_batch(tmp_path, fk):
    config = _config(tmp_path, steps=60)
    windows = _windows(np.random.default_rng(1))
    trainer = MotionTrainer(config, fk, fk.body_table([fk_body_offsets()]))
    net = trainer.fit(NETWORK_BY_NAME["pelvis_goal"], windows, tmp_path, progress=False, log=lambda s: None)
    assert net.step == 60
    first, last = net.history[0]["loss"], net.history[-1]["loss"]
    assert last < 0.5 * first, net.history
    # the chained calls: a prediction over both calls has the window's length
    pred = trainer.unroll(net.params, jnp.asarray(windows.poses[:4]), jnp.asarray(windows.goals[:4]),
                          {k: jnp.asarray(v) for k, v in net.stats.items()}, 1.0)
    assert pred.shape == (4, 2 * N_PRED, 66)


def fk_body_offsets() -> dict:
    from lgpjax.data.human_model import make_body

    return make_body(np.random.default_rng(5), 1.7).offsets


def test_goal_loss_through_mjx_matches_mujoco_and_finite_differences(fk):
    rng = np.random.default_rng(2)
    table = fk.body_table([fk_body_offsets(), fk_body_offsets() | {"rElbowTransX": -0.3}])
    poses = rng.uniform(-0.8, 0.8, (3, 66))
    poses[:, 0:3] = rng.uniform(-1, 1, (3, 3))
    body = np.array([0, 1, 1])
    goals = rng.normal(size=(3, 3))
    # value: MuJoCo's C forward kinematics of the same bodies
    reached = np.stack([fk.positions_host(poses[i:i + 1], table[body[i]])[0, 0] for i in range(3)])
    expect = np.mean(np.sum((goals - reached) ** 2, axis=1))
    with jax.enable_x64(True):
        fk64 = GoalFK.create(fk_body_offsets())

        def loss(x):
            return goal_loss(fk64, x, jnp.asarray(goals), jnp.asarray(0), jnp.asarray(body), jnp.asarray(table))

        value_and_grad = jax.jit(jax.value_and_grad(loss))  # one compilation for the values and the gradient
        value, grad = value_and_grad(jnp.asarray(poses))
        np.testing.assert_allclose(float(value), expect, rtol=1e-9)
        eps = 1e-6

        def f(x):
            return value_and_grad(x)[0]

        for i, j in [(0, 0), (1, 5), (2, 30), (0, 33), (1, 40), (2, 3)]:
            e = np.zeros_like(poses)
            e[i, j] = eps
            fd = (float(f(jnp.asarray(poses + e))) - float(f(jnp.asarray(poses - e)))) / (2 * eps)
            assert abs(fd - float(grad[i, j])) < 1e-6 + 1e-5 * abs(fd), (i, j, fd, float(grad[i, j]))
        # joints below the right wrist's chain do not move it
        left_knee = 6 + 3 * 13
        np.testing.assert_allclose(np.asarray(grad)[:, left_knee:left_knee + 3], 0.0, atol=1e-12)


def test_rotation_loss_is_sin_squared_of_half_the_angle():
    a = np.zeros((1, 1, 66))
    b = np.zeros((1, 1, 66))
    b[..., 6 + 3 * 2] = 0.7  # neck X by 0.7 rad
    with jax.enable_x64(True):
        value = float(rotation_loss(jnp.asarray(b), jnp.asarray(a)))
    assert value == pytest.approx(np.sin(0.35) ** 2 / 21, rel=1e-9)


def test_checkpoint_round_trip_and_resume_equals_one_run(tmp_path, fk):
    windows = _windows(np.random.default_rng(3))
    table = fk.body_table([fk_body_offsets()])
    config = _config(tmp_path / "a", steps=20)
    trainer = MotionTrainer(config, fk, table)
    spec = NETWORK_BY_NAME["hand_goal"]
    whole = trainer.fit(spec, windows, tmp_path / "a", progress=False, log=lambda s: None)
    loaded = load_network(config, spec, tmp_path / "a")
    assert loaded.step == 20
    for x, y in zip(jax.tree.leaves(whole.params), jax.tree.leaves(loaded.params)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    for k in whole.stats:
        np.testing.assert_array_equal(whole.stats[k], loaded.stats[k])
    # 10 steps, stop, resume to 20 (a new process would see only the checkpoint): as 20 steps at once
    half = trainer.fit(spec, windows, tmp_path / "b", progress=False, log=lambda s: None, stop_at=10)
    assert half.step == 10 and load_network(config, spec, tmp_path / "b").step == 10
    resumed = trainer.fit(spec, windows, tmp_path / "b", progress=False, log=lambda s: None)
    assert resumed.step == 20
    for x, y in zip(jax.tree.leaves(whole.params), jax.tree.leaves(resumed.params)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-6, atol=1e-7)


def test_corrupt_or_mismatched_checkpoints_are_clear_errors(tmp_path):
    model = MotionGRU(hidden=8, n_pred=N_PRED)
    stats = {"pose_mean": jnp.zeros(66), "pose_std": jnp.ones(66), "vel_std": jnp.ones(66)}
    x = jnp.zeros((1, N_OBS + 1, 66))
    params = model.init(jax.random.key(0), x, jnp.zeros((1, 3)), jnp.ones(1), stats)
    path = save_checkpoint(tmp_path / "n.ckpt", params=params, opt_state={}, step=3,
                           stats={k: np.asarray(v) for k, v in stats.items()}, meta={"network": "hand_goal"})
    assert load_checkpoint(path, params_template=params, expect_meta={"network": "hand_goal"}).step == 3
    data = path.read_bytes()
    flipped = bytearray(data)
    flipped[-20] ^= 0xFF
    (tmp_path / "flip.ckpt").write_bytes(bytes(flipped))
    with pytest.raises(CheckpointError, match="flip.ckpt: corrupt checkpoint: payload SHA-256"):
        load_checkpoint(tmp_path / "flip.ckpt", params_template=params)
    (tmp_path / "cut.ckpt").write_bytes(data[:-100])
    with pytest.raises(CheckpointError, match="truncated"):
        load_checkpoint(tmp_path / "cut.ckpt", params_template=params)
    (tmp_path / "junk.ckpt").write_bytes(b"\x00junk" * 10)
    with pytest.raises(CheckpointError, match="bad magic"):
        load_checkpoint(tmp_path / "junk.ckpt", params_template=params)
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "missing.ckpt", params_template=params)
    bigger = MotionGRU(hidden=12, n_pred=N_PRED).init(jax.random.key(0), x, jnp.zeros((1, 3)), jnp.ones(1), stats)
    with pytest.raises(CheckpointError, match=r"has shape \[8\], the model expects \[12\]"):
        load_checkpoint(path, params_template=bigger)
    with pytest.raises(CheckpointError, match="written with network = \"hand_goal\""):
        load_checkpoint(path, params_template=params, expect_meta={"network": "pelvis_goal"})


def test_apply_windows_gives_every_window_its_own_prediction_whatever_its_batch():
    """A window predicted in a batch of 70 (two chunks of ``CALL_WIDTH``) equals it predicted alone, bit for bit, and
    equals the network applied to that window by hand (canonicalised at its last pose, mapped back)."""
    from predict.poses import canonicalise, frame_of, uncanonicalise
    from predict.rollout import CALL_WIDTH, apply_windows

    model = MotionGRU(hidden=16, n_pred=N_PRED, output_init_scale=1.0)
    rng = np.random.default_rng(3)
    B = CALL_WIDTH + 6
    histories = rng.normal(size=(B, N_OBS + 1, 66)) * 0.3
    histories[:, :, :2] += rng.uniform(-2, 2, (B, 1, 2))
    goals = np.concatenate([rng.uniform(-2, 2, (B, 2)), np.full((B, 1), 0.9)], axis=1)
    stats = {"pose_mean": jnp.zeros(66), "pose_std": jnp.ones(66), "vel_std": jnp.full(66, 0.1)}
    params = model.init(jax.random.key(1), jnp.zeros((1, N_OBS + 1, 66)), jnp.zeros((1, 3)), jnp.ones(1), stats)
    apply = jax.jit(model.apply)
    together = apply_windows(apply, params, stats, histories, N_OBS, goals)
    assert together.shape == (B, N_PRED, 66)
    for b in (0, CALL_WIDTH - 1, CALL_WIDTH, B - 1):
        alone = apply_windows(apply, params, stats, histories[b:b + 1], N_OBS, goals[b:b + 1])
        np.testing.assert_array_equal(alone[0], together[b])
        origin, phi = frame_of(histories[b:b + 1, N_OBS])
        local = canonicalise(histories[b:b + 1], origin, phi, N_OBS)
        d = goals[b, :2] - origin[0]
        c, s = np.cos(phi[0]), np.sin(phi[0])
        goal = np.array([[c * d[0] + s * d[1], -s * d[0] + c * d[1], goals[b, 2]]])
        out = np.asarray(model.apply(params, jnp.asarray(local, jnp.float32), jnp.asarray(goal, jnp.float32),
                                     jnp.ones(1), stats), np.float64)
        by_hand = uncanonicalise(out[0], origin[0], phi[0], float(histories[b, -1, 5]))
        np.testing.assert_allclose(together[b], by_hand, atol=1e-4)
    assert not np.allclose(together[0], together[1])
