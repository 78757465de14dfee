"""The hybrid Hessian's retry (a lane whose exact-block Newton step is unusable is re-solved with the
projected blocks in the same step, checked against a dense solve of the projected system), the two
line searches (against a brute-force scan of the step lengths), the GPU's automatic choices, and the
planner's penalty-start setting."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lgpjax.lgp import instances
from lgpjax.nlp import derivatives, newton
from lgpjax.nlp.batch import build_batch, to_device
from lgpjax.nlp.options import SolverOptions
from lgpjax.nlp.solver import _params
from test_nlp_banded import dense_from_bands


@jax.jit
def _merit_at(x, s, p):
    """The merit of one problem at ``x`` with the multipliers of state ``s``, straight from the geometry
    (the reference of the line-search tests, one length at a time; jitted once per shape)."""
    return derivatives.merit_value(x, derivatives.geometry(x, p), newton.multipliers(s), p, derivatives.disc_planes(p))


LINE_SEARCH_SCALES = np.array([0.5, 1.0, 4.0, 16.0, 64.0, -1.0])
"""Newton steps scaled to very different lengths (some pass at once, some need shorter lengths); the last
is an ascent direction, never accepted."""


def _scaled_steps(options: SolverOptions):
    """``(batch, st, dx, slope, prm)`` of the line-search tests: 6 problems at their initial state, each Newton
    step scaled by :data:`LINE_SEARCH_SCALES` (call under ``jax.enable_x64``)."""
    static = options.static
    batch = to_device(build_batch(instances.mixed_batch_problems(6, 7, ("static", "window"))), "float64")
    prm = _params(options.params(), jnp.float64)
    st = jax.vmap(lambda p: newton.init_state(p, prm, static))(batch)
    D, L1, L2, grad = jax.vmap(lambda s, p: newton.damped_system(s, p, static))(st, batch)
    dx = -jnp.asarray(LINE_SEARCH_SCALES)[:, None, None] * newton.solve_bands(D, L1, L2, grad, static)
    return batch, st, dx, jnp.sum(grad * dx, axis=(1, 2)), prm


def test_an_unusable_exact_step_is_replaced_by_the_projected_step_at_once():
    problems = instances.mixed_batch_problems(3, 5, ("static",))
    options = SolverOptions()
    static = options.static
    with jax.enable_x64(True):
        batch = to_device(build_batch(problems), "float64")
        prm = _params(options.params(), jnp.float64)
        st = jax.vmap(lambda p: newton.init_state(p, prm, static))(batch)
        st = st._replace(exact=jnp.ones_like(st.exact))
        running = jnp.ones(3, bool)
        grad = jnp.asarray(np.random.default_rng(0).normal(size=st.x.shape))
        good = -grad  # a descent direction: kept
        dx = good.at[0, 5].set(jnp.nan).at[2].set(grad[2])  # lane 0: a failed Cholesky; lane 2: ascent
        slope = jnp.sum(grad * dx, axis=(1, 2))
        new, out, out_slope = newton._projected_retry(st, batch, static, running, grad, dx, slope)
        projected = st._replace(exact=jnp.zeros_like(st.exact))
        D, L1, L2, _ = jax.vmap(lambda s, p: newton.damped_system(s, p, static))(projected, batch)
        mask = np.asarray(jax.vmap(lambda p: derivatives.terms.step_mask(p))(batch))
    out = np.asarray(out)
    for k in (0, 2):
        want = -np.linalg.solve(dense_from_bands(*(np.asarray(a[k]) for a in (D, L1, L2))), np.asarray(grad[k]).reshape(-1))
        np.testing.assert_allclose(out[k][mask[k]], want.reshape(-1, 2)[mask[k]], rtol=1e-7, atol=1e-9)
    np.testing.assert_array_equal(out[1], np.asarray(good[1]))  # a usable exact step is left alone
    assert np.all(np.isfinite(out)) and np.all(np.asarray(out_slope) < 0)
    np.testing.assert_allclose(np.asarray(out_slope), np.sum(np.asarray(grad) * out, axis=(1, 2)))
    assert list(np.asarray(new.exact)) == [False, True, False]  # projected for the rest of the outer iteration
    assert list(np.asarray(new.iterations - st.iterations)) == [1, 0, 1]  # the unusable solve counts in the work done
    assert list(np.asarray(new.inner - st.inner)) == [0, 0, 0]  # and leaves the outer iteration its budget


def test_the_planner_solves_at_one_penalty_unless_told_otherwise():
    from lgpjax.errors import ConfigError
    from lgpjax.lgp import NLPSettings
    from lgpjax.lgp.nlp_calls import solver_options

    assert solver_options(NLPSettings()).penalty_starts == ()
    assert solver_options(NLPSettings(penalty_starts=True)).penalty_starts == SolverOptions().penalty_starts != ()
    with pytest.raises(ConfigError, match="nlp.penalty_starts"):
        NLPSettings(penalty_starts="yes")


def test_both_line_searches_take_the_first_passing_step_length_of_a_brute_force_scan():
    """Lanes with Newton steps scaled by ``s`` to very different lengths (some pass at once, some need halvings, one
    never passes): both searches take the first of ``1, 1/2, ..., 2^{1-K}`` whose merit passes the Armijo
    test, computed here one length at a time from the merit function."""
    K = SolverOptions().line_search_steps
    with jax.enable_x64(True):
        results = {}
        for kind in ("backtracking", "parallel"):
            options = SolverOptions(line_search=kind)
            batch, st, dx, slope, prm = _scaled_steps(options)
            results[kind] = jax.device_get(newton.line_search(st, batch, dx, slope, options.static, prm))
        want_alpha, want_found = [], []
        for k in range(len(LINE_SEARCH_SCALES)):
            p = jax.tree.map(lambda a: a[k], batch)
            s = jax.tree.map(lambda a: a[k], st)
            passing = None
            for j in range(K):
                a = 0.5 ** j
                x = s.x + a * dx[k]  # outer iteration 0: no second-order correction
                m = _merit_at(x, s, p)
                if np.isfinite(float(m)) and float(m) <= float(s.merit) + newton.ARMIJO * a * float(slope[k]) and slope[k] < 0:
                    passing = a
                    break
            want_found.append(passing is not None)
            want_alpha.append(passing if passing is not None else 0.5 ** (K - 1))
    assert want_found == [True] * 5 + [False] and len(set(want_alpha[:5])) >= 3  # the lanes need different halvings
    for kind, ls in results.items():
        assert list(ls.found) == want_found, kind
        np.testing.assert_array_equal(ls.alpha, want_alpha, err_msg=kind)
    for field in ("x", "merit"):
        found = np.asarray(want_found)
        np.testing.assert_allclose(np.asarray(getattr(results["parallel"], field))[found],
                                   np.asarray(getattr(results["backtracking"], field))[found], rtol=1e-12, atol=1e-12)


def test_interpolating_line_search_follows_the_safeguarded_quadratic_of_a_step_by_step_reference():
    """``"interpolating"``: after a rejected length ``a`` with merit ``m(a)``, the next length is the
    minimiser of the parabola through ``m(0)``, ``m'(0)`` and ``m(a)`` (found here by ``np.polyfit``
    through three points of that parabola, not by the closed form) kept in ``[a/10, a/2]``; the first
    length passing the Armijo test is taken. The reference walks each lane one merit evaluation at a time."""
    options = SolverOptions(line_search="interpolating")
    K = options.line_search_steps
    with jax.enable_x64(True):
        batch, st, dx, slope, prm = _scaled_steps(options)
        got = jax.device_get(newton.line_search(st, batch, dx, slope, options.static, prm))
        want_alpha, want_found, lengths_tried = [], [], []
        for k in range(len(LINE_SEARCH_SCALES)):
            p = jax.tree.map(lambda a: a[k], batch)
            s = jax.tree.map(lambda a: a[k], st)
            m0, g0 = float(s.merit), float(slope[k])

            def merit_at(a):
                x = s.x + a * dx[k]
                return float(_merit_at(x, s, p))

            a, found, tried = 1.0, False, 0
            for _ in range(K):
                m, tried = merit_at(a), tried + 1
                if np.isfinite(m) and m <= m0 + newton.ARMIJO * a * g0 and g0 < 0:
                    found = True
                    break
                curve = m - m0 - g0 * a
                if np.isfinite(m) and curve > 0:
                    ts = np.array([0.0, a / 2, a])
                    coef = np.polyfit(ts, m0 + g0 * ts + curve * (ts / a) ** 2, 2)
                    a = float(np.clip(-coef[1] / (2 * coef[0]), 0.1 * a, 0.5 * a))
                else:
                    a = 0.5 * a
            want_alpha.append(a)
            want_found.append(found)
            lengths_tried.append(tried)
    assert want_found == [True] * 5 + [False]
    assert len(set(lengths_tried[:5])) >= 3  # the lanes need different numbers of lengths
    assert any(a not in [0.5 ** j for j in range(K)] for a in want_alpha[:5])  # not the halving lengths
    assert list(got.found) == want_found
    np.testing.assert_allclose(got.alpha[:5], want_alpha[:5], rtol=1e-9)


@pytest.mark.parametrize("backend", ["cpu", "gpu", "tpu"])
def test_automatic_choices_per_backend(monkeypatch, backend):
    """``"auto"`` settings resolved per backend (:mod:`lgpjax.backend`): on a CPU the CPU's; on a GPU or a TPU
    (never measured) the accelerator's, the planner's call width and one-program calls included (the
    parallel line search, every disc unrolled, no lane chunks); the Pallas kernel on wide batches only on
    GPUs, the cyclic reduction otherwise off the CPU; explicit settings are kept everywhere."""
    from lgpjax.lgp.nlp_calls import CPU_CALL_WIDTH, GPU_CALL_WIDTH, NLPSettings, call_width, solver_options

    monkeypatch.setattr(jax, "default_backend", lambda: backend)
    static = SolverOptions().static
    cpu = backend == "cpu"
    assert newton.lane_chunk(static) == (2 if cpu else 0)
    assert newton.resolve_line_search(static) == ("interpolating" if cpu else "parallel")
    assert newton.resolve_line_search(SolverOptions(line_search="backtracking").static) == "backtracking"
    assert derivatives.disc_unroll() == (derivatives.DISC_UNROLL if cpu else derivatives.DISC_UNROLL_GPU)
    assert derivatives.DISC_UNROLL_GPU > derivatives.DISC_UNROLL
    wide = newton.resolve_linear_solver(static, newton.GPU_KERNEL_WIDTH)
    assert wide == {"cpu": "steps", "gpu": "kernel", "tpu": "cyclic"}[backend]
    if not cpu:
        assert newton.resolve_linear_solver(static, newton.GPU_KERNEL_WIDTH // 2) == "cyclic"
    assert newton.resolve_linear_solver(SolverOptions(linear_solver="scan").static, 8) == "scan"
    settings = NLPSettings()
    assert call_width(settings) == (CPU_CALL_WIDTH if cpu else GPU_CALL_WIDTH)
    assert solver_options(settings).chunk_iterations == (SolverOptions.chunk_iterations if cpu else None)
