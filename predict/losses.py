"""Training losses of the motion networks.

For predicted poses ``x [B, T, 66]`` and targets ``x* [B, T, 66]`` (canonical frame):

* base position: ``mean_{b, t} ||p_{b,t} - p*_{b,t}||^2`` over the base translation (m^2);
* rotation: ``mean_{b, t, j} (1 - <q_{b,t,j}, q*_{b,t,j}>^2)`` over the base and the 20 joint
  rotations (``q`` unit quaternions of ``Rx Ry Rz``); ``1 - <q, q*>^2 = sin^2(theta / 2)`` for the
  angle ``theta`` between the two rotations, smooth and blind to the sign of ``q``;
* goal: ``mean_b ||g_b - phi(x_{b,T})||^2`` with ``phi`` the MJX forward kinematics of the window's
  goal body (right wrist or pelvis) for the participant's body (:class:`predict.fk.GoalFK`),
  at the last predicted step ``T`` of a network call.

Per call ``L_c = w_base base_c + w_rot rotation_c + w_goal goal_c`` (``predict.config.LossConfig``);
chained calls are averaged with per-call weights.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from predict.config import LossConfig
from predict.fk import GoalFK
from predict.poses import quaternions


def base_position_loss(pred: jax.Array, target: jax.Array) -> jax.Array:
    """``mean ||p - p*||^2`` of the base translation (columns 0:3)."""
    return jnp.mean(jnp.sum((pred[..., 0:3] - target[..., 0:3]) ** 2, axis=-1))


def rotation_loss(pred: jax.Array, target: jax.Array) -> jax.Array:
    """``mean (1 - <q, q*>^2)`` over the 21 rotations of every pose."""
    dot = jnp.sum(quaternions(pred, jnp) * quaternions(target, jnp), axis=-1)
    return jnp.mean(1.0 - dot ** 2)


def goal_distances(fk: GoalFK, last_pose: jax.Array, goal: jax.Array, goal_body: jax.Array, body: jax.Array,
                   body_pos: jax.Array) -> jax.Array:
    """``||g_b - phi(x_b)[goal_body]||^2`` ``[B]`` for ``last_pose [B, 66]``, ``goal [B, 3]``, ``body [B]``.

    ``goal_body`` is an index into ``predict.fk.KINDS`` (0 = right wrist, 1 = pelvis), traced.
    """
    positions = fk.positions(last_pose, body, body_pos)  # [B, n_goal_bodies, 3]
    reached = jnp.take(positions, goal_body, axis=1)
    return jnp.sum((goal - reached) ** 2, axis=-1)


def goal_loss(fk: GoalFK, last_pose: jax.Array, goal: jax.Array, goal_body: jax.Array, body: jax.Array,
              body_pos: jax.Array) -> jax.Array:
    """``mean_b ||g_b - phi(x_b)[goal_body]||^2`` (see :func:`goal_distances`)."""
    return jnp.mean(goal_distances(fk, last_pose, goal, goal_body, body, body_pos))


def motion_loss(pred: jax.Array, target: jax.Array, goal: jax.Array, goal_body: jax.Array, body: jax.Array,
                fk: GoalFK | None, weights: LossConfig, body_pos: jax.Array | None = None,
                call_weights: jax.Array | None = None) -> tuple[jax.Array, dict[str, jax.Array]]:
    """The weighted loss of chained network calls.

    Args:
      pred, target: ``[B, C, T, 66]`` poses of C calls of T steps.
      goal: ``[B, C, 3]`` the goal of each call (for its last step); body: ``[B]`` body-table rows.
      goal_body: index of the goal body (0 right wrist, 1 pelvis), traced.
      fk: the kinematics, or None to leave the goal term out (it then reads 0).
      call_weights: ``[C]`` weight of each call (default all 1): ``total = sum_c w_c L_c / sum_c w_c``.

    Returns:
      ``(total, {"base", "rotation", "goal"})``, the parts weighted the same way.
    """
    B, C = pred.shape[:2]
    w = jnp.ones((C,), pred.dtype) if call_weights is None else call_weights.astype(pred.dtype)
    w = w / jnp.sum(w)
    base = jax.vmap(base_position_loss, in_axes=1)(pred, target)  # [C]
    rotation = jax.vmap(rotation_loss, in_axes=1)(pred, target)
    if fk is not None:
        d = goal_distances(fk, pred[:, :, -1].reshape(B * C, -1), goal.reshape(B * C, 3), goal_body,
                           jnp.repeat(body, C), body_pos)
        goal_term = jnp.mean(d.reshape(B, C), axis=0)  # [C]
    else:
        goal_term = jnp.zeros((C,), pred.dtype)
    parts = {"base": w @ base, "rotation": w @ rotation, "goal": w @ goal_term}
    total = weights.base_position * parts["base"] + weights.rotation * parts["rotation"] + weights.goal * parts["goal"]
    return total, parts
