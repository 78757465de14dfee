"""Behaviour of the batched JAX solver through its public API (lgpjax.nlp.solve_problems / solve / solve_device).

Every solve uses one of a few fixed shapes (``nlp_reference.SMALL`` at width 1,
``nlp_reference.BIG`` at width 8, one compacting width-2 solve, one float32 solve), so the
whole file compiles the solver a handful of times.
"""

from __future__ import annotations

from dataclasses import replace

import jax
import numpy as np
import pytest

import nlp_reference as ref
from lgpjax.errors import ConfigError, LgpjaxError
from lgpjax.lgp import instances
from lgpjax.nlp import (
    STATUS_NAMES,
    Bucket,
    NLPProblem,
    Obstacle,
    ProblemError,
    SolverOptions,
    Waypoint,
    Weights,
    build_batch,
    solve,
    solve_device,
    solve_problems,
    to_device,
)
from lgpjax.nlp import multistart, solver
from lgpjax.nlp.problem import DEFAULT_TOL


def small_gamma_problem() -> NLPProblem:
    """gamma 0.5 (a very soft min: two discs far apart still lower d by up to 1.4 m) and alpha 1, feasible."""
    return NLPProblem(
        id="soft", x0=(0.0, -1.5), T=60,
        waypoints=(Waypoint(30, (1.0, 0.5), 0.4, t_end=34), Waypoint(60, (2.6, 1.2), 0.3)),
        obstacles=(Obstacle((0.9, -0.6), 0.2), Obstacle((-2.8, 2.8), 0.3, window=(10, 50))),
        weights=Weights(gamma=0.5, alpha=1.0),
    )


def assert_same(a, b, *, atol: float, what: str = "") -> None:
    """The same verdict, cost and trajectory."""
    assert (a.id, a.status, a.feasible) == (b.id, b.status, b.feasible), what
    np.testing.assert_allclose(a.trajectory, b.trajectory, atol=atol, rtol=0, err_msg=what)
    assert a.cost == pytest.approx(b.cost, rel=max(atol, 1e-12)), what
    assert a.max_violation == pytest.approx(b.max_violation, rel=1e-6, abs=max(atol, 1e-12)), what


def test_batched_equals_one_by_one():
    problems = ref.skeleton_instances()
    batched = ref.skeleton_batch_solutions()
    for p, b in zip(problems, batched):
        assert_same(b, ref.solve_alone(p), atol=1e-6, what=p.id)


def test_padding_never_changes_a_result():
    """Alone at width 1 (bucket SMALL), alone in the bigger bucket BIG (8 copies), and beside other problems."""
    problems = [small_gamma_problem(), replace(small_gamma_problem(), id="soft-alpha", weights=Weights(gamma=0.5, alpha=0.2)),
                *ref.skeleton_instances()[3:6]]
    alone = [ref.solve_alone(p) for p in problems]
    big_alone = [ref.solve_batch([p])[0] for p in problems]
    beside = ref.solve_batch(problems + list(ref.skeleton_instances()[:3]))
    for a, b, c in zip(alone, big_alone, beside):
        assert_same(a, b, atol=1e-8, what=a.id)
        assert_same(a, c, atol=1e-8, what=a.id)
        assert a.iterations == b.iterations == c.iterations
    assert alone[0].feasible and alone[1].feasible  # the soft-min problems are real tests, not failures
    assert alone[0].cost != pytest.approx(alone[1].cost, rel=1e-3)  # alpha matters


def test_reported_numbers_are_those_of_the_returned_trajectory():
    """No false claims: cost, violation and feasibility recomputed in numpy from the trajectory."""
    for p, s in zip(ref.skeleton_instances(), ref.skeleton_batch_solutions()):
        assert s.trajectory.shape == (p.T + 1, 2)
        np.testing.assert_array_equal(s.trajectory[0], p.x0)
        assert s.cost == pytest.approx(ref.cost(p, s.trajectory), rel=1e-10)
        assert s.max_violation == pytest.approx(ref.max_violation(p, s.trajectory), rel=1e-8, abs=1e-12)
        assert s.feasible == (ref.max_violation(p, s.trajectory) <= DEFAULT_TOL)
        assert s.status in STATUS_NAMES and (s.status != "solved" or s.feasible)
        assert s.multipliers is not None and s.multipliers.equality.shape == (p.T,)
        assert np.all(s.multipliers.inequality >= 0)


def _lagrangian_gradients(p: NLPProblem, s) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of ``f`` and of ``L = f + sum lam_eq h + sum lam_in (margin - d)`` at the solution."""
    x0 = s.trajectory[:1]
    lam_eq, lam_in = s.multipliers.equality, s.multipliers.inequality

    def f(x):
        return ref.cost(p, np.vstack([x0, x]))

    def lagrangian(x):
        traj = np.vstack([x0, x])
        return (f(x) + sum(lam_eq[t - 1] * h for t, h in ref.equalities(p, traj).items())
                + sum(lam_in[t - 1] * g for t, g in ref.inequalities(p, traj).items()))

    x = s.trajectory[1:]
    grads = np.zeros((2,) + x.shape)
    for k, fn in enumerate((f, lagrangian)):
        for i in range(p.T):
            for j in range(2):
                e = np.zeros_like(x)
                e[i, j] = 1e-6
                grads[k, i, j] = (fn(x + e) - fn(x - e)) / 2e-6
    return grads[0], grads[1]


def test_reported_multipliers_satisfy_the_kkt_conditions():
    """Stationarity of the Lagrangian with the reported multipliers (to 0.2 % of the cost gradient),
    inequality multipliers >= 0 and only on (nearly) active constraints, none off the waypoint steps."""
    hug = NLPProblem(  # a cheap obstacle term: the path hugs the disc, its inequality is active
        id="hug", x0=(0.0, -1.0), T=30, waypoints=(Waypoint(30, (0.0, 1.0), 0.2),),
        obstacles=(Obstacle((0.05, 0.0), 0.3), Obstacle((1.5, 0.0), 0.3, window=(5, 25))), weights=Weights(obstacle=10.0))
    for p in (hug, ref.skeleton_instances()[1]):
        s = ref.solve_alone(p, replace(ref.FAST, penalty_starts=SolverOptions().penalty_starts))  # the defaults
        assert s.feasible
        grad_f, grad_l = _lagrangian_gradients(p, s)
        assert np.abs(grad_l).max() <= 2e-3 * np.abs(grad_f).max(), (p.id, np.abs(grad_l).max(), np.abs(grad_f).max())
        lam_in = s.multipliers.inequality
        g = ref.inequalities(p, s.trajectory)
        assert np.all(lam_in >= 0) and all(abs(g[t + 1]) <= 1e-3 for t in np.flatnonzero(lam_in > 0))
        on_eq = {t for w in p.waypoints for t in range(w.t, w.last + 1)}
        assert all(s.multipliers.equality[t - 1] == 0 for t in range(1, p.T + 1) if t not in on_eq)
    assert np.count_nonzero(ref.solve_alone(hug).multipliers.inequality) >= 1  # an active inequality was checked


def test_compaction_equals_no_compaction():
    """Chunked solve (finished problems dropped between chunks of Newton steps) of two problems, the chunk
    chosen between their step counts so that one stops in the first chunk and the other runs on
    compacted, vs each solved in one uncompacted call."""
    problems = [ref.skeleton_instances()[0], ref.skeleton_instances()[7]]
    plain = [ref.solve_alone(p) for p in problems]
    its = sorted(s.iterations for s in plain)
    assert its[1] - its[0] >= 2, its
    chunk = (its[0] + its[1]) // 2
    compacted = solve_problems(problems, replace(ref.FAST, chunk_iterations=chunk), bucket=ref.SMALL, batch_size=2)
    for a, b in zip(compacted, plain):
        assert_same(a, b, atol=1e-6, what=a.id)
        assert a.iterations == b.iterations


def test_sorted_rounds_equal_one_call_and_padding_is_inert():
    """On CPUs a batch wider than a lane chunk is solved in one call with the running lanes sorted first
    every ``sort_iterations`` steps and finished chunks skipped: every problem's result equals its
    solve alone (one uncompacted call), whatever its lane, and padding lanes (``live``) change nothing."""
    problems = list(ref.skeleton_instances())[:7]
    plain = [ref.solve_alone(p, replace(ref.FAST, homotopy=False)) for p in problems]
    its = sorted(s.iterations for s in plain)
    assert its[0] < its[-1] and its[-1] > 2  # the lanes finish at different steps: the sort permutes them
    for order in (range(7), range(6, -1, -1)):
        chosen = [problems[i] for i in order]
        count = solver.compiled_variants()
        sorted_ = solve_problems(chosen, SolverOptions(sort_iterations=2, homotopy=False, penalty_starts=()), bucket=ref.SMALL,
                                 batch_size=16)
        for a, i in zip(sorted_, order):
            assert_same(a, plain[i], atol=1e-6, what=a.id)
            assert a.iterations == plain[i].iterations
    assert solver.compiled_variants() == count  # the second order reused the compiled solver


def test_thread_groups_deal_every_lane_once_in_balanced_groups():
    """Sorted by decreasing horizon and dealt out in a snake order: every lane once, group sizes within
    one, each group holding long and short horizons; narrow batches stay whole."""
    horizons = [70, 450, 100, 420, 140, 380, 170, 350, 210, 310, 240, 280, 90, 400, 120, 330, 60, 200]
    groups = solver._thread_groups(horizons, 2)
    assert len(groups) == 2
    assert sorted(np.concatenate(groups).tolist()) == list(range(len(horizons)))
    assert abs(groups[0].size - groups[1].size) <= 1
    load = [sum(horizons[i] for i in g) for g in groups]
    assert abs(load[0] - load[1]) <= max(horizons) - min(horizons)
    assert all(np.all(np.diff(g) > 0) for g in groups)
    assert len(solver._thread_groups(horizons, 8)) == 2  # 18 lanes: two groups of 8 lanes or more, not 8
    assert [g.tolist() for g in solver._thread_groups(horizons[:15], 2)] == [list(range(15))]


def test_threads_split_a_batch_and_change_no_result(monkeypatch):
    """``threads=2``: the lanes are solved in two calls on two host threads, each problem's result that
    of its solve alone (as in one thread)."""
    import threading

    problems = [replace(p, id=f"{p.id}-{k}") for k in range(2) for p in ref.skeleton_instances()]
    alone = {p.id: ref.solve_alone(p, replace(ref.FAST, homotopy=False)) for p in ref.skeleton_instances()}
    seen = []
    real_solve = solver.solve

    def recording(batch, options, **kw):
        seen.append((threading.get_ident(), kw.get("live")))
        return real_solve(batch, options, **kw)

    monkeypatch.setattr(solver, "solve", recording)
    # no batch_size: each part gets the width of its own lanes (8 here, narrower than the 16 problems)
    out = solve_problems(problems, SolverOptions(homotopy=False, threads=2, penalty_starts=()), bucket=ref.SMALL)
    assert sorted(live for _, live in seen) == [8, 8]
    assert len({ident for ident, _ in seen}) == 2 and threading.get_ident() not in {i for i, _ in seen}
    for a, p in zip(out, problems):
        b = alone[p.id.rsplit("-", 1)[0]]
        assert a.id == p.id
        assert_same(replace(a, id=b.id), b, atol=1e-6, what=p.id)


def test_horizon_classes_take_the_cut_with_the_fewest_padded_steps():
    """Against every cut tried one by one: the two classes hold every lane once, the short ones within the
    cut, and no cut (or none) gives fewer padded steps; small savings or few short lanes: one class."""
    def padded(classes, horizons):
        return sum(c.size * 64 * -(-max(horizons[j] for j in c) // 64) for c in classes)

    rng = np.random.default_rng(4)
    for horizons in ([70] * 10 + [450] * 10, list(rng.integers(40, 460, 37)), [200] * 30 + [450] * 3):
        classes = solver.horizon_classes(horizons, 64)
        assert sorted(np.concatenate(classes).tolist()) == list(range(len(horizons)))
        T = np.asarray(horizons)
        S = 64 * -(-T.max() // 64)
        cuts = [[np.arange(T.size)]] + [[np.flatnonzero(T > s), np.flatnonzero(T <= s)]
                                        for s in range(64, S, 64) if 8 <= np.sum(T <= s) < T.size]
        best = min(padded(c, horizons) for c in cuts)
        assert padded(classes, horizons) == best or (len(classes) == 1 and best > 0.8 * T.size * S)
    assert len(solver.horizon_classes([70] * 10 + [450] * 10, 64)) == 2
    assert len(solver.horizon_classes([70] * 7 + [450] * 10, 64)) == 1  # 7 short lanes: not worth a shape
    assert len(solver.horizon_classes([400] * 10 + [450] * 10, 64)) == 1  # saves under a fifth


def test_a_batch_split_by_horizon_changes_no_result():
    """No ``bucket``: the short problems (T = 60) go to a bucket of 64 steps, the others (T 70-100) to one
    of 128; every result equals the problem's solve alone in the one-problem bucket of 128 steps."""
    short = [replace(small_gamma_problem(), id=f"soft{k}") for k in range(8)]
    problems = short + list(ref.skeleton_instances())
    assert [c.size for c in solver.horizon_classes([p.T for p in problems])] == [8, 8]
    options = SolverOptions(homotopy=False, penalty_starts=())
    alone = {p.id: ref.solve_alone(p, replace(ref.FAST, homotopy=False)) for p in [short[0], *ref.skeleton_instances()]}
    for a, p in zip(solve_problems(problems, options), problems):
        b = alone["soft0" if p.id.startswith("soft") else p.id]
        assert_same(replace(a, id=b.id), b, atol=1e-6, what=p.id)


def test_skipping_chunks_computes_active_chunks_only():
    """``skipping_chunks``: the active lanes' outputs equal the plain map's; chunks without an active lane
    are not computed (their outputs are zeros, where the function would give ones)."""
    import jax.numpy as jnp

    from lgpjax.nlp.newton import skipping_chunks

    x = jnp.arange(12.0).reshape(12, 1)
    active = jnp.zeros(12, bool).at[1].set(True).at[9].set(True)
    out = skipping_chunks(lambda a: a * 2.0 + 1.0, (x,), active, 4)
    expect = np.asarray(x) * 2.0 + 1.0
    assert np.array_equal(np.asarray(out[0:4]), expect[0:4])  # chunk 0 holds lane 1: computed whole
    assert np.array_equal(np.asarray(out[8:12]), expect[8:12])
    assert np.array_equal(np.asarray(out[4:8]), np.zeros((4, 1)))  # no active lane: skipped


def test_repeated_calls_and_traced_options_do_not_recompile():
    p = ref.skeleton_instances()[1]
    first = ref.solve_alone(p)
    count = solver.compiled_variants()
    again = ref.solve_alone(p)
    assert solver.compiled_variants() == count
    assert_same(first, again, atol=0.0)
    loose = ref.solve_alone(p, replace(ref.FAST, tol=5e-2, cost_rtol=1e-2, mu_init=1e3))  # traced numbers only
    assert solver.compiled_variants() == count
    assert loose.iterations < first.iterations  # the traced values did reach the solver
    other = replace(p, id="other", x0=(p.x0[0] + 0.05, p.x0[1]), init=None)
    ref.solve_alone(other)
    assert solver.compiled_variants() == count


def test_float32_agrees_with_float64_on_an_easy_instance():
    p = ref.skeleton_instances()[0]  # T = 70, 6 static discs, no moving one
    f64 = ref.solve_alone(p)
    # a tight bucket without a moving-disc slot (also the solver's Mm = 0 layout)
    (f32,) = solve_problems([p], replace(ref.FAST, dtype="float32"), bucket=Bucket(72, 6, 0), batch_size=1)
    assert f64.feasible and f32.feasible
    np.testing.assert_allclose(f32.trajectory, f64.trajectory, atol=2e-3)
    assert f32.cost == pytest.approx(f64.cost, rel=1e-3)
    assert f32.max_violation == pytest.approx(ref.max_violation(p, f32.trajectory), abs=1e-5)
    assert f32.cost == pytest.approx(ref.cost(p, f32.trajectory), rel=1e-5)


def test_solve_and_solve_device_agree_with_solve_problems():
    p = ref.skeleton_instances()[2]
    want = ref.solve_alone(p)
    batch = build_batch([p], ref.SMALL)
    out = solve(batch, ref.FAST)
    np.testing.assert_allclose(np.asarray(out.x)[0, : p.T], want.trajectory[1:], atol=1e-12)
    assert STATUS_NAMES[int(out.status[0])] == want.status
    with jax.enable_x64(True):
        dev = solve_device(to_device(batch), ref.FAST)
        np.testing.assert_allclose(np.asarray(dev.x)[0, : p.T], want.trajectory[1:], atol=1e-12)
        assert float(dev.cost[0]) == pytest.approx(want.cost, rel=1e-12)
        assert int(dev.iterations[0]) == want.iterations


BAD_OPTIONS = [
    (dict(outer_iterations=0), "outer_iterations"),
    (dict(inner_iterations=2.5), "inner_iterations"),
    (dict(correction_from_outer=-1), "correction_from_outer"),
    (dict(threads=0), "threads"),
    (dict(line_search_steps=True), "line_search_steps"),
    (dict(dtype="float16"), "dtype"),
    (dict(linear_solver="dense"), "linear_solver"),
    (dict(line_search="golden"), "line_search"),
    (dict(hessian="bfgs"), "hessian"),
    (dict(block_size=3), "block_size"),
    (dict(block_size=1), "block_size"),
    (dict(chunk_iterations=0), "chunk_iterations"),
    (dict(starts=0), "starts"),
    (dict(tol=0.0), "tol"),
    (dict(tol=float("nan")), "tol"),
    (dict(tol=float("inf")), "tol"),
    (dict(violation_target=1.5), "violation_target"),
    (dict(mu_increase=1.0), "mu_increase"),
    (dict(mu_init=1e6, mu_max=1e3), "mu_max"),
    (dict(inner_rtol=1.0), "inner_rtol"),
    (dict(mu_init_eq=-1.0), "mu_init_eq"),
    (dict(damping_init=-1e-4), "damping_init"),
    (dict(cost_rtol=0), "cost_rtol"),
    (dict(penalty_starts=(0.0,)), "penalty_starts"),
    (dict(horizon_split=1), "horizon_split"),
    (dict(penalty_starts=[1e3]), "penalty_starts"),
    (dict(penalty_starts=(float("nan"),)), "penalty_starts"),
    (dict(penalty_starts=(1e9,)), "penalty_starts"),
    (dict(penalty_starts=(1e4,), mu_max=1e3, mu_init=1e2, mu_init_eq=1e2), "mu_max"),
]


@pytest.mark.parametrize("kwargs, field", BAD_OPTIONS, ids=[f for _, f in BAD_OPTIONS])
def test_bad_solver_options_are_config_errors_naming_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=f"SolverOptions.{field}"):
        SolverOptions(**kwargs)


@pytest.mark.parametrize("field, value", [("violation_target", "0.1"), ("mu_increase", None), ("inner_rtol", "x"),
                                          ("mu_max", "big"), ("mu_init_eq", "1e5")])
def test_non_numbers_in_solver_options_are_config_errors(field, value):
    with pytest.raises(ConfigError, match=f"SolverOptions.{field}"):
        SolverOptions(**{field: value})


@pytest.mark.parametrize("field", ["tol", "chunk_iterations"])
def test_booleans_in_solver_options_are_config_errors(field):
    with pytest.raises(ConfigError, match=f"SolverOptions.{field}"):
        SolverOptions(**{field: True})


def test_bucket_and_batch_size_arguments_are_checked():
    p = ref.skeleton_instances()[3]  # T = 100, 7 static discs, 1 moving
    with pytest.raises(ProblemError, match=f"{p.id!r}.*does not fit bucket"):
        solve_problems([p], ref.FAST, bucket=Bucket(64, 8, 1))  # too few steps
    with pytest.raises(ProblemError, match="does not fit"):
        solve_problems([p], ref.FAST, bucket=Bucket(128, 4, 1))  # too few static slots
    with pytest.raises(ProblemError, match="does not fit"):
        solve_problems([p], ref.FAST, bucket=Bucket(128, 8, 0))  # no moving slot
    with pytest.raises(ConfigError, match="batch_size=1 cannot hold 2 problems"):
        solve_problems([p, replace(p, id="q")], ref.FAST, bucket=ref.SMALL, batch_size=1)
    with pytest.raises(ConfigError, match="batch_size=2 cannot hold 6 problems"):
        solve_problems([p, replace(p, id="q")], replace(ref.FAST, starts=3), batch_size=2)
    with pytest.raises(ConfigError, match="block_size"):
        solve_problems([p], ref.FAST, bucket=Bucket(129, 8, 1))  # 129 steps: block size 2 does not divide
    assert solve_problems([], ref.FAST) == []


def test_multistart_is_never_worse_and_keeps_the_best_start():
    problems = [ref.skeleton_instances()[4], ref.skeleton_instances()[6]]
    plain = replace(ref.FAST, homotopy=False)  # the detour starts alone (homotopy starts: test_nlp_vs_ipopt)
    single = ref.solve_batch(problems, plain)
    multi = ref.solve_batch(problems, replace(plain, starts=3))  # 6 lanes of the width-8 batch
    for p, one, best in zip(problems, single, multi):
        assert best.feasible or not one.feasible
        if one.feasible:
            assert best.cost <= one.cost * (1 + 1e-9)
        # the best start is the best of the three initial paths solved one by one
        starts = ref.solve_batch([replace(p, id=f"{p.id}/{k}", init=multistart.detour_path(p, k)) for k in range(3)],
                                 plain)
        feasible = [s for s in starts if s.feasible]
        assert best.cost == pytest.approx(min(s.cost for s in feasible), rel=1e-8)
        assert best.iterations == sum(s.iterations for s in starts)
        assert best.cost == pytest.approx(ref.cost(p, best.trajectory), rel=1e-10)


def test_penalty_starts_keep_the_best_of_the_solves_at_each_penalty():
    """``penalty_starts``: the best of the solves with ``mu_init`` and with each listed penalty, each
    equal to that solve alone, their Newton steps summed."""
    problems = [ref.skeleton_instances()[4], ref.skeleton_instances()[6], ref.skeleton_instances()[1]]
    both = ref.solve_batch(problems, replace(ref.FAST, penalty_starts=(1e3,)))
    soft = ref.solve_batch(problems, replace(ref.FAST, mu_init=1e3, penalty_starts=()))
    stiff = ref.solve_batch(problems, replace(ref.FAST, penalty_starts=()))
    for best, a, b in zip(both, soft, stiff):
        feasible = [s for s in (a, b) if s.feasible]
        assert best.feasible == bool(feasible)
        assert best.cost == pytest.approx(min(s.cost for s in feasible), rel=1e-8)
        assert best.iterations == a.iterations + b.iterations


def test_detour_starts_keep_every_constrained_step_and_differ_elsewhere():
    p = instances.random_instance(np.random.default_rng(8), n_objects=2, humans=("static",), final_move=True)
    base = multistart.detour_path(p, 0)
    np.testing.assert_array_equal(base, p.init)
    fixed = sorted({s for w in p.waypoints for s in range(w.t, w.last + 1)} | {p.T})
    free = [s for s in range(1, p.T + 1) if s not in fixed]
    for k in (1, 2, 3, 4):
        path = multistart.detour_path(p, k)
        assert path.shape == (p.T, 2)
        np.testing.assert_allclose(path[np.array(fixed) - 1], base[np.array(fixed) - 1], atol=1e-12)
        assert np.abs(path[np.array(free) - 1] - base[np.array(free) - 1]).max() > 0.05
        np.testing.assert_array_equal(path, multistart.detour_path(p, k))  # deterministic
    expanded, owner = multistart.expand_starts([p, replace(p, id="other")], 3)
    assert owner == [0, 0, 0, 1, 1, 1] and [q.id for q in expanded] == [p.id] * 3 + ["other"] * 3


def test_warnings_reach_the_solution():
    inside = NLPProblem(
        id="inside", x0=(0.0, -1.5), T=40, waypoints=(Waypoint(40, (2.0, 1.0), 0.3),),
        obstacles=(Obstacle((0.05, -1.45), 0.3, name="person"), Obstacle((1.0, 0.0), 0.2)),
    )
    unreachable = replace(inside, id="unreachable", obstacles=(Obstacle((2.0, 1.0), 0.5),))
    clean = replace(inside, id="clean", obstacles=(Obstacle((1.0, 0.0), 0.2),))
    s_inside, s_unreachable, s_clean = (ref.solve_alone(p) for p in (inside, unreachable, clean))
    assert len(s_inside.warnings) == 1 and "x0 lies inside obstacles[0] (person)" in s_inside.warnings[0]
    assert any("waypoints[0]'s circle lies inside obstacles[0]" in w for w in s_unreachable.warnings)
    assert not s_unreachable.feasible and s_unreachable.status != "solved"
    assert s_clean.warnings == () and s_clean.feasible
    assert s_inside.cost == pytest.approx(ref.cost(inside, s_inside.trajectory), rel=1e-10)


def test_a_disc_covering_a_hold_circle_mid_hold_is_warned_about():
    p = NLPProblem(
        id="mid-hold", x0=(0.0, -1.5), T=40, waypoints=(Waypoint(10, (1.0, 0.0), 0.2, t_end=30), Waypoint(40, (-1.0, 1.0), 0.3)),
        obstacles=(Obstacle((1.0, 0.0), 0.5, window=(15, 20)),),
    )
    s = ref.solve_alone(p)
    assert not s.feasible  # the hold cannot be met at steps 15..20
    assert any("waypoints[0]'s circle lies inside obstacles[0]" in w for w in s.warnings), s.warnings


def test_bad_problems_are_project_errors_before_solving():
    p = small_gamma_problem()
    with pytest.raises(ProblemError, match="'soft'.*weights.gamma must be > 0"):
        solve_problems([replace(p, weights=Weights(gamma=0.0))], ref.FAST)
    with pytest.raises(LgpjaxError, match="init must have shape"):
        solve_problems([replace(p, init=np.zeros((3, 2)))], ref.FAST)
