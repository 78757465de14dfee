"""The terms of the trajectory NLP, one small pure function each (the definition of :mod:`lgpjax.nlp.problem`).

Notation (one problem, padded to ``S`` steps; arrays of :class:`lgpjax.nlp.batch.ProblemBatch`
without the leading batch axis): free variables ``x [S, 2]`` hold ``x_1..x_S``; the fixed
start is ``x_0 = x0`` and ``x_{-1} = x_prev``; steps ``s > T`` are padding.

* ``points(x) [S + 1, 2]`` = ``x_0 .. x_S``;
* discs present at step ``t`` (static and moving, inside their window): ``present [S + 1, M + Mm]``;
  their centres at step ``t``: ``disc_centers [S + 1, M + Mm, 2]``;
* smooth distance ``d(x_t, t) = -(1/gamma) log sum_{i present} exp(-gamma d_i)``,
  ``d_i = ||x_t - c_i(t)|| - r_i - rho``; a step with no disc present has no distance
  (``FAR`` is stored, and every term that uses it is masked out, so neither its value nor
  ``gamma`` can leak into a result).

Residuals (the cost is the sum of their squares):

* temporal, window ``s = 1..T`` over ``(x_{s-2}, x_{s-1}, x_s)``:
  ``r_acc = sqrt(w_acc dt) / dt^2 (x_s - 2 x_{s-1} + x_{s-2})``, ``r_vel = sqrt(w_vel dt) / dt (x_s - x_{s-1})``;
* isometric obstacle term at ``t = 0..T-1`` (a disc present at ``t``):
  ``r_obs,t = sqrt(w_obs dt) exp(-alpha d(x_t, t) / 2) (x_{t+1} - x_t) / dt`` (``[2]``).

Constraints: ``h_s = ||x_s - c_s|| - r_s = 0`` at the steps with an equality, and
``g_s = margin - d(x_s, s) <= 0`` at the steps ``1..T`` with a disc present.

These functions are the readable definition, evaluated for reported costs and
violations and the ranking cost; the solver uses the closed-form derivatives of
:mod:`lgpjax.nlp.derivatives`, which the tests check against autodiff of these and
against finite differences.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

if TYPE_CHECKING:
    from lgpjax.nlp.batch import ProblemBatch

Array = jax.Array

FAR = 1.0e3
"""Distance (m) stored at a step where no disc is present (never enters a result: masked)."""


def safe_norm(v: Array) -> Array:
    """``||v||`` over the last axis, with gradient 0 (not NaN) at ``v = 0``."""
    sq = jnp.sum(v * v, axis=-1)
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


# --- per-problem layout ------------------------------------------------------------------


def step_numbers(p: ProblemBatch) -> Array:
    """``[S]`` int: 1-based step numbers ``1..S``."""
    return jnp.arange(1, p.init.shape[-2] + 1, dtype=p.n_steps.dtype)


def step_mask(p: ProblemBatch) -> Array:
    """``[S]`` bool: True for real steps ``s <= T``."""
    return step_numbers(p) <= p.n_steps


def points(x: Array, p: ProblemBatch) -> Array:
    """``[S + 1, 2]``: ``x_0, x_1, .., x_S``."""
    return jnp.concatenate([p.x0[None, :], x], axis=0)


def present(p: ProblemBatch) -> Array:
    """``[S + 1, M + Mm]`` bool: disc i exists at step ``t = 0..S`` (mask and window)."""
    t = jnp.arange(p.init.shape[-2] + 1, dtype=p.n_steps.dtype)[:, None]
    static = p.obs_mask[None, :] & (p.obs_from[None, :] <= t) & (t <= p.obs_to[None, :])
    moving = p.mov_mask[None, :] & (p.mov_from[None, :] <= t) & (t <= p.mov_to[None, :])
    return jnp.concatenate([static, moving], axis=1)


def disc_centers(p: ProblemBatch) -> Array:
    """``[S + 1, M + Mm, 2]``: every disc's centre at steps ``0..S``."""
    n = p.init.shape[-2] + 1
    static = jnp.broadcast_to(p.obs_center[None], (n,) + p.obs_center.shape)
    moving = jnp.swapaxes(p.mov_center, 0, 1)  # [S + 1, Mm, 2]
    return jnp.concatenate([static, moving], axis=1)


def disc_radii(p: ProblemBatch) -> Array:
    """``[M + Mm]``: disc radii (static first, then moving)."""
    return jnp.concatenate([p.obs_radius, p.mov_radius])


# --- per-step / per-window terms ----------------------------------------------------------


def smooth_distance(x: Array, centers: Array, radii: Array, active: Array, robot_radius: Array, gamma: Array) -> Array:
    """Soft-min ``-(1/gamma) log sum_{i active} exp(-gamma d_i(x))`` at one point (``FAR`` when none is active).

    ``x [2]``, ``centers [M, 2]``, ``radii, active [M]``. A shifted log-sum-exp over the
    active discs only (inactive ones are excluded exactly).
    """
    d = safe_norm(x[None, :] - centers) - radii - robot_radius
    z = jnp.where(active, -gamma * d, -jnp.inf)
    any_active = jnp.any(active)
    z_max = jax.lax.stop_gradient(jnp.where(any_active, jnp.max(z), 0.0))
    total = jnp.sum(jnp.where(active, jnp.exp(z - z_max), 0.0))
    soft = -(z_max + jnp.log(jnp.where(any_active, total, 1.0))) / gamma
    return jnp.where(any_active, soft, FAR)


def acceleration_residual(x_prev2: Array, x_prev: Array, x: Array, scale: Array) -> Array:
    """``r_acc = scale (x_s - 2 x_{s-1} + x_{s-2})`` with ``scale = sqrt(w_acc dt) / dt^2``; ``[2]``."""
    return scale * (x - 2.0 * x_prev + x_prev2)


def velocity_residual(x_prev: Array, x: Array, scale: Array) -> Array:
    """``r_vel = scale (x_s - x_{s-1})`` with ``scale = sqrt(w_vel dt) / dt``; ``[2]``."""
    return scale * (x - x_prev)


def temporal_residual(window: Array, acc_scale: Array, vel_scale: Array) -> Array:
    """``[r_acc, r_vel]`` (``[4]``) of one window ``(x_{s-2}, x_{s-1}, x_s)`` (``window [3, 2]``)."""
    return jnp.concatenate([
        acceleration_residual(window[0], window[1], window[2], acc_scale),
        velocity_residual(window[1], window[2], vel_scale),
    ])


def obstacle_residual(distance: Array, x: Array, x_next: Array, obs_scale: Array, alpha: Array, dt: Array) -> Array:
    """``r_obs = obs_scale exp(-alpha d / 2) (x_next - x) / dt`` with ``obs_scale = sqrt(w_obs dt)``; ``[2]``."""
    return obs_scale * jnp.exp(-0.5 * alpha * distance) * (x_next - x) / dt


def waypoint_residual(x: Array, center: Array, radius: Array) -> Array:
    """Equality ``h = ||x - c|| - r`` (signed distance to the waypoint circle)."""
    return safe_norm(x - center) - radius


def inequality_residual(distance: Array, margin: Array) -> Array:
    """Inequality ``g = margin - d <= 0``."""
    return margin - distance


# --- per-problem quantities ----------------------------------------------------------------


def residual_scales(p: ProblemBatch) -> tuple[Array, Array, Array]:
    """``(sqrt(w_acc dt)/dt^2, sqrt(w_vel dt)/dt, sqrt(w_obs dt))`` of one problem."""
    acc = jnp.sqrt(p.w_acc * p.dt) / p.dt**2
    vel = jnp.sqrt(p.w_vel * p.dt) / p.dt
    obs = jnp.sqrt(p.w_obs * p.dt)
    return acc, vel, obs


def windows(x: Array, x0: Array, x_prev: Array) -> Array:
    """``[S, 3, 2]``: window ``s`` is ``(x_{s-2}, x_{s-1}, x_s)`` with ``x_{-1} = x_prev``, ``x_0 = x0``."""
    ext = jnp.concatenate([x_prev[None, :], x0[None, :], x], axis=0)
    return jnp.stack([ext[:-2], ext[1:-1], ext[2:]], axis=1)


def smooth_distances(x: Array, p: ProblemBatch) -> tuple[Array, Array]:
    """``(d [S + 1], any [S + 1])``: ``d(x_t, t)`` at steps ``0..S`` and whether a disc is present there."""
    act = present(p)
    radii = disc_radii(p)
    d = jax.vmap(lambda xt, c, a: smooth_distance(xt, c, radii, a, p.robot_radius, p.gamma))(
        points(x, p), disc_centers(p), act
    )
    return d, jnp.any(act, axis=1)


def temporal_residuals(x: Array, p: ProblemBatch) -> Array:
    """``[S, 4]``: ``[r_acc, r_vel]`` of every window, 0 on padded steps."""
    acc, vel, _ = residual_scales(p)
    r = jax.vmap(lambda w: temporal_residual(w, acc, vel))(windows(x, p.x0, p.x_prev))
    return jnp.where(step_mask(p)[:, None], r, 0.0)


def obstacle_residuals(x: Array, p: ProblemBatch) -> Array:
    """``[S, 2]``: ``r_obs,t`` for ``t = 0..S-1``, 0 where ``t >= T`` or no disc is present at ``t``."""
    _, _, obs = residual_scales(p)
    d, any_ = smooth_distances(x, p)
    pts = points(x, p)
    r = jax.vmap(lambda dt_, a, b: obstacle_residual(dt_, a, b, obs, p.alpha, p.dt))(d[:-1], pts[:-1], pts[1:])
    t = step_numbers(p) - 1
    return jnp.where(((t < p.n_steps) & any_[:-1])[:, None], r, 0.0)


def cost(x: Array, p: ProblemBatch) -> Array:
    """The objective ``f(x)`` of one problem (``x [S, 2]``; padded steps ignored)."""
    return jnp.sum(temporal_residuals(x, p) ** 2) + jnp.sum(obstacle_residuals(x, p) ** 2)


def equality_residuals(x: Array, p: ProblemBatch) -> Array:
    """``[S]``: ``h_s`` at every step with an equality, 0 elsewhere."""
    h = jax.vmap(waypoint_residual)(x, p.eq_center, p.eq_radius)
    return jnp.where(p.eq_mask & step_mask(p), h, 0.0)


def inequality_residuals(x: Array, p: ProblemBatch) -> tuple[Array, Array]:
    """``(g [S], active [S])``: ``g_s = margin - d(x_s, s)`` and where it applies (``s <= T``, a disc present)."""
    d, any_ = smooth_distances(x, p)
    active = any_[1:] & step_mask(p)
    return jnp.where(active, inequality_residual(d[1:], p.margin), 0.0), active


def max_violation(x: Array, p: ProblemBatch) -> Array:
    """``max(max_s |h_s|, max_s max(0, g_s))`` (m)."""
    h = jnp.max(jnp.abs(equality_residuals(x, p)), initial=0.0)
    g, active = inequality_residuals(x, p)
    return jnp.maximum(h, jnp.max(jnp.where(active, jnp.maximum(g, 0.0), 0.0), initial=0.0))
