"""Banded symmetric systems in time: per-step bands -> block-tridiagonal Cholesky solve.

The Gauss-Newton matrix of a trajectory with terms that touch at most three
consecutive steps is block-pentadiagonal in 2x2 per-step blocks:

* ``D [S, 2, 2]``: diagonal block of step ``i`` (0-based);
* ``L1 [S, 2, 2]``: block (i, i-1) (``L1[0]`` couples to the fixed start and is ignored);
* ``L2 [S, 2, 2]``: block (i, i-2) (``L2[0]``, ``L2[1]`` are ignored).

Grouping ``b >= 2`` consecutive steps into one block of size ``n = 2b`` makes it
block-*tridiagonal* with ``S / b`` blocks: diagonal blocks ``A [nb, n, n]`` and
sub-diagonal blocks ``C [nb, n, n]`` (``C[j]`` = rows of block j, columns of block
j-1; ``C[0] = 0``). It is factored by the block Cholesky recursion, a ``lax.scan``
over blocks:

    W_j = C_j L_{j-1}^{-T},   L_j L_j^T = A_j - W_j W_j^T,

and solved by forward (``y_j = L_j^{-1}(r_j - W_j y_{j-1})``) and backward
(``z_j = L_j^{-T}(y_j - W_{j+1}^T z_{j+1})``) substitution scans. Cost O(S b^2)
flops with ``S / b`` sequential steps (larger ``b`` = fewer sequential steps, the GPU
setting). Nothing here is dense in ``S``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import solve_triangular

Array = jax.Array


def _shift_patterns(b: int) -> tuple[np.ndarray, ...]:
    """Static 0/1 matrices placing per-step bands into (diagonal, sub-diagonal) blocks of b steps."""
    p = np.arange(b)[:, None]
    q = np.arange(b)[None, :]
    eye = (p == q).astype(np.float64)
    in1 = (p - q == 1).astype(np.float64)  # (p, q) with q = p-1 inside the block
    in2 = (p - q == 2).astype(np.float64)
    out1 = (p + b - q == 1).astype(np.float64)  # q = p-1 in the previous block
    out2 = (p + b - q == 2).astype(np.float64)
    return eye, in1, in2, out1, out2


def bands_to_blocks(D: Array, L1: Array, L2: Array, block_size: int) -> tuple[Array, Array]:
    """Regroup per-step bands into block-tridiagonal form.

    Args:
      D, L1, L2: ``[S, 2, 2]`` bands (see module docstring); ``S`` a multiple of ``block_size``.
      block_size: steps per block ``b >= 2``.

    Returns:
      ``(A, C)``, each ``[S / b, 2b, 2b]``; ``A`` symmetric, ``C[0] = 0``.
    """
    b = block_size
    S = D.shape[0]
    if b < 2 or S % b:
        raise ValueError(f"block_size must be >= 2 and divide the padded steps {S}, got {b}")
    nb = S // b
    eye, in1, in2, out1, out2 = (jnp.asarray(m, D.dtype) for m in _shift_patterns(b))
    Db, L1b, L2b = (m.reshape(nb, b, 2, 2) for m in (D, L1, L2))

    def place(pattern, blocks):  # [b, b] x [nb, b, 2, 2] -> [nb, b, 2, b, 2] (row step p carries the block)
        return jnp.einsum("pq,jpac->jpaqc", pattern, blocks)

    lower = place(in1, L1b) + place(in2, L2b)
    A = place(eye, Db) + lower + jnp.swapaxes(jnp.swapaxes(lower, 1, 3), 2, 4)
    C = place(out1, L1b) + place(out2, L2b)
    A = A.reshape(nb, 2 * b, 2 * b)
    C = C.reshape(nb, 2 * b, 2 * b).at[0].set(0.0)
    return A, C


def blocks_to_dense(A: Array, C: Array) -> np.ndarray:
    """Dense ``[S*2, S*2]`` matrix of a block-tridiagonal ``(A, C)`` (numpy; for tests only)."""
    A, C = np.asarray(A), np.asarray(C)
    nb, n, _ = A.shape
    M = np.zeros((nb * n, nb * n), dtype=A.dtype)
    for j in range(nb):
        M[j * n : (j + 1) * n, j * n : (j + 1) * n] = A[j]
        if j > 0:
            M[j * n : (j + 1) * n, (j - 1) * n : j * n] = C[j]
            M[(j - 1) * n : j * n, j * n : (j + 1) * n] = C[j].T
    return M


def cholesky_forward(A: Array, C: Array, rhs: Array) -> tuple[Array, Array, Array]:
    """Block Cholesky factorisation fused with the forward substitution (one ``lax.scan``).

    Args:
      A, C: ``[nb, n, n]`` block-tridiagonal SPD matrix.
      rhs: ``[nb, n]``.

    Returns:
      ``(L, W, y)``: diagonal factors ``L [nb, n, n]`` (lower), sub-diagonal factors
      ``W [nb, n, n]`` and ``y = L^{-1} rhs`` ``[nb, n]``.
    """
    n = A.shape[-1]

    def step(carry, blocks):
        L_prev, y_prev = carry
        A_j, C_j, r_j = blocks
        W_j = solve_triangular(L_prev, C_j.T, lower=True).T  # C_j L_prev^{-T}
        L_j = jnp.linalg.cholesky(A_j - W_j @ W_j.T)
        y_j = solve_triangular(L_j, r_j - W_j @ y_prev, lower=True)
        return (L_j, y_j), (L_j, W_j, y_j)

    init = (jnp.eye(n, dtype=A.dtype), jnp.zeros((n,), A.dtype))
    with jax.named_scope("factorisation"):
        _, (L, W, y) = jax.lax.scan(step, init, (A, C, rhs))
    return L, W, y


def backward(L: Array, W: Array, y: Array) -> Array:
    """Backward substitution ``z = L^{-T} y`` of the block factor (a reverse ``lax.scan``)."""
    n = L.shape[-1]
    W_next = jnp.concatenate([W[1:], jnp.zeros((1, n, n), W.dtype)], axis=0)

    def step(z_next, blocks):
        L_j, Wn_j, y_j = blocks
        z_j = solve_triangular(L_j, y_j - Wn_j.T @ z_next, lower=True, trans=1)
        return z_j, z_j

    with jax.named_scope("back_substitution"):
        _, z = jax.lax.scan(step, jnp.zeros((n,), y.dtype), (L, W_next, y), reverse=True)
    return z


def solve_block_tridiagonal(A: Array, C: Array, rhs: Array) -> Array:
    """Solve ``M z = rhs`` for the SPD block-tridiagonal ``M = (A, C)``; ``rhs``/result ``[nb, n]``."""
    L, W, y = cholesky_forward(A, C, rhs)
    return backward(L, W, y)


def solve_banded(D: Array, L1: Array, L2: Array, rhs: Array, block_size: int) -> Array:
    """Solve the per-step banded SPD system (bands ``[S, 2, 2]``, ``rhs [S, 2]``) -> ``[S, 2]``."""
    A, C = bands_to_blocks(D, L1, L2, block_size)
    S = rhs.shape[0]
    z = solve_block_tridiagonal(A, C, rhs.reshape(S // block_size, 2 * block_size))
    return z.reshape(S, 2)
