"""Closed-form derivatives of the augmented-Lagrangian merit, structure-of-arrays.

For one problem (``vmap`` batches them) the merit of :mod:`lgpjax.nlp.newton` is

    m(x) = sum ||r_acc||^2 + ||r_vel||^2                 (temporal, linear in x)
         + sum_t e(x_t, t) ||x_{t+1} - x_t||^2           (isometric obstacle term, t = 0..T-1)
         + sum_s mu_s/2 max(0, margin - d_s + lam_s/mu_s)^2      (inequalities, PHR)
         + sum_s mu'_s/2 (h_s + lam'_s/mu'_s)^2                  (equalities)

with ``e(x, t) = (w_obs / dt) exp(-alpha d(x, t))`` (0 where no disc is present). Its
Newton matrix is block-pentadiagonal in 2x2 per-step blocks: ``D [S, 2, 2]`` (step i),
``L1 [S, 2, 2]`` (block (i, i-1)) and ``L2 [S, 2, 2]`` (block (i, i-2)), the layout of
:mod:`lgpjax.nlp.banded` (index ``i`` is step ``s = i + 1``).

Soft-min distance and its derivatives (per point, :func:`soft_distance_soa`): with
``u_i = (x - c_i) / ||x - c_i||`` and weights ``w_i = exp(-gamma d_i) / sum_j exp(-gamma d_j)``
over the discs present, ``grad d = sum_i w_i u_i = g`` and
``hess d = sum_i w_i (I - u_i u_i^T) / ||x - c_i|| - gamma (sum_i w_i u_i u_i^T - g g^T)``.

Isometric term at ``t`` (``v = x_{t+1} - x_t``, ``q = ||v||^2``, ``g = grad d(x_t)``,
``H = hess d(x_t)``, ``e = e(x_t)``): value ``e q``; gradient ``2 e v`` on ``x_{t+1}`` and
``-2 e v - alpha e q g`` on ``x_t``. Its residual ``sqrt(e) v`` gives the Gauss-Newton
blocks ``2 e I`` (``x_{t+1}``), ``2 e (I + alpha/2 (g v^T + v g^T) + alpha^2/4 q g g^T)``
(``x_t``) and ``-2 e (I + alpha/2 v g^T)`` (block (x_{t+1}, x_t)); the exact Hessian has
``e (alpha^2 q g g^T - alpha q H + 2 alpha (g v^T + v g^T) + 2 I)`` on ``x_t`` and
``-e (2 alpha v g^T + 2 I)`` off the diagonal.

Inequality at step ``s`` (``phi(d) = mu/2 q^2``, ``q = max(0, margin - d + lam/mu)``):
``phi' = -mu q``, ``phi'' = mu [q > 0]``; gradient ``phi' g``; exact Hessian
``phi'' g g^T + phi' H``, Gauss-Newton ``phi'' g g^T``.

Equality at step ``s`` (``e = h + lam/mu``, ``u = (x - c)/||x - c||``): gradient ``mu e u``;
exact Hessian ``mu u u^T + mu e (I - u u^T)/||x - c||``, Gauss-Newton ``mu u u^T``.

``hessian`` modes: ``"gauss_newton"`` (every block above in its Gauss-Newton form),
``"newton"`` (exact per-step inequality / equality blocks projected onto the PSD cone,
Gauss-Newton isometric blocks), ``"exact"`` (exact everywhere) and ``"hybrid"``
(``exact`` where the traced flag is set, else ``newton``). The tests check every
formula against autodiff of :mod:`lgpjax.nlp.terms` and against finite differences.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp

from lgpjax.nlp import terms

if TYPE_CHECKING:
    from lgpjax.nlp.batch import ProblemBatch

Array = jax.Array


class DiscPlanes(NamedTuple):
    """Discs of one problem laid out as ``[M + Mm, S + 1]`` planes (steps are the minor axis).

    Attributes:
      cx, cy: centre coordinates at steps ``0..S``.
      reach: ``r_i + rho`` (``[M + Mm, 1]``): the distance at which the robot touches disc i.
      present: bool, disc i exists at step t.
      any_present: ``[S + 1]`` bool, some disc exists at step t.
    """

    cx: Array
    cy: Array
    reach: Array
    present: Array
    any_present: Array


def disc_planes(p: ProblemBatch) -> DiscPlanes:
    """The :class:`DiscPlanes` of one problem (static discs broadcast over steps, moving ones as given)."""
    n = p.init.shape[-2] + 1
    M = p.obs_center.shape[0]
    cx = jnp.concatenate([jnp.broadcast_to(p.obs_center[:, 0:1], (M, n)), p.mov_center[..., 0]], axis=0)
    cy = jnp.concatenate([jnp.broadcast_to(p.obs_center[:, 1:2], (M, n)), p.mov_center[..., 1]], axis=0)
    reach = (terms.disc_radii(p) + p.robot_radius)[:, None]
    present = terms.present(p).T
    return DiscPlanes(cx, cy, reach, present, jnp.any(present, axis=0))


class SoftDistance(NamedTuple):
    """Soft-min distance at points ``[..., S + 1]`` with optional derivatives (each ``[..., S + 1]``)."""

    d: Array
    gx: Array | None = None
    gy: Array | None = None
    hxx: Array | None = None
    hxy: Array | None = None
    hyy: Array | None = None


def soft_distance_soa(px: Array, py: Array, planes: DiscPlanes, gamma: Array, derivatives: bool = False) -> SoftDistance:
    """Soft-min distance ``d`` (and ``grad d``, ``hess d`` entries) at points ``px, py [..., S + 1]``.

    The formulas of the module docstring over ``[..., M + Mm, S + 1]`` planes; discs not
    present enter no sum; ``d = FAR`` (derivatives 0) where none is present. NaN-free at
    ``x = c_i`` (that disc's direction and curvature are taken as 0 there).
    """
    dx = px[..., None, :] - planes.cx
    dy = py[..., None, :] - planes.cy
    sq = dx * dx + dy * dy
    pos = sq > 0
    norm = jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)
    z = jnp.where(planes.present, -gamma * (norm - planes.reach), -jnp.inf)
    any_ = planes.any_present
    z_max = jnp.where(any_, jnp.max(z, axis=-2), 0.0)
    e = jnp.where(planes.present, jnp.exp(z - z_max[..., None, :]), 0.0)
    total = jnp.where(any_, jnp.sum(e, axis=-2), 1.0)
    d = jnp.where(any_, -(z_max + jnp.log(total)) / gamma, terms.FAR)
    if not derivatives:
        return SoftDistance(d)
    inv = jnp.where(pos, 1.0 / jnp.where(pos, norm, 1.0), 0.0)
    w = e / total[..., None, :]
    ux, uy = dx * inv, dy * inv
    wux, wuy = w * ux, w * uy
    gx, gy = jnp.sum(wux, axis=-2), jnp.sum(wuy, axis=-2)
    wi = w * inv
    sxx, sxy, syy = jnp.sum(wux * ux, -2), jnp.sum(wux * uy, -2), jnp.sum(wuy * uy, -2)
    swi = jnp.sum(wi, -2)
    cxx = swi - jnp.sum(wi * ux * ux, -2)
    cxy = -jnp.sum(wi * ux * uy, -2)
    cyy = swi - jnp.sum(wi * uy * uy, -2)
    hxx = cxx - gamma * (sxx - gx * gx)
    hxy = cxy - gamma * (sxy - gx * gy)
    hyy = cyy - gamma * (syy - gy * gy)
    return SoftDistance(d, gx, gy, hxx, hxy, hyy)


def psd_2x2(a: Array, b: Array, c: Array) -> tuple[Array, Array, Array]:
    """Projection of symmetric 2x2 matrices ``[[a, b], [b, c]]`` onto the PSD cone (closed-form eigen-split).

    With ``m = (a + c)/2``, ``rad = sqrt(((a - c)/2)^2 + b^2)`` and eigenvalues ``m +- rad``
    clipped at 0: ``P = s I + t N`` with ``s, t`` the half sum / difference of the clipped
    eigenvalues and ``N = [[a - c, 2b], [2b, c - a]] / (2 rad)``.
    """
    half = 0.5 * (a - c)
    mean = 0.5 * (a + c)
    rad = jnp.sqrt(half * half + b * b)
    pos = rad > 0
    safe = jnp.where(pos, rad, 1.0)
    nx = jnp.where(pos, half / safe, 0.0)
    ny = jnp.where(pos, b / safe, 0.0)
    l1 = jnp.maximum(mean + rad, 0.0)
    l2 = jnp.maximum(mean - rad, 0.0)
    s, t = 0.5 * (l1 + l2), 0.5 * (l1 - l2)
    return s + t * nx, t * ny, s - t * nx


def _shift(a: Array, k: int) -> Array:
    """``out[i] = a[i + k]`` along axis 0 (zero past the end)."""
    pad = jnp.zeros((k,) + a.shape[1:], a.dtype)
    return jnp.concatenate([a[k:], pad], axis=0)


def _sym(a: Array, b: Array, c: Array) -> Array:
    """``[..., 2, 2]`` from the entries of symmetric 2x2 matrices."""
    return jnp.stack([jnp.stack([a, b], -1), jnp.stack([b, c], -1)], -2)


def _full(a00: Array, a01: Array, a10: Array, a11: Array) -> Array:
    """``[..., 2, 2]`` from the four entries."""
    return jnp.stack([jnp.stack([a00, a01], -1), jnp.stack([a10, a11], -1)], -2)


class Multipliers(NamedTuple):
    """Traced multipliers and penalties of one problem (each ``[S]``)."""

    lam_eq: Array
    mu_eq: Array
    lam_in: Array
    mu_in: Array


def temporal_bands(p: ProblemBatch) -> tuple[Array, Array, Array]:
    """Constant bands ``(D, L1, L2)`` ``[S, 2, 2]`` of the temporal terms' exact Hessian ``2 J^T J``.

    Window ``s`` (steps ``s-2, s-1, s``) has residual coefficients ``a (1, -2, 1)``
    (acceleration, ``a = sqrt(w_acc dt)/dt^2``) and ``v (0, -1, 1)`` (velocity), the same
    for both coordinates; window ``s`` contributes ``2 (a^2 c_p c_q + v^2 e_p e_q) I`` to
    block ``(s-2+p, s-2+q)``. Windows past ``T`` are masked out.
    """
    acc, vel, _ = terms.residual_scales(p)
    m = terms.step_mask(p).astype(p.init.dtype)
    ca = jnp.array([1.0, -2.0, 1.0], p.init.dtype)
    cv = jnp.array([0.0, -1.0, 1.0], p.init.dtype)
    Hw = 2.0 * (acc**2 * ca[:, None] * ca[None, :] + vel**2 * cv[:, None] * cv[None, :])  # [3, 3]
    eye = jnp.eye(2, dtype=p.init.dtype)
    Dsc = m * Hw[2, 2] + _shift(m, 1) * Hw[1, 1] + _shift(m, 2) * Hw[0, 0]
    L1sc = m * Hw[2, 1] + _shift(m, 1) * Hw[1, 0]
    L2sc = m * Hw[2, 0]
    return Dsc[:, None, None] * eye, L1sc[:, None, None] * eye, L2sc[:, None, None] * eye


def temporal_gradient(r: Array, p: ProblemBatch) -> Array:
    """Gradient ``2 J^T r`` ``[S, 2]`` of the temporal terms from their residuals ``r [S, 4]`` (masked)."""
    acc, vel, _ = terms.residual_scales(p)
    ra, rv = r[:, :2], r[:, 2:]
    # window s touches x_s (coef a, v), x_{s-1} (-2a, -v), x_{s-2} (a, 0)
    g_self = acc * ra + vel * rv
    g_prev = -2.0 * acc * ra - vel * rv
    g_prev2 = acc * ra
    return 2.0 * (g_self + _shift(g_prev, 1) + _shift(g_prev2, 2))


def isometric_weights(dist: Array, planes: DiscPlanes, p: ProblemBatch) -> Array:
    """``[S]``: ``e_t = (w_obs / dt) exp(-alpha d_t)`` for ``t = 0..S-1`` (0 where ``t >= T`` or no disc is present)."""
    t = terms.step_numbers(p) - 1
    on = (t < p.n_steps) & planes.any_present[:-1]
    return jnp.where(on, p.w_obs / p.dt * jnp.exp(-p.alpha * dist[:-1]), 0.0)


def newton_system(x: Array, mult: Multipliers, p: ProblemBatch, hessian: str, exact: Array):
    """Bands ``(D, L1, L2)`` of the merit's Hessian model, its gradient ``[S, 2]`` and value (module docstring).

    ``exact`` (traced bool) selects the exact blocks in ``"hybrid"`` mode. Padded steps
    get identity diagonal blocks and zero gradient (frozen).
    """
    valid = terms.step_mask(p)
    dtype = x.dtype
    planes = disc_planes(p)
    pts = terms.points(x, p)
    sd = soft_distance_soa(pts[:, 0], pts[:, 1], planes, p.gamma, derivatives=True)

    # temporal terms
    r = terms.temporal_residuals(x, p)
    D, L1, L2 = temporal_bands(p)
    grad = temporal_gradient(r, p)
    value = jnp.sum(r**2)

    # isometric obstacle term, t = 0..S-1 (x_t = pts[t], x_{t+1} = pts[t + 1] = unknown index t)
    e = isometric_weights(sd.d, planes, p)
    v = pts[1:] - pts[:-1]
    vx, vy = v[:, 0], v[:, 1]
    q = vx * vx + vy * vy
    gx, gy = sd.gx[:-1], sd.gy[:-1]
    a = p.alpha
    value = value + jnp.sum(e * q)
    g_next = 2.0 * e[:, None] * v
    g_self = -2.0 * e[:, None] * v - (a * e * q)[:, None] * jnp.stack([gx, gy], -1)
    t_ge1 = (jnp.arange(x.shape[0]) >= 1).astype(dtype)
    grad = grad + g_next + _shift(g_self * t_ge1[:, None], 1)
    gv_xx, gv_xy, gv_yy = gx * vx, 0.5 * (gx * vy + vx * gy), gy * vy  # sym(g v^T) entries
    # Gauss-Newton self block: 2e (I + a/2 (g v^T + v g^T) + a^2/4 q g g^T)
    gs_a = 2.0 * e * (1.0 + a * gv_xx + 0.25 * a * a * q * gx * gx)
    gs_b = 2.0 * e * (a * gv_xy + 0.25 * a * a * q * gx * gy)
    gs_c = 2.0 * e * (1.0 + a * gv_yy + 0.25 * a * a * q * gy * gy)
    # Gauss-Newton off-diagonal block (x_{t+1}, x_t): -2e (I + a/2 v g^T)
    go = (-2.0 * e * (1.0 + 0.5 * a * vx * gx), -2.0 * e * (0.5 * a * vx * gy),
          -2.0 * e * (0.5 * a * vy * gx), -2.0 * e * (1.0 + 0.5 * a * vy * gy))
    if hessian in ("exact", "hybrid"):
        hxx, hxy, hyy = sd.hxx[:-1], sd.hxy[:-1], sd.hyy[:-1]
        xs_a = e * (a * a * q * gx * gx - a * q * hxx + 4.0 * a * gv_xx + 2.0)
        xs_b = e * (a * a * q * gx * gy - a * q * hxy + 4.0 * a * gv_xy)
        xs_c = e * (a * a * q * gy * gy - a * q * hyy + 4.0 * a * gv_yy + 2.0)
        xo = (-e * (2.0 * a * vx * gx + 2.0), -e * (2.0 * a * vx * gy),
              -e * (2.0 * a * vy * gx), -e * (2.0 * a * vy * gy + 2.0))
        if hessian == "exact":
            gs_a, gs_b, gs_c, go = xs_a, xs_b, xs_c, xo
        else:
            pick = lambda u, w: jnp.where(exact, u, w)  # noqa: E731
            gs_a, gs_b, gs_c = pick(xs_a, gs_a), pick(xs_b, gs_b), pick(xs_c, gs_c)
            go = tuple(pick(u, w) for u, w in zip(xo, go))
    eye = jnp.eye(2, dtype=dtype)
    D = D + 2.0 * e[:, None, None] * eye + _shift(_sym(gs_a, gs_b, gs_c) * t_ge1[:, None, None], 1)
    L1 = L1 + _full(*go) * t_ge1[:, None, None]

    # inequalities at steps s = 1..S (index s - 1): distances at pts[1:]
    act = planes.any_present[1:] & valid
    d_s = sd.d[1:]
    qi = jnp.where(act, jnp.maximum(0.0, p.margin - d_s + mult.lam_in / mult.mu_in), 0.0)
    value = value + jnp.sum(0.5 * mult.mu_in * qi * qi)
    d1 = -mult.mu_in * qi
    d2 = mult.mu_in * (qi > 0).astype(dtype)
    gx1, gy1 = sd.gx[1:], sd.gy[1:]
    grad = grad + jnp.stack([d1 * gx1, d1 * gy1], -1)
    ia, ib, ic = d2 * gx1 * gx1, d2 * gx1 * gy1, d2 * gy1 * gy1
    if hessian != "gauss_newton":
        ea, eb, ec = ia + d1 * sd.hxx[1:], ib + d1 * sd.hxy[1:], ic + d1 * sd.hyy[1:]
        ia, ib, ic = _blend(ea, eb, ec, hessian, exact)

    # equalities at steps with a waypoint
    on_eq = p.eq_mask & valid
    dxc = x - p.eq_center
    norm = terms.safe_norm(dxc)
    inv = jnp.where(norm > 0, 1.0 / jnp.where(norm > 0, norm, 1.0), 0.0)
    ux, uy = dxc[:, 0] * inv, dxc[:, 1] * inv
    ee = jnp.where(on_eq, norm - p.eq_radius + mult.lam_eq / mult.mu_eq, 0.0)
    value = value + jnp.sum(0.5 * mult.mu_eq * ee * ee)
    grad = grad + (mult.mu_eq * ee)[:, None] * jnp.stack([ux, uy], -1)
    mu_on = jnp.where(on_eq, mult.mu_eq, 0.0)
    qa, qb, qc = mu_on * ux * ux, mu_on * ux * uy, mu_on * uy * uy
    if hessian != "gauss_newton":
        k = mult.mu_eq * ee * inv
        ea, eb, ec = qa + k * (1.0 - ux * ux), qb - k * ux * uy, qc + k * (1.0 - uy * uy)
        qa, qb, qc = _blend(ea, eb, ec, hessian, exact)

    D = D + _sym(ia + qa, ib + qb, ic + qc)
    D = jnp.where(valid[:, None, None], D, eye)  # frozen padded steps
    L1 = jnp.where(valid[:, None, None], L1, 0.0)
    L2 = jnp.where(valid[:, None, None], L2, 0.0)
    grad = jnp.where(valid[:, None], grad, 0.0)
    return D, L1, L2, grad, value


def _blend(a: Array, b: Array, c: Array, hessian: str, exact: Array) -> tuple[Array, Array, Array]:
    """Per-step 2x2 blocks in the ``hessian`` mode: exact, PSD-projected, or (hybrid) either by ``exact``."""
    if hessian == "exact":
        return a, b, c
    pa, pb, pc = psd_2x2(a, b, c)
    if hessian == "newton":
        return pa, pb, pc
    return jnp.where(exact, a, pa), jnp.where(exact, b, pb), jnp.where(exact, c, pc)


def merit_along(x: Array, dx: Array, alphas: Array, mult: Multipliers, p: ProblemBatch) -> Array:
    """``m(x + a dx)`` for every step length ``a`` of ``alphas [L]`` -> ``[L]``.

    The temporal residuals are affine in ``x``, so their part is the exact quadratic
    ``|r|^2 + 2 a r.(J dx) + a^2 |J dx|^2`` (``J dx`` = the temporal residuals of ``dx``
    with a zero start); the obstacle, inequality and equality terms are evaluated at
    every candidate (one soft-min distance evaluation over ``[L, S + 1]`` points).
    """
    valid = terms.step_mask(p)
    r = terms.temporal_residuals(x, p)
    acc, vel, _ = terms.residual_scales(p)
    zero = jnp.zeros_like(p.x0)
    rd = jax.vmap(lambda w: terms.temporal_residual(w, acc, vel))(terms.windows(dx, zero, zero))
    rd = jnp.where(valid[:, None], rd, 0.0)
    c0, c1, c2 = jnp.sum(r * r), 2.0 * jnp.sum(r * rd), jnp.sum(rd * rd)
    temporal = c0 + alphas * (c1 + alphas * c2)

    planes = disc_planes(p)
    xs = x[None] + alphas[:, None, None] * dx[None]  # [L, S, 2]
    pts = jnp.concatenate([jnp.broadcast_to(p.x0, (alphas.shape[0], 1, 2)), xs], axis=1)  # [L, S + 1, 2]
    d = soft_distance_soa(pts[..., 0], pts[..., 1], planes, p.gamma).d  # [L, S + 1]
    e = jax.vmap(lambda dl: isometric_weights(dl, planes, p))(d)  # [L, S]
    v = pts[:, 1:] - pts[:, :-1]
    iso = jnp.sum(e * jnp.sum(v * v, -1), axis=-1)
    act = planes.any_present[1:] & valid
    qi = jnp.where(act, jnp.maximum(0.0, p.margin - d[:, 1:] + mult.lam_in / mult.mu_in), 0.0)
    ineq = jnp.sum(0.5 * mult.mu_in * qi * qi, axis=-1)
    on_eq = p.eq_mask & valid
    h = terms.safe_norm(xs - p.eq_center) - p.eq_radius
    ee = jnp.where(on_eq, h + mult.lam_eq / mult.mu_eq, 0.0)
    eq = jnp.sum(0.5 * mult.mu_eq * ee * ee, axis=-1)
    return temporal + iso + ineq + eq


def merit(x: Array, mult: Multipliers, p: ProblemBatch) -> Array:
    """The augmented-Lagrangian merit ``m(x)`` written directly from :mod:`lgpjax.nlp.terms` (the reference for tests)."""
    f = terms.cost(x, p)
    g, active = terms.inequality_residuals(x, p)
    qi = jnp.where(active, jnp.maximum(0.0, g + mult.lam_in / mult.mu_in), 0.0)
    h = terms.equality_residuals(x, p)
    on_eq = p.eq_mask & terms.step_mask(p)
    ee = jnp.where(on_eq, h + mult.lam_eq / mult.mu_eq, 0.0)
    return f + jnp.sum(0.5 * mult.mu_in * qi * qi) + jnp.sum(0.5 * mult.mu_eq * ee * ee)
