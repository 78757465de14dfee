"""The hybrid Hessian's retry (a lane whose exact-block Newton step is unusable is re-solved with the
projected blocks in the same step, checked against a dense solve of the projected system) and the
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
