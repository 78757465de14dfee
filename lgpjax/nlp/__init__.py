"""Batched trajectory NLPs: problem types, the JAX solver, ranking costs, warm starts, IPOPT baseline.

Public names:

* problem types: :class:`NLPProblem`, :class:`Waypoint`, :class:`Obstacle`, :class:`Weights`,
  :class:`Multipliers`, :class:`NLPSolution`;
* JAX solver: :func:`solve_problems` (host level), :func:`solve` (one padded batch),
  :func:`solve_device` (a device-resident batch, no host copies; with :func:`to_device`),
  :class:`SolverOptions`, :class:`BatchSolution`;
* batches: :func:`build_batch`, :func:`bucket_for`, :func:`merge_buckets`, :class:`ProblemBatch`, :class:`Bucket`;
* ranking: :func:`initial_path`, :func:`ranking_costs`;
* warm starts: :func:`shifted_warm_start`;
* compile cache: :func:`enable_compile_cache`;
* IPOPT baseline: :func:`solve_problems_ipopt` (needs the optional ``casadi``).

Precision: the JAX solver runs in float64 by default, enabled only inside its calls with
the scoped ``jax.enable_x64`` context (the global JAX setting is not changed).
Importing this package does not import JAX; the solver names load it on first use.
"""

from lgpjax.nlp.batch import (
    Bucket,
    ProblemBatch,
    ProblemError,
    bucket_for,
    build_batch,
    merge_buckets,
)
from lgpjax.nlp.init_path import initial_path
from lgpjax.nlp.options import SolverOptions
from lgpjax.nlp.problem import (
    DEFAULT_TOL,
    Multipliers,
    NLPProblem,
    NLPSolution,
    Obstacle,
    Waypoint,
    Weights,
)
from lgpjax.nlp.warm import shifted_warm_start

# Names whose modules import JAX (or casadi) are loaded on first access, so that
# ``import lgpjax.nlp`` (done by the CLI dispatcher for ``lgpjax --help``) stays light.
_LAZY = {
    "ranking_cost": "lgpjax.nlp.ranking",
    "ranking_costs": "lgpjax.nlp.ranking",
    "STATUS_NAMES": "lgpjax.nlp.solver",
    "BatchSolution": "lgpjax.nlp.solver",
    "solve": "lgpjax.nlp.solver",
    "solve_device": "lgpjax.nlp.solver",
    "solve_problems": "lgpjax.nlp.solver",
    "to_device": "lgpjax.nlp.batch",
    "enable_compile_cache": "lgpjax.nlp.compile_cache",
    "solve_problems_ipopt": "lgpjax.nlp.ipopt",
}

__all__ = [
    "DEFAULT_TOL",
    "STATUS_NAMES",
    "BatchSolution",
    "Bucket",
    "Multipliers",
    "NLPProblem",
    "NLPSolution",
    "Obstacle",
    "ProblemBatch",
    "ProblemError",
    "SolverOptions",
    "Waypoint",
    "Weights",
    "build_batch",
    "bucket_for",
    "enable_compile_cache",
    "initial_path",
    "merge_buckets",
    "ranking_cost",
    "ranking_costs",
    "shifted_warm_start",
    "solve",
    "solve_device",
    "solve_problems",
    "solve_problems_ipopt",
    "to_device",
]


def __getattr__(name: str):
    """Lazy access to the JAX solver, ranking and the IPOPT baseline (casadi is optional)."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'lgpjax.nlp' has no attribute {name!r}")
