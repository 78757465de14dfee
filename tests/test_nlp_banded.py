"""Block-tridiagonal Cholesky solve (lgpjax.nlp.banded) vs numpy.linalg.solve on the dense matrix."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lgpjax.nlp import banded
from nlp_merit_point import MeritPoint


@pytest.fixture(autouse=True)
def _x64():
    with jax.enable_x64(True):
        yield


def dense_from_bands(D: np.ndarray, L1: np.ndarray, L2: np.ndarray) -> np.ndarray:
    """Direct dense assembly of the per-step band (independent of bands_to_blocks)."""
    S = D.shape[0]
    H = np.zeros((2 * S, 2 * S))
    for i in range(S):
        H[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = D[i]
        if i >= 1:
            H[2 * i : 2 * i + 2, 2 * i - 2 : 2 * i] = L1[i]
            H[2 * i - 2 : 2 * i, 2 * i : 2 * i + 2] = L1[i].T
        if i >= 2:
            H[2 * i : 2 * i + 2, 2 * i - 4 : 2 * i - 2] = L2[i]
            H[2 * i - 4 : 2 * i - 2, 2 * i : 2 * i + 2] = L2[i].T
    return H


def random_bands(rng: np.random.Generator, S: int, scale: float = 1.0):
    """Bands of sum_s J_s^T J_s over random 3-step windows plus a small diagonal: SPD, pentadiagonal."""
    J = rng.normal(0, scale, (S, 4, 3, 2))
    J[0, :, :2] = 0.0  # window 1 touches x_{-1}, x_0 (fixed)
    J[1, :, 0] = 0.0
    A = np.einsum("iras,irbt->iabst", J, J)
    D = A[:, 2, 2].copy()
    D[:-1] += A[1:, 1, 1]
    D[:-2] += A[2:, 0, 0]
    D += 1e-3 * np.eye(2)
    L1 = A[:, 2, 1].copy()
    L1[:-1] += A[1:, 1, 0]
    L2 = A[:, 2, 0].copy()
    # entries coupling to the fixed start are ignored by the solver: fill them with junk
    L1[0] = rng.normal(size=(2, 2))
    L2[:2] = rng.normal(size=(2, 2, 2))
    return D, L1, L2


@pytest.mark.parametrize("block_size", [2, 4, 8])
def test_blocks_reproduce_the_dense_band(block_size):
    rng = np.random.default_rng(block_size)
    D, L1, L2 = random_bands(rng, 32)
    A, C = banded.bands_to_blocks(jnp.asarray(D), jnp.asarray(L1), jnp.asarray(L2), block_size)
    np.testing.assert_array_equal(banded.blocks_to_dense(A, C), dense_from_bands(D, L1, L2))


@pytest.mark.parametrize("block_size", [2, 4, pytest.param(8, marks=pytest.mark.slow), pytest.param(16, marks=pytest.mark.slow)])
def test_block_cholesky_solve_matches_dense_solve(block_size):
    rng = np.random.default_rng(10 + block_size)
    S = 48
    D, L1, L2 = random_bands(rng, S, scale=rng.uniform(0.1, 10))
    rhs = rng.normal(size=(S, 2))
    z = jax.jit(banded.solve_banded, static_argnums=4)(*(jnp.asarray(a) for a in (D, L1, L2, rhs)), block_size)
    ref = np.linalg.solve(dense_from_bands(D, L1, L2), rhs.ravel())
    np.testing.assert_allclose(np.asarray(z).ravel(), ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())


def test_block_cholesky_under_vmap_matches_dense_solve():
    rng = np.random.default_rng(7)
    bands = [random_bands(rng, 16) for _ in range(3)]
    D, L1, L2 = (np.stack(x) for x in zip(*bands))
    rhs = rng.normal(size=(3, 16, 2))
    z = jax.jit(jax.vmap(lambda d, l1, l2, r: banded.solve_banded(d, l1, l2, r, 2)))(D, L1, L2, rhs)
    for i in range(3):
        ref = np.linalg.solve(dense_from_bands(D[i], L1[i], L2[i]), rhs[i].ravel())
        np.testing.assert_allclose(np.asarray(z[i]).ravel(), ref, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("hessian", ["newton", "gauss_newton"])
def test_real_damped_newton_matrix_solve_matches_dense_solve(hessian):
    """The damped Newton matrix of a real merit (static, windowed and moving discs, holds; padded steps)."""
    point = MeritPoint(0)
    D, L1, L2, grad, _ = point.system(hessian)
    D = D + 1e-4 * np.eye(2)
    z = jax.jit(banded.solve_banded, static_argnums=4)(*(jnp.asarray(a) for a in (D, L1, L2, grad)), 2)
    H = dense_from_bands(D, L1, L2)
    want = np.linalg.solve(H, grad.ravel())
    assert np.linalg.cond(H) > 1e4  # a realistically ill-conditioned matrix
    np.testing.assert_allclose(np.asarray(z).ravel(), want, rtol=1e-7, atol=1e-9 * np.abs(want).max())


def test_block_size_must_divide_steps():
    D = jnp.zeros((10, 2, 2))
    with pytest.raises(ValueError, match="block_size"):
        banded.bands_to_blocks(D, D, D, 4)


def test_unrolled_small_block_cholesky_and_substitutions_match_numpy():
    """chol_unrolled / forward_unrolled / backward_unrolled on blocks with a trailing batch axis vs numpy."""
    rng = np.random.default_rng(21)
    n, N = 6, 5
    G = rng.normal(size=(N, n, n))
    M = G @ np.swapaxes(G, 1, 2) + 0.1 * np.eye(n)  # SPD
    b = rng.normal(size=(N, n))
    Mt, bt = np.moveaxis(M, 0, -1), np.moveaxis(b, 0, -1)  # batch last
    L, inv = jax.jit(banded.chol_unrolled)(jnp.asarray(Mt))
    L = np.moveaxis(np.asarray(L), -1, 0)
    np.testing.assert_allclose(L, np.linalg.cholesky(M), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.moveaxis(np.asarray(inv), -1, 0), 1.0 / np.diagonal(L, axis1=1, axis2=2), rtol=1e-12)
    Lt = jnp.asarray(np.moveaxis(L, 0, -1))
    y = np.moveaxis(np.asarray(banded.forward_unrolled(Lt, inv, jnp.asarray(bt))), -1, 0)
    z = np.moveaxis(np.asarray(banded.backward_unrolled(Lt, inv, jnp.asarray(np.moveaxis(y, 0, -1)))), -1, 0)
    for i in range(N):
        np.testing.assert_allclose(y[i], np.linalg.solve(L[i], b[i]), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(z[i], np.linalg.solve(M[i], b[i]), rtol=1e-9, atol=1e-11)
    # an indefinite block gives NaN (the solver rejects such a step)
    bad = np.diag([1.0, -1.0, 1.0])[:, :, None]
    L_bad, _ = banded.chol_unrolled(jnp.asarray(bad))
    assert np.isnan(np.asarray(L_bad)).any()


@pytest.mark.parametrize("block_size, method", [(2, "scan"), (4, "scan"), (4, "lapack")])
def test_batched_batch_last_solve_matches_dense_solve(block_size, method):
    rng = np.random.default_rng(30 + block_size)
    N, S = 4, 32
    bands = [random_bands(rng, S, scale=rng.uniform(0.1, 10)) for _ in range(N)]
    D, L1, L2 = (np.stack(x) for x in zip(*bands))
    rhs = rng.normal(size=(N, S, 2))
    z = jax.jit(banded.solve_banded_batch, static_argnums=(4, 5))(*(jnp.asarray(a) for a in (D, L1, L2, rhs)), block_size, method)
    for i in range(N):
        ref = np.linalg.solve(dense_from_bands(D[i], L1[i], L2[i]), rhs[i].ravel())
        np.testing.assert_allclose(np.asarray(z[i]).ravel(), ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())


@pytest.mark.parametrize("S, block_size", [(6, 2)])
def test_cyclic_reduction_matches_dense_solve(S, block_size):
    """Block cyclic reduction (3 blocks, padded to 4) vs the dense solve, batched and single."""
    rng = np.random.default_rng(40 + S)
    N = 3
    bands = [random_bands(rng, S, scale=rng.uniform(0.1, 10)) for _ in range(N)]
    D, L1, L2 = (np.stack(x) for x in zip(*bands))
    rhs = rng.normal(size=(N, S, 2))
    z = jax.jit(banded.solve_banded_batch, static_argnums=(4, 5))(
        *(jnp.asarray(a) for a in (D, L1, L2, rhs)), block_size, "cyclic"
    )
    for i in range(N):
        ref = np.linalg.solve(dense_from_bands(D[i], L1[i], L2[i]), rhs[i].ravel())
        np.testing.assert_allclose(np.asarray(z[i]).ravel(), ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())
    one = jax.jit(banded.solve_banded, static_argnums=(4, 5))(*(jnp.asarray(a[0]) for a in (D, L1, L2, rhs)),
                                                              block_size, "cyclic")
    np.testing.assert_allclose(np.asarray(one), np.asarray(z[0]), rtol=1e-12, atol=1e-14)
