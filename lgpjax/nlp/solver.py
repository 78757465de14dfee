"""Batched augmented-Lagrangian Gauss-Newton / Levenberg-Marquardt trajectory solver (issue 3, item 2).

For one problem (``vmap`` batches them), the inner loop minimises the merit

    m(x) = f(x) + sum_k mu_k/2 (h_k + lam_k/mu_k)^2 + sum_s mu_s/2 max(0, g_s + lam_s/mu_s)^2

(the augmented Lagrangian up to a constant; equalities ``h``, PHR inequalities
``g = margin - d <= 0``) by damped Newton steps ``(H + damping diag(H)) dx = -grad m``:

* the temporal residuals (acceleration, velocity; linear) contribute their exact
  ``2 J^T J`` on windows of three steps;
* the per-step terms (obstacle potential, inequality) and per-waypoint equalities are
  functions of one step ``x_s`` each; their 2x2 Hessian is the Gauss-Newton ``2 J^T J``
  (``hessian="gauss_newton"``), the exact Hessian projected onto the PSD cone
  (``"newton"``), the exact Hessian (``"exact"``), or (default, ``"hybrid"``) projected
  in the first outer iteration (the initial path may cross obstacles: strongly
  indefinite) and exact afterwards, falling back to projected for the rest of an outer
  iteration when an exact step fails (indefinite total Hessian: the Cholesky gives NaN
  and the step is rejected). Exact per-step Hessians keep the constraint curvature
  ``(lam + mu h) grad^2 h`` and the tangential obstacle curvature that Gauss-Newton /
  projection drop; they halve the iteration counts on the benchmark instances.

All derivatives are closed-form (no autodiff in the loop): the temporal bands are
constant (:func:`temporal_bands`), the per-step and waypoint gradients / 2x2 Hessians
follow from the chain rule through the soft-min distance (:func:`step_derivatives`,
:func:`waypoint_derivatives`), computed structure-of-arrays over ``[M, S]`` planes.

``H`` is banded (per-step blocks couple steps at most two apart) and is solved by the
block-tridiagonal Cholesky of :mod:`lgpjax.nlp.banded` with ``block_size`` steps per
block, for the whole batch at once (batch-last layout). Line search: the full step is
taken when it passes an Armijo test; otherwise the best passing candidate of
``1/2, 1/4, ...`` (``line_search_steps`` in all); the shorter candidates are evaluated
only when some active problem of the batch rejects its full step (a batch-level
``lax.cond``). Along a direction the temporal merit is an exact quadratic in the step
length (:func:`line_merits`), so only the per-step terms are evaluated per candidate. The
damping is adapted per problem (down after a full step, up after a short or rejected
one). An inner loop ends when the achieved or the predicted (``-grad.dx``) decrease is
below ``inner_rtol`` of the merit.

The outer loop (KOMO-like) updates ``lam_k += mu_k h_k``, ``lam_s = max(0, lam_s +
mu_s g_s)`` and raises each constraint's own penalty ``mu`` by ``mu_increase`` when
its violation did not shrink to a quarter. Both loops have fixed budgets. They run as
one flat ``lax.while_loop`` of Newton steps at the *batch* level (:func:`run_ticks`):
each problem does its own outer update when its own inner loop ends (outer iterations
are not synchronised across the batch), a per-problem mask freezes problems that
stopped (``where(done, old, new)``), and the loop ends when none is running, so a batch
costs the Newton steps of its slowest member. :func:`solve` by default runs that loop in
chunks and compacts the running problems into smaller batches between chunks
(``SolverOptions.chunk_iterations``), so the slow members do not keep the full width.

The best iterate is kept (the feasible one of lowest cost; else the least violating).
Status: ``solved`` (feasible, converged: violation <= tol and the cost changed by less
than ``cost_rtol`` over an outer iteration), ``infeasible`` (no feasible iterate and a
violated constraint's penalty reached ``mu_max``: the augmented Lagrangian could not
reduce the violation), ``max_iter`` (budget ran out otherwise).

Precision: float64 by default (enabled in a scope with ``jax.enable_x64``): penalties up
to 1e8 on 1e-3 m violations next to 1e3-weighted exponentials need it for 1e-3 m
feasibility and 1 % cost agreement with IPOPT. ``dtype="float32"`` is safe on GPU for
the default weights with ``mu_max`` lowered to about 1e6 (the default for float32): it
reaches 1e-3 m feasibility with costs within about 1e-3 relative of float64 on the
test instances (tested), but cannot resolve violations much below 1e-4 m.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from lgpjax.errors import ConfigError
from lgpjax.nlp import banded, terms
from lgpjax.nlp.batch import Bucket, ProblemBatch, build_batch, bucket_for, take
from lgpjax.nlp.problem import DEFAULT_TOL, NLPProblem, NLPSolution

Array = jax.Array

STATUS_NAMES: tuple[str, ...] = ("solved", "infeasible", "max_iter")
"""``BatchSolution.status`` codes: index into this tuple."""


@dataclass(frozen=True)
class SolverOptions:
    """Static solver configuration (hashable: one compile per options x bucket).

    Attributes:
      outer_iterations: budget of augmented-Lagrangian (multiplier) updates.
      inner_iterations: budget of damped Newton steps per outer iteration.
      line_search_steps: number of candidate step lengths ``1, 1/2, ..., 2^{1-n}``.
      tol: feasibility tolerance on ``max_violation`` (m).
      dtype: ``"float64"`` (default, CPU) or ``"float32"`` (GPU; see module docstring).
      block_size: steps per block of the block-tridiagonal Cholesky (>= 2, divides
        ``step_multiple``): 2 on CPU (fastest measured), 8..16 on GPU (fewer sequential scan steps).
      linear_solver: ``"scan"`` (sequential block Cholesky, ``S / block_size`` steps; the
        fastest on CPU) or ``"cyclic"`` (block cyclic reduction, ``log2`` depth; for GPUs,
        where sequential kernel launches dominate; slow to compile on CPU) or ``"lapack"``
        (the sequential scan with per-block LAPACK / cuSOLVER calls, the original
        formulation: not vectorised over the batch on CPU; kept for GPU comparison).
      hessian: per-step 2x2 Hessians: ``"hybrid"`` (default: PSD-projected in the first
        outer iteration and after a failed step, exact otherwise), ``"newton"`` (always
        PSD-projected), ``"exact"`` (never projected; fails from poor starts) or
        ``"gauss_newton"``.
      mu_init: initial penalty of every constraint.
      mu_increase: factor applied to a constraint's penalty when its violation stalls.
      mu_max: penalty cap (None: 1e8 for float64, 1e6 for float32); reaching it on a
        violated constraint is the infeasibility verdict.
      damping_init: initial Levenberg-Marquardt damping (relative to ``diag(H)``).
      inner_rtol: an inner loop stops when a step lowers the merit by less than this
        fraction (None: 1e-10 for float64, 1e-6 for float32).
      cost_rtol: an outer loop converges (when feasible) once the cost changes by less
        than this fraction between outer iterations.
      violation_target: convergence also needs ``max_violation <= violation_target * tol``
        (penalties of constraints above it keep rising); the margin below ``tol`` makes the
        cost of the returned point close to that of the exact (IPOPT) solution.
      step_multiple: padded horizons are multiples of this (shape buckets).
      pad_batch: pad the batch size to a power of two (fewer distinct compiled shapes).
      chunk_iterations: :func:`solve` runs the batch-level loop in chunks of this many
        Newton steps and, between chunks, drops the problems that stopped and gathers the
        running ones into a smaller batch (size padded to a power of two with frozen
        copies: at most ``log2 N`` extra compiled sizes per bucket), so that the few
        problems needing the whole budget run at small width. Each problem's iterates are
        those of the uncompacted solve up to floating-point rounding (XLA's CPU code for
        another batch size may round differently, as for batched vs one-by-one solves).
        ``None``: one call for the whole solve (what :func:`solve_device` always does).
      horizon_groups: :func:`solve_problems` solves one batch per padded horizon (a
        multiple of ``step_multiple``) when True; when False (default) one batch of all
        problems, padded to the longest horizon (padded steps are frozen). With compaction
        one batch is faster and compiles far fewer shapes (``bench/nlp.py batch64``, 2 CPU
        cores, chunks of 16: 1.8 s vs 1.9 s per call, 20 s vs 60 s first call).
    """

    outer_iterations: int = 32
    inner_iterations: int = 8
    line_search_steps: int = 6
    tol: float = DEFAULT_TOL
    dtype: str = "float64"
    block_size: int = 2
    linear_solver: str = "scan"
    hessian: str = "hybrid"
    mu_init: float = 1e3
    mu_increase: float = 10.0
    mu_max: float | None = None
    damping_init: float = 1e-4
    inner_rtol: float | None = None
    cost_rtol: float = 1e-4
    violation_target: float = 0.1
    step_multiple: int = 64
    pad_batch: bool = True
    chunk_iterations: int | None = 32
    horizon_groups: bool = False

    def __post_init__(self) -> None:
        def bad(field: str, value, expected: str) -> ConfigError:
            return ConfigError(f"SolverOptions.{field} must be {expected}, got {value!r}")

        for name in ("outer_iterations", "inner_iterations", "line_search_steps", "block_size", "step_multiple"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise bad(name, value, "an integer >= 1")
        if self.chunk_iterations is not None and (
            not isinstance(self.chunk_iterations, int) or self.chunk_iterations < 1
        ):
            raise bad("chunk_iterations", self.chunk_iterations, "None or an integer >= 1")
        if self.dtype not in ("float64", "float32"):
            raise bad("dtype", self.dtype, "'float64' or 'float32'")
        if self.linear_solver not in ("scan", "cyclic", "lapack"):
            raise bad("linear_solver", self.linear_solver, "'scan', 'cyclic' or 'lapack'")
        if self.hessian not in ("hybrid", "exact", "newton", "gauss_newton"):
            raise bad("hessian", self.hessian, "'hybrid', 'exact', 'newton' or 'gauss_newton'")
        if self.block_size < 2 or self.step_multiple % self.block_size:
            raise bad("block_size", self.block_size, f">= 2 and a divisor of step_multiple={self.step_multiple}")
        if not self.tol > 0:
            raise bad("tol", self.tol, "> 0")
        for name in ("mu_init", "damping_init", "cost_rtol"):
            if not getattr(self, name) > 0:
                raise bad(name, getattr(self, name), "> 0")
        if not 0 < self.violation_target <= 1:
            raise bad("violation_target", self.violation_target, "in (0, 1]")
        if not self.mu_increase > 1:
            raise bad("mu_increase", self.mu_increase, "> 1")

    @property
    def penalty_cap(self) -> float:
        """``mu_max`` or its dtype default."""
        if self.mu_max is not None:
            return float(self.mu_max)
        return 1e8 if self.dtype == "float64" else 1e6

    @property
    def inner_tolerance(self) -> float:
        """``inner_rtol`` or its dtype default."""
        if self.inner_rtol is not None:
            return float(self.inner_rtol)
        return 1e-10 if self.dtype == "float64" else 1e-6


class SolverState(NamedTuple):
    """Per-problem iteration state (leading batch axis outside vmap)."""

    x: Array  # [S, 2] current iterate
    lam_eq: Array  # [K] equality multipliers
    mu_eq: Array  # [K] equality penalties
    lam_in: Array  # [S] inequality multipliers (>= 0)
    mu_in: Array  # [S] inequality penalties
    damping: Array  # [] Levenberg-Marquardt damping
    exact: Array  # [] bool, hybrid Hessian: use the exact per-step Hessians
    viol_eq: Array  # [K] |h| after the previous outer iteration
    viol_in: Array  # [S] max(0, g) after the previous outer iteration
    cost: Array  # [] f after the previous outer iteration
    best_x: Array  # [S, 2]
    best_cost: Array  # []
    best_violation: Array  # []
    best_feasible: Array  # [] bool
    best_lam_eq: Array  # [K] multipliers matching best_x
    best_lam_in: Array  # [S]
    inner_done: Array  # [] bool
    done: Array  # [] bool (converged or declared infeasible)
    converged: Array  # [] bool
    iterations: Array  # [] int, Newton steps taken
    outer: Array  # [] int, outer iterations taken
    inner: Array  # [] int, Newton steps taken in the current outer iteration


class BatchSolution(NamedTuple):
    """Result of :func:`solve` (leading batch axis).

    Attributes:
      x: ``[N, S, 2]`` returned ``x_1..x_S`` (padded steps meaningless).
      cost: ``[N]`` ``f`` at ``x``.
      max_violation: ``[N]``.
      feasible: ``[N]`` bool, ``max_violation <= tol``.
      status: ``[N]`` int, index into :data:`STATUS_NAMES`.
      iterations: ``[N]`` Newton steps; outer_iterations: ``[N]``.
      lam_eq: ``[N, K]`` equality multipliers at ``x`` (``grad f + lam_eq grad h + lam_in grad g = 0``).
      lam_in: ``[N, S]`` inequality multipliers at ``x``.
    """

    x: Array
    cost: Array
    max_violation: Array
    feasible: Array
    status: Array
    iterations: Array
    outer_iterations: Array
    lam_eq: Array
    lam_in: Array


# --- per-problem building blocks ---------------------------------------------------------


def _shift(a: Array, k: int) -> Array:
    """``out[i] = a[i + k]`` (zero past the end)."""
    pad = jnp.zeros((k,) + a.shape[1:], a.dtype)
    return jnp.concatenate([a[k:], pad], axis=0)


def _psd_2x2(H: Array) -> Array:
    """Projection of a symmetric 2x2 matrix onto the PSD cone (closed-form eigen-split, NaN-safe)."""
    a, b, c = H[0, 0], 0.5 * (H[0, 1] + H[1, 0]), H[1, 1]
    mean = 0.5 * (a + c)
    radius = jnp.sqrt(0.25 * (a - c) ** 2 + b * b)
    safe = jnp.where(radius > 0, radius, 1.0)
    N = jnp.where(radius > 0, jnp.array([[0.5 * (a - c), b], [b, 0.5 * (c - a)]]) / safe, 0.0)
    eye = jnp.eye(2, dtype=H.dtype)
    return jnp.maximum(mean + radius, 0.0) * 0.5 * (eye + N) + jnp.maximum(mean - radius, 0.0) * 0.5 * (eye - N)


def _step_residuals(xs, active, lam, mu, valid, p: ProblemBatch) -> Array:
    """Per-step residuals ``[r_obs, sqrt(mu/2) max(0, g + lam/mu)]`` of one step (0 on padded steps)."""
    _, _, obs_scale = terms.residual_scales(p)
    d = terms.smooth_distance(xs, p.obs_center, p.obs_radius, active, p.robot_radius, p.gamma)
    r_obs = terms.obstacle_residual(d, obs_scale, p.alpha)
    g = terms.inequality_residual(d, p.margin)
    r_in = jnp.sqrt(0.5 * mu) * jnp.maximum(0.0, g + lam / mu)
    return jnp.where(valid, jnp.stack([r_obs, r_in]), 0.0)


def _waypoint_residual(xk, center, radius, lam, mu, mask) -> Array:
    """Augmented equality residual ``sqrt(mu/2) (h + lam/mu)`` (``[1]``; 0 for padded waypoints)."""
    h = terms.waypoint_residual(xk, center, radius)
    return jnp.where(mask, jnp.sqrt(0.5 * mu) * (h + lam / mu), 0.0)[None]


def merit(x: Array, st: SolverState, p: ProblemBatch) -> Array:
    """Augmented-Lagrangian merit ``m(x)`` of one problem (sum of all squared residuals)."""
    with jax.named_scope("residuals"):
        temporal = jnp.sum(terms.temporal_residuals(x, p) ** 2)
        local = terms.over_steps(lambda xs, a, l, m, v: _step_residuals(xs, a, l, m, v, p))(
            x, terms.active_obstacles(p), st.lam_in, st.mu_in, terms.step_mask(p)
        )
        eq = terms.over_steps(_waypoint_residual)(
            terms.waypoint_points(x, p), p.wp_center, p.wp_radius, st.lam_eq, st.mu_eq, p.wp_mask
        )
    return temporal + jnp.sum(local**2) + jnp.sum(eq**2)


def _project(H: Array, hessian: str, exact) -> Array:
    """Per-step 2x2 Hessians ``[..., 2, 2]`` per the ``hessian`` mode (GN handled by the caller)."""
    if hessian == "exact" or hessian == "gauss_newton":
        return H
    P = jax.vmap(_psd_2x2)(H.reshape(-1, 2, 2)).reshape(H.shape)
    if hessian == "newton":
        return P
    return jnp.where(exact, H, P)  # hybrid


def _psd_soa(a: Array, b: Array, c: Array) -> tuple[Array, Array, Array]:
    """PSD projection of symmetric 2x2 matrices given by their entries ``(a, b, c)`` (closed-form eigen-split)."""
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


def step_derivatives(x: Array, st: SolverState, p: ProblemBatch, hessian: str):
    """Closed-form value ``[S]``, gradient ``[S, 2]`` and 2x2 Hessian ``[S, 2, 2]`` of the per-step terms.

    Per step, ``phi(d) = P(d) + mu/2 q^2`` with ``P = w_obs dt exp(-alpha d)`` (the
    obstacle potential) and ``q = max(0, margin - d + lam/mu)`` (PHR term), so
    ``phi' = -alpha P - mu q``, ``phi'' = alpha^2 P + mu [q > 0]``; chain rule through
    the smooth distance ``d(x)``: ``grad = phi' grad d``, exact
    ``hess = phi'' grad d grad d^T + phi' hess d``; Gauss-Newton
    ``hess = (alpha^2/2 P + mu [q > 0]) grad d grad d^T`` (``2 J^T J`` of the two residuals).
    "newton" projects the exact Hessian onto the PSD cone; "hybrid" projects where
    ``st.exact`` is False. Structure-of-arrays (:func:`lgpjax.nlp.terms.smooth_distance_soa`).
    """
    valid = terms.step_mask(p)
    active = terms.active_obstacles(p)
    _, _, obs_scale = terms.residual_scales(p)
    d, (gx, gy), (hxx, hxy, hyy) = terms.smooth_distance_soa(x[:, 0], x[:, 1], p, active, derivatives=True)
    P = obs_scale**2 * jnp.exp(-p.alpha * d)
    mu, lam = st.mu_in, st.lam_in
    q = jnp.maximum(0.0, p.margin - d + lam / mu)
    on = (q > 0).astype(x.dtype)
    value = P + 0.5 * mu * q * q
    d1 = -p.alpha * P - mu * q
    if hessian == "gauss_newton":
        k = 0.5 * p.alpha**2 * P + mu * on
        a, b, c = k * gx * gx, k * gx * gy, k * gy * gy
    else:
        d2 = p.alpha**2 * P + mu * on
        a, b, c = d2 * gx * gx + d1 * hxx, d2 * gx * gy + d1 * hxy, d2 * gy * gy + d1 * hyy
        if hessian != "exact":
            pa, pb, pc = _psd_soa(a, b, c)
            if hessian == "newton":
                a, b, c = pa, pb, pc
            else:
                a, b, c = (jnp.where(st.exact, u, v) for u, v in ((a, pa), (b, pb), (c, pc)))
    m = valid.astype(x.dtype)
    H = jnp.stack([jnp.stack([a, b], -1), jnp.stack([b, c], -1)], -2) * m[:, None, None]
    grad = jnp.stack([d1 * gx, d1 * gy], -1) * m[:, None]
    return value * m, grad, H


def step_values(px: Array, py: Array, st: SolverState, p: ProblemBatch) -> Array:
    """Sum over steps of the per-step merit terms ``P(d) + mu/2 q^2`` at points ``px, py [..., S]`` -> ``[...]``."""
    valid = terms.step_mask(p)
    _, _, obs_scale = terms.residual_scales(p)
    d = terms.smooth_distance_soa(px, py, p, terms.active_obstacles(p))
    q = jnp.maximum(0.0, p.margin - d + st.lam_in / st.mu_in)
    value = obs_scale**2 * jnp.exp(-p.alpha * d) + 0.5 * st.mu_in * q * q
    return jnp.sum(jnp.where(valid, value, 0.0), axis=-1)


def waypoint_derivatives(x: Array, st: SolverState, p: ProblemBatch, hessian: str):
    """Closed-form value ``[K]``, gradient ``[K, 2]``, Hessian ``[K, 2, 2]`` of ``mu/2 (h + lam/mu)^2``.

    With ``e = h + lam/mu``: ``grad = mu e u``, exact ``hess = mu u u^T + mu e hess h``,
    Gauss-Newton ``hess = mu u u^T``.
    """
    h, u, Hh = jax.vmap(terms.waypoint_derivatives)(terms.waypoint_points(x, p), p.wp_center, p.wp_radius)
    mu, lam = st.mu_eq, st.lam_eq
    e = h + lam / mu
    uu = u[:, :, None] * u[:, None, :]
    H = mu[:, None, None] * uu
    if hessian != "gauss_newton":
        H = _project(H + (mu * e)[:, None, None] * Hh, hessian, st.exact)
    m = p.wp_mask.astype(x.dtype)
    return 0.5 * mu * e * e * m, (mu * e * m)[:, None] * u, H * m[:, None, None]


def temporal_bands(p: ProblemBatch):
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


def newton_system(x: Array, st: SolverState, p: ProblemBatch, hessian: str):
    """Bands ``(D, L1, L2)`` of the merit's Hessian model, its gradient ``[S, 2]`` and value.

    ``hessian`` selects the per-step 2x2 Hessians (module docstring); for ``"hybrid"``
    the exact ones are used where ``st.exact`` is True, the PSD-projected ones elsewhere.
    All derivatives are closed-form (:func:`temporal_bands`, :func:`step_derivatives`,
    :func:`waypoint_derivatives`).
    """
    valid = terms.step_mask(p)
    with jax.named_scope("jacobians"):
        r = terms.temporal_residuals(x, p)  # [S, 4], masked
        D, L1, L2 = temporal_bands(p)
        grad = temporal_gradient(r, p)
        value = jnp.sum(r**2)
        v_s, g_s, H_s = step_derivatives(x, st, p, hessian)
        v_k, g_k, H_k = waypoint_derivatives(x, st, p, hessian)
        idx = p.wp_step - 1
        D = (D + H_s).at[idx].add(H_k)
        grad = (grad + g_s).at[idx].add(g_k)
        value = value + jnp.sum(v_s) + jnp.sum(v_k)
        eye = jnp.eye(2, dtype=x.dtype)
        D = jnp.where(valid[:, None, None], D, eye)  # frozen padded steps
        grad = jnp.where(valid[:, None], grad, 0.0)
    return D, L1, L2, grad, value


def line_merits(st: SolverState, p: ProblemBatch, dx: Array, alphas: Array) -> Array:
    """``merit(x + a dx)`` for every step length ``a`` of ``alphas [L]`` -> ``[L]``.

    The temporal residuals are affine in ``x``, so their part is the exact quadratic
    ``|r|^2 + 2 a r.(J dx) + a^2 |J dx|^2`` (``J dx`` = the temporal residuals of ``dx``
    with a zero start); only the per-step and waypoint terms are evaluated per candidate.
    """
    r = terms.temporal_residuals(st.x, p)
    zero = jnp.zeros_like(p.x0)
    acc, vel, _ = terms.residual_scales(p)
    rd = terms.over_steps(lambda w: terms.temporal_residual(w, acc, vel))(terms.windows(dx, zero))
    rd = jnp.where(terms.step_mask(p)[:, None], rd, 0.0)
    c0, c1, c2 = jnp.sum(r * r), 2.0 * jnp.sum(r * rd), jnp.sum(rd * rd)
    temporal = c0 + alphas * (c1 + alphas * c2)
    xs = st.x[None] + alphas[:, None, None] * dx[None]  # [L, S, 2]
    local = step_values(xs[..., 0], xs[..., 1], st, p)
    xk = xs[:, p.wp_step - 1]  # [L, K, 2]
    h = terms.safe_norm(xk - p.wp_center) - p.wp_radius
    e = h + st.lam_eq / st.mu_eq
    eq = jnp.sum(jnp.where(p.wp_mask, 0.5 * st.mu_eq * e * e, 0.0), axis=-1)
    return temporal + local + eq


def _damped_system(st: SolverState, p: ProblemBatch, opts: SolverOptions):
    """Damped Newton system of one problem: bands ``(D + damping, L1, L2)``, gradient, merit."""
    D, L1, L2, grad, m0 = newton_system(st.x, st, p, opts.hessian)
    eye = jnp.eye(2, dtype=D.dtype)
    diag = jnp.diagonal(D, axis1=1, axis2=2)  # [S, 2]
    floor = 1e-9 * (jnp.max(diag) + 1.0)
    D_damped = D + st.damping * (diag[:, :, None] * eye + floor * eye)
    return D_damped, L1, L2, grad, m0


def _accept_step(
    st: SolverState, p: ProblemBatch, opts: SolverOptions, dx: Array, grad: Array, m0: Array, merits: Array
) -> SolverState:
    """Step choice from the candidate merits ``[L]`` and the damping / hybrid-Hessian / inner-stop bookkeeping.

    The full step is taken when it passes the Armijo test; otherwise the best passing
    shorter candidate (``merits[1:]``; ``inf`` where not evaluated).
    """
    slope = jnp.sum(grad * dx)  # < 0 for a descent direction
    alphas = 0.5 ** jnp.arange(opts.line_search_steps, dtype=st.x.dtype)
    with jax.named_scope("line_search"):
        ok = jnp.isfinite(merits) & (merits <= m0 + 1e-4 * alphas * slope) & (slope < 0)
        pick = jnp.where(ok[0], 0, jnp.argmin(jnp.where(ok, merits, jnp.inf)))
        accepted = jnp.any(ok)
        m_new = jnp.where(accepted, merits[pick], m0)
        x_new = jnp.where(accepted, st.x + alphas[pick] * dx, st.x)

    damping = jnp.where(
        accepted, jnp.where(pick == 0, st.damping / 3.0, st.damping * 2.0), st.damping * 10.0
    )
    # hybrid: a failed step with the exact (possibly indefinite) Hessian falls back to the
    # PSD-projected one for the rest of this outer iteration, without raising the damping
    fallback = (opts.hessian == "hybrid") & st.exact & ~accepted
    damping = jnp.where(fallback, st.damping, damping)
    exact = st.exact & ~fallback
    damping = jnp.clip(damping, 1e-12, 1e8)
    # negligible achieved decrease, or negligible predicted decrease (Newton decrement)
    small = ((m0 - m_new) <= opts.inner_tolerance * jnp.abs(m0)) | (-slope <= opts.inner_tolerance * jnp.abs(m0))
    stuck = ~accepted & (st.damping >= 1e8)
    inner_done = ((accepted & small) | stuck | ~jnp.isfinite(m0)) & ~fallback

    frozen = st.done | st.inner_done
    new = st._replace(x=x_new, damping=damping, exact=exact, inner_done=inner_done, iterations=st.iterations + 1)
    return jax.tree.map(lambda old, nw: jnp.where(frozen, old, nw), st, new)


def _newton_step_batch(st: SolverState, batch: ProblemBatch, opts: SolverOptions) -> SolverState:
    """One damped Newton step of every problem of a batch (no-op for problems that are done).

    Assembly and line search are ``vmap``ped per problem; the banded solve runs on the
    whole batch at once, batch-last (:func:`lgpjax.nlp.banded.solve_banded_batch`). The
    line search first evaluates the full step only; the shorter candidates are evaluated
    (all at once, behind a batch-level ``lax.cond``) only when some active problem's full
    step fails the Armijo test.
    """
    D, L1, L2, grad, m0 = jax.vmap(lambda s, p: _damped_system(s, p, opts))(st, batch)
    dx = -banded.solve_banded_batch(D, L1, L2, grad, opts.block_size, opts.linear_solver)
    dtype = st.x.dtype
    alphas = 0.5 ** jnp.arange(opts.line_search_steps, dtype=dtype)
    with jax.named_scope("line_search"):
        full = jax.vmap(lambda s, p, d: line_merits(s, p, d, alphas[:1]))(st, batch, dx)  # [N, 1]
        slope = jnp.sum(grad * dx, axis=(1, 2))
        ok_full = jnp.isfinite(full[:, 0]) & (full[:, 0] <= m0 + 1e-4 * slope) & (slope < 0)
        need = jnp.any(~ok_full & ~st.done & ~st.inner_done)
        if opts.line_search_steps > 1:
            rest = jax.lax.cond(
                need,
                lambda: jax.vmap(lambda s, p, d: line_merits(s, p, d, alphas[1:]))(st, batch, dx),
                lambda: jnp.full((dx.shape[0], opts.line_search_steps - 1), jnp.inf, dtype),
            )
            merits = jnp.concatenate([full, rest], axis=1)
        else:
            merits = full
    return jax.vmap(lambda s, p, d, g, m, ms: _accept_step(s, p, opts, d, g, m, ms))(st, batch, dx, grad, m0, merits)


def _newton_step(st: SolverState, p: ProblemBatch, opts: SolverOptions) -> SolverState:
    """One damped Newton step of a single problem (no leading batch axis; for profiling and tests)."""
    one = lambda a: a[None]  # noqa: E731
    out = _newton_step_batch(jax.tree.map(one, st), jax.tree.map(one, p), opts)
    return jax.tree.map(lambda a: a[0], out)


def _outer_update(st: SolverState, p: ProblemBatch, opts: SolverOptions) -> SolverState:
    """Multiplier / penalty update, best-iterate bookkeeping and convergence test of one problem."""
    valid = terms.step_mask(p)
    h = terms.equality_residuals(st.x, p)
    g = terms.inequality_residuals(st.x, p)
    viol_eq = jnp.abs(h)
    viol_in = jnp.where(valid, jnp.maximum(g, 0.0), 0.0)
    violation = jnp.maximum(jnp.max(viol_eq, initial=0.0), jnp.max(viol_in, initial=0.0))
    f = terms.cost(st.x, p)
    feasible = violation <= opts.tol

    lam_eq = jnp.where(p.wp_mask, st.lam_eq + st.mu_eq * h, 0.0)
    lam_in = jnp.where(valid, jnp.maximum(0.0, st.lam_in + st.mu_in * g), 0.0)

    cap = opts.penalty_cap
    small = opts.violation_target * opts.tol
    raise_eq = (viol_eq > small) & (viol_eq > 0.25 * st.viol_eq)
    raise_in = (viol_in > small) & (viol_in > 0.25 * st.viol_in)
    mu_eq = jnp.where(raise_eq, jnp.minimum(st.mu_eq * opts.mu_increase, cap), st.mu_eq)
    mu_in = jnp.where(raise_in, jnp.minimum(st.mu_in * opts.mu_increase, cap), st.mu_in)

    # tiers: 0 = meets the convergence target, 1 = feasible, 2 = infeasible; lower tier wins,
    # then lower cost (tiers 0, 1) or lower violation (tier 2).
    tier = jnp.where(violation <= small, 0, jnp.where(feasible, 1, 2))
    best_tier = jnp.where(
        st.best_violation <= small, 0, jnp.where(st.best_violation <= opts.tol, 1, 2)
    )
    better = (tier < best_tier) | (
        (tier == best_tier) & jnp.where(tier < 2, f < st.best_cost, violation < st.best_violation)
    )
    pick = lambda new, old: jnp.where(better, new, old)  # noqa: E731

    converged = (violation <= small) & (jnp.abs(f - st.cost) <= opts.cost_rtol * jnp.maximum(jnp.abs(f), 1.0))
    at_cap = jnp.any((viol_eq > opts.tol) & (st.mu_eq >= cap)) | jnp.any((viol_in > opts.tol) & (st.mu_in >= cap))
    previous = jnp.maximum(jnp.max(st.viol_eq, initial=0.0), jnp.max(st.viol_in, initial=0.0))
    stalled = ~feasible & at_cap & (violation > 0.9 * previous)

    new = st._replace(
        lam_eq=lam_eq,
        mu_eq=mu_eq,
        lam_in=lam_in,
        mu_in=mu_in,
        viol_eq=viol_eq,
        viol_in=viol_in,
        cost=f,
        best_x=pick(st.x, st.best_x),
        best_cost=pick(f, st.best_cost),
        best_violation=pick(violation, st.best_violation),
        best_feasible=st.best_feasible | feasible,
        best_lam_eq=pick(lam_eq, st.best_lam_eq),
        best_lam_in=pick(lam_in, st.best_lam_in),
        done=converged | stalled,
        converged=converged,
        outer=st.outer + 1,
        damping=jnp.maximum(st.damping, 1e-6),
        exact=jnp.ones((), bool),
    )
    return jax.tree.map(lambda old, nw: jnp.where(st.done, old, nw), st, new)


def _init_state(p: ProblemBatch, opts: SolverOptions) -> SolverState:
    dtype = p.init.dtype
    S = p.init.shape[0]
    K = p.wp_step.shape[0]
    return SolverState(
        x=p.init,
        lam_eq=jnp.zeros((K,), dtype),
        mu_eq=jnp.full((K,), opts.mu_init, dtype),
        lam_in=jnp.zeros((S,), dtype),
        mu_in=jnp.full((S,), opts.mu_init, dtype),
        damping=jnp.asarray(opts.damping_init, dtype),
        exact=jnp.zeros((), bool),
        viol_eq=jnp.full((K,), jnp.inf, dtype),
        viol_in=jnp.full((S,), jnp.inf, dtype),
        cost=jnp.asarray(jnp.inf, dtype),
        best_x=p.init,
        best_cost=jnp.asarray(jnp.inf, dtype),
        best_violation=jnp.asarray(jnp.inf, dtype),
        best_feasible=jnp.zeros((), bool),
        best_lam_eq=jnp.zeros((K,), dtype),
        best_lam_in=jnp.zeros((S,), dtype),
        inner_done=jnp.zeros((), bool),
        done=jnp.zeros((), bool),
        converged=jnp.zeros((), bool),
        iterations=jnp.zeros((), jnp.int32),
        outer=jnp.zeros((), jnp.int32),
        inner=jnp.zeros((), jnp.int32),
    )


# --- batch level -------------------------------------------------------------------------


def _tick_batch(st: SolverState, batch: ProblemBatch, opts: SolverOptions) -> SolverState:
    """One Newton step of every running problem, then the outer update of those whose inner loop just ended.

    A problem is running while ``~inner_done``; its inner loop ends when the step sets
    ``inner_done`` or after ``inner_iterations`` steps; the outer update (behind a
    batch-level ``lax.cond``: only when some problem needs it) then restarts it, unless it
    is done or used its ``outer_iterations``. Every problem follows its own sequence
    (outer iterations are not synchronised across the batch), the same as for a batch of
    one up to floating-point rounding (XLA may compile other batch widths differently).
    """
    running = ~st.done & ~st.inner_done
    st = _newton_step_batch(st, batch, opts)
    inner = st.inner + running.astype(st.inner.dtype)
    end = running & (st.inner_done | (inner >= opts.inner_iterations))
    st = st._replace(inner=inner)
    outer = jax.vmap(lambda s, p: _outer_update(s, p, opts))

    def update(st):
        new = outer(st, batch)
        new = new._replace(
            inner=jnp.zeros_like(new.inner), inner_done=new.done | (new.outer >= opts.outer_iterations)
        )
        mask = lambda a: end.reshape(end.shape + (1,) * (a.ndim - 1))  # noqa: E731
        return jax.tree.map(lambda old, nw: jnp.where(mask(old), nw, old), st, new)

    return jax.lax.cond(jnp.any(end), update, lambda st: st, st)


def _max_ticks(opts: SolverOptions) -> int:
    return opts.outer_iterations * opts.inner_iterations


def run_ticks(state: SolverState, batch: ProblemBatch, opts: SolverOptions, ticks: int) -> SolverState:
    """Up to ``ticks`` batch steps (:func:`_tick_batch`), stopping early once no problem is running."""

    def cond(carry):
        t, st = carry
        return (t < ticks) & jnp.any(~st.inner_done)

    def body(carry):
        t, st = carry
        return t + 1, _tick_batch(st, batch, opts)

    _, state = jax.lax.while_loop(cond, body, (0, state))
    return state


def init_states(batch: ProblemBatch, opts: SolverOptions) -> SolverState:
    """Initial per-problem states of a batch (leading batch axis)."""
    return jax.vmap(lambda p: _init_state(p, opts))(batch)


def run_iterations(batch: ProblemBatch, opts: SolverOptions) -> SolverState:
    """The whole solve of a (device) batch: final per-problem states.

    One flat batch-level loop of Newton steps (at most ``outer_iterations x
    inner_iterations``; each problem does its outer updates when its own inner loop
    ends), stopping when every problem is done or out of budget.
    """
    return run_ticks(init_states(batch, opts), batch, opts, _max_ticks(opts))


def _finish(st: SolverState, p: ProblemBatch, opts: SolverOptions) -> BatchSolution:
    x = st.best_x
    f = terms.cost(x, p)
    violation = terms.max_violation(x, p)
    feasible = violation <= opts.tol
    cap = opts.penalty_cap
    at_cap = jnp.maximum(jnp.max(st.mu_eq, initial=0.0), jnp.max(st.mu_in, initial=0.0)) >= cap
    status = jnp.where(feasible & st.converged, 0, jnp.where(~feasible & at_cap, 1, 2))
    return BatchSolution(
        x=x,
        cost=f,
        max_violation=violation,
        feasible=feasible,
        status=status.astype(jnp.int32),
        iterations=st.iterations,
        outer_iterations=st.outer,
        lam_eq=st.best_lam_eq,
        lam_in=st.best_lam_in,
    )


@partial(jax.jit, static_argnums=1)
def _solve_jit(batch: ProblemBatch, opts: SolverOptions) -> BatchSolution:
    state = run_iterations(batch, opts)
    return jax.vmap(lambda s, p: _finish(s, p, opts))(state, batch)


def solve_device(batch: ProblemBatch, options: SolverOptions = SolverOptions()) -> BatchSolution:
    """Device-level entry point: solve a batch that is already on the device (see :func:`to_device`).

    No host copies: the result is a :class:`BatchSolution` of device arrays (block on it
    with ``jax.block_until_ready`` to time it). Compiled once per bucket, batch size and
    options. Call under ``jax.enable_x64(True)`` for float64 (the dtype of ``batch``'s
    floats must match ``options.dtype``). This is what ``bench/nlp.py gpu`` times.
    """
    S = batch.init.shape[-2]
    if S % options.block_size:
        raise ConfigError(f"SolverOptions.block_size={options.block_size} must divide the padded steps S={S}")
    return _solve_jit(batch, options)


def to_device(batch: ProblemBatch, dtype: str = "float64") -> ProblemBatch:
    """Host batch -> device arrays (floats in ``dtype``, ints int32, masks bool).

    Call under ``jax.enable_x64(True)`` for float64 (as :func:`solve` does).
    """
    fdtype = jnp.float64 if dtype == "float64" else jnp.float32

    def convert(a):
        a = np.asarray(a)
        if a.dtype == bool:
            return jnp.asarray(a)
        if np.issubdtype(a.dtype, np.integer):
            return jnp.asarray(a, jnp.int32)
        return jnp.asarray(a, fdtype)

    return ProblemBatch(*(convert(a) for a in batch))


@partial(jax.jit, static_argnums=1)
def _init_jit(batch: ProblemBatch, opts: SolverOptions) -> SolverState:
    return init_states(batch, opts)


@partial(jax.jit, static_argnums=(2, 3))
def _ticks_jit(state: SolverState, batch: ProblemBatch, opts: SolverOptions, ticks: int) -> SolverState:
    return run_ticks(state, batch, opts, ticks)


@partial(jax.jit, static_argnums=2)
def _finish_jit(state: SolverState, batch: ProblemBatch, opts: SolverOptions) -> BatchSolution:
    return jax.vmap(lambda s, p: _finish(s, p, opts))(state, batch)


def _solve_compacting(batch: ProblemBatch, opts: SolverOptions) -> BatchSolution:
    """:func:`solve` in chunks of ``opts.chunk_iterations`` batch steps, compacting between chunks.

    After each chunk the problems that stopped running are stored (host side) and the
    running ones are gathered into a smaller batch, its size padded to a power of two
    with frozen (``done``) copies, whenever that size is below the current one. Every
    problem's iterates are those of the uncompacted solve up to floating-point rounding
    (its sequence does not depend on the rest of the batch; see ``chunk_iterations``).
    """
    host = lambda tree: jax.tree.map(np.asarray, jax.device_get(tree))  # noqa: E731
    full_batch = host(batch)
    state = host(_init_jit(batch, opts))
    final = jax.tree.map(np.array, state)  # writable copy, filled as problems stop
    lanes = np.arange(full_batch.init.shape[0])  # original index of each lane; -1 = padding
    cur_batch = full_batch
    left = _max_ticks(opts)
    while True:
        ticks = min(opts.chunk_iterations, left)
        state = host(_ticks_jit(state, cur_batch, opts, ticks))
        left -= ticks
        running = ~state.inner_done
        stopped = ~running & (lanes >= 0) if left > 0 else lanes >= 0
        for dst, src in zip(final, state):
            dst[lanes[stopped]] = src[stopped]
        keep = np.nonzero(running & (lanes >= 0))[0]
        if left <= 0 or keep.size == 0:
            break
        size = 1 << max(0, (keep.size - 1).bit_length())
        if size < lanes.size:
            sel = np.concatenate([keep, np.full(size - keep.size, keep[0])])
            pad = np.arange(size) >= keep.size
            state = jax.tree.map(lambda a: a[sel], state)
            state = state._replace(done=state.done | pad, inner_done=state.inner_done | pad)
            cur_batch = jax.tree.map(lambda a: a[sel], cur_batch)
            lanes = np.where(pad, -1, lanes[sel])
    return _finish_jit(final, batch, opts)


def solve(batch: ProblemBatch, options: SolverOptions = SolverOptions()) -> BatchSolution:
    """Solve a padded batch with the jitted, vmapped solver (compiled once per bucket, batch size and options).

    With ``options.chunk_iterations`` (the default) the solve runs in chunks of that many
    batch-level Newton steps and the problems still running are compacted into a smaller
    batch (a power of two: a few compiled sizes per bucket) between chunks, so that the
    batch does not pay for its slowest member at full width; the results are those of
    the uncompacted solve (``chunk_iterations=None``, or a batch of one: one call, as
    :func:`solve_device`).

    Args:
      batch: host (numpy) or device batch from :func:`lgpjax.nlp.batch.build_batch`.
      options: static solver configuration; ``options.block_size`` must divide the padded steps.

    Returns:
      :class:`BatchSolution` of device arrays (float64 when ``options.dtype == "float64"``).
    """
    S = batch.init.shape[-2]
    if S % options.block_size:
        raise ConfigError(f"SolverOptions.block_size={options.block_size} must divide the padded steps S={S}")
    with jax.enable_x64(options.dtype == "float64"):
        device_batch = to_device(batch, options.dtype)
        if options.chunk_iterations is None or batch.init.shape[0] == 1:  # nothing to compact
            return _solve_jit(device_batch, options)
        return _solve_compacting(device_batch, options)


def solve_bucket_count() -> int:
    """Number of compiled variants of the solver's jitted functions (for no-recompile checks)."""
    return sum(f._cache_size() for f in (_solve_jit, _init_jit, _ticks_jit, _finish_jit))


def _group_by_bucket(
    problems: Sequence[NLPProblem], step_multiple: int, by_horizon: bool = True
) -> dict[Bucket, list[int]]:
    groups: dict[Bucket, list[int]] = {}
    km = bucket_for(problems, step_multiple)
    if not by_horizon:
        return {km: list(range(len(problems)))}
    for i, p in enumerate(problems):
        steps = bucket_for([p], step_multiple).steps
        groups.setdefault(Bucket(steps, km.waypoints, km.obstacles), []).append(i)
    return groups


def solve_problems(problems: Sequence[NLPProblem], options: SolverOptions = SolverOptions()) -> list[NLPSolution]:
    """Solve NLPs in batches with :func:`solve`; results in input order.

    By default all problems form one batch, padded to the longest horizon rounded up to
    ``options.step_multiple``; with ``options.horizon_groups`` they are grouped by padded
    horizon (one batch per multiple of ``options.step_multiple``). Waypoint / obstacle
    counts are padded to the maxima over all problems. Each group is
    padded (its size to a power of two with copies of its first problem when
    ``options.pad_batch``) and solved by :func:`solve`. ``time_s`` of each solution is its
    group's wall time (including host transfers, excluding nothing) divided by the
    group size.
    """
    problems = list(problems)
    results: list[NLPSolution | None] = [None] * len(problems)
    if not problems:
        return []
    for bucket, index in sorted(_group_by_bucket(problems, options.step_multiple, options.horizon_groups).items()):
        start = time.perf_counter()
        group = [problems[i] for i in index]
        batch = build_batch(group, bucket)
        n = len(group)
        if options.pad_batch:
            padded = 1 << max(0, (n - 1).bit_length())
            batch = take(batch, np.concatenate([np.arange(n), np.zeros(padded - n, int)]))
        out = jax.device_get(solve(batch, options))
        elapsed = time.perf_counter() - start
        for j, i in enumerate(index):
            T = problems[i].T
            traj = np.concatenate([np.asarray(problems[i].x0, np.float64)[None], np.asarray(out.x[j, :T], np.float64)])
            results[i] = NLPSolution(
                id=problems[i].id,
                status=STATUS_NAMES[int(out.status[j])],
                feasible=bool(out.feasible[j]),
                cost=float(out.cost[j]),
                max_violation=float(out.max_violation[j]),
                trajectory=traj,
                iterations=int(out.iterations[j]),
                time_s=elapsed / n,
            )
    return results  # type: ignore[return-value]
