"""The fused banded solve (lgpjax.nlp.banded_kernel) against a dense numpy solve."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lgpjax.nlp import banded_kernel
from test_nlp_banded import dense_from_bands


def random_banded(rng: np.random.Generator, N: int, S: int):
    """Random SPD block-pentadiagonal systems: bands [N, S, 2, 2] and rhs [N, S, 2] (dominant diagonal)."""
    L1 = rng.normal(size=(N, S, 2, 2))
    L2 = rng.normal(size=(N, S, 2, 2))
    L1[:, 0] = 7.0  # couplings to the fixed start: must be ignored
    L2[:, :2] = -5.0
    A = rng.normal(size=(N, S, 2, 2))
    D = A @ np.swapaxes(A, -1, -2) + 12.0 * np.eye(2)
    return D, L1, L2, rng.normal(size=(N, S, 2))


def dense_solve(D, L1, L2, r) -> np.ndarray:
    S = D.shape[0]
    return np.linalg.solve(dense_from_bands(D, L1, L2), r.reshape(-1)).reshape(S, 2)


@pytest.mark.parametrize("method", ["steps", "kernel"])
@pytest.mark.parametrize("N, S", [(3, 13), (5, 64)])
def test_banded_solve_matches_dense_solve(method, N, S):
    rng = np.random.default_rng(N * 100 + S)
    D, L1, L2, r = random_banded(rng, N, S)
    with jax.enable_x64(True):
        z = banded_kernel.solve_banded_batch_steps(*(jnp.asarray(a) for a in (D, L1, L2, r)), method, interpret=True)
    for k in range(N):
        np.testing.assert_allclose(np.asarray(z[k]), dense_solve(D[k], L1[k], L2[k], r[k]), rtol=1e-10, atol=1e-10)


def test_indefinite_system_gives_nan_not_a_wrong_answer():
    rng = np.random.default_rng(1)
    D, L1, L2, r = random_banded(rng, 2, 9)
    D[1, 4] = -np.eye(2)  # indefinite
    with jax.enable_x64(True):
        z = banded_kernel.solve_banded_batch_steps(*(jnp.asarray(a) for a in (D, L1, L2, r)), "steps")
    assert np.all(np.isfinite(np.asarray(z[0]))) and np.any(np.isnan(np.asarray(z[1])))
