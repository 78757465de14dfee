"""Batched trajectory NLPs (issue 3): problem types, the JAX solver, ranking costs, IPOPT baseline.

Public names:

* problem types: :class:`NLPProblem`, :class:`Waypoint`, :class:`Obstacle`, :class:`Weights`,
  :class:`NLPSolution`;
* JAX solver: :func:`solve_problems` (host level: one padded batch), :func:`solve` (one padded
  batch), :func:`solve_device` (a device-resident batch, no host copies; with :func:`to_device`), :class:`SolverOptions`, :class:`BatchSolution`;
* batches: :func:`build_batch`, :func:`bucket_for`, :class:`ProblemBatch`, :class:`Bucket`;
* ranking: :func:`initial_path`, :func:`ranking_costs`, :func:`ranking_cost`;
* IPOPT baseline: :func:`solve_problems_ipopt` (needs the optional ``casadi``; imported
  lazily on first access).

Precision: the JAX solver runs in float64 by default, enabled only inside its calls with
the scoped ``jax.enable_x64`` context (the global JAX setting is not changed).
Importing this package does not import JAX; the solver names load it on first use.
"""

from lgpjax.nlp.batch import Bucket, ProblemBatch, ProblemError, build_batch, bucket_for
from lgpjax.nlp.problem import DEFAULT_TOL, NLPProblem, NLPSolution, Obstacle, Waypoint, Weights

# Names whose modules import JAX (or casadi) are loaded on first access, so that
# ``import lgpjax.nlp`` (done by the CLI dispatcher for ``lgpjax --help``) stays light.
_LAZY = {
    "initial_path": "lgpjax.nlp.ranking",
    "ranking_cost": "lgpjax.nlp.ranking",
    "ranking_costs": "lgpjax.nlp.ranking",
    "STATUS_NAMES": "lgpjax.nlp.solver",
    "BatchSolution": "lgpjax.nlp.solver",
    "SolverOptions": "lgpjax.nlp.solver",
    "solve": "lgpjax.nlp.solver",
    "solve_device": "lgpjax.nlp.solver",
    "to_device": "lgpjax.nlp.solver",
    "solve_problems": "lgpjax.nlp.solver",
    "solve_problems_ipopt": "lgpjax.nlp.ipopt",
}

__all__ = [
    "DEFAULT_TOL",
    "STATUS_NAMES",
    "BatchSolution",
    "Bucket",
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
    "to_device",
    "initial_path",
    "ranking_cost",
    "ranking_costs",
    "solve",
    "solve_device",
    "solve_problems",
    "solve_problems_ipopt",
]


def __getattr__(name: str):
    """Lazy access to the JAX solver, ranking and the IPOPT baseline (casadi is optional)."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'lgpjax.nlp' has no attribute {name!r}")
