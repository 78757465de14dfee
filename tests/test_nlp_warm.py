"""Warm starts: lgpjax.nlp.shifted_warm_start and the re-solve of a problem shifted in time (Dynamic LGP's trigger).

The shifted problem is built here from its definition (``nlp_reference.shifted_problem``):
``x_0' = x_tau``, ``x_prev' = x_{tau-1}``, ``T' = T - tau``, every step ``s`` becomes ``s - tau``
(waypoints and holds, windows, moving-disc centres). By the principle of optimality the old
solution's tail solves it, so a warm re-solve must be cheap and land on that tail.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import nlp_reference as ref
from lgpjax.errors import LgpjaxError
from lgpjax.lgp import instances
from lgpjax.nlp import Multipliers, NLPSolution, shifted_warm_start
from lgpjax.nlp.problem import DEFAULT_TOL

TAU = 10


def _solution(T: int, multipliers: bool = True) -> NLPSolution:
    traj = np.stack([np.arange(T + 1.0), -np.arange(T + 1.0)], axis=1)  # x_t = (t, -t)
    m = Multipliers(100.0 + np.arange(1.0, T + 1), 200.0 + np.arange(1.0, T + 1)) if multipliers else None
    return NLPSolution("old", "solved", True, 1.0, 0.0, traj, 3, 0.1, multipliers=m)


@pytest.mark.parametrize("shift, horizon", [(0, 8), (3, 5), (3, 7), (6, 4), (2, 12)])
def test_shifted_warm_start_reads_the_old_solution_at_the_new_steps(shift, horizon):
    """init'[s - 1] = x_{s + tau} and lambda'_s = lambda_{s + tau} for s = 1..T', the last value repeated past T."""
    T = 8
    init, m = shifted_warm_start(_solution(T), shift, horizon)
    assert init.shape == (horizon, 2) and m.equality.shape == (horizon,) and m.inequality.shape == (horizon,)
    for s in range(1, horizon + 1):
        old = min(s + shift, T)  # old step (the horizon may run past the old one)
        np.testing.assert_array_equal(init[s - 1], [old, -old])
        assert m.equality[s - 1] == 100.0 + old and m.inequality[s - 1] == 200.0 + old


def test_shifted_warm_start_without_multipliers_and_bad_arguments():
    init, m = shifted_warm_start(_solution(6, multipliers=False), 2, 4)
    assert m is None
    np.testing.assert_array_equal(init[:, 0], [3, 4, 5, 6])
    for shift, horizon in ((-1, 3), (0, 0)):
        with pytest.raises(LgpjaxError, match="shifted_warm_start"):
            shifted_warm_start(_solution(6), shift, horizon)


@pytest.fixture(scope="module", params=[(3, ("window", "moving")), (5, ("window", "static"))], ids=["moving", "window"])
def shifted(request):
    """``(problem, cold solution, shifted problem, its cold solve, its warm solve)``."""
    seed, humans = request.param
    p = instances.random_instance(np.random.default_rng(seed), n_objects=1, humans=humans, final_move=True,
                                  problem_id=f"warm{seed}")
    cold = ref.solve_alone(p)
    q = ref.shifted_problem(p, cold.trajectory, TAU)
    init, multipliers = shifted_warm_start(cold, TAU, q.T)
    return p, cold, q, ref.solve_alone(q), ref.solve_alone(replace(q, init=init, init_multipliers=multipliers))


def test_the_shifted_problem_is_the_tail_of_the_old_one(shifted):
    """The old tail is feasible for the shifted problem and its cost there is the old cost minus the first steps'."""
    p, cold, q, _, _ = shifted
    assert cold.feasible and q.T == p.T - TAU
    assert any(o.centers is not None or o.window is not None for o in q.obstacles)
    tail = cold.trajectory[TAU:]
    assert ref.max_violation(q, tail) == pytest.approx(
        max([0.0] + [abs(h) for s, h in ref.equalities(p, cold.trajectory).items() if s > TAU]
            + [max(0.0, g) for s, g in ref.inequalities(p, cold.trajectory).items() if s > TAU]), abs=1e-12)
    head = replace(p, T=TAU, waypoints=(), obstacles=tuple(
        replace(o, centers=None if o.centers is None else np.asarray(o.centers)[: TAU + 1]) for o in p.obstacles))
    assert ref.cost(p, cold.trajectory) == pytest.approx(ref.cost(head, cold.trajectory[: TAU + 1])
                                                         + ref.cost(q, tail), rel=1e-12)


def test_a_warm_resolve_is_cheap_and_lands_on_the_old_tail(shifted):
    p, cold, q, cold_q, warm_q = shifted
    assert cold_q.feasible and warm_q.feasible and warm_q.status == "solved"
    assert warm_q.iterations <= cold_q.iterations / 3, (warm_q.iterations, cold_q.iterations)
    np.testing.assert_allclose(warm_q.trajectory, cold.trajectory[TAU:], atol=1e-3)
    np.testing.assert_allclose(warm_q.trajectory, cold_q.trajectory, atol=1e-3)
    assert warm_q.cost == pytest.approx(cold_q.cost, rel=1e-3)
    assert warm_q.cost == pytest.approx(ref.cost(q, warm_q.trajectory), rel=1e-10)
    assert warm_q.max_violation <= DEFAULT_TOL


def test_init_alone_is_honoured_and_the_solution_multipliers_fit_the_problem(shifted):
    """The shifted path without multipliers still starts the solve near the answer (fewer steps than cold)."""
    p, cold, q, cold_q, warm_q = shifted
    init, _ = shifted_warm_start(cold, TAU, q.T)
    path_only = ref.solve_alone(replace(q, init=init))
    assert path_only.feasible and path_only.iterations < cold_q.iterations
    assert cold.multipliers.equality.shape == (p.T,) and np.all(cold.multipliers.inequality >= 0)
    eq_steps = {s for w in p.waypoints for s in range(w.t, w.last + 1)}
    off = [s for s in range(1, p.T + 1) if s not in eq_steps]
    np.testing.assert_array_equal(cold.multipliers.equality[np.array(off) - 1], 0.0)
