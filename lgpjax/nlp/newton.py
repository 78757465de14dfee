"""One damped Newton step and one augmented-Lagrangian update (per problem, and for a batch).

For one problem the inner loop minimises the merit

    m(x) = f(x) + sum_s mu'_s/2 (h_s + lam'_s/mu'_s)^2 + sum_s mu_s/2 max(0, g_s + lam_s/mu_s)^2

(the augmented Lagrangian up to a constant; PHR inequalities ``g = margin - d <= 0``) by
damped Newton steps ``(H + damping diag(H)) dx = -grad m`` with the banded Hessian model
of :mod:`lgpjax.nlp.derivatives`. Line search: the full step is taken when it passes the
Armijo test ``m(x + a dx) <= m(x) + 1e-4 a grad.dx``; otherwise the best passing candidate
of ``1/2, 1/4, ...``. The damping falls after a full step and rises after a short or
rejected one. In the hybrid Hessian mode the first outer iteration uses the projected blocks
(the initial path may cross discs: strongly indefinite) and every later one starts with the
exact blocks; a rejected exact step (an indefinite matrix: the Cholesky gives NaN) switches
to the projected blocks for the rest of that outer iteration. (Never retrying after a
rejection was measured to need about 1.5x more Newton steps: exact steps converge faster.)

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

from lgpjax.nlp import banded, derivatives, terms
from lgpjax.nlp.batch import ProblemBatch
from lgpjax.nlp.options import SolverParams, SolverStatic

Array = jax.Array

ARMIJO = 1e-4
DAMPING_RANGE = (1e-12, 1e8)


class SolverState(NamedTuple):
    """Per-problem iteration state (leading batch axis outside vmap)."""

    x: Array  # [S, 2] current iterate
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


def multipliers(st: SolverState) -> derivatives.Multipliers:
    """The multipliers and penalties of a state."""
    return derivatives.Multipliers(st.lam_eq, st.mu_eq, st.lam_in, st.mu_in)


def init_state(p: ProblemBatch, prm: SolverParams) -> SolverState:
    """The state at ``p.init`` with the warm-start multipliers ``p.lam_eq0``, ``p.lam_in0`` (0 when cold)."""
    dtype = p.init.dtype
    S = p.init.shape[0]
    inf = jnp.asarray(jnp.inf, dtype)
    return SolverState(
        x=p.init, lam_eq=p.lam_eq0, mu_eq=jnp.full((S,), prm.mu_init_eq, dtype), lam_in=p.lam_in0,
        mu_in=jnp.full((S,), prm.mu_init, dtype),
        damping=jnp.asarray(prm.damping_init, dtype), exact=jnp.zeros((), bool),
        viol_eq=jnp.full((S,), jnp.inf, dtype), viol_in=jnp.full((S,), jnp.inf, dtype),
        cost=terms.cost(p.init, p), best_x=p.init, best_cost=inf, best_violation=inf,
        best_lam_eq=p.lam_eq0, best_lam_in=p.lam_in0,
        inner_done=jnp.zeros((), bool), done=jnp.zeros((), bool), converged=jnp.zeros((), bool),
        iterations=jnp.zeros((), jnp.int32), outer=jnp.zeros((), jnp.int32), inner=jnp.zeros((), jnp.int32),
    )


def damped_system(st: SolverState, p: ProblemBatch, static: SolverStatic):
    """``(D + damping (diag D + floor), L1, L2, grad, m)`` of one problem."""
    D, L1, L2, grad, m0 = derivatives.newton_system(st.x, multipliers(st), p, static.hessian, st.exact)
    eye = jnp.eye(2, dtype=D.dtype)
    diag = jnp.diagonal(D, axis1=1, axis2=2)  # [S, 2]
    floor = 1e-9 * (jnp.max(diag) + 1.0)
    return D + st.damping * (diag[:, :, None] * eye + floor * eye), L1, L2, grad, m0


def armijo_ok(merits: Array, m0: Array, slope: Array, alphas: Array) -> Array:
    """The Armijo test ``m(a) <= m0 + ARMIJO a slope`` (finite merits, descent direction) per candidate."""
    return jnp.isfinite(merits) & (merits <= m0 + ARMIJO * alphas * slope) & (slope < 0)


def accept_step(st: SolverState, static: SolverStatic, prm: SolverParams, dx: Array, grad: Array, m0: Array,
                merits: Array) -> SolverState:
    """Step choice from the candidate merits ``[L]`` and the damping / hybrid / inner-stop bookkeeping."""
    slope = jnp.sum(grad * dx)
    alphas = 0.5 ** jnp.arange(static.line_search_steps, dtype=st.x.dtype)
    ok = armijo_ok(merits, m0, slope, alphas)
    pick = jnp.where(ok[0], 0, jnp.argmin(jnp.where(ok, merits, jnp.inf)))
    accepted = jnp.any(ok)
    m_new = jnp.where(accepted, merits[pick], m0)
    x_new = jnp.where(accepted, st.x + alphas[pick] * dx, st.x)

    damping = jnp.where(accepted, jnp.where(pick == 0, st.damping / 3.0, st.damping * 2.0), st.damping * 10.0)
    fallback = (static.hessian == "hybrid") & st.exact & ~accepted
    damping = jnp.clip(jnp.where(fallback, st.damping, damping), *DAMPING_RANGE)
    rtol = prm.inner_rtol
    small = ((m0 - m_new) <= rtol * jnp.abs(m0)) | (-slope <= rtol * jnp.abs(m0))
    stuck = ~accepted & (st.damping >= DAMPING_RANGE[1])
    inner_done = ((accepted & small) | stuck | ~jnp.isfinite(m0)) & ~fallback

    frozen = st.done | st.inner_done
    new = st._replace(x=x_new, damping=damping, exact=st.exact & ~fallback, inner_done=inner_done,
                      iterations=st.iterations + 1)
    return jax.tree.map(lambda old, nw: jnp.where(frozen, old, nw), st, new)


def newton_step_batch(st: SolverState, batch: ProblemBatch, static: SolverStatic, prm: SolverParams) -> SolverState:
    """One damped Newton step of every problem of a batch (no-op for problems that are done).

    Assembly and line search are ``vmap``ped per problem; the banded solve runs on the
    whole batch at once, batch-last (:func:`lgpjax.nlp.banded.solve_banded_batch`). The
    shorter line-search candidates are evaluated (all at once, behind a batch-level
    ``lax.cond``) only when some running problem's full step fails the Armijo test.
    """
    with jax.named_scope("assembly"):
        D, L1, L2, grad, m0 = jax.vmap(lambda s, p: damped_system(s, p, static))(st, batch)
    with jax.named_scope("linear_solve"):
        dx = -banded.solve_banded_batch(D, L1, L2, grad, static.block_size, static.linear_solver, static.scan_unroll)
    dtype = st.x.dtype
    alphas = 0.5 ** jnp.arange(static.line_search_steps, dtype=dtype)
    along = jax.vmap(lambda s, p, d, a: derivatives.merit_along(s.x, d, a, multipliers(s), p), in_axes=(0, 0, 0, None))
    with jax.named_scope("line_search"):
        full = along(st, batch, dx, alphas[:1])  # [N, 1]
        slope = jnp.sum(grad * dx, axis=(1, 2))
        ok_full = armijo_ok(full[:, 0], m0, slope, alphas[0])
        if static.line_search_steps > 1:
            need = jnp.any(~ok_full & ~st.done & ~st.inner_done)
            rest = jax.lax.cond(
                need,
                lambda: along(st, batch, dx, alphas[1:]),
                lambda: jnp.full((dx.shape[0], static.line_search_steps - 1), jnp.inf, dtype),
            )
            merits = jnp.concatenate([full, rest], axis=1)
        else:
            merits = full
    return jax.vmap(lambda s, d, g, m, ms: accept_step(s, static, prm, d, g, m, ms))(st, dx, grad, m0, merits)


def outer_update(st: SolverState, p: ProblemBatch, prm: SolverParams) -> SolverState:
    """Multiplier / penalty update, best-iterate bookkeeping and convergence test of one problem."""
    h = terms.equality_residuals(st.x, p)
    g, active = terms.inequality_residuals(st.x, p)
    on_eq = p.eq_mask & terms.step_mask(p)
    viol_eq = jnp.abs(h)
    viol_in = jnp.where(active, jnp.maximum(g, 0.0), 0.0)
    violation = jnp.maximum(jnp.max(viol_eq, initial=0.0), jnp.max(viol_in, initial=0.0))
    f = terms.cost(st.x, p)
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

    new = st._replace(
        lam_eq=lam_eq, mu_eq=mu_eq, lam_in=lam_in, mu_in=mu_in, viol_eq=viol_eq, viol_in=viol_in, cost=f,
        best_x=pick(st.x, st.best_x), best_cost=pick(f, st.best_cost), best_violation=pick(violation, st.best_violation),
        best_lam_eq=pick(lam_eq, st.best_lam_eq), best_lam_in=pick(lam_in, st.best_lam_in),
        done=converged | stalled, converged=converged, outer=st.outer + 1,
        damping=jnp.maximum(st.damping, 1e-6), exact=jnp.ones((), bool),
    )
    return jax.tree.map(lambda old, nw: jnp.where(st.done, old, nw), st, new)
