"""MaxEnt IRL numerics against a plain numpy reference, the gradient identity against jax.grad, and fitting."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from predict.errors import PredictError
from predict.irl import (
    IRLProblem,
    demo_log_likelihood,
    irl_gradient,
    maxent_irl,
    maxent_irl_problems,
    soft_value_iteration,
    state_visitation,
)


def _reference(P, r, H, mask, p0):
    """The convention written out with loops (float64)."""
    S, A, _ = P.shape
    V = np.zeros((H + 1, S))
    Q = np.zeros((H, S, A))
    pi = np.zeros((H, S, A))
    for t in range(H - 1, -1, -1):
        for s in range(S):
            for a in range(A):
                Q[t, s, a] = r[s] + sum(P[s, a, s2] * V[t + 1, s2] for s2 in range(S)) if mask[s, a] else -np.inf
            m = max(Q[t, s, a] for a in range(A) if mask[s, a])
            V[t, s] = m + np.log(sum(np.exp(Q[t, s, a] - m) for a in range(A) if mask[s, a]))
            for a in range(A):
                pi[t, s, a] = np.exp(Q[t, s, a] - V[t, s]) if mask[s, a] else 0.0
    D = np.zeros((H, S))
    D[0] = p0
    for t in range(H - 1):
        for s in range(S):
            for a in range(A):
                for s2 in range(S):
                    D[t + 1, s2] += D[t, s] * pi[t, s, a] * P[s, a, s2]
    return V, Q, pi, D


def _random_mdp(rng, S=6, A=3, deterministic=False):
    if deterministic:
        succ = rng.integers(0, S, (S, A))
        P = np.zeros((S, A, S))
        P[np.arange(S)[:, None], np.arange(A)[None, :], succ] = 1.0
    else:
        succ = None
        P = rng.random((S, A, S)) ** 3
        P /= P.sum(-1, keepdims=True)
    mask = rng.random((S, A)) < 0.7
    mask[np.arange(S), rng.integers(0, A, S)] = True  # every state keeps a valid action
    return P, succ, mask


@pytest.fixture(autouse=True)
def _x64():
    with jax.enable_x64(True):
        yield


def test_soft_value_iteration_and_visitation_match_the_numpy_reference():
    rng = np.random.default_rng(0)
    P, _, mask = _random_mdp(rng)
    r = rng.normal(size=P.shape[0])
    p0 = rng.random(P.shape[0])
    p0 /= p0.sum()
    H = 5
    V, Q, pi = soft_value_iteration(jnp.asarray(P), jnp.asarray(r), H, jnp.asarray(mask))
    D = state_visitation(jnp.asarray(P), pi, jnp.asarray(p0))
    V_ref, Q_ref, pi_ref, D_ref = _reference(P, r, H, mask, p0)
    assert V.shape == (H + 1, 6) and Q.shape == (H, 6, 3) and pi.shape == (H, 6, 3) and D.shape == (H, 6)
    np.testing.assert_allclose(V, V_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.where(mask, Q, 0.0), np.where(mask, Q_ref, 0.0), rtol=1e-12, atol=1e-12)
    assert np.all(np.isneginf(np.asarray(Q)[:, ~mask]))
    np.testing.assert_allclose(pi, pi_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(D, D_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(pi).sum(-1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(D).sum(-1), 1.0, rtol=1e-12)


def test_successor_table_is_the_same_mdp_as_its_dense_transitions():
    rng = np.random.default_rng(1)
    P, succ, mask = _random_mdp(rng, S=7, A=4, deterministic=True)
    r = rng.normal(size=7)
    dense = soft_value_iteration(jnp.asarray(P), jnp.asarray(r), 6, jnp.asarray(mask))
    table = soft_value_iteration(jnp.asarray(succ), jnp.asarray(r), 6, jnp.asarray(mask))
    for a, b in zip(dense, table):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    p0 = np.eye(7)[2]
    np.testing.assert_allclose(state_visitation(jnp.asarray(P), dense[2], p0),
                               state_visitation(jnp.asarray(succ), table[2], p0), atol=1e-12)


def test_log_likelihood_gradient_is_empirical_minus_expected_feature_counts():
    rng = np.random.default_rng(2)
    S, A, K, H, N = 8, 3, 4, 6, 5
    _, succ, mask = _random_mdp(rng, S, A, deterministic=True)
    F = rng.normal(size=(S, K))
    theta = rng.normal(size=K)
    _, _, pi = soft_value_iteration(jnp.asarray(succ), jnp.asarray(F @ theta), H, jnp.asarray(mask))
    states = np.zeros((N, H), np.int64)
    actions = np.zeros((N, H), np.int64)
    for n in range(N):
        s = int(rng.integers(S))
        for t in range(H):
            a = int(rng.choice(A, p=np.asarray(pi[t, s])))
            states[n, t], actions[n, t] = s, a
            s = int(succ[s, a])
    theta_eval = rng.normal(size=K)
    auto = jax.grad(demo_log_likelihood)(jnp.asarray(theta_eval), jnp.asarray(succ), jnp.asarray(F),
                                         jnp.asarray(states), jnp.asarray(actions), H, jnp.asarray(mask))
    problem = IRLProblem(succ[None], F[None], states[None], H, mask[None])
    identity = irl_gradient(theta_eval, [problem], dtype=jnp.float64)
    # by hand as well: empirical counts minus N F^T sum_t D_t with p0 the demos' start distribution
    _, _, pi_e = soft_value_iteration(jnp.asarray(succ), jnp.asarray(F @ theta_eval), H, jnp.asarray(mask))
    p0 = np.bincount(states[:, 0], minlength=S) / N
    D = np.asarray(state_visitation(jnp.asarray(succ), pi_e, p0))
    by_hand = F[states].sum((0, 1)) - N * F.T @ D.sum(0)
    np.testing.assert_allclose(auto, by_hand, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(identity, by_hand, rtol=1e-9, atol=1e-9)


def test_maxent_irl_reaches_a_stationary_point_at_least_as_likely_as_the_true_reward():
    rng = np.random.default_rng(3)
    S, A, K, H, N = 10, 3, 3, 5, 300
    _, succ, mask = _random_mdp(rng, S, A, deterministic=True)
    F = rng.normal(size=(S, K))
    true = np.array([1.5, -1.0, 0.5])
    _, _, pi = soft_value_iteration(jnp.asarray(succ), jnp.asarray(F @ true), H, jnp.asarray(mask))
    pi = np.asarray(pi)
    states = np.zeros((N, H), np.int64)
    actions = np.zeros((N, H), np.int64)
    for n in range(N):
        s = int(rng.integers(S))
        for t in range(H):
            a = int(rng.choice(A, p=pi[t, s] / pi[t, s].sum()))
            states[n, t], actions[n, t] = s, a
            s = int(succ[s, a])
    theta = maxent_irl(succ, F, states, H, action_mask=mask, steps=600, learning_rate=0.1, dtype=jnp.float64)
    def ll(th):
        return float(demo_log_likelihood(jnp.asarray(th), jnp.asarray(succ), jnp.asarray(F),
                                         jnp.asarray(states), jnp.asarray(actions), H, jnp.asarray(mask)))

    assert ll(theta) >= ll(true) - 1e-6  # the maximum-likelihood estimate
    assert ll(theta) > ll(np.zeros(K)) + 10.0
    problem = IRLProblem(succ[None], F[None], states[None], H, mask[None])
    assert np.linalg.norm(irl_gradient(theta, [problem], dtype=jnp.float64)) / N < 1e-3
    np.testing.assert_allclose(theta, true, atol=0.5)  # 300 demos pin the reward down roughly


def test_batched_problems_sum_their_gradients_and_do_not_recompile():
    rng = np.random.default_rng(4)
    S, A, K, H = 6, 3, 2, 4
    probs = []
    for _ in range(2):
        _, succ, mask = _random_mdp(rng, S, A, deterministic=True)
        probs.append((succ, rng.normal(size=(S, K)), rng.integers(0, S, (3, H)), mask))
    stacked = IRLProblem(np.stack([p[0] for p in probs]), np.stack([p[1] for p in probs]),
                         np.stack([p[2] for p in probs]), H, np.stack([p[3] for p in probs]))
    theta = rng.normal(size=K)
    total = irl_gradient(theta, [stacked], dtype=jnp.float64)
    parts = sum(irl_gradient(theta, [IRLProblem(p[0][None], p[1][None], p[2][None], H, p[3][None])],
                             dtype=jnp.float64) for p in probs)
    np.testing.assert_allclose(total, parts, rtol=1e-10)
    from predict import irl

    maxent_irl_problems([stacked], steps=5, dtype=jnp.float64)
    size = irl._optimise._cache_size()
    maxent_irl_problems([stacked], steps=5, learning_rate=0.2, l2=0.1, dtype=jnp.float64)
    assert irl._optimise._cache_size() == size


def test_a_state_without_valid_actions_is_an_error():
    P = np.zeros((2, 2, 2))
    P[:, :, 0] = 1.0
    mask = np.array([[True, False], [False, False]])
    with pytest.raises(PredictError, match="state 1 has no valid action"):
        soft_value_iteration(P, np.zeros(2), 3, mask)
    with pytest.raises(PredictError, match="horizon"):
        soft_value_iteration(P, np.zeros(2), 0)


def test_a_shorter_demo_placed_late_in_a_longer_horizon_has_its_own_gradient():
    rng = np.random.default_rng(5)
    S, A, K = 7, 3, 3
    _, succ, mask = _random_mdp(rng, S, A, deterministic=True)
    F = rng.normal(size=(S, K))
    theta = rng.normal(size=K)
    h, H = 4, 7
    demo = rng.integers(0, S, (1, h))
    own = irl_gradient(theta, [IRLProblem(succ[None], F[None], demo[None], h, mask[None])], dtype=jnp.float64)
    padded = np.zeros((1, 1, H), np.int64)
    padded[0, 0, :h] = demo[0]
    padded[0, 0, h:] = 3  # ignored
    shifted = irl_gradient(theta, [IRLProblem(succ[None], F[None], padded, H, mask[None], None, np.array([[H - h]]))],
                           dtype=jnp.float64)
    np.testing.assert_allclose(shifted, own, rtol=1e-10, atol=1e-12)
    # and the policy with h steps left is the tail of the longer one
    _, _, pi_h = soft_value_iteration(succ, F @ theta, h, mask)
    _, _, pi_H = soft_value_iteration(succ, F @ theta, H, mask)
    np.testing.assert_allclose(pi_H[H - h:], pi_h, rtol=1e-12, atol=1e-14)
