"""One damped Newton step and one augmented-Lagrangian update (per problem, and for a batch).

For one problem the inner loop minimises the merit

    m(x) = f(x) + sum_s mu'_s/2 (h_s + lam'_s/mu'_s)^2 + sum_s mu_s/2 max(0, g_s + lam_s/mu_s)^2

(the augmented Lagrangian up to a constant; PHR inequalities ``g = margin - d <= 0``) by
damped Newton steps ``(H + damping diag(H)) dx = -grad m`` with the banded Hessian model
of :mod:`lgpjax.nlp.derivatives`.

The state carries the geometry of its iterate (soft-min distances and their derivatives:
the expensive part), so a step costs one disc pass with derivatives: the candidates
``x + a dx`` are evaluated with distance values only (a batch-wide line search may try
several for all its problems while one of them still fails), the accepted one then with
derivatives, and that geometry serves the next step. Line search: backtracking from ``a = 1``
(at most ``line_search_steps`` candidates) until the Armijo test
``m(x + a dx) <= m(x) + 1e-4 a grad.dx`` passes, by halves or (on CPUs, :func:`interpolated_length`)
to the minimiser of the quadratic model of the merit along the step; a batch tries another length
only while some running problem still fails. From outer iteration ``correction_from_outer`` on, a
candidate's waypoint steps get a second-order correction back onto the circles' linearisation
(:func:`second_order_correction`). The damping falls
after a full step and rises after a short or rejected one.

Hessian modes (:mod:`lgpjax.nlp.derivatives`): in ``"hybrid"`` the first outer iteration
uses the projected blocks (the initial path may cross discs: strongly indefinite) and every
later one starts with the exact blocks. An unusable exact step (an indefinite matrix: the Cholesky
gives NaN; or no descent direction) is solved again with the projected blocks in the same Newton
step (:func:`_projected_retry`), and an exact step that the line search rejects ends the exact
blocks too; either way the projected blocks serve for the rest of that outer iteration. (Never
going back to the exact blocks after a rejection was measured to need about 1.5x more Newton steps.)

The outer update sets ``lam' += mu' h``, ``lam = max(0, lam + mu g)``, raises the penalty of
every constraint whose violation is above ``violation_target * tol`` and did not fall by 4x,
keeps the best iterate (met target < feasible < infeasible, then lower cost / violation),
and stops on convergence (violation at the target and the cost settled) or when a violated
constraint's penalty reached the cap without progress (the infeasibility verdict).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from lgpjax.backend import on_cpu, on_gpu
from lgpjax.nlp import banded, banded_kernel, derivatives, terms
from lgpjax.nlp.batch import ProblemBatch
from lgpjax.nlp.options import SolverParams, SolverStatic

Array = jax.Array

ARMIJO = 1e-4
DAMPING_RANGE = (1e-12, 1e8)


class SolverState(NamedTuple):
    """Per-problem iteration state (leading batch axis outside vmap)."""

    x: Array  # [S, 2] current iterate
    geom: derivatives.Geometry  # geometry of x (distances with derivatives)
    merit: Array  # [] m(x) with the current multipliers
    lam_eq: Array  # [S] equality multipliers
    mu_eq: Array  # [S] equality penalties
    lam_in: Array  # [S] inequality multipliers (>= 0)
    mu_in: Array  # [S] inequality penalties
    damping: Array  # [] Levenberg-Marquardt damping
    exact: Array  # [] bool, hybrid Hessian: use the exact blocks
    viol_eq: Array  # [S] |h| after the previous outer iteration
    viol_in: Array  # [S] max(0, g) after the previous outer iteration
    cost: Array  # [] f after the previous outer iteration (f(init) at the start)
    best_x: Array  # [S, 2]
    best_cost: Array  # []
    best_violation: Array  # []
    best_lam_eq: Array  # [S] multipliers matching best_x
    best_lam_in: Array  # [S]
    inner_done: Array  # [] bool
    done: Array  # [] bool (converged or declared infeasible)
    converged: Array  # [] bool
    iterations: Array  # [] int, Newton steps taken
    outer: Array  # [] int, outer iterations taken
    inner: Array  # [] int, Newton steps taken in the current outer iteration


def lane_chunk(static: SolverStatic) -> int:
    """The lanes per chunk of :func:`per_problem`: ``static.chunk_lanes``, or for None 2 on CPUs and 0
    (the whole batch at once) on any other backend (:mod:`lgpjax.backend`)."""
    if static.chunk_lanes is not None:
        return static.chunk_lanes
    return 2 if on_cpu() else 0


def skipping_chunks(fn, args, active: Array, chunk: int):
    """``fn`` (a function of a batch) over consecutive chunks of ``chunk`` lanes (``lax.map``), where a
    chunk with no ``active`` lane is not computed: its outputs are zeros.

    On CPUs a ``lax.cond`` inside the sequential map runs only its taken branch, so the cost
    follows the number of chunks holding an active lane, at one compiled batch width. The width
    must be a multiple of ``chunk``.
    """
    width = active.shape[0]
    n = width // chunk
    xs = jax.tree.map(lambda a: a.reshape((n, chunk) + a.shape[1:]), args)
    shape = jax.eval_shape(fn, *jax.tree.map(lambda a: a[0], xs))

    def zeros(_):
        return jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shape)

    def body(item):
        on, x = item
        return jax.lax.cond(jnp.any(on), lambda x: fn(*x), zeros, x)

    out = jax.lax.map(body, (active.reshape(n, chunk), xs))
    return jax.tree.map(lambda o: o.reshape((width,) + o.shape[2:]), out)


def per_problem(static: SolverStatic, fn, *args, active: Array | None = None):
    """``fn`` mapped over the leading (batch) axis of ``args``: in chunks of :func:`lane_chunk` problems
    with ``lax.map`` (each chunk ``vmap``ped), or all at once with ``vmap`` (chunk 0, or a batch no
    wider than a chunk). With ``active`` (``bool [N]``) a chunk without an active lane is skipped
    (:func:`skipping_chunks`): the outputs of inactive lanes are then meaningless (zeros where
    their whole chunk is inactive) and the caller must not use them."""
    chunk = lane_chunk(static)
    width = jax.tree.leaves(args)[0].shape[0]
    if chunk == 0 or width <= chunk:
        return jax.vmap(fn)(*args)
    if active is not None and width % chunk == 0:
        return skipping_chunks(jax.vmap(fn), args, active, chunk)
    return jax.lax.map(lambda a: fn(*a), args, batch_size=chunk)


def multipliers(st: SolverState) -> derivatives.Multipliers:
    """The multipliers and penalties of a state."""
    return derivatives.Multipliers(st.lam_eq, st.mu_eq, st.lam_in, st.mu_in)


def geometry_of(x: Array, p: ProblemBatch, static: SolverStatic) -> derivatives.Geometry:
    """The geometry (with derivatives) of ``x`` in the static distance settings."""
    low = jnp.float32 if static.distance_dtype == "float32" else None
    return derivatives.geometry(x, p, derivatives.disc_planes(p), method=static.distance_method, dtype=low)


def init_state(p: ProblemBatch, prm: SolverParams, static: SolverStatic) -> SolverState:
    """The state at ``p.init`` with the warm-start multipliers ``p.lam_eq0``, ``p.lam_in0`` (0 when cold)."""
    dtype = p.init.dtype
    S = p.init.shape[0]
    inf = jnp.asarray(jnp.inf, dtype)
    geom = geometry_of(p.init, p, static)
    planes = derivatives.disc_planes(p)
    f, _, _, _ = derivatives.objective_and_constraints(p.init, geom, p, planes)
    st = SolverState(
        x=p.init, geom=geom, merit=inf, lam_eq=p.lam_eq0, mu_eq=jnp.full((S,), prm.mu_init_eq, dtype),
        lam_in=p.lam_in0, mu_in=jnp.full((S,), prm.mu_init, dtype),
        damping=jnp.asarray(prm.damping_init, dtype), exact=jnp.zeros((), bool),
        viol_eq=jnp.full((S,), jnp.inf, dtype), viol_in=jnp.full((S,), jnp.inf, dtype),
        cost=f, best_x=p.init, best_cost=inf, best_violation=inf,
        best_lam_eq=p.lam_eq0, best_lam_in=p.lam_in0,
        inner_done=jnp.zeros((), bool), done=jnp.zeros((), bool), converged=jnp.zeros((), bool),
        iterations=jnp.zeros((), jnp.int32), outer=jnp.zeros((), jnp.int32), inner=jnp.zeros((), jnp.int32),
    )
    return st._replace(merit=derivatives.merit_value(p.init, geom, multipliers(st), p, planes))


def damped_system(st: SolverState, p: ProblemBatch, static: SolverStatic):
    """``(D + damping (diag D + floor), L1, L2, grad)`` of one problem at its iterate."""
    planes = derivatives.disc_planes(p)
    D, L1, L2, grad, _ = derivatives.assemble(st.x, st.geom, multipliers(st), p, planes, static.hessian, st.exact)
    eye = jnp.eye(2, dtype=D.dtype)
    diag = jnp.diagonal(D, axis1=1, axis2=2)  # [S, 2]
    floor = 1e-9 * (jnp.max(diag) + 1.0)
    return D + st.damping * (diag[:, :, None] * eye + floor * eye), L1, L2, grad


class _Search(NamedTuple):
    """Backtracking line-search carry (leading batch axis)."""

    k: Array  # [] candidates evaluated so far
    alpha: Array  # [N] current step length
    found: Array  # [N] bool, Armijo met
    x: Array  # [N, S, 2] accepted candidate (or the iterate)
    merit: Array  # [N] its merit


class _Accepted(NamedTuple):
    """The line search's result: the accepted candidate with its geometry (with derivatives)."""

    alpha: Array  # [N]
    found: Array  # [N] bool
    x: Array  # [N, S, 2]
    geom: derivatives.Geometry
    merit: Array  # [N]


def second_order_correction(x_old: Array, geom_old: derivatives.Geometry, x: Array, p: ProblemBatch) -> Array:
    """The trial point ``x = x_old + step`` moved along each waypoint circle's radius so that its residual
    equals the linearised prediction: ``h(x') = h(x_old) + u_old . step`` with ``h(x) = ||x - c|| - r`` and
    ``u_old = (x_old - c) / ||x_old - c||``, i.e. ``x' = x - (h(x) - h_lin) (x - c) / ||x - c||`` at every
    real step holding an equality (elsewhere ``x' = x``).

    A Newton step moves a point on a circle along its tangent, which leaves the circle by about
    ``|step|^2 / 2r``; the penalty ``mu / 2 h^2`` of that second-order error (``mu`` up to 1e8) makes the
    line search cut the step to centimetres, so a point slides along its circle a little per step.
    The correction removes that error and keeps what the Newton model planned (the residual and
    with it the multiplier update are those of the linearisation)."""
    on = p.eq_mask & terms.step_mask(p) & (geom_old.eq_norm > 0)
    u_old = jnp.stack([geom_old.eq_ux, geom_old.eq_uy], axis=-1)
    h_lin = geom_old.eq_norm - p.eq_radius + jnp.sum(u_old * (x - x_old), axis=-1)
    rel = x - p.eq_center
    norm = terms.safe_norm(rel)
    ok = on & (norm > 0)
    unit = rel / jnp.where(ok, norm, 1.0)[:, None]
    return jnp.where(ok[:, None], x - (norm - p.eq_radius - h_lin)[:, None] * unit, x)


def _candidate(st: SolverState, batch: ProblemBatch, dx: Array, alpha: Array, static: SolverStatic,
               prm: SolverParams, active: Array):
    """``x + alpha dx`` (with the :func:`second_order_correction` from outer iteration
    ``prm.correction_from_outer`` on) and its merit, from distances without derivatives (a rejected
    candidate needs none); meaningless for the lanes not ``active`` (their chunks may be skipped,
    :func:`per_problem`)."""
    return per_problem(static, lambda s, p, d, a: _candidate_one(s, p, d, a, static, prm), st, batch, dx, alpha,
                       active=active)


def _candidate_one(s: SolverState, p: ProblemBatch, d: Array, a: Array, static: SolverStatic, prm: SolverParams):
    """:func:`_candidate` of one problem and one step length ``a``."""
    low = jnp.float32 if static.distance_dtype == "float32" else None
    x = s.x + a * d
    x = jnp.where(s.outer >= prm.correction_from_outer, second_order_correction(s.x, s.geom, x, p), x)
    planes = derivatives.disc_planes(p)
    geom = derivatives.geometry(x, p, planes, derivatives=False, method=static.distance_method, dtype=low)
    return x, derivatives.merit_value(x, geom, multipliers(s), p, planes)


def resolve_line_search(static: SolverStatic) -> str:
    """The line search used: ``static.line_search``, or for ``"auto"`` ``"interpolating"`` on CPUs and
    ``"parallel"`` on any other backend.

    On the CPU the interpolated lengths evaluate fewer candidates than halving: on the 64 mixed
    benchmark NLPs 8951 lane evaluations in 1958 rounds against 11787 in 3358 (5473 chunks of lanes
    computed against 7934), for the same Newton steps (6665 against 6655); on 64 ``lgpjax nlp
    example`` NLPs of each of the seeds 202, 606, 707 and 1515 the same cost gaps to IPOPT (median
    -0.03 %, the worst of each seed within 0.01 points of halving's). A GPU keeps the parallel search:
    its two rounds hold fixed lengths."""
    if static.line_search != "auto":
        return static.line_search
    return "interpolating" if on_cpu() else "parallel"


def _armijo(st: SolverState, slope: Array, merit: Array, alpha: Array) -> Array:
    """The Armijo test ``m(x + a dx) <= m(x) + ARMIJO a grad.dx`` (a finite merit, a descent direction);
    ``merit`` and ``alpha`` of shape ``[N]`` or ``[N, K]`` (K step lengths per problem)."""
    expand = (lambda a: a[:, None]) if merit.ndim == 2 else (lambda a: a)  # noqa: E731
    return jnp.isfinite(merit) & (merit <= expand(st.merit) + ARMIJO * alpha * expand(slope)) & expand(slope < 0)


def line_search(st: SolverState, batch: ProblemBatch, dx: Array, slope: Array, static: SolverStatic,
                prm: SolverParams) -> _Accepted:
    """Backtracking from the full step (module docstring), for every running problem of the batch: the
    first of ``line_search_steps`` lengths (``1, 1/2, ..., 2^{1 - line_search_steps}``, or interpolated)
    that passes the Armijo test.

    ``"backtracking"``: one ``while_loop`` evaluates the candidates (the full step first, then
    halves for the problems that still fail) with distance values only, so the candidate
    evaluation is compiled once and a rejected candidate costs no derivatives; ``"interpolating"``
    is the same loop with :func:`interpolated_length` in place of the halving. ``"parallel"``
    (:func:`_parallel_candidates`): the same choice in at most two rounds. Either way the
    geometry with derivatives is computed once, at the accepted candidate, and its merit is taken
    from it.
    """
    running = ~st.done & ~st.inner_done
    method = resolve_line_search(static)
    if method == "parallel":
        ls = _parallel_candidates(st, batch, dx, slope, static, prm, running)
    else:
        ls = _backtracking(st, batch, dx, slope, static, prm, running, interpolate=method == "interpolating")

    def accepted(s, p, x):
        geom = geometry_of(x, p, static)
        return geom, derivatives.merit_value(x, geom, multipliers(s), p, derivatives.disc_planes(p))

    geom, merit = per_problem(static, accepted, st, batch, ls.x, active=running & ls.found)
    return _Accepted(ls.alpha, ls.found, ls.x, geom, jnp.where(ls.found, merit, ls.merit))


def _parallel_candidates(st: SolverState, batch: ProblemBatch, dx: Array, slope: Array, static: SolverStatic,
                         prm: SolverParams, running: Array) -> _Search:
    """The backtracking choice in at most two rounds: the full step for every problem, then, only when
    a running problem rejects it (a ``lax.cond``), the other ``line_search_steps - 1`` step lengths
    ``2^{-k}`` of every problem at once (``vmap`` over the step lengths); each problem takes the largest
    passing length. The same result as :func:`_backtracking`, in two sequential rounds instead of up to
    ``line_search_steps``: for a GPU, where a small batch costs the kernel launches and loop tests of
    each round, not its arithmetic."""
    ones = jnp.ones_like(st.merit)
    x1, merit1 = _candidate(st, batch, dx, ones, static, prm, running)
    found1 = _armijo(st, slope, merit1, ones)
    first = _Search(jnp.ones((), jnp.int32), ones, found1, x1, merit1)
    K = static.line_search_steps
    if K == 1:
        return first

    def rest(first: _Search) -> _Search:
        alphas = 0.5 ** jnp.arange(1, K, dtype=st.merit.dtype)  # [K - 1]

        def one(s, p, d):
            return jax.vmap(lambda a: _candidate_one(s, p, d, a, static, prm))(alphas)

        xs, merits = per_problem(static, one, st, batch, dx, active=running & ~first.found)  # [N, K-1, S, 2], [N, K-1]
        ok = _armijo(st, slope, merits, jnp.broadcast_to(alphas, merits.shape))
        k = jnp.argmax(ok, axis=1)  # the first passing length (0 when none passes)
        found = jnp.any(ok, axis=1)
        k = jnp.where(found, k, K - 2)  # none: the last (shortest), as the backtracking search leaves it
        lane = jnp.arange(k.shape[0])
        use = first.found
        pick = lambda a, b: jnp.where(use.reshape(use.shape + (1,) * (a.ndim - 1)), a, b)  # noqa: E731
        return _Search(jnp.asarray(K, jnp.int32), pick(first.alpha, alphas[k]), first.found | found,
                       pick(first.x, xs[lane, k]), pick(first.merit, merits[lane, k]))

    return jax.lax.cond(jnp.any(running & ~found1), rest, lambda f: f, first)


def _backtracking(st: SolverState, batch: ProblemBatch, dx: Array, slope: Array, static: SolverStatic,
                  prm: SolverParams, running: Array, interpolate: bool = False) -> _Search:
    """The backtracking ``while_loop`` of :func:`line_search`; with ``interpolate`` a rejected length
    ``a`` is followed by :func:`interpolated_length` instead of ``a / 2``."""

    def cond(c):
        return (c.k == 0) | ((c.k < static.line_search_steps) & jnp.any(running & ~c.found))

    def body(c):
        shorter = interpolated_length(st.merit, slope, c.alpha, c.merit) if interpolate else 0.5 * c.alpha
        alpha = jnp.where(c.found | (c.k == 0), c.alpha, shorter)
        x, merit = _candidate(st, batch, dx, alpha, static, prm, running & ~c.found)
        new = _Search(c.k + 1, alpha, _armijo(st, slope, merit, alpha), x, merit)
        keep = lambda old, nw: jnp.where(c.found.reshape(c.found.shape + (1,) * (old.ndim - 1)), old, nw)  # noqa: E731
        return jax.tree.map(keep, c, new)._replace(k=c.k + 1)

    none = jnp.zeros_like(running)
    init = _Search(jnp.zeros((), jnp.int32), jnp.ones_like(st.merit), none, st.x, st.merit)
    return jax.lax.while_loop(cond, body, init)


def interpolated_length(merit0: Array, slope: Array, alpha: Array, merit: Array) -> Array:
    """The next step length after ``alpha`` was rejected: the minimiser of the quadratic through
    ``m(0) = merit0``, ``m'(0) = slope`` and ``m(alpha) = merit``,
    ``a* = -slope alpha^2 / (2 (m(alpha) - m(0) - slope alpha))``, kept in ``[alpha / 10, alpha / 2]``
    (the safeguard of Nocedal and Wright, Numerical Optimization, 3.5); ``alpha / 2`` where the
    quadratic has no minimum (a non-finite merit or no curvature)."""
    curve = merit - merit0 - slope * alpha
    ok = jnp.isfinite(merit) & (curve > 0)
    quad = -slope * alpha * alpha / (2.0 * jnp.where(ok, curve, 1.0))
    return jnp.where(ok, jnp.clip(quad, 0.1 * alpha, 0.5 * alpha), 0.5 * alpha)


AUTO_STEPS_WIDTH = 32
"""``linear_solver="auto"`` on CPU: from this batch width up the per-step recursion (vector lanes over
the batch) beats the blocked scan (measured on 2 CPU cores: 64 problems of 512 steps 4.6 ms
against 14 ms; one problem 1.5 ms against 0.34 ms)."""


STEPS_UNROLL = 4
"""Unroll factor of the per-step recursion under ``"auto"`` (64 problems: 3.2 ms against 6.3 ms unrolled once)."""


GPU_KERNEL_WIDTH = 2048
"""``linear_solver="auto"`` on GPUs: from this batch width up the Pallas kernel (one sequential walk over the
steps per lane), below it the block cyclic reduction (log depth, more arithmetic). Measured on an H100,
float32, 4096 NLPs of T = 450 (512 padded steps), per Newton step of the batch: at width 4096 the kernel
5.3-5.7 ms against 7.2-8.0 ms; at width 512 1.7 ms against 1.1 ms, at 128 2.1 ms against 0.5 ms (a
small batch waits on the kernel's 2 x 512 dependent steps)."""


def resolve_linear_solver(static: SolverStatic, width: int) -> str:
    """The linear solver used for a batch of ``width``: ``static.linear_solver``, or for ``"auto"``
    on CPUs ``"steps"`` for wide batches and ``"scan"`` for narrow ones; on GPUs the Pallas kernel for
    wide batches (:data:`GPU_KERNEL_WIDTH`) and ``"cyclic"`` for narrower ones; on any other backend
    ``"cyclic"`` (the kernel is written for GPUs)."""
    if static.linear_solver != "auto":
        return static.linear_solver
    if not on_cpu():
        return "kernel" if on_gpu() and width >= GPU_KERNEL_WIDTH else "cyclic"
    return "steps" if width >= AUTO_STEPS_WIDTH else "scan"


SOLVE_LANES = (8, 4)
"""Chunk widths of the linear solve when its chunks are skipped (:func:`solve_bands` with ``active``):
the first that is narrower than the batch and divides its width (in the CPU sorted solve, whose
steps run on 8 lanes at a time, that is 4). The per-step recursion over 512 steps cost, in process
CPU time on 2 cores, 1.2 / 1.3 / 1.5 / 2.5 ms for 1 / 4 / 8 / 16 lanes: a narrow chunk costs little
more than one lane, so skipping idle chunks pays at the tail of a solve."""


def solve_bands(D: Array, L1: Array, L2: Array, rhs: Array, static: SolverStatic, active: Array | None = None) -> Array:
    """The banded Newton solve of a batch in the static ``linear_solver`` (:mod:`lgpjax.nlp.banded`,
    :mod:`lgpjax.nlp.banded_kernel`; ``"kernel"`` runs in Pallas' interpreter off GPU).

    With ``active`` on a CPU (``linear_solver="auto"``, lanes in chunks) the batch is solved in
    chunks of :data:`SOLVE_LANES` lanes by the per-step recursion, skipping the chunks without an
    active lane (:func:`skipping_chunks`; their solutions are zeros)."""
    width = rhs.shape[0]
    lanes = next((c for c in SOLVE_LANES if width > c and width % c == 0), None)
    if active is not None and lanes and static.linear_solver == "auto" and lane_chunk(static) > 0:
        def steps(D, L1, L2, r):
            return banded_kernel.solve_banded_batch_steps(D, L1, L2, r, "steps", interpret=True, unroll=STEPS_UNROLL)
        return skipping_chunks(steps, (D, L1, L2, rhs), active, lanes)
    method = resolve_linear_solver(static, width)
    if method in ("kernel", "steps"):
        interpret = not on_gpu()
        unroll = static.scan_unroll if static.linear_solver != "auto" else STEPS_UNROLL
        return banded_kernel.solve_banded_batch_steps(D, L1, L2, rhs, method, interpret=interpret, unroll=unroll)
    return banded.solve_banded_batch(D, L1, L2, rhs, static.block_size, method, static.scan_unroll)


def newton_step_batch(st: SolverState, batch: ProblemBatch, static: SolverStatic, prm: SolverParams) -> SolverState:
    """One damped Newton step of every problem of a batch (no-op for problems that are done).

    Assembly is ``vmap``ped per problem; the banded solve runs on the whole batch at once,
    batch-last (:func:`lgpjax.nlp.banded.solve_banded_batch`), or on CPUs in chunks of lanes;
    then :func:`line_search`. Chunks of lanes that take no step are skipped (:func:`per_problem`).
    """
    running = ~st.done & ~st.inner_done
    with jax.named_scope("assembly"):
        D, L1, L2, grad = per_problem(static, lambda s, p: damped_system(s, p, static), st, batch, active=running)
        if lane_chunk(static) > 0:  # chunks may have been skipped: their lanes get the identity system (dx = 0)
            D, L1, L2, grad = _identity_outside(running, D, L1, L2, grad)
    with jax.named_scope("linear_solve"):
        dx = -solve_bands(D, L1, L2, grad, static, active=running)
    slope = jnp.sum(grad * dx, axis=(1, 2))
    if static.hessian == "hybrid":
        st, dx, slope = _projected_retry(st, batch, static, running, grad, dx, slope)
    with jax.named_scope("line_search"):
        ls = line_search(st, batch, dx, slope, static, prm)
    return jax.vmap(lambda s, sl, a, f, x, g, m: _accept(s, static, prm, sl, a, f, x, g, m))(
        st, slope, ls.alpha, ls.found, ls.x, ls.geom, ls.merit)


def _projected_retry(st: SolverState, batch: ProblemBatch, static: SolverStatic, running: Array, grad: Array,
                     dx: Array, slope: Array):
    """In ``"hybrid"`` mode, the lanes whose exact-block step is unusable (a non-finite step: the Cholesky
    of an indefinite matrix; or no descent direction) are re-solved at once with the projected blocks,
    and stay projected for the rest of their outer iteration. The gradient is the same in both modes;
    only the bands are rebuilt, and only in a batch (chunk) holding such a lane. The extra solve counts
    in ``iterations`` (work done) but not in the outer iteration's ``inner_iterations`` budget.

    (Before, such a step went through the line search, every candidate failing, and used up a Newton
    step of the budget. Measured on 64 ``lgpjax nlp example`` NLPs of each of the seeds 101, 404, 606,
    707, 808: the Newton steps within 5 % either way, the same cost gaps to IPOPT, and one problem
    of seed 808 that ended infeasible (IPOPT feasible) now feasible.)"""
    bad = running & st.exact & ~(jnp.all(jnp.isfinite(dx), axis=(1, 2)) & (slope < 0))
    # the unusable solve is counted in the work done (``iterations``), not in the outer iteration's budget
    st = st._replace(exact=st.exact & ~bad, iterations=st.iterations + bad.astype(st.iterations.dtype))

    def retry(args):
        dx, slope = args
        D, L1, L2, _ = per_problem(static, lambda s, p: damped_system(s, p, static), st, batch, active=bad)
        again = -solve_bands(*_identity_outside(bad, D, L1, L2, grad), static, active=bad)
        dx = jnp.where(bad[:, None, None], again, dx)
        return dx, jnp.sum(grad * dx, axis=(1, 2))

    dx, slope = jax.lax.cond(jnp.any(bad), retry, lambda a: a, (dx, slope))
    return st, dx, slope


def _identity_outside(on: Array, D: Array, L1: Array, L2: Array, grad: Array):
    """The banded system ``(D, L1, L2, grad)`` of the lanes ``on``; every other lane gets the identity
    matrix and a zero gradient (its step is 0, whatever its bands held: skipped chunks leave zeros)."""
    D = jnp.where(on[:, None, None, None], D, jnp.eye(2, dtype=D.dtype))
    L1, L2 = (jnp.where(on[:, None, None, None], L, 0.0) for L in (L1, L2))
    return D, L1, L2, jnp.where(on[:, None, None], grad, 0.0)


def _accept(st: SolverState, static: SolverStatic, prm: SolverParams, slope: Array, alpha: Array, found: Array,
            x: Array, geom: derivatives.Geometry, merit: Array) -> SolverState:
    """Damping / hybrid / inner-stop bookkeeping of one problem after its line search."""
    full = found & (alpha == 1.0)
    damping = jnp.where(found, jnp.where(full, st.damping / 3.0, st.damping * 2.0), st.damping * 10.0)
    fallback = (static.hessian == "hybrid") & st.exact & ~found
    damping = jnp.clip(jnp.where(fallback, st.damping, damping), *DAMPING_RANGE)
    m_new = jnp.where(found, merit, st.merit)
    rtol = prm.inner_rtol
    small = ((st.merit - m_new) <= rtol * jnp.abs(st.merit)) | (-slope <= rtol * jnp.abs(st.merit))
    stuck = ~found & (st.damping >= DAMPING_RANGE[1])
    inner_done = ((found & small) | stuck | ~jnp.isfinite(st.merit)) & ~fallback
    pick = lambda new, old: jnp.where(found, new, old)  # noqa: E731
    new = st._replace(x=pick(x, st.x), geom=jax.tree.map(pick, geom, st.geom), merit=m_new, damping=damping,
                      exact=st.exact & ~fallback, inner_done=inner_done, iterations=st.iterations + 1)
    frozen = st.done | st.inner_done
    return jax.tree.map(lambda old, nw: jnp.where(frozen, old, nw), st, new)


def outer_update(st: SolverState, p: ProblemBatch, prm: SolverParams) -> SolverState:
    """Multiplier / penalty update, best-iterate bookkeeping and convergence test of one problem."""
    planes = derivatives.disc_planes(p)
    f, h, g, active = derivatives.objective_and_constraints(st.x, st.geom, p, planes)
    on_eq = p.eq_mask & terms.step_mask(p)
    viol_eq = jnp.abs(h)
    viol_in = jnp.where(active, jnp.maximum(g, 0.0), 0.0)
    violation = jnp.maximum(jnp.max(viol_eq, initial=0.0), jnp.max(viol_in, initial=0.0))
    feasible = violation <= prm.tol

    lam_eq = jnp.where(on_eq, st.lam_eq + st.mu_eq * h, 0.0)
    lam_in = jnp.where(active, jnp.maximum(0.0, st.lam_in + st.mu_in * g), 0.0)
    small = prm.violation_target * prm.tol
    cap = prm.mu_max
    raise_eq = (viol_eq > small) & (viol_eq > 0.25 * st.viol_eq)
    raise_in = (viol_in > small) & (viol_in > 0.25 * st.viol_in)
    mu_eq = jnp.where(raise_eq, jnp.minimum(st.mu_eq * prm.mu_increase, cap), st.mu_eq)
    mu_in = jnp.where(raise_in, jnp.minimum(st.mu_in * prm.mu_increase, cap), st.mu_in)

    # tiers: 0 = meets the convergence target, 1 = feasible, 2 = infeasible; lower tier wins,
    # then lower cost (tiers 0, 1) or lower violation (tier 2).
    def tier_of(v):
        return jnp.where(v <= small, 0, jnp.where(v <= prm.tol, 1, 2))

    tier, best_tier = tier_of(violation), tier_of(st.best_violation)
    better = (tier < best_tier) | ((tier == best_tier) & jnp.where(tier < 2, f < st.best_cost, violation < st.best_violation))
    pick = lambda new, old: jnp.where(better, new, old)  # noqa: E731

    converged = (violation <= small) & (jnp.abs(f - st.cost) <= prm.cost_rtol * jnp.maximum(jnp.abs(f), 1.0))
    at_cap = jnp.any((viol_eq > prm.tol) & (st.mu_eq >= cap)) | jnp.any((viol_in > prm.tol) & (st.mu_in >= cap))
    previous = jnp.maximum(jnp.max(jnp.where(on_eq, st.viol_eq, 0.0), initial=0.0),
                           jnp.max(jnp.where(active, st.viol_in, 0.0), initial=0.0))
    stalled = ~feasible & at_cap & (violation > 0.9 * previous)

    mult = derivatives.Multipliers(lam_eq, mu_eq, lam_in, mu_in)
    new = st._replace(
        merit=derivatives.merit_value(st.x, st.geom, mult, p, planes),
        lam_eq=lam_eq, mu_eq=mu_eq, lam_in=lam_in, mu_in=mu_in, viol_eq=viol_eq, viol_in=viol_in, cost=f,
        best_x=pick(st.x, st.best_x), best_cost=pick(f, st.best_cost), best_violation=pick(violation, st.best_violation),
        best_lam_eq=pick(lam_eq, st.best_lam_eq), best_lam_in=pick(lam_in, st.best_lam_in),
        done=converged | stalled, converged=converged, outer=st.outer + 1,
        damping=jnp.maximum(st.damping, 1e-6), exact=jnp.ones((), bool),
    )
    return jax.tree.map(lambda old, nw: jnp.where(st.done, old, nw), st, new)
