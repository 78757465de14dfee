"""Closed-form derivatives of the augmented-Lagrangian merit (lgpjax.nlp.derivatives) vs independent references.

* value and gradient of ``newton_system`` vs the numpy merit (``nlp_reference.merit``) and its
  central finite differences, and vs ``jax.grad`` of ``derivatives.merit``;
* ``"exact"`` bands vs the dense ``jax.hessian`` of ``derivatives.merit`` (nothing beyond the band);
* ``"gauss_newton"`` bands vs ``2 J^T J`` of the numpy residuals (finite-difference Jacobian)
  plus the constraint outer products; ``"gauss_newton"`` / ``"newton"`` positive semi-definite;
* ``merit_along`` vs ``merit`` at ``x + a dx``.

The problems have static, windowed and moving (also windowed) discs, holds and ``x_prev``,
padded to more steps / discs than they use.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import nlp_reference as ref
from lgpjax.nlp import Bucket
from lgpjax.nlp import derivatives
from nlp_merit_point import BUCKET, MeritPoint, dense_from_bands

MODES = ("exact", "newton", "gauss_newton", "hybrid")


@pytest.fixture(autouse=True)
def _x64():
    with jax.enable_x64(True):
        yield


_merit = jax.jit(derivatives.merit)
_grad = jax.jit(jax.grad(derivatives.merit))
_hess = jax.jit(jax.hessian(derivatives.merit))
_along = jax.jit(derivatives.merit_along)


@pytest.fixture(scope="module", params=[0, 1])
def case(request):
    with jax.enable_x64(True):
        return MeritPoint(request.param)


@pytest.fixture(scope="module")
def inside_case():
    with jax.enable_x64(True):
        return MeritPoint(5, inside=True)


def test_value_and_gradient_match_numpy_finite_differences_and_autodiff(case):
    T = case.T
    D, L1, L2, grad, value = case.system("exact")
    x_free = np.asarray(case.x)[:T]
    assert value == pytest.approx(case.numpy_merit(x_free), rel=1e-11)
    assert float(_merit(case.x, case.mult, case.p)) == pytest.approx(value, rel=1e-12)
    fd = np.zeros((T, 2))
    h = 1e-6
    for i in range(T):
        for j in range(2):
            e = np.zeros((T, 2))
            e[i, j] = h
            fd[i, j] = (case.numpy_merit(x_free + e) - case.numpy_merit(x_free - e)) / (2 * h)
    scale = np.abs(fd).max()
    np.testing.assert_allclose(grad[:T], fd, rtol=1e-5, atol=1e-6 * scale)
    np.testing.assert_allclose(grad[:T], np.asarray(_grad(case.x, case.mult, case.p))[:T], rtol=1e-10,
                               atol=1e-10 * scale)
    np.testing.assert_array_equal(grad[T:], 0.0)  # padded steps are frozen
    for mode in MODES:  # the gradient and value do not depend on the Hessian model
        _, _, _, g2, v2 = case.system(mode)
        np.testing.assert_allclose(g2, grad, rtol=1e-13, atol=1e-13 * scale)
        assert v2 == pytest.approx(value, rel=1e-13)


def test_exact_bands_are_the_dense_hessian_and_nothing_lies_beyond_the_band(case):
    T, S = case.T, case.S
    D, L1, L2, _, _ = case.system("exact")
    H = np.asarray(_hess(case.x, case.mult, case.p)).reshape(2 * S, 2 * S)
    scale = np.abs(H).max()
    np.testing.assert_allclose(dense_from_bands(D, L1, L2, T), H[: 2 * T, : 2 * T], rtol=1e-9, atol=1e-11 * scale)
    blocks = np.abs(H).reshape(S, 2, S, 2).max(axis=(1, 3))
    i, j = np.indices((S, S))
    assert np.all(blocks[np.abs(i - j) > 2] == 0.0)
    assert np.all(blocks[T:, :] == 0.0) and np.all(blocks[:, T:] == 0.0)  # the merit ignores padded steps
    np.testing.assert_array_equal(D[T:], np.broadcast_to(np.eye(2), (S - T, 2, 2)))  # frozen: identity
    np.testing.assert_array_equal(L1[T:], 0.0)
    np.testing.assert_array_equal(L2[T:], 0.0)


def _numpy_residuals(case: MeritPoint, x_free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(r, c)``: the cost residuals (``f = |r|^2``: acceleration, velocity, isometric obstacle term) and
    the active constraint residuals scaled by ``sqrt(mu)`` (``sqrt(mu) (margin - d)`` where ``g + lam/mu > 0``,
    ``sqrt(mu') h``)."""
    p = case.problem
    traj = np.vstack([np.asarray(p.x0)[None], x_free])
    T, dt, w = p.T, p.dt, p.weights
    x_prev = np.asarray(p.x0 if p.x_prev is None else p.x_prev)
    ext = np.vstack([x_prev[None], traj])
    r = []
    for t in range(T):
        r.extend(np.sqrt(w.acceleration * dt) / dt**2 * (ext[t + 2] - 2 * ext[t + 1] + ext[t]))
        r.extend(np.sqrt(w.velocity * dt) / dt * (traj[t + 1] - traj[t]))
        d = ref.soft_distance(p, traj[t], t)
        if d is not None:
            r.extend(np.sqrt(w.obstacle * dt) * np.exp(-0.5 * w.alpha * d) * (traj[t + 1] - traj[t]) / dt)
    c_point = np.asarray(case.x)[:T]
    g_at = ref.inequalities(p, np.vstack([np.asarray(p.x0)[None], c_point]))
    c = []
    for s, g in ref.inequalities(p, traj).items():
        if g_at[s] + case.lam_in[s - 1] / case.mu_in[s - 1] > 0:  # active set of the evaluation point
            c.append(np.sqrt(case.mu_in[s - 1]) * g)
    for s, h in ref.equalities(p, traj).items():
        c.append(np.sqrt(case.mu_eq[s - 1]) * h)
    return np.asarray(r), np.asarray(c)


def test_gauss_newton_bands_are_the_residual_jacobian_product(case):
    T = case.T
    D, L1, L2, _, _ = case.system("gauss_newton")
    x_free = np.asarray(case.x)[:T]
    h = 1e-6
    r0, c0 = _numpy_residuals(case, x_free)
    Jr, Jc = np.zeros((r0.size, 2 * T)), np.zeros((c0.size, 2 * T))
    for k in range(2 * T):
        e = np.zeros(2 * T)
        e[k] = h
        rp, cp = _numpy_residuals(case, x_free + e.reshape(T, 2))
        rm, cm = _numpy_residuals(case, x_free - e.reshape(T, 2))
        Jr[:, k], Jc[:, k] = (rp - rm) / (2 * h), (cp - cm) / (2 * h)
    want = 2.0 * Jr.T @ Jr + Jc.T @ Jc
    np.testing.assert_allclose(dense_from_bands(D, L1, L2, T), want, rtol=1e-6, atol=1e-7 * np.abs(want).max())


@pytest.mark.parametrize("mode", ["gauss_newton", "newton"])
def test_gauss_newton_and_newton_models_are_positive_semidefinite(mode, inside_case, case):
    D, L1, L2, _, _ = inside_case.system("exact")
    exact_eigs = np.linalg.eigvalsh(dense_from_bands(D, L1, L2, inside_case.T))
    assert exact_eigs.min() < -1e-3 * exact_eigs.max()  # the exact Hessian is indefinite here: a real test
    for c in (inside_case, case):
        D, L1, L2, _, _ = c.system(mode)
        eigs = np.linalg.eigvalsh(dense_from_bands(D, L1, L2, c.T))
        assert eigs.min() >= -1e-10 * eigs.max(), (mode, eigs.min(), eigs.max())


def test_newton_model_keeps_the_gauss_newton_couplings_and_hybrid_switches_between_the_models(inside_case):
    gn, newton, exact = (inside_case.system(m) for m in ("gauss_newton", "newton", "exact"))
    np.testing.assert_allclose(newton[1], gn[1], rtol=1e-13, atol=1e-12)  # L1: isometric Gauss-Newton in both
    np.testing.assert_allclose(newton[2], gn[2], rtol=1e-13, atol=1e-12)
    for flag, model in ((True, exact), (False, newton)):
        hybrid = inside_case.system("hybrid", flag)
        for a, b in zip(hybrid[:3], model[:3]):
            np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-12 * np.abs(b).max())


def test_merit_along_is_the_merit_at_each_step_length(case):
    rng = np.random.default_rng(11)
    dx = np.zeros((case.S, 2))
    dx[: case.T] = rng.normal(0, 0.05, (case.T, 2))
    alphas = jnp.asarray([1.0, 0.5, 0.25, 0.125, 1.0 / 16, 0.0])
    along = np.asarray(_along(case.x, jnp.asarray(dx), alphas, case.mult, case.p))
    for a, m in zip(np.asarray(alphas), along):
        x_a = np.asarray(case.x)[: case.T] + a * dx[: case.T]
        assert m == pytest.approx(case.numpy_merit(x_a), rel=1e-11), a
        assert m == pytest.approx(float(_merit(case.x + a * jnp.asarray(dx), case.mult, case.p)), rel=1e-12)


def test_bands_do_not_depend_on_the_padding():
    """The problem in its smallest bucket (T = S, every disc slot used) and in BUCKET (4 more steps,
    1 more static and 1 more moving slot): the same bands, gradient and value."""
    small, big = MeritPoint(3, bucket=Bucket(12, 5, 2)), MeritPoint(3, bucket=BUCKET)
    T = small.T
    a, b = small.system("exact"), big.system("exact")
    for u, v in zip(a[:4], b[:4]):
        np.testing.assert_allclose(u[:T], v[:T], rtol=1e-13, atol=1e-13 * np.abs(u).max())
    assert a[4] == pytest.approx(b[4], rel=1e-14)


def test_online_soft_distance_is_the_log_sum_exp_over_the_discs_present():
    """The one-pass soft-min (one exponential per disc and point) against numpy's log-sum-exp and its
    central finite differences: discs absent at some steps (before, between and after present ones,
    so the running maximum starts late, grows and stays), a step with no disc (``FAR``), and discs
    near and far (the maximum changes hands along the path)."""
    rng = np.random.default_rng(5)
    n_static, n_moving, steps = 5, 2, 9
    cx, cy = rng.uniform(-1, 1, n_static), rng.uniform(-1, 1, n_static)
    mcx, mcy = rng.uniform(-1, 1, (n_moving, steps)), rng.uniform(-1, 1, (n_moving, steps))
    reach = rng.uniform(0.2, 0.5, n_static + n_moving)
    t_from = np.array([0, 3, 0, 5, 1, 2, 0])
    t_to = np.array([7, 7, 2, 7, 6, 4, 7])  # step 8: no disc at all
    mask = np.array([True, True, True, True, False, True, True])
    present = mask[:, None] & (t_from[:, None] <= np.arange(steps)) & (np.arange(steps) <= t_to[:, None])
    gamma = 60.0
    planes = derivatives.DiscPlanes(jnp.asarray(cx), jnp.asarray(cy), jnp.asarray(mcx), jnp.asarray(mcy),
                                    jnp.asarray(reach), jnp.asarray(t_from), jnp.asarray(t_to), jnp.asarray(mask),
                                    jnp.arange(steps), jnp.asarray(present.any(axis=0)))
    px, py = rng.uniform(-1.5, 1.5, steps), rng.uniform(-1.5, 1.5, steps)

    def numpy_soft(px, py):
        out = np.full(steps, float("nan"))
        for t in range(steps):
            z = [-gamma * (np.hypot(px[t] - c[0], py[t] - c[1]) - reach[i])
                 for i, c in enumerate([(cx[k], cy[k]) for k in range(n_static)]
                                       + [(mcx[k, t], mcy[k, t]) for k in range(n_moving)])
                 if mask[i] and t_from[i] <= t <= t_to[i]]
            out[t] = -np.logaddexp.reduce(z) / gamma if z else 1.0e3
        return out

    sd = derivatives.soft_distance_online(jnp.asarray(px), jnp.asarray(py), planes, jnp.asarray(gamma))
    value = derivatives.soft_distance_value_online(jnp.asarray(px), jnp.asarray(py), planes, jnp.asarray(gamma))
    np.testing.assert_allclose(np.asarray(sd.d), numpy_soft(px, py), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(np.asarray(value.d), np.asarray(sd.d), rtol=1e-15, atol=0)
    h = 1e-6
    fd = {}
    for name, (ex, ey) in (("x", (h, 0.0)), ("y", (0.0, h))):
        fd[name] = (numpy_soft(px + ex, py + ey) - numpy_soft(px - ex, py - ey)) / (2 * h)
    live = np.arange(steps) < 8
    np.testing.assert_allclose(np.asarray(sd.gx)[live], fd["x"][live], atol=1e-6)
    np.testing.assert_allclose(np.asarray(sd.gy)[live], fd["y"][live], atol=1e-6)
    gx_fd = lambda dx, dy: (numpy_soft(px + dx + h, py + dy) - numpy_soft(px + dx - h, py + dy)) / (2 * h)  # noqa: E731
    hxx = (gx_fd(1e-4, 0.0) - gx_fd(-1e-4, 0.0)) / 2e-4
    hxy = (gx_fd(0.0, 1e-4) - gx_fd(0.0, -1e-4)) / 2e-4
    np.testing.assert_allclose(np.asarray(sd.hxx)[live], hxx[live], rtol=1e-3, atol=1e-2)
    np.testing.assert_allclose(np.asarray(sd.hxy)[live], hxy[live], rtol=1e-3, atol=1e-2)
    assert np.all(np.asarray(sd.gx)[~live] == 0) and np.asarray(sd.d)[8] == 1.0e3
