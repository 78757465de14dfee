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

The small-block Cholesky and triangular solves are unrolled over the static block size
(:func:`chol_unrolled`, :func:`forward_unrolled`, :func:`backward_unrolled`: elementwise
ops only, no LAPACK custom calls), with matrix indices leading and batch axes trailing:
:func:`solve_banded_batch` lays a batch out as ``[nb, n, n, N]`` so the problems are the
vector lanes of every op and a scan step is a few fused kernels. Small inner products are
summed in a fixed left-to-right order (:func:`_ordered_sum`), so a problem's result does
not depend on the batch it is solved in. Measured on the 2-core CPU (S = 512, float64):
``b = 2`` is fastest (0.3-0.45 ms for one problem, 4.3-6.7 ms for 64); ``b = 4``
0.4-0.6 / 12.7-15 ms.

:func:`solve_block_tridiagonal_cyclic` (``method="cyclic"``) is a block cyclic reduction:
``log2(nb)`` levels instead of ``nb`` sequential steps, for GPUs. On this CPU it is slower
(2.5 ms for one problem at ``b = 2``) and slow to compile (~18 s at ``b = 2``, ~50 s at
``b = 4``), so ``"scan"`` is the default; it is untimed on GPU so far.
The code is dtype-generic; the precision choice (float64 on CPU, float32 on GPU) is the
solver's (see :mod:`lgpjax.nlp.solver`), whose float32 path is tested.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from lgpjax.nlp.batch import pow2_at_least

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


def _bcast(v: Array, ndim: int) -> Array:
    """``v [n, *B]`` -> ``[n, 1, ..., 1, *B]`` with ``ndim`` axes in all (aligns a column with ``[n, *R, *B]``)."""
    return v.reshape(v.shape[:1] + (1,) * (ndim - v.ndim) + v.shape[1:])


def _ordered_sum(terms: list) -> Array:
    """Left-to-right sum of a list of arrays (a fixed order, so results do not depend on the batch layout)."""
    total = terms[0]
    for t in terms[1:]:
        total = total + t
    return total


def chol_unrolled(M: Array) -> tuple[Array, Array]:
    """Cholesky ``M = L L^T`` of small SPD blocks ``M [n, n, *B]``, unrolled over the static ``n``.

    Matrix indices lead and any batch axes ``*B`` trail, so the batch is the vector lane:
    each of the ``n`` rank-1 updates is one elementwise op over ``[n, n, *B]`` (no
    per-matrix LAPACK call; XLA fuses them). Returns ``(L, inv_diag)``, ``L [n, n, *B]``
    lower-triangular and ``inv_diag = 1 / diag(L)`` ``[n, *B]``. A non-positive pivot
    (indefinite ``M``) yields NaN, which the solver treats as a rejected step.
    """
    n = M.shape[0]
    rows = _bcast(jnp.arange(n), M.ndim - 1)
    cols, inv = [], []
    for k in range(n):
        ik = 1.0 / jnp.sqrt(M[k, k])
        col = jnp.where(rows >= k, M[:, k] * ik[None], 0.0)  # column k of L: [n, *B]
        cols.append(col)
        inv.append(ik)
        if k + 1 < n:
            M = M - col[:, None] * col[None, :]
    return jnp.stack(cols, axis=1), jnp.stack(inv, axis=0)


def forward_unrolled(L: Array, inv_diag: Array, B: Array) -> Array:
    """``L^{-1} B`` for lower-triangular ``L [n, n, *Bt]`` and ``B [n, *R, *Bt]`` (unrolled columns)."""
    n = L.shape[0]
    out = []
    for k in range(n):
        yk = B[k] * inv_diag[k]
        out.append(yk)
        if k + 1 < n:
            B = B - _bcast(L[:, k], B.ndim) * yk[None]
    return jnp.stack(out, axis=0)


def backward_unrolled(L: Array, inv_diag: Array, y: Array) -> Array:
    """``L^{-T} y`` for lower-triangular ``L [n, n, *Bt]`` and ``y [n, *Bt]`` (unrolled, last row first)."""
    n = L.shape[0]
    z = [None] * n
    for k in reversed(range(n)):
        acc = y[k]
        for j in range(k + 1, n):
            acc = acc - L[j, k] * z[j]
        z[k] = acc * inv_diag[k]
    return jnp.stack(z, axis=0)


def cholesky_forward(A: Array, C: Array, rhs: Array, unroll: int = 1) -> tuple[Array, Array, Array, Array]:
    """Block Cholesky factorisation fused with the forward substitution (one ``lax.scan``).

    Args:
      A, C: ``[nb, n, n, *B]`` block-tridiagonal SPD matrices (``*B``: optional trailing batch axes).
      rhs: ``[nb, n, *B]``.
      unroll: ``lax.scan`` unroll factor.

    Returns:
      ``(L, inv_diag, W, y)``: diagonal factors ``L [nb, n, n, *B]`` (lower) with the
      reciprocals of their diagonals ``inv_diag [nb, n, *B]``, sub-diagonal factors
      ``W_j = C_j L_{j-1}^{-T}`` ``[nb, n, n, *B]`` and ``y = L^{-1} rhs`` ``[nb, n, *B]``.
    """
    n = A.shape[1]
    batch = A.shape[3:]

    def step(carry, blocks):
        L_prev, inv_prev, y_prev = carry
        A_j, C_j, r_j = blocks
        W_j = jnp.swapaxes(forward_unrolled(L_prev, inv_prev, jnp.swapaxes(C_j, 0, 1)), 0, 1)
        S_j = A_j - _ordered_sum([W_j[:, None, k] * W_j[None, :, k] for k in range(n)])
        L_j, inv_j = chol_unrolled(S_j)
        y_j = forward_unrolled(L_j, inv_j, r_j - _ordered_sum([W_j[:, k] * y_prev[k][None] for k in range(n)]))
        return (L_j, inv_j, y_j), (L_j, inv_j, W_j, y_j)

    eye = jnp.broadcast_to(jnp.eye(n, dtype=A.dtype).reshape((n, n) + (1,) * len(batch)), (n, n) + batch)
    init = (eye, jnp.ones((n,) + batch, A.dtype), jnp.zeros((n,) + batch, A.dtype))
    with jax.named_scope("factorisation"):
        _, (L, inv, W, y) = jax.lax.scan(step, init, (A, C, rhs), unroll=unroll)
    return L, inv, W, y


def backward(L: Array, inv_diag: Array, W: Array, y: Array, unroll: int = 1) -> Array:
    """Backward substitution ``z = L^{-T} y`` of the block factor (a reverse ``lax.scan``)."""
    W_next = jnp.concatenate([W[1:], jnp.zeros_like(W[:1])], axis=0)

    def step(z_next, blocks):
        L_j, inv_j, Wn_j, y_j = blocks
        z_j = backward_unrolled(L_j, inv_j, y_j - _ordered_sum([Wn_j[k] * z_next[k][None] for k in range(z_next.shape[0])]))
        return z_j, z_j

    with jax.named_scope("back_substitution"):
        _, z = jax.lax.scan(step, jnp.zeros_like(y[0]), (L, inv_diag, W_next, y), reverse=True, unroll=unroll)
    return z


def solve_block_tridiagonal(A: Array, C: Array, rhs: Array, unroll: int = 1) -> Array:
    """Solve ``M z = rhs`` for SPD block-tridiagonal ``M = (A, C)``: ``A, C [nb, n, n, *B]``, ``rhs``/result ``[nb, n, *B]``."""
    L, inv, W, y = cholesky_forward(A, C, rhs, unroll)
    return backward(L, inv, W, y, unroll)


def _lapack_one(A: Array, C: Array, rhs: Array) -> Array:
    """Block Cholesky scan of one system (``A, C [nb, n, n]``, ``rhs [nb, n]``) with the LAPACK /
    cuSOLVER kernels (``jnp.linalg.cholesky``, ``solve_triangular``) on each block: the
    solver's original formulation, kept as ``method="lapack"`` for comparison on GPU."""
    from jax.scipy.linalg import solve_triangular

    n = A.shape[-1]

    def fwd(carry, blocks):
        L_prev, y_prev = carry
        A_j, C_j, r_j = blocks
        W_j = solve_triangular(L_prev, C_j.T, lower=True).T
        L_j = jnp.linalg.cholesky(A_j - W_j @ W_j.T)
        y_j = solve_triangular(L_j, r_j - W_j @ y_prev, lower=True)
        return (L_j, y_j), (L_j, W_j, y_j)

    _, (L, W, y) = jax.lax.scan(fwd, (jnp.eye(n, dtype=A.dtype), jnp.zeros((n,), A.dtype)), (A, C, rhs))
    W_next = jnp.concatenate([W[1:], jnp.zeros_like(W[:1])], axis=0)

    def bwd(z_next, blocks):
        L_j, Wn_j, y_j = blocks
        z_j = solve_triangular(L_j, y_j - Wn_j.T @ z_next, lower=True, trans=1)
        return z_j, z_j

    _, z = jax.lax.scan(bwd, jnp.zeros((n,), y.dtype), (L, W_next, y), reverse=True)
    return z


def solve_block_tridiagonal_lapack(A: Array, C: Array, rhs: Array, unroll: int = 1) -> Array:
    """:func:`solve_block_tridiagonal` with per-block LAPACK / cuSOLVER calls (``vmap`` over ``*B``)."""
    batch = A.shape[3:]
    if not batch:
        return _lapack_one(A, C, rhs)
    nb, n = A.shape[:2]
    N = int(np.prod(batch))
    A2, C2 = (jnp.moveaxis(m.reshape(nb, n, n, N), -1, 0) for m in (A, C))
    r2 = jnp.moveaxis(rhs.reshape(nb, n, N), -1, 0)
    z = jax.vmap(_lapack_one)(A2, C2, r2)
    return jnp.moveaxis(z, 0, -1).reshape((nb, n) + batch)


def _solver(method: str, unroll: int = 1):
    if method == "scan":
        return lambda A, C, r: solve_block_tridiagonal(A, C, r, unroll)
    if method == "cyclic":
        return solve_block_tridiagonal_cyclic
    if method == "lapack":
        return solve_block_tridiagonal_lapack
    raise ValueError(f"method must be 'scan', 'cyclic' or 'lapack', got {method!r}")


def solve_banded(D: Array, L1: Array, L2: Array, rhs: Array, block_size: int, method: str = "scan") -> Array:
    """Solve one per-step banded SPD system (bands ``[S, 2, 2]``, ``rhs [S, 2]``) -> ``[S, 2]``.

    ``method``: ``"scan"`` (sequential block Cholesky, unrolled blocks), ``"cyclic"``
    (cyclic reduction) or ``"lapack"`` (sequential, per-block LAPACK / cuSOLVER calls).
    """
    A, C = bands_to_blocks(D, L1, L2, block_size)
    S = rhs.shape[0]
    z = _solver(method)(A, C, rhs.reshape(S // block_size, 2 * block_size))
    return z.reshape(S, 2)


def solve_banded_batch(D: Array, L1: Array, L2: Array, rhs: Array, block_size: int, method: str = "scan",
                       unroll: int = 1) -> Array:
    """:func:`solve_banded` for a batch (leading axis ``N``: bands ``[N, S, 2, 2]``, ``rhs [N, S, 2]``).

    The blocks are laid out batch-last (``[nb, n, n, N]``) so that every elementwise op
    of the unrolled block formulas runs over the batch as contiguous vector lanes.
    """
    N, S = rhs.shape[:2]
    nb, n = S // block_size, 2 * block_size
    A, C = jax.vmap(lambda d, l1, l2: bands_to_blocks(d, l1, l2, block_size))(D, L1, L2)
    A, C = (jnp.moveaxis(m, 0, -1) for m in (A, C))  # [nb, n, n, N]
    r = jnp.moveaxis(rhs.reshape(N, nb, n), 0, -1)  # [nb, n, N]
    z = _solver(method, unroll)(A, C, r)
    return jnp.moveaxis(z, -1, 0).reshape(N, S, 2)


# --- cyclic reduction (log-depth) ------------------------------------------------------------


def _mm(P: Array, Q: Array) -> Array:
    """Block products ``P Q`` of ``[n, k, ...]`` x ``[k, m, ...]`` (matrix indices lead; fixed-order sums)."""
    return _ordered_sum([P[:, k][:, None] * Q[k][None, :] for k in range(P.shape[1])])


def _mv(P: Array, v: Array) -> Array:
    """Block matrix-vector products ``P v`` of ``[n, k, ...]`` x ``[k, ...]``."""
    return _ordered_sum([P[:, k] * v[k][None] for k in range(P.shape[1])])


def _prev(X: Array, axis: int) -> Array:
    """``out[m] = X[m - 1]`` along ``axis`` (zero at ``m = 0``)."""
    pad = jnp.zeros_like(jax.lax.slice_in_dim(X, 0, 1, axis=axis))
    return jnp.concatenate([pad, jax.lax.slice_in_dim(X, 0, X.shape[axis] - 1, axis=axis)], axis=axis)


def _next(X: Array, axis: int) -> Array:
    """``out[m] = X[m + 1]`` along ``axis`` (zero at the end)."""
    pad = jnp.zeros_like(jax.lax.slice_in_dim(X, 0, 1, axis=axis))
    return jnp.concatenate([jax.lax.slice_in_dim(X, 1, X.shape[axis], axis=axis), pad], axis=axis)


def _cyclic(A: Array, C: Array, r: Array) -> Array:
    """Cyclic reduction on ``A, C [n, n, nb, *B]``, ``r [n, nb, *B]`` (``nb`` a power of two)."""
    n, nb = A.shape[0], A.shape[2]
    if nb == 1:
        L, inv = chol_unrolled(A)
        return backward_unrolled(L, inv, forward_unrolled(L, inv, r))
    Ae, Ao = A[:, :, 0::2], A[:, :, 1::2]
    Ce, Co = C[:, :, 0::2], C[:, :, 1::2]
    re, ro = r[:, 0::2], r[:, 1::2]
    # odd block i = 2m+1 couples to even 2m (C_o[m]) and 2m+2 (C_e[m+1]^T)
    Cn_t = jnp.swapaxes(_next(Ce, 2), 0, 1)  # [n, n, mh, *B]
    rhs = jnp.concatenate([Co, Cn_t, ro[:, None]], axis=1)  # [n, 2n+1, mh, *B]
    L, inv = chol_unrolled(Ao)
    sol = backward_unrolled(L, inv, forward_unrolled(L, inv, rhs))
    X, Y, u = sol[:, :n], sol[:, n : 2 * n], sol[:, 2 * n]
    Ct_o = jnp.swapaxes(Co, 0, 1)
    Yp, Xp, up = _prev(Y, 2), _prev(X, 2), _prev(u, 1)
    A_red = Ae - _mm(Ce, Yp) - _mm(Ct_o, X)
    C_red = -_mm(Ce, Xp)
    r_red = re - _mv(Ce, up) - _mv(Ct_o, u)
    xe = _cyclic(A_red, C_red, r_red)  # [n, mh, *B]
    xo = u - _mv(X, xe) - _mv(Y, _next(xe, 1))
    return jnp.stack([xe, xo], axis=2).reshape((n, nb) + xe.shape[2:])


def solve_block_tridiagonal_cyclic(A: Array, C: Array, rhs: Array) -> Array:
    """:func:`solve_block_tridiagonal` by block cyclic reduction: ``log2(nb)`` levels instead of ``nb`` steps.

    Level by level, the odd blocks are eliminated (one batched small-block Cholesky per
    level, vectorised over the blocks and the batch); the reduced system of the even
    blocks is again SPD block-tridiagonal (Schur complement):
    ``A'_m = A_{2m} - C_{2m} A_{2m-1}^{-1} C_{2m-1}^T - C_{2m+1}^T A_{2m+1}^{-1} C_{2m+1}``,
    ``C'_m = -C_{2m} A_{2m-1}^{-1} C_{2m-1}``; the odd unknowns follow by back-substitution.
    About twice the flops of the sequential scan, but no sequential loop: the setting for
    GPUs and for single problems on CPU. ``nb`` is padded to a power of two with identity
    blocks. Shapes as in :func:`solve_block_tridiagonal`.
    """
    nb = A.shape[0]
    size = pow2_at_least(nb)
    if size != nb:
        n = A.shape[1]
        eye = jnp.broadcast_to(jnp.eye(n, dtype=A.dtype).reshape((1, n, n) + (1,) * (A.ndim - 3)),
                               (size - nb,) + A.shape[1:])
        A = jnp.concatenate([A, eye], axis=0)
        C = jnp.concatenate([C, jnp.zeros((size - nb,) + C.shape[1:], C.dtype)], axis=0)
        rhs = jnp.concatenate([rhs, jnp.zeros((size - nb,) + rhs.shape[1:], rhs.dtype)], axis=0)
    At, Ct = jnp.moveaxis(A, 0, 2), jnp.moveaxis(C, 0, 2)  # [n, n, nb, *B]
    with jax.named_scope("cyclic_reduction"):
        z = _cyclic(At, Ct, jnp.moveaxis(rhs, 0, 1))
    return jnp.moveaxis(z, 1, 0)[:nb]
