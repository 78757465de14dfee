"""The goal-conditioned GRU encoder-decoder over poses (flax linen), VRED-style.

Input: a canonicalised window head ``history [B, 1 + n_obs, 66]`` (pose 0 only gives the first
velocity), a goal ``g [B, 3]`` in the reference frame and ``goal_on [B]`` (1 = conditioned,
0 = the same network without goal input: the goal features are multiplied by 0, so the goal
weights see zero input and zero gradient, which is the function class of a network without
that input).

Per step t the input is ``[(x_t - mean) / std, v_t / vel_std, goal_on * Rz(-phi_t)(g - p_t)]``:
pose, velocity ``v_t = x_t - x_{t-1}``, and the goal seen from the pose's own frame,
recomputed at every step (observed and predicted). The encoder GRU reads the observed steps
``1 .. n_obs``; the decoder GRU starts from its state and, for ``n_pred`` steps, predicts a
velocity ``v = vel_std * W h`` and adds it (residual): ``x_{t+1} = x_t + v``. The output layer
starts near zero, so the untrained network is (almost) the zero-velocity baseline.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from predict.poses import N_COLUMNS, point_in_own_frame


def step_features(x, v, goal, goal_on, stats):
    """``[..., 66 + 66 + 3]`` network input of pose ``x``, velocity ``v`` and goal (see the module docstring)."""
    g = point_in_own_frame(goal, x, jnp) * goal_on[..., None]
    return jnp.concatenate([(x - stats["pose_mean"]) / stats["pose_std"], v / stats["vel_std"], g], axis=-1)


class _DecoderStep(nn.Module):
    hidden: int
    output_init_scale: float

    @nn.compact
    def __call__(self, carry, _, goal, goal_on, stats):
        h, x, v = carry
        h, _ = nn.GRUCell(self.hidden, name="cell")(h, step_features(x, v, goal, goal_on, stats))
        init = nn.initializers.variance_scaling(self.output_init_scale ** 2, "fan_in", "normal")
        v = nn.Dense(N_COLUMNS, kernel_init=init, name="velocity")(h) * stats["vel_std"]
        x = x + v
        return (h, x, v), x


class MotionGRU(nn.Module):
    """GRU encoder-decoder predicting ``n_pred`` poses ``[B, n_pred, 66]`` (canonical frame).

    Attributes:
      hidden: GRU state size.
      n_pred: predicted steps (static).
      output_init_scale: scale of the output layer's initial weights.
    """

    hidden: int
    n_pred: int
    output_init_scale: float = 0.01

    @nn.compact
    def __call__(self, history: jax.Array, goal: jax.Array, goal_on: jax.Array, stats: dict) -> jax.Array:
        x = history[:, 1:]
        v = history[:, 1:] - history[:, :-1]
        inputs = step_features(x, v, goal[:, None, :], goal_on[:, None], stats)
        encoder = nn.RNN(nn.GRUCell(self.hidden, name="encoder_cell"), return_carry=True)
        h, _ = encoder(inputs)
        decoder = nn.scan(
            _DecoderStep, variable_broadcast="params", split_rngs={"params": False},
            in_axes=(0, nn.broadcast, nn.broadcast, nn.broadcast), length=self.n_pred,
        )(self.hidden, self.output_init_scale, name="decoder")
        steps = jnp.zeros((self.n_pred,), history.dtype)
        _, poses = decoder((h, x[:, -1], v[:, -1]), steps, goal, goal_on, stats)
        return jnp.swapaxes(poses, 0, 1)
