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

from lgpjax.backend import on_cpu
from lgpjax.nlp import terms

if TYPE_CHECKING:
    from lgpjax.nlp.batch import ProblemBatch

Array = jax.Array


class DiscPlanes(NamedTuple):
    """The discs of one problem, static ones by their centre and moving ones by their path.

    Attributes:
      static_cx, static_cy: ``[M]`` centres of the static discs.
      moving_cx, moving_cy: ``[Mm, S + 1]`` centres of the moving discs at steps ``0..S``.
      reach: ``[M + Mm]`` ``r_i + rho`` (static first): the distance at which the robot touches disc i.
      t_from, t_to: ``[M + Mm]`` inclusive step window; mask: ``[M + Mm]`` bool, a real disc.
      steps: ``[S + 1]`` the step numbers ``0..S``.
      any_present: ``[S + 1]`` bool, some disc exists at step t.
    """

    static_cx: Array
    static_cy: Array
    moving_cx: Array
    moving_cy: Array
    reach: Array
    t_from: Array
    t_to: Array
    mask: Array
    steps: Array
    any_present: Array

    @property
    def count(self) -> int:
        return self.reach.shape[0]

    def present(self, i: int) -> Array:
        """``[S + 1]`` bool: disc ``i`` exists at step t."""
        return self.mask[i] & (self.t_from[i] <= self.steps) & (self.steps <= self.t_to[i])

    def center(self, i: int) -> tuple[Array, Array]:
        """Disc ``i``'s centre: scalars (static) or ``[S + 1]`` (moving)."""
        M = self.static_cx.shape[0]
        if i < M:
            return self.static_cx[i], self.static_cy[i]
        return self.moving_cx[i - M], self.moving_cy[i - M]

    def full(self) -> tuple[Array, Array, Array]:
        """``(cx, cy, present)`` as ``[M + Mm, S + 1]`` planes (for the plane-wise evaluation)."""
        n = self.steps.shape[0]
        M = self.static_cx.shape[0]
        cx = jnp.concatenate([jnp.broadcast_to(self.static_cx[:, None], (M, n)), self.moving_cx], axis=0)
        cy = jnp.concatenate([jnp.broadcast_to(self.static_cy[:, None], (M, n)), self.moving_cy], axis=0)
        present = self.mask[:, None] & (self.t_from[:, None] <= self.steps) & (self.steps <= self.t_to[:, None])
        return cx, cy, present


def disc_planes(p: ProblemBatch) -> DiscPlanes:
    """The :class:`DiscPlanes` of one problem."""
    steps = jnp.arange(p.init.shape[-2] + 1, dtype=p.n_steps.dtype)
    reach = terms.disc_radii(p) + p.robot_radius
    t_from = jnp.concatenate([p.obs_from, p.mov_from])
    t_to = jnp.concatenate([p.obs_to, p.mov_to])
    mask = jnp.concatenate([p.obs_mask, p.mov_mask])
    present = mask[:, None] & (t_from[:, None] <= steps) & (steps <= t_to[:, None])
    return DiscPlanes(p.obs_center[:, 0], p.obs_center[:, 1], p.mov_center[..., 0], p.mov_center[..., 1], reach,
                      t_from, t_to, mask, steps, jnp.any(present, axis=0))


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
    cx, cy, present = planes.full()
    dx = px[..., None, :] - cx
    dy = py[..., None, :] - cy
    sq = dx * dx + dy * dy
    pos = sq > 0
    norm = jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)
    z = jnp.where(present, -gamma * (norm - planes.reach[:, None]), -jnp.inf)
    any_ = planes.any_present
    z_max = jnp.where(any_, jnp.max(z, axis=-2), 0.0)
    e = jnp.where(present, jnp.exp(z - z_max[..., None, :]), 0.0)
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


DISC_UNROLL = 2
"""A disc group (static or moving) of at most this many slots is unrolled in the online passes;
a larger one is folded by ``lax.scan`` over chunks of :data:`DISC_CHUNK` discs, so the compiled
program and its compile time stay bounded in the disc count (time and memory grow linearly).
Measured on 2 CPU cores (16 mixed problems, bucket (512, 8, 2), under load): folding the 8
static slots in chunks of 2 compiled the initial state in 23.5 s against 41.8 s unrolled, and
ran 32 Newton steps in 5.6 s against 6.1 s (``bench/results/nlp_disc_unroll_20261216.txt``)."""

DISC_CHUNK = 2
"""Discs per ``lax.scan`` iteration (unrolled inside the body) for disc groups above :data:`DISC_UNROLL`."""

DISC_UNROLL_GPU = 64
""":data:`DISC_UNROLL` on GPUs, where each ``lax.scan`` iteration is a round of kernel launches and the
compile time matters less: an H100 solved 4096 NLPs of T = 450 (bucket (512, 8, 2)) in float32 in
0.557 s with every disc unrolled against 0.592 s with the CPU's folding (first call 41 s against 32 s)."""


def disc_unroll() -> int:
    """The largest disc group unrolled in the online passes on this backend: :data:`DISC_UNROLL` on CPUs,
    :data:`DISC_UNROLL_GPU` elsewhere."""
    return DISC_UNROLL if on_cpu() else DISC_UNROLL_GPU


def _exponent(px: Array, py: Array, cx: Array, cy: Array, reach: Array, present: Array, gamma: Array):
    """For one disc (centre ``cx, cy``: scalars or ``[S + 1]``) at points ``[..., S + 1]``: the offsets
    ``dx, dy`` from its centre, ``1 / ||.||`` (0 at the centre) and the log-sum-exp exponent
    ``z = -gamma (||.|| - reach)`` (``-inf`` where the disc is absent)."""
    dx, dy = px - cx, py - cy
    sq = dx * dx + dy * dy
    pos = sq > 0
    safe = jnp.where(pos, sq, 1.0)
    if on_cpu():  # XLA's CPU rsqrt costs 2.5x a square root and a division (float64, 2-core AMD EPYC)
        root = jnp.sqrt(safe)
        norm, inv = jnp.where(pos, root, 0.0), jnp.where(pos, 1.0 / root, 0.0)
    else:
        rs = jax.lax.rsqrt(safe)
        norm, inv = jnp.where(pos, sq * rs, 0.0), jnp.where(pos, rs, 0.0)
    return dx, dy, inv, jnp.where(present, -gamma * (norm - reach), -jnp.inf)


def fold_discs(px: Array, py: Array, planes: DiscPlanes, gamma: Array, carry, step):
    """``carry = step(carry, dx, dy, inv, z)`` folded over every disc of ``planes`` (static, then moving).

    The per-disc quantities are those of :func:`_exponent`. A group of at most
    :func:`disc_unroll` discs is unrolled (XLA fuses the whole pass); a larger one runs as a
    ``lax.scan`` over chunks of :data:`DISC_CHUNK` discs (padding slots are absent discs,
    ``z = -inf``, which ``step`` must treat as contributing nothing).
    """
    M = planes.static_cx.shape[0]
    steps = planes.steps
    groups = ((planes.static_cx, planes.static_cy, slice(0, M)),
              (planes.moving_cx, planes.moving_cy, slice(M, planes.count)))
    for cx, cy, part in groups:
        reach, t_from, t_to, mask = planes.reach[part], planes.t_from[part], planes.t_to[part], planes.mask[part]
        n = reach.shape[0]
        if n == 0:
            continue
        if n <= disc_unroll():
            for i in range(n):
                present = mask[i] & (t_from[i] <= steps) & (steps <= t_to[i])
                carry = step(carry, *_exponent(px, py, cx[i], cy[i], reach[i], present, gamma))
            continue
        pad = (-n) % DISC_CHUNK
        grow = lambda a: jnp.pad(a, [(0, pad)] + [(0, 0)] * (a.ndim - 1))  # noqa: E731
        chunked = lambda a: grow(a).reshape((-1, DISC_CHUNK) + a.shape[1:])  # noqa: E731
        xs = tuple(chunked(a) for a in (cx, cy, reach, t_from, t_to, mask))

        def body(c, chunk):
            ccx, ccy, creach, cfrom, cto, cmask = chunk
            for j in range(DISC_CHUNK):
                present = cmask[j] & (cfrom[j] <= steps) & (steps <= cto[j])
                c = step(c, *_exponent(px, py, ccx[j], ccy[j], creach[j], present, gamma))
            return c, None

        carry, _ = jax.lax.scan(body, carry, xs)
    return carry


def _online_max_step(m: Array, z: Array) -> tuple[Array, Array, Array]:
    """One step of the online log-sum-exp: the new running maximum ``m' = max(m, z)``, the factor
    ``exp(m - m')`` that rescales the running sums and the new term ``exp(z - m')``, from one
    exponential: one of the two is ``exp(-|z - m|)`` and the other 1. ``m = -inf`` (nothing present
    yet) gives the factor 0 and ``z = -inf`` (an absent disc) the term 0; both give ``(-inf, 1, 0)``."""
    m_new = jnp.maximum(m, z)
    grows = z > m
    t = jnp.exp(jnp.where(jnp.isfinite(m_new), -jnp.abs(z - m), -jnp.inf))
    return m_new, jnp.where(grows, t, 1.0), jnp.where(grows, 1.0, t)


def soft_distance_online(px: Array, py: Array, planes: DiscPlanes, gamma: Array) -> SoftDistance:
    """:func:`soft_distance_soa` with derivatives in one pass over the discs (an online log-sum-exp).

    The discs are folded one by one (:func:`fold_discs`); a running maximum ``m`` of
    ``z_i = -gamma d_i`` rescales the running sums ``s = sum_i exp(z_i - m)``,
    ``sum_i exp(z_i - m) u_i``, ... by ``exp(m_old - m_new)`` whenever it grows, so every
    quantity is an elementwise function of ``[..., S + 1]`` planes (no reduction over the disc
    axis) and XLA fuses the pass. Same values as :func:`soft_distance_soa` up to rounding.
    """
    zero = jnp.zeros(jnp.broadcast_shapes(px.shape, planes.steps.shape), px.dtype)

    def step(c, dx, dy, inv, z):
        m, s, sx, sy, sxx, sxy, syy, swi, cxx, cxy, cyy = c
        m_new, scale, e = _online_max_step(m, z)
        ux, uy = dx * inv, dy * inv
        ex, ey, ei = e * ux, e * uy, e * inv
        return (m_new, s * scale + e, sx * scale + ex, sy * scale + ey,
                sxx * scale + ex * ux, sxy * scale + ex * uy, syy * scale + ey * uy, swi * scale + ei,
                cxx * scale + ei * ux * ux, cxy * scale + ei * ux * uy, cyy * scale + ei * uy * uy)

    m, s, sx, sy, sxx, sxy, syy, swi, cxx, cxy, cyy = fold_discs(px, py, planes, gamma, (zero - jnp.inf,) + (zero,) * 10, step)
    any_ = planes.any_present
    it = jnp.where(any_, 1.0 / jnp.where(any_, s, 1.0), 0.0)
    d = jnp.where(any_, -(jnp.where(any_, m, 0.0) + jnp.log(jnp.where(any_, s, 1.0))) / gamma, terms.FAR)
    gx, gy = sx * it, sy * it
    hxx = (swi - cxx) * it - gamma * (sxx * it - gx * gx)
    hxy = -cxy * it - gamma * (sxy * it - gx * gy)
    hyy = (swi - cyy) * it - gamma * (syy * it - gy * gy)
    return SoftDistance(d, gx, gy, hxx, hxy, hyy)


def soft_distance_value_online(px: Array, py: Array, planes: DiscPlanes, gamma: Array) -> SoftDistance:
    """The soft-min distance ``d = -(m + log s) / gamma`` alone, by the running maximum ``m`` and sum
    ``s`` of :func:`soft_distance_online` (the same recurrences, so the same ``d``), without the
    derivative sums: what a line-search candidate needs."""
    zero = jnp.zeros(jnp.broadcast_shapes(px.shape, planes.steps.shape), px.dtype)

    def step(c, dx, dy, inv, z):
        m, s = c
        m_new, scale, e = _online_max_step(m, z)
        return m_new, s * scale + e

    m, s = fold_discs(px, py, planes, gamma, (zero - jnp.inf, zero), step)
    any_ = planes.any_present
    return SoftDistance(jnp.where(any_, -(jnp.where(any_, m, 0.0) + jnp.log(jnp.where(any_, s, 1.0))) / gamma,
                                  terms.FAR))


def soft_distance(px: Array, py: Array, planes: DiscPlanes, gamma: Array, derivatives: bool = False,
                  method: str = "online") -> SoftDistance:
    """Soft-min distance (and derivatives) at points ``[..., S + 1]``: ``method`` ``"online"`` or ``"planes"``."""
    if method == "online":
        if derivatives:
            return soft_distance_online(px, py, planes, gamma)
        return soft_distance_value_online(px, py, planes, gamma)
    return soft_distance_soa(px, py, planes, gamma, derivatives)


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


class Geometry(NamedTuple):
    """The expensive, multiplier-free quantities at an iterate (one problem).

    Attributes:
      dist: :class:`SoftDistance` at steps ``0..S`` (``[S + 1]`` each; derivatives may be None).
      eq_norm: ``[S]`` ``||x_s - c_s||`` to the waypoint centre of step ``s`` (0 where none).
      eq_ux, eq_uy: ``[S]`` the unit direction ``(x_s - c_s) / ||x_s - c_s||``.
    """

    dist: SoftDistance
    eq_norm: Array
    eq_ux: Array
    eq_uy: Array


def geometry(x: Array, p: ProblemBatch, planes: DiscPlanes | None = None, *, derivatives: bool = True,
             method: str = "online", dtype=None) -> Geometry:
    """Soft-min distances (with derivatives) at ``x_0..x_S`` and the waypoint geometry of ``x [S, 2]``.

    ``dtype`` (e.g. ``jnp.float32``) evaluates the disc sums in a lower precision and
    returns them in ``x.dtype``.
    """
    planes = disc_planes(p) if planes is None else planes
    pts = terms.points(x, p)
    px, py = pts[:, 0], pts[:, 1]
    if dtype is not None and dtype != x.dtype:
        low = planes._replace(static_cx=planes.static_cx.astype(dtype), static_cy=planes.static_cy.astype(dtype),
                              moving_cx=planes.moving_cx.astype(dtype), moving_cy=planes.moving_cy.astype(dtype),
                              reach=planes.reach.astype(dtype))
        sd = soft_distance(px.astype(dtype), py.astype(dtype), low, p.gamma.astype(dtype), derivatives, method)
        sd = SoftDistance(*(None if a is None else a.astype(x.dtype) for a in sd))
    else:
        sd = soft_distance(px, py, planes, p.gamma, derivatives, method)
    dxc = x - p.eq_center
    norm = terms.safe_norm(dxc)
    inv = jnp.where(norm > 0, 1.0 / jnp.where(norm > 0, norm, 1.0), 0.0)
    return Geometry(sd, norm, dxc[:, 0] * inv, dxc[:, 1] * inv)


class MeritParts(NamedTuple):
    """Per-step pieces of the merit shared by its value and its derivatives (one problem, ``[S]`` each)."""

    e: Array  # isometric weight e_t, t = 0..S-1
    v: Array  # [S, 2] x_{t+1} - x_t
    qi: Array  # inequality PHR residual max(0, margin - d + lam/mu) (0 where inactive)
    ee: Array  # equality residual h + lam/mu (0 where none)


def merit_parts(x: Array, geom: Geometry, mult: Multipliers, p: ProblemBatch, planes: DiscPlanes) -> MeritParts:
    """The :class:`MeritParts` of ``x`` from its geometry."""
    valid = terms.step_mask(p)
    d = geom.dist.d
    e = isometric_weights(d, planes, p)
    pts = terms.points(x, p)
    act = planes.any_present[1:] & valid
    qi = jnp.where(act, jnp.maximum(0.0, p.margin - d[1:] + mult.lam_in / mult.mu_in), 0.0)
    on_eq = p.eq_mask & valid
    ee = jnp.where(on_eq, geom.eq_norm - p.eq_radius + mult.lam_eq / mult.mu_eq, 0.0)
    return MeritParts(e, pts[1:] - pts[:-1], qi, ee)


def merit_value(x: Array, geom: Geometry, mult: Multipliers, p: ProblemBatch, planes: DiscPlanes) -> Array:
    """The merit ``m(x)`` from the geometry of ``x`` (no disc sums: cheap)."""
    parts = merit_parts(x, geom, mult, p, planes)
    r = terms.temporal_residuals(x, p)
    return (jnp.sum(r * r) + jnp.sum(parts.e * jnp.sum(parts.v * parts.v, -1))
            + jnp.sum(0.5 * mult.mu_in * parts.qi * parts.qi) + jnp.sum(0.5 * mult.mu_eq * parts.ee * parts.ee))


def objective_and_constraints(x: Array, geom: Geometry, p: ProblemBatch, planes: DiscPlanes):
    """``(f, h [S], g [S], ineq_active [S])`` from the geometry of ``x``: the cost, the equality residuals
    (0 where none), the inequality residuals ``margin - d`` and where they apply."""
    valid = terms.step_mask(p)
    r = terms.temporal_residuals(x, p)
    e = isometric_weights(geom.dist.d, planes, p)
    pts = terms.points(x, p)
    v = pts[1:] - pts[:-1]
    f = jnp.sum(r * r) + jnp.sum(e * jnp.sum(v * v, -1))
    h = jnp.where(p.eq_mask & valid, geom.eq_norm - p.eq_radius, 0.0)
    active = planes.any_present[1:] & valid
    g = jnp.where(active, p.margin - geom.dist.d[1:], 0.0)
    return f, h, g, active


def assemble(x: Array, geom: Geometry, mult: Multipliers, p: ProblemBatch, planes: DiscPlanes, hessian: str,
             exact: Array):
    """Bands ``(D, L1, L2)`` of the merit's Hessian model, its gradient ``[S, 2]`` and value (module docstring).

    ``geom`` must hold the distance derivatives. ``exact`` (traced bool) selects the exact
    blocks in ``"hybrid"`` mode. Padded steps get identity diagonal blocks and zero gradient.
    """
    valid = terms.step_mask(p)
    dtype = x.dtype
    sd = geom.dist
    parts = merit_parts(x, geom, mult, p, planes)

    # temporal terms
    r = terms.temporal_residuals(x, p)
    D, L1, L2 = temporal_bands(p)
    grad = temporal_gradient(r, p)
    value = jnp.sum(r**2)

    # isometric obstacle term, t = 0..S-1 (x_t = pts[t], x_{t+1} = unknown index t)
    e, v = parts.e, parts.v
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
    # Gauss-Newton self block 2e (I + a/2 (g v^T + v g^T) + a^2/4 q g g^T); off-diagonal -2e (I + a/2 v g^T)
    gs_a = 2.0 * e * (1.0 + a * gv_xx + 0.25 * a * a * q * gx * gx)
    gs_b = 2.0 * e * (a * gv_xy + 0.25 * a * a * q * gx * gy)
    gs_c = 2.0 * e * (1.0 + a * gv_yy + 0.25 * a * a * q * gy * gy)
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

    # inequalities at steps s = 1..S (distances at pts[1:])
    qi = parts.qi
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
    ux, uy, ee = geom.eq_ux, geom.eq_uy, parts.ee
    inv = jnp.where(geom.eq_norm > 0, 1.0 / jnp.where(geom.eq_norm > 0, geom.eq_norm, 1.0), 0.0)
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


def newton_system(x: Array, mult: Multipliers, p: ProblemBatch, hessian: str, exact: Array):
    """:func:`assemble` at ``x`` from scratch: ``(D, L1, L2, grad, value)``."""
    planes = disc_planes(p)
    return assemble(x, geometry(x, p, planes), mult, p, planes, hessian, exact)


def _blend(a: Array, b: Array, c: Array, hessian: str, exact: Array) -> tuple[Array, Array, Array]:
    """Per-step 2x2 blocks in the ``hessian`` mode: exact, PSD-projected, or (hybrid) either by ``exact``."""
    if hessian == "exact":
        return a, b, c
    pa, pb, pc = psd_2x2(a, b, c)
    if hessian == "newton":
        return pa, pb, pc
    return jnp.where(exact, a, pa), jnp.where(exact, b, pb), jnp.where(exact, c, pc)


def merit_along(x: Array, dx: Array, alphas: Array, mult: Multipliers, p: ProblemBatch) -> Array:
    """``m(x + a dx)`` for every step length ``a`` of ``alphas [L]`` -> ``[L]`` (from the geometry at each point)."""
    planes = disc_planes(p)

    def at(a):
        xa = x + a * dx
        return merit_value(xa, geometry(xa, p, planes, derivatives=False), mult, p, planes)

    return jax.vmap(at)(alphas)


def merit(x: Array, mult: Multipliers, p: ProblemBatch) -> Array:
    """The augmented-Lagrangian merit ``m(x)`` written directly from :mod:`lgpjax.nlp.terms` (the reference for tests)."""
    f = terms.cost(x, p)
    g, active = terms.inequality_residuals(x, p)
    qi = jnp.where(active, jnp.maximum(0.0, g + mult.lam_in / mult.mu_in), 0.0)
    h = terms.equality_residuals(x, p)
    on_eq = p.eq_mask & terms.step_mask(p)
    ee = jnp.where(on_eq, h + mult.lam_eq / mult.mu_eq, 0.0)
    return f + jnp.sum(0.5 * mult.mu_in * qi * qi) + jnp.sum(0.5 * mult.mu_eq * ee * ee)
