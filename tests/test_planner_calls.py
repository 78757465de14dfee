"""The planner's solver and ranking calls on a CPU: one width for a whole run (larger batches in several
calls of it), the same results as each problem solved alone and as the numpy reference cost."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import nlp_reference as ref
from lgpjax.errors import ConfigError
from lgpjax.lgp import nlp_calls
from lgpjax.lgp.nlp_calls import CPU_CALL_WIDTH, NLPSettings, rank_batch, solve_batch
from lgpjax.nlp import init_path, ranking, solver


def _problems(n: int):
    base = ref.skeleton_instances()
    return [replace(base[k % len(base)], id=f"{base[k % len(base)].id}-{k}") for k in range(n)]


def test_a_large_planner_batch_runs_in_calls_of_one_width(monkeypatch):
    """``nlp.batch_size`` 8 (on a CPU the default is :data:`CPU_CALL_WIDTH`): 12 problems in two calls of 8."""
    width = 8
    problems = _problems(width + 4)
    widths, ranked = [], []
    real_solve, real_rank = solver.solve, ranking.ranking_cost
    monkeypatch.setattr(solver, "solve", lambda batch, options, **kw: widths.append(batch.init.shape[0])
                        or real_solve(batch, options, **kw))
    monkeypatch.setattr(ranking, "ranking_cost", lambda batch: ranked.append(batch.init.shape[0]) or real_rank(batch))
    assert nlp_calls.call_width(NLPSettings()) == CPU_CALL_WIDTH
    settings = NLPSettings(batch_size=width)
    out = solve_batch(problems, settings, ref.SMALL)
    assert widths == [width, width]
    alone = {p.id: ref.solve_alone(p, replace(ref.FAST, homotopy=False)) for p in ref.skeleton_instances()}
    for a, p in zip(out, problems):
        b = alone[p.id.rsplit("-", 1)[0]]
        assert a.id == p.id and a.feasible == b.feasible
        np.testing.assert_allclose(a.trajectory, b.trajectory, atol=1e-6)
    costs = rank_batch(problems, settings, ref.SMALL)
    assert ranked == [width, width]
    want = [ref.cost(p, init_path.initial_path(p) if p.init is None else np.asarray(p.init))
            for p in problems]
    np.testing.assert_allclose(costs, want, rtol=1e-9)


def test_off_the_cpu_every_planner_call_has_one_width_and_runs_in_one_program(monkeypatch):
    """A GPU backend: the calls take :data:`GPU_CALL_WIDTH` lanes and the solver no compaction (one compiled
    program per bucket and width); the CPU keeps its width and its regrouping; a mesh the solver's widths."""
    import jax

    from lgpjax.nlp import SolverOptions

    cpu = nlp_calls.solver_options(NLPSettings())
    assert cpu.chunk_iterations == SolverOptions.chunk_iterations is not None
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    assert nlp_calls.call_width(NLPSettings()) == nlp_calls.GPU_CALL_WIDTH
    assert nlp_calls.call_width(NLPSettings(batch_size=64)) == 64
    assert nlp_calls.call_width(NLPSettings(devices=2)) is None
    gpu = nlp_calls.solver_options(NLPSettings(), starts=4)
    assert gpu.chunk_iterations is None and gpu.starts == 4
    assert replace(gpu, chunk_iterations=cpu.chunk_iterations) == replace(cpu, starts=4)


def test_more_starts_than_the_call_width_is_a_config_error():
    with pytest.raises(ConfigError, match="nlp.batch_size=2 cannot hold the 4 starts"):
        solve_batch(_problems(1), NLPSettings(batch_size=2), ref.SMALL, starts=4)
