"""Backend-dependent defaults agree on which machine they run on (:mod:`lgpjax.backend`)."""

from __future__ import annotations

import jax
import pytest

from lgpjax.lgp.nlp_calls import CPU_CALL_WIDTH, GPU_CALL_WIDTH, NLPSettings, call_width, solver_options
from lgpjax.nlp import SolverOptions, derivatives, newton


@pytest.mark.parametrize("backend", ["cpu", "gpu", "tpu"])
def test_solver_and_planner_take_the_same_side(monkeypatch, backend):
    """On a CPU every default is the CPU's; on a GPU or a TPU (never measured) every default is the
    accelerator's, the planner's call width and one-program calls included; only the Pallas kernel
    is kept to GPUs."""
    monkeypatch.setattr(jax, "default_backend", lambda: backend)
    static = SolverOptions().static
    cpu = backend == "cpu"
    assert newton.lane_chunk(static) == (2 if cpu else 0)
    assert newton.resolve_line_search(static) == ("interpolating" if cpu else "parallel")
    assert derivatives.disc_unroll() == (derivatives.DISC_UNROLL if cpu else derivatives.DISC_UNROLL_GPU)
    wide = newton.resolve_linear_solver(static, newton.GPU_KERNEL_WIDTH)
    assert wide == {"cpu": "steps", "gpu": "kernel", "tpu": "cyclic"}[backend]
    settings = NLPSettings()
    assert call_width(settings) == (CPU_CALL_WIDTH if cpu else GPU_CALL_WIDTH)
    assert solver_options(settings).chunk_iterations == (SolverOptions.chunk_iterations if cpu else None)
