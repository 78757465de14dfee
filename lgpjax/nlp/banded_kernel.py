"""A fused banded solve for GPUs: the whole 2x2-block banded Cholesky of a lane in one Pallas kernel.

The Newton matrix is block-pentadiagonal in 2x2 per-step blocks ``D_i`` (diagonal),
``L1_i`` (block (i, i-1)) and ``L2_i`` (block (i, i-2)); ``L1_0``, ``L2_0`` and ``L2_1``
couple to the fixed start and are ignored (the layout of :mod:`lgpjax.nlp.banded`). Its
Cholesky factor has the same band; step by step (``X^{-T}`` = inverse transpose of a
lower-triangular 2x2 block):

    P_i = L2_i F_{i-2}^{-T}                                  (block (i, i-2) of the factor)
    Q_i = (L1_i - P_i Q_{i-1}^T) F_{i-1}^{-T}                 (block (i, i-1))
    F_i F_i^T = D_i - P_i P_i^T - Q_i Q_i^T                   (block (i, i), lower triangular)
    y_i = F_i^{-1} (r_i - P_i y_{i-2} - Q_i y_{i-1})          (forward substitution)
    z_i = F_i^{-T} (y_i - Q_{i+1}^T z_{i+1} - P_{i+2}^T z_{i+2})   (backward, i = S-1 .. 0)

About 80 flops a step and no block larger than 2x2, so a lane keeps its whole recursion in
registers: one program of the kernel handles ``lanes`` problems (the batch is the vector
axis) and walks the ``S`` steps in a loop, reading every band once and writing the factor
once (read back by the backward loop). On a GPU this replaces the ``S / b`` sequential
launches of the scan formulation by one launch. :func:`solve_banded_steps` is the same
recursion as a ``lax.scan`` (any backend; the reference the kernel is tested against, in
Pallas' interpreter on CPU).

Inputs are component planes ``[S, N]`` (steps leading, batch minor): ``d = (d00, d01, d11)``,
``l1 = (a00, a01, a10, a11)``, ``l2 = (b00, b01, b10, b11)`` (``a_rc``: row r of step i, column
c of step i-1), ``r = (r0, r1)``. A non-positive pivot gives NaN (a rejected step), as in
:mod:`lgpjax.nlp.banded`.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from lgpjax.nlp.batch import pow2_at_least

Array = jax.Array


def _solve_lt(b00, b01, b10, b11, f00, f10, f11):
    """``X = B F^{-T}`` for a 2x2 ``B`` and lower-triangular ``F = [[f00, 0], [f10, f11]]``."""
    x00 = b00 / f00
    x10 = b10 / f00
    x01 = (b01 - x00 * f10) / f11
    x11 = (b11 - x10 * f10) / f11
    return x00, x01, x10, x11


def _forward_step(carry, d, a, b, r, first, second):
    """One step of the factorisation and forward substitution (module docstring); ``first``/``second``:
    masks of the couplings to steps ``i-1`` / ``i-2`` (0 at the start)."""
    fm, fmm, qm, ym, ymm = carry  # F_{i-1}, F_{i-2}, Q_{i-1}, y_{i-1}, y_{i-2}
    d00, d01, d11 = d
    a = tuple(first * v for v in a)
    b = tuple(second * v for v in b)
    p00, p01, p10, p11 = _solve_lt(*b, *fmm)
    q00_, q01_, q10_, q11_ = qm
    m00 = a[0] - (p00 * q00_ + p01 * q01_)
    m01 = a[1] - (p00 * q10_ + p01 * q11_)
    m10 = a[2] - (p10 * q00_ + p11 * q01_)
    m11 = a[3] - (p10 * q10_ + p11 * q11_)
    q00, q01, q10, q11 = _solve_lt(m00, m01, m10, m11, *fm)
    s00 = d00 - (p00 * p00 + p01 * p01) - (q00 * q00 + q01 * q01)
    s01 = d01 - (p00 * p10 + p01 * p11) - (q00 * q10 + q01 * q11)
    s11 = d11 - (p10 * p10 + p11 * p11) - (q10 * q10 + q11 * q11)
    f00 = jnp.sqrt(s00)
    f10 = s01 / f00
    f11 = jnp.sqrt(s11 - f10 * f10)
    t0 = r[0] - (p00 * ymm[0] + p01 * ymm[1]) - (q00 * ym[0] + q01 * ym[1])
    t1 = r[1] - (p10 * ymm[0] + p11 * ymm[1]) - (q10 * ym[0] + q11 * ym[1])
    y0 = t0 / f00
    y1 = (t1 - f10 * y0) / f11
    f, q, p, y = (f00, f10, f11), (q00, q01, q10, q11), (p00, p01, p10, p11), (y0, y1)
    return (f, fm, q, y, ym), (f, q, p, y)


def _backward_step(carry, f, y, q_next, p_next2):
    """One step of the backward substitution: ``z_i`` from ``z_{i+1}``, ``z_{i+2}`` (module docstring)."""
    zn, znn = carry
    w0 = y[0] - (q_next[0] * zn[0] + q_next[2] * zn[1]) - (p_next2[0] * znn[0] + p_next2[2] * znn[1])
    w1 = y[1] - (q_next[1] * zn[0] + q_next[3] * zn[1]) - (p_next2[1] * znn[0] + p_next2[3] * znn[1])
    z1 = w1 / f[2]
    z0 = (w0 - f[1] * z1) / f[0]
    return ((z0, z1), zn), (z0, z1)


def _init_carry(shape, dtype):
    zero, one = jnp.zeros(shape, dtype), jnp.ones(shape, dtype)
    eye = (one, zero, one)
    return eye, eye, (zero, zero, zero, zero), (zero, zero), (zero, zero)


def solve_banded_steps(d, l1, l2, r, unroll: int = 1):
    """The recursion of the module docstring as two ``lax.scan`` over steps (planes ``[S, N]``) -> ``(z0, z1)``."""
    S = d[0].shape[0]
    idx = jnp.arange(S)
    first = (idx >= 1).astype(d[0].dtype)
    second = (idx >= 2).astype(d[0].dtype)

    def fwd(carry, xs):
        d_, a_, b_, r_, m1, m2 = xs
        return _forward_step(carry, d_, a_, b_, r_, m1, m2)

    shape = d[0].shape[1:]
    first_b = jnp.broadcast_to(first.reshape((S,) + (1,) * len(shape)), (S,) + shape)
    second_b = jnp.broadcast_to(second.reshape((S,) + (1,) * len(shape)), (S,) + shape)
    _, (f, q, p, y) = jax.lax.scan(fwd, _init_carry(shape, d[0].dtype), (d, l1, l2, r, first_b, second_b), unroll=unroll)
    zero = jnp.zeros((1,) + shape, d[0].dtype)
    q_next = tuple(jnp.concatenate([c[1:], zero]) for c in q)
    p_next2 = tuple(jnp.concatenate([c[2:], zero, zero]) for c in p)

    def bwd(carry, xs):
        f_, y_, qn, pn = xs
        return _backward_step(carry, f_, y_, qn, pn)

    zeros = (jnp.zeros(shape, d[0].dtype),) * 2
    _, z = jax.lax.scan(bwd, (zeros, zeros), (f, y, q_next, p_next2), reverse=True, unroll=unroll)
    return z


def _kernel(*refs, steps: int):
    """Pallas kernel: refs = 13 input planes ``[S, lanes]`` then 2 output planes and 11 factor planes."""
    d00, d01, d11, a00, a01, a10, a11, b00, b01, b10, b11, r0, r1 = refs[:13]
    z0, z1 = refs[13:15]
    f00, f10, f11, q00, q01, q10, q11, p00, p01, p10, p11 = refs[15:]
    lanes = d00.shape[1]
    dtype = d00.dtype

    def fwd(i, carry):
        one = jnp.ones((lanes,), dtype)
        first = jnp.where(i >= 1, one, 0.0 * one)
        second = jnp.where(i >= 2, one, 0.0 * one)
        d = (d00[i, :], d01[i, :], d11[i, :])
        a = (a00[i, :], a01[i, :], a10[i, :], a11[i, :])
        b = (b00[i, :], b01[i, :], b10[i, :], b11[i, :])
        r = (r0[i, :], r1[i, :])
        carry, (f, q, p, y) = _forward_step(carry, d, a, b, r, first, second)
        for ref, v in zip((f00, f10, f11), f):
            ref[i, :] = v
        for ref, v in zip((q00, q01, q10, q11), q):
            ref[i, :] = v
        for ref, v in zip((p00, p01, p10, p11), p):
            ref[i, :] = v
        z0[i, :] = y[0]
        z1[i, :] = y[1]
        return carry

    jax.lax.fori_loop(0, steps, fwd, _init_carry((lanes,), dtype))

    zero = jnp.zeros((lanes,), dtype)

    def bwd(k, carry):
        i = steps - 1 - k
        zn, znn, qn, pn, pnn = carry
        f = (f00[i, :], f10[i, :], f11[i, :])
        y = (z0[i, :], z1[i, :])
        (zi, zn2), _ = _backward_step((zn, znn), f, y, qn, pnn)
        z0[i, :] = zi[0]
        z1[i, :] = zi[1]
        q_i = (q00[i, :], q01[i, :], q10[i, :], q11[i, :])
        p_i = (p00[i, :], p01[i, :], p10[i, :], p11[i, :])
        return zi, zn, q_i, p_i, pn

    zeros4 = (zero, zero, zero, zero)
    jax.lax.fori_loop(0, steps, bwd, ((zero, zero), (zero, zero), zeros4, zeros4, zeros4))


@partial(jax.jit, static_argnames=("lanes", "interpret"))
def solve_banded_kernel(d, l1, l2, r, *, lanes: int = 128, interpret: bool = False):
    """:func:`solve_banded_steps` as one Pallas kernel (GPU; ``interpret=True`` runs it anywhere).

    Planes ``[S, N]``; ``N`` is padded to a multiple of ``lanes`` (identity systems) and
    ``S`` to a power of two (identity steps), as the kernel's blocks need.
    """
    from jax.experimental import pallas as pl

    S, N = d[0].shape
    S2 = pow2_at_least(S)
    N2 = -(-N // lanes) * lanes
    dtype = d[0].dtype

    def pad(x, fill):
        return jnp.pad(x, ((0, S2 - S), (0, N2 - N)), constant_values=fill)

    planes = [pad(d[0], 1.0), pad(d[1], 0.0), pad(d[2], 1.0)]
    planes += [pad(x, 0.0) for x in (*l1, *l2, *r)]
    spec = pl.BlockSpec((S2, lanes), lambda j: (0, j))
    out_shape = [jax.ShapeDtypeStruct((S2, N2), dtype)] * 13
    outs = pl.pallas_call(
        partial(_kernel, steps=S2),
        out_shape=out_shape,
        grid=(N2 // lanes,),
        in_specs=[spec] * 13,
        out_specs=[spec] * 13,
        interpret=interpret,
    )(*planes)
    return outs[0][:S, :N], outs[1][:S, :N]


def bands_to_planes(D: Array, L1: Array, L2: Array, rhs: Array):
    """Batch-first bands (``[N, S, 2, 2]``, rhs ``[N, S, 2]``) -> component planes ``[S, N]``."""
    t = lambda x: jnp.swapaxes(x, 0, 1)  # noqa: E731
    d = (t(D[..., 0, 0]), t(0.5 * (D[..., 0, 1] + D[..., 1, 0])), t(D[..., 1, 1]))
    l1 = tuple(t(L1[..., i, j]) for i in (0, 1) for j in (0, 1))
    l2 = tuple(t(L2[..., i, j]) for i in (0, 1) for j in (0, 1))
    return d, l1, l2, (t(rhs[..., 0]), t(rhs[..., 1]))


def solve_banded_batch_steps(D: Array, L1: Array, L2: Array, rhs: Array, method: str = "kernel",
                             interpret: bool = False, unroll: int = 1) -> Array:
    """Solve a batch of banded systems (``[N, S, 2, 2]`` bands, rhs ``[N, S, 2]``) -> ``[N, S, 2]``.

    ``method``: ``"kernel"`` (:func:`solve_banded_kernel`) or ``"steps"`` (:func:`solve_banded_steps`).
    """
    d, l1, l2, r = bands_to_planes(D, L1, L2, rhs)
    if method == "kernel":
        z0, z1 = solve_banded_kernel(d, l1, l2, r, interpret=interpret)
    else:
        z0, z1 = solve_banded_steps(d, l1, l2, r, unroll)
    return jnp.stack([z0.T, z1.T], axis=-1)
