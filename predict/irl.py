"""Tabular maximum-entropy inverse reinforcement learning with a finite horizon (jitted).

The convention, exactly (``H`` the horizon, ``P[s, a, s']`` the transitions, ``r[s]`` the
state reward, invalid actions masked out)::

    V_H(s)       = 0
    Q_t(s, a)    = r(s) + sum_s' P[s, a, s'] V_{t+1}(s')        (-inf where action_mask[s, a] is False)
    V_t(s)       = logsumexp_a Q_t(s, a)
    pi_t(a | s)  = exp(Q_t(s, a) - V_t(s))
    D_0          = p0
    D_{t+1}(s')  = sum_{s, a} D_t(s) pi_t(a | s) P[s, a, s']
    visitation   = sum_{t=0}^{H-1} D_t

With a linear reward ``r = F theta`` (``F [S, K]`` state features) the log-likelihood of
demonstrations ``LL(theta) = sum_demos sum_{t<H} log pi_t(a_t | s_t)`` has the gradient

    dLL / dtheta = sum_demos sum_{t<H} F(s_t)  -  N F^T visitation        (p0 = the demos' start states)

for deterministic transitions (the symbolic task domain); :func:`maxent_irl` ascends it with an
optax optimiser. The backward recursion and the forward visitation are ``lax.scan`` loops over
the horizon; one compilation per (shapes, horizon).

Transitions are either a dense ``float [S, A, S]`` array or, for a deterministic MDP, an
``int [S, A]`` successor table ``next`` (``P[s, a, s'] = 1`` iff ``s' = next[s, a]``), which
holds the same MDP in ``S A`` instead of ``S^2 A`` numbers. Every function accepts both.
Every state needs at least one valid action (else ``V = -inf`` there); padded states of a
batch are given a valid self-loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import optax

from predict.errors import PredictError


def _is_successor_table(P) -> bool:
    return jnp.issubdtype(jnp.asarray(P).dtype, jnp.integer)


def _n_actions(P) -> int:
    return int(P.shape[-1] if _is_successor_table(P) else P.shape[-2])


def expected_next(P: jax.Array, values: jax.Array) -> jax.Array:
    """``sum_s' P[s, a, s'] values[s']``: ``[S, A]`` for a dense ``P [S, A, S]`` or a successor table ``[S, A]``."""
    if _is_successor_table(P):
        return values[P]
    return jnp.einsum("sap,p->sa", P, values)


def push_forward(P: jax.Array, mass: jax.Array) -> jax.Array:
    """``sum_{s, a} mass[s, a] P[s, a, s']``: the next-state distribution ``[S]`` of state-action mass ``[S, A]``."""
    if _is_successor_table(P):
        return jnp.zeros(mass.shape[0], mass.dtype).at[P.reshape(-1)].add(mass.reshape(-1))
    return jnp.einsum("sa,sap->p", mass, P)


def _check_mask(action_mask) -> None:
    """On concrete input: every state has a valid action (else V would be -inf)."""
    if action_mask is None or isinstance(action_mask, jax.core.Tracer):
        return
    mask = np.asarray(action_mask)
    empty = np.flatnonzero(~mask.any(axis=-1).reshape(-1))
    if empty.size:
        raise PredictError(f"action_mask: state {int(empty[0])} has no valid action "
                           f"({empty.size} such states); give it a self-loop")


@partial(jax.jit, static_argnames=("horizon",))
def _soft_value_iteration(P, r, horizon: int, action_mask):
    n_actions = _n_actions(P)
    mask = jnp.ones((r.shape[0], n_actions), bool) if action_mask is None else action_mask

    def backward(v_next, _):
        q = r[:, None] + expected_next(P, v_next)
        q = jnp.where(mask, q, -jnp.inf)
        v = jax.nn.logsumexp(q, axis=1)
        pi = jnp.where(mask, jnp.exp(q - v[:, None]), 0.0)
        return v, (v, q, pi)

    v_end = jnp.zeros_like(r)
    _, (v, q, pi) = jax.lax.scan(backward, v_end, None, length=horizon, reverse=True)
    return jnp.concatenate([v, v_end[None]], axis=0), q, pi


def soft_value_iteration(P: jax.Array, r: jax.Array, horizon: int,
                         action_mask: jax.Array | None = None) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Finite-horizon soft value iteration (the module's convention).

    Args:
      P: transitions, ``float [S, A, S]`` or an ``int [S, A]`` successor table.
      r: state reward ``[S]``.
      horizon: ``H`` (static).
      action_mask: ``bool [S, A]``, False = invalid (``Q = -inf``, ``pi = 0``); None = all valid.

    Returns:
      ``(V [H + 1, S], Q [H, S, A], pi [H, S, A])``, time first; ``V[H] = 0``.
    """
    if horizon < 1:
        raise PredictError(f"horizon must be >= 1, got {horizon}")
    _check_mask(action_mask)
    return _soft_value_iteration(P, jnp.asarray(r), int(horizon), action_mask)


@jax.jit
def _state_visitation(P, pi, p0):
    def forward(d, pi_t):
        return push_forward(P, d[:, None] * pi_t), d

    _, D = jax.lax.scan(forward, p0, pi)
    return D


def state_visitation(P: jax.Array, pi: jax.Array, p0: jax.Array) -> jax.Array:
    """State distributions ``D [H, S]`` under the policy ``pi [H, S, A]`` from ``p0 [S]``: ``D_0 = p0``,
    ``D_{t+1}(s') = sum_{s, a} D_t(s) pi_t(a | s) P[s, a, s']``; ``D.sum(0)`` is the expected visitation."""
    return _state_visitation(P, pi, jnp.asarray(p0, dtype=pi.dtype))


def demo_log_likelihood(theta: jax.Array, P: jax.Array, features: jax.Array, demo_states: jax.Array,
                        demo_actions: jax.Array, horizon: int,
                        action_mask: jax.Array | None = None) -> jax.Array:
    """``sum_demos sum_{t<H} log pi_t(a_t | s_t)`` under ``r = features @ theta``.

    Args:
      theta: reward weights ``[K]``; features ``[S, K]``.
      demo_states, demo_actions: ``int [N, H]``: the state at step t and the action taken there.
    """
    _, _, pi = _soft_value_iteration(P, features @ theta, int(horizon), action_mask)
    t = jnp.arange(horizon)[None, :]
    return jnp.sum(jnp.log(pi[t, demo_states, demo_actions]))


@dataclass(frozen=True)
class IRLProblem:
    """Demonstrations in one or several MDPs sharing a horizon (one batch of :func:`maxent_irl_problems`).

    Attributes:
      P: ``[M, S, A, S]`` float or ``[M, S, A]`` int successor tables (M MDPs padded to S states).
      features: ``[M, S, K]``.
      demos: ``int [M, N, H]``: state indices ``s_0 .. s_{H-1}`` of up to N demos per MDP.
      horizon: ``H``.
      action_mask: ``bool [M, S, A]`` or None.
      demo_weights: ``[M, N]``, 1 for a real demo, 0 for padding; None = all real.
      start_step: ``int [M, N]``: demo n of MDP m has the shorter horizon ``H - start_step[m, n]`` and is
        placed at steps ``start_step .. H - 1`` of the common horizon. Exact, because the
        finite-horizon soft values and policy depend only on the number of steps left:
        ``pi^(H - o)_t = pi^(H)_{t + o}``. Its ``demos`` row holds its ``H - o`` states first, then
        anything (ignored). None = all 0.
    """

    P: np.ndarray
    features: np.ndarray
    demos: np.ndarray
    horizon: int
    action_mask: np.ndarray | None = None
    demo_weights: np.ndarray | None = None
    start_step: np.ndarray | None = None

    def arrays(self, dtype) -> dict:
        M, N = self.demos.shape[:2]
        if self.demos.shape[2] != self.horizon:
            raise PredictError(f"demos have {self.demos.shape[2]} steps, horizon is {self.horizon}")
        weights = np.ones((M, N)) if self.demo_weights is None else np.asarray(self.demo_weights, float)
        mask = (np.ones(self.features.shape[:2] + (_n_actions(self.P[0]),), bool)
                if self.action_mask is None else np.asarray(self.action_mask, bool))
        _check_mask(mask)
        start = np.zeros((M, N), np.int64) if self.start_step is None else np.asarray(self.start_step, np.int64)
        if start.shape != (M, N) or np.any(start < 0) or np.any(start >= self.horizon):
            raise PredictError(f"start_step must be [{M}, {N}] integers in [0, {self.horizon}), got {start.tolist()}")
        return {
            "P": jnp.asarray(self.P) if _is_successor_table(self.P) else jnp.asarray(self.P, dtype),
            "features": jnp.asarray(self.features, dtype),
            "demos": jnp.asarray(self.demos, jnp.int32),
            "weights": jnp.asarray(weights, dtype),
            "mask": jnp.asarray(mask),
            "start": jnp.asarray(start, jnp.int32),
        }


@partial(jax.jit, static_argnames=("horizon",))
def _group_gradient(theta, data, horizon: int):
    """Summed over the group's MDPs and demos: (weighted empirical feature counts, F^T expected visitation).

    The expected visitation of all demos of one MDP is one forward pass (it is linear in the start
    distribution): every demo injects its weight at its start state at its start step.
    """

    def one(P, F, demos, weights, mask, start):
        _, _, pi = _soft_value_iteration(P, F @ theta, horizon, mask)
        S = F.shape[0]
        inject = jnp.zeros((horizon, S), F.dtype).at[start, demos[:, 0]].add(weights)  # [H, S]

        def forward(d, inputs):
            inject_t, pi_t = inputs
            d = d + inject_t
            return push_forward(P, d[:, None] * pi_t), d

        _, D = jax.lax.scan(forward, jnp.zeros(S, F.dtype), (inject, pi))
        expected = F.T @ D.sum(0)
        counted = (jnp.arange(horizon)[None, :] < horizon - start[:, None]).astype(F.dtype)  # [N, H]
        empirical = jnp.einsum("n,nh,nhk->k", weights, counted, F[demos])
        return empirical, expected

    empirical, expected = jax.vmap(one)(data["P"], data["features"], data["demos"], data["weights"], data["mask"],
                                        data["start"])
    return empirical.sum(0), expected.sum(0)


def irl_gradient(theta: jax.Array, problems: Sequence[IRLProblem], *, dtype=jnp.float32) -> jax.Array:
    """``sum over demos of dLL/dtheta`` (empirical minus expected feature counts) over ``problems``."""
    total = 0.0
    for problem in problems:
        emp, exp = _group_gradient(jnp.asarray(theta, dtype), problem.arrays(dtype), problem.horizon)
        total = total + (emp - exp)
    return total


_DEFAULT_OPTIMIZER = optax.inject_hyperparams(optax.adam)(learning_rate=0.05)


@partial(jax.jit, static_argnames=("horizons", "steps", "optimizer"))
def _optimise(theta0, groups, horizons, steps, optimizer, learning_rate, l2, n_demos):
    state = optimizer.init(theta0)
    if isinstance(state, optax.InjectHyperparamsState):
        state.hyperparams["learning_rate"] = learning_rate

    def step(carry, _):
        theta, state = carry
        grad = 0.0
        for data, horizon in zip(groups, horizons):
            emp, exp = _group_gradient(theta, data, horizon)
            grad = grad + (emp - exp)
        # minimise  -LL / N + l2 / 2 ||theta||^2
        loss_grad = -grad / n_demos + l2 * theta
        updates, state = optimizer.update(loss_grad, state, theta)
        return (optax.apply_updates(theta, updates), state), jnp.linalg.norm(loss_grad)

    (theta, _), grad_norms = jax.lax.scan(step, (theta0, state), None, length=steps)
    return theta, grad_norms


def maxent_irl_problems(problems: Sequence[IRLProblem], *, steps: int = 300, learning_rate: float = 0.05,
                        l2: float = 0.0, optimizer: optax.GradientTransformation | None = None,
                        theta0: np.ndarray | None = None, dtype=jnp.float32,
                        return_gradient_norms: bool = False):
    """Reward weights maximising ``LL / N - l2 / 2 ||theta||^2`` over all demos of ``problems``.

    One jitted ``lax.scan`` of ``steps`` optimiser steps; each step runs the soft value iteration
    and the visitation of every MDP (vmapped within a problem, problems of different horizons
    in sequence). ``optimizer`` defaults to Adam with ``learning_rate``.

    Returns:
      ``theta [K]`` (numpy), plus the gradient norm per step if ``return_gradient_norms``.
    """
    if not problems:
        raise PredictError("maxent_irl: no demonstrations")
    groups = tuple(p.arrays(dtype) for p in problems)
    horizons = tuple(int(p.horizon) for p in problems)
    K = groups[0]["features"].shape[-1]
    n_demos = float(sum(float(g["weights"].sum()) for g in groups))
    if n_demos <= 0:
        raise PredictError("maxent_irl: every demonstration has weight 0")
    theta0 = jnp.zeros(K, dtype) if theta0 is None else jnp.asarray(theta0, dtype)
    opt = _DEFAULT_OPTIMIZER if optimizer is None else optimizer
    theta, norms = _optimise(theta0, groups, horizons, int(steps), opt, jnp.asarray(learning_rate, dtype),
                             jnp.asarray(l2, dtype), jnp.asarray(n_demos, dtype))
    theta = np.asarray(theta)
    return (theta, np.asarray(norms)) if return_gradient_norms else theta


def maxent_irl(P: jax.Array, features: jax.Array, demos: jax.Array, horizon: int, *,
               action_mask: jax.Array | None = None, steps: int = 300, learning_rate: float = 0.05,
               l2: float = 0.0, optimizer: optax.GradientTransformation | None = None,
               theta0: np.ndarray | None = None, dtype=jnp.float32) -> np.ndarray:
    """MaxEnt IRL in one MDP: reward weights ``theta [K]`` with ``r = features @ theta``.

    Args:
      P: ``float [S, A, S]`` or ``int [S, A]`` successor table.
      features: ``[S, K]``.
      demos: ``int [N, H]`` visited states ``s_0 .. s_{H-1}``; ``p0`` is their empirical start distribution.
      horizon: ``H``.
      action_mask: ``bool [S, A]`` or None.
      steps, learning_rate, l2, optimizer, theta0, dtype: see :func:`maxent_irl_problems`.
    """
    demos = np.asarray(demos)
    if demos.ndim != 2 or demos.shape[1] != horizon:
        raise PredictError(f"demos must have shape [N, {horizon}], got {list(demos.shape)}")
    problem = IRLProblem(
        P=np.asarray(P)[None], features=np.asarray(features)[None], demos=demos[None], horizon=int(horizon),
        action_mask=None if action_mask is None else np.asarray(action_mask)[None],
    )
    return maxent_irl_problems([problem], steps=steps, learning_rate=learning_rate, l2=l2,
                               optimizer=optimizer, theta0=theta0, dtype=dtype)
