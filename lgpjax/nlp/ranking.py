"""Ranking costs: the objective of each skeleton NLP on its straight initial path.

A skeleton is ranked by ``f`` (:func:`lgpjax.nlp.terms.cost`) evaluated on the path its
NLP starts from: ``problem.init`` when given (e.g. the ``outer`` landmark path of
:func:`lgpjax.lgp.skeleton_nlp`), else :func:`lgpjax.nlp.init_path.initial_path`. One
jitted, vmapped call per bucket and batch width.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import numpy as np

from lgpjax.backend import on_cpu
from lgpjax.errors import ConfigError
from lgpjax.nlp import terms
from lgpjax.nlp.batch import (
    Bucket,
    ProblemBatch,
    build_batch,
    take,
    to_device,
)
from lgpjax.nlp.compile_cache import enable_compile_cache
from lgpjax.nlp.problem import NLPProblem
from lgpjax.nlp.program_cache import cached_jit, register_types
from lgpjax.nlp.sharding import padded_width, shard, sorted_width

register_types((ProblemBatch,))  # the argument of the kept program


@cached_jit()
def ranking_cost(batch: ProblemBatch) -> jax.Array:
    """``[N]``: the cost ``f`` of every problem of a padded batch at its ``init`` path."""
    return jax.vmap(lambda p: terms.cost(p.init, p))(batch)


def ranking_costs(problems: Sequence[NLPProblem], dtype: str = "float64", *, bucket: Bucket | None = None,
                  batch_size: int | None = None, mesh=None) -> np.ndarray:
    """``[N]`` float64: ``f`` on the initial path of every problem (one batched call).

    Args:
      problems: the NLPs.
      dtype: ``"float64"`` (default; enabled in a scope with ``jax.enable_x64``) or ``"float32"``.
      bucket, batch_size: fixed padded sizes (default: the smallest bucket; on a CPU without a
        mesh the width :func:`lgpjax.nlp.sharding.sorted_width`, else the next power of two of
        the count, times the device count with a mesh), as for
        :func:`lgpjax.nlp.solver.solve_problems`.
      mesh: optional device mesh to split the batch over (:mod:`lgpjax.nlp.sharding`).
    """
    problems = list(problems)
    if not problems:
        return np.zeros((0,), np.float64)
    enable_compile_cache()
    n = len(problems)
    if batch_size is not None:
        width = int(batch_size)
    elif mesh is None and on_cpu():
        width = sorted_width(n)  # the solver's CPU widths: few compiled variants per run
    else:
        width = padded_width(n, mesh)
    if width < n:
        raise ConfigError(f"batch_size={batch_size} cannot hold {n} problems")
    if mesh is not None and width % mesh.devices.size:
        raise ConfigError(f"batch_size={batch_size} is not a multiple of the {mesh.devices.size} devices")
    batch = take(build_batch(problems, bucket), np.concatenate([np.arange(n), np.zeros(width - n, int)]))
    with jax.enable_x64(dtype == "float64"):
        device_batch = to_device(batch, dtype)
        if mesh is not None:
            device_batch = shard(device_batch, mesh)
        return np.asarray(ranking_cost(device_batch), dtype=np.float64)[:n]
