"""The terms of the trajectory NLP, one small pure function each (issue 3's exact definition).

Notation (one problem, padded to ``S`` steps; arrays of :class:`lgpjax.nlp.batch.ProblemBatch`
without the leading batch axis): free variables ``x [S, 2]`` hold ``x_1..x_S``; the
fixed start is ``x_0 = x0`` and ``x_{-1} = x_0``; steps ``s > T`` are padding.

Residuals (the cost is the sum of their squares):

* temporal, at window ``s = 1..T`` over ``(x_{s-2}, x_{s-1}, x_s)``:
  ``r_acc = sqrt(w_acc dt) / dt^2 (x_s - 2 x_{s-1} + x_{s-2})`` and
  ``r_vel = sqrt(w_vel dt) / dt (x_s - x_{s-1})``;
* obstacle potential at step ``s = 1..T``: ``r_obs = sqrt(w_obs dt) exp(-alpha d(x_s) / 2)``.

so that ``f = sum ||r_acc||^2 + ||r_vel||^2 + r_obs^2`` is exactly issue 3's cost.
Constraints: ``h_k = ||x_{t_k} - c_k|| - r_k = 0`` per waypoint and
``g_s = margin - d(x_s) <= 0`` per step, with the smooth distance
``d(x) = -(1/gamma) log sum_i exp(-gamma d_i(x))``, ``d_i = ||x - c_i|| - r_i - rho``
over the obstacles *active* at that step (mask and time window
``obs_from <= s <= obs_to``). A step with no active obstacle gets ``d = FAR``
(finite, so every expression and gradient stays NaN-free; ``exp(-alpha FAR)`` is 0
in float32 and float64).

Norms use :func:`safe_norm` (zero gradient at 0 instead of NaN). Every function here
is a pure function of one step / window / problem; :func:`over_steps` (``jax.vmap``)
turns a per-step function into a per-trajectory one, and ``jax.vmap`` again batches
problems.

The solver's derivatives are closed-form (:func:`smooth_distance_derivatives`,
:func:`waypoint_derivatives`, and the structure-of-arrays :func:`smooth_distance_soa`
over ``[M, S]`` planes, which vectorises over steps on CPU); the tests check them against
autodiff of the functions above and against finite differences.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

if TYPE_CHECKING:
    from lgpjax.nlp.batch import ProblemBatch

Array = jax.Array

FAR = 1.0e3
"""Distance (m) given to an obstacle that is masked out or outside its time window."""


def safe_norm(v: Array) -> Array:
    """``||v||`` over the last axis, with gradient 0 (not NaN) at ``v = 0``."""
    sq = jnp.sum(v * v, axis=-1)
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def over_steps(fn):
    """Batch a per-step (or per-window, per-waypoint) term over its leading axis (``jax.vmap``)."""
    return jax.vmap(fn)


# --- per-step / per-window terms ---------------------------------------------------------


def obstacle_distances(x: Array, centers: Array, radii: Array, robot_radius: Array) -> Array:
    """``d_i(x) = ||x - c_i|| - r_i - rho`` for every obstacle: ``x [2]``, ``centers [M, 2]`` -> ``[M]``."""
    return safe_norm(x[None, :] - centers) - radii - robot_radius


def smooth_distance(
    x: Array, centers: Array, radii: Array, active: Array, robot_radius: Array, gamma: Array
) -> Array:
    """Soft-min ``d(x) = -(1/gamma) log sum_{i active} exp(-gamma d_i(x))`` (``FAR`` when none is active).

    Computed as a shifted log-sum-exp; inactive obstacles enter with distance ``FAR``
    (their weight ``exp(-gamma (FAR - d_min))`` is 0), so the result never exceeds the
    true minimum over the active obstacles and is finite everywhere.
    """
    d = jnp.where(active, obstacle_distances(x, centers, radii, robot_radius), FAR)
    z = -gamma * d
    z_max = jax.lax.stop_gradient(jnp.max(z))
    soft = -(z_max + jnp.log(jnp.sum(jnp.exp(z - z_max)))) / gamma
    return jnp.where(jnp.any(active), soft, FAR)


def acceleration_residual(x_prev2: Array, x_prev: Array, x: Array, scale: Array) -> Array:
    """``r_acc = scale (x_s - 2 x_{s-1} + x_{s-2})`` with ``scale = sqrt(w_acc dt) / dt^2``; ``[2]``."""
    return scale * (x - 2.0 * x_prev + x_prev2)


def velocity_residual(x_prev: Array, x: Array, scale: Array) -> Array:
    """``r_vel = scale (x_s - x_{s-1})`` with ``scale = sqrt(w_vel dt) / dt``; ``[2]``."""
    return scale * (x - x_prev)


def temporal_residual(window: Array, acc_scale: Array, vel_scale: Array) -> Array:
    """``[r_acc, r_vel]`` (``[4]``) of one window ``(x_{s-2}, x_{s-1}, x_s)`` (``window [3, 2]``)."""
    return jnp.concatenate(
        [
            acceleration_residual(window[0], window[1], window[2], acc_scale),
            velocity_residual(window[1], window[2], vel_scale),
        ]
    )


def obstacle_residual(distance: Array, obs_scale: Array, alpha: Array) -> Array:
    """``r_obs = obs_scale exp(-alpha d / 2)`` with ``obs_scale = sqrt(w_obs dt)`` (so ``r_obs^2`` is the potential)."""
    return obs_scale * jnp.exp(-0.5 * alpha * distance)


def waypoint_residual(x: Array, center: Array, radius: Array) -> Array:
    """Equality ``h = ||x - c|| - r`` (signed distance to the waypoint circle)."""
    return safe_norm(x - center) - radius


def inequality_residual(distance: Array, margin: Array) -> Array:
    """Inequality ``g = margin - d <= 0``."""
    return margin - distance


# --- per-problem quantities --------------------------------------------------------------


def residual_scales(p: ProblemBatch) -> tuple[Array, Array, Array]:
    """``(sqrt(w_acc dt)/dt^2, sqrt(w_vel dt)/dt, sqrt(w_obs dt))`` of one problem."""
    acc = jnp.sqrt(p.w_acc * p.dt) / p.dt**2
    vel = jnp.sqrt(p.w_vel * p.dt) / p.dt
    obs = jnp.sqrt(p.w_obs * p.dt)
    return acc, vel, obs


def step_numbers(p: ProblemBatch) -> Array:
    """``[S]`` int: 1-based step numbers ``1..S``."""
    return jnp.arange(1, p.init.shape[-2] + 1, dtype=p.n_steps.dtype)


def step_mask(p: ProblemBatch) -> Array:
    """``[S]`` bool: True for real steps ``s <= T``."""
    return step_numbers(p) <= p.n_steps


def active_obstacles(p: ProblemBatch) -> Array:
    """``[S, M]`` bool: obstacle i is present at step s (mask and time window ``obs_from <= s <= obs_to``)."""
    s = step_numbers(p)[:, None]
    return p.obs_mask[None, :] & (p.obs_from[None, :] <= s) & (s <= p.obs_to[None, :])


def windows(x: Array, x0: Array) -> Array:
    """``[S, 3, 2]``: window ``s`` is ``(x_{s-2}, x_{s-1}, x_s)`` with ``x_{-1} = x_0 = x0``."""
    ext = jnp.concatenate([x0[None, :], x0[None, :], x], axis=0)
    return jnp.stack([ext[:-2], ext[1:-1], ext[2:]], axis=1)


def smooth_distances(x: Array, p: ProblemBatch) -> Array:
    """``[S]``: ``d(x_s)`` at every step (``FAR`` where no obstacle is active)."""
    active = active_obstacles(p)
    return over_steps(
        lambda xs, act: smooth_distance(xs, p.obs_center, p.obs_radius, act, p.robot_radius, p.gamma)
    )(x, active)


def temporal_residuals(x: Array, p: ProblemBatch) -> Array:
    """``[S, 4]``: ``[r_acc, r_vel]`` of every window, 0 on padded steps."""
    acc, vel, _ = residual_scales(p)
    r = over_steps(lambda w: temporal_residual(w, acc, vel))(windows(x, p.x0))
    return jnp.where(step_mask(p)[:, None], r, 0.0)


def obstacle_residuals(x: Array, p: ProblemBatch) -> Array:
    """``[S]``: ``r_obs`` at every step, 0 on padded steps."""
    _, _, obs = residual_scales(p)
    r = obstacle_residual(smooth_distances(x, p), obs, p.alpha)
    return jnp.where(step_mask(p), r, 0.0)


def cost(x: Array, p: ProblemBatch) -> Array:
    """Issue 3's objective ``f(x)`` of one problem (``x [S, 2]``; padded steps ignored)."""
    return jnp.sum(temporal_residuals(x, p) ** 2) + jnp.sum(obstacle_residuals(x, p) ** 2)


def waypoint_points(x: Array, p: ProblemBatch) -> Array:
    """``[K, 2]``: ``x_{t_k}`` of every waypoint (padded waypoints point at step 1)."""
    return x[p.wp_step - 1]


def equality_residuals(x: Array, p: ProblemBatch) -> Array:
    """``[K]``: ``h_k`` of every waypoint, 0 for padded waypoints."""
    h = over_steps(waypoint_residual)(waypoint_points(x, p), p.wp_center, p.wp_radius)
    return jnp.where(p.wp_mask, h, 0.0)


def inequality_residuals(x: Array, p: ProblemBatch) -> Array:
    """``[S]``: ``g_s = margin - d(x_s)``; a large negative value on padded steps."""
    g = inequality_residual(smooth_distances(x, p), p.margin)
    return jnp.where(step_mask(p), g, -FAR)


def max_violation(x: Array, p: ProblemBatch) -> Array:
    """``max(max_k |h_k|, max_s max(0, g_s))`` (m)."""
    h = jnp.max(jnp.abs(equality_residuals(x, p)), initial=0.0)
    g = jnp.max(jnp.maximum(inequality_residuals(x, p), 0.0), initial=0.0)
    return jnp.maximum(h, g)


# --- closed-form derivatives (used by the solver; checked against autodiff and finite differences) ---


def smooth_distance_derivatives(
    x: Array, centers: Array, radii: Array, active: Array, robot_radius: Array, gamma: Array
) -> tuple[Array, Array, Array]:
    """``(d, grad d [2], hess d [2, 2])`` of :func:`smooth_distance` in closed form.

    With ``u_i = (x - c_i) / ||x - c_i||`` and the soft-min weights
    ``w_i = exp(-gamma d_i) / sum_j exp(-gamma d_j)`` (0 for inactive obstacles):
    ``grad d = sum_i w_i u_i = g`` and
    ``hess d = sum_i w_i (I - u_i u_i^T) / ||x - c_i|| - gamma (sum_i w_i u_i u_i^T - g g^T)``.
    All zero (and ``d = FAR``) when no obstacle is active; NaN-free at ``x = c_i``
    (that obstacle's direction and curvature are taken as 0 there).
    """
    delta = x[None, :] - centers  # [M, 2]
    norm = safe_norm(delta)
    inv = jnp.where(norm > 0, 1.0 / jnp.where(norm > 0, norm, 1.0), 0.0)
    u = delta * inv[:, None]
    d_i = jnp.where(active, norm - radii - robot_radius, FAR)
    z = -gamma * d_i
    z_max = jnp.max(z)
    e = jnp.where(active, jnp.exp(z - z_max), 0.0)
    total = jnp.sum(e)
    any_active = total > 0
    w = e / jnp.where(any_active, total, 1.0)
    d = jnp.where(any_active, -(z_max + jnp.log(jnp.where(any_active, total, 1.0))) / gamma, FAR)
    g = jnp.sum(w[:, None] * u, axis=0)
    uu = u[:, :, None] * u[:, None, :]  # [M, 2, 2]
    eye = jnp.eye(2, dtype=x.dtype)
    curv = jnp.sum((w * inv)[:, None, None] * (eye - uu), axis=0)
    spread = jnp.sum(w[:, None, None] * uu, axis=0) - g[:, None] * g[None, :]
    H = curv - gamma * spread
    return d, g, H


def waypoint_derivatives(x: Array, center: Array, radius: Array) -> tuple[Array, Array, Array]:
    """``(h, grad h, hess h)`` of :func:`waypoint_residual`: ``grad h = u``, ``hess h = (I - u u^T) / ||x - c||``."""
    delta = x - center
    norm = safe_norm(delta)
    inv = jnp.where(norm > 0, 1.0 / jnp.where(norm > 0, norm, 1.0), 0.0)
    u = delta * inv
    H = inv * (jnp.eye(2, dtype=x.dtype) - u[:, None] * u[None, :])
    return norm - radius, u, H


def smooth_distance_soa(px: Array, py: Array, p: ProblemBatch, active: Array, derivatives: bool = False):
    """:func:`smooth_distance` at many points, structure-of-arrays (no small trailing axes).

    ``px, py [..., S]`` (any leading axes, e.g. line-search candidates), ``active [S, M]``.
    Returns ``d [..., S]``; with ``derivatives`` also ``(gx, gy)`` and the Hessian entries
    ``(hxx, hxy, hyy)`` of :func:`smooth_distance_derivatives`, each ``[..., S]``. Same
    formulas, laid out as ``[..., M, S]`` planes so XLA vectorises over steps.
    """
    cx, cy = p.obs_center[:, 0], p.obs_center[:, 1]
    dx = px[..., None, :] - cx[:, None]
    dy = py[..., None, :] - cy[:, None]
    sq = dx * dx + dy * dy
    pos = sq > 0
    norm = jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)
    act = active.T  # [M, S]: steps are the minor (vector) axis
    d_i = jnp.where(act, norm - p.obs_radius[:, None] - p.robot_radius, FAR)
    z = -p.gamma * d_i
    z_max = jnp.max(z, axis=-2, keepdims=True)
    e = jnp.where(act, jnp.exp(z - z_max), 0.0)
    total = jnp.sum(e, axis=-2)
    any_active = total > 0
    safe_total = jnp.where(any_active, total, 1.0)
    d = jnp.where(any_active, -(z_max[..., 0, :] + jnp.log(safe_total)) / p.gamma, FAR)
    if not derivatives:
        return d
    inv = jnp.where(pos, 1.0 / jnp.where(pos, norm, 1.0), 0.0)
    w = e / safe_total[..., None, :]
    ux, uy = dx * inv, dy * inv
    wux, wuy = w * ux, w * uy
    gx, gy = jnp.sum(wux, axis=-2), jnp.sum(wuy, axis=-2)
    wi = w * inv
    # curvature sum_i w_i (I - u u^T)/|.| minus gamma (sum_i w_i u u^T - g g^T)
    sxx, sxy, syy = jnp.sum(wux * ux, -2), jnp.sum(wux * uy, -2), jnp.sum(wuy * uy, -2)
    swi = jnp.sum(wi, -2)
    cxx = swi - jnp.sum(wi * ux * ux, -2)
    cxy = -jnp.sum(wi * ux * uy, -2)
    cyy = swi - jnp.sum(wi * uy * uy, -2)
    g = p.gamma
    hxx = cxx - g * (sxx - gx * gx)
    hxy = cxy - g * (sxy - gx * gy)
    hyy = cyy - g * (syy - gy * gy)
    return d, (gx, gy), (hxx, hxy, hyy)
