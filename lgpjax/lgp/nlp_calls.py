"""The planner's only two calls into the NLP solver: batched ranking and batched solving.

Every trajectory NLP the planner ranks or solves goes through :func:`rank_batch` or
:func:`solve_batch`, so the padded shapes of a whole run (one :class:`lgpjax.nlp.Bucket`
from :func:`run_bucket`) and the sharding of the batch axis over devices
(``NLPSettings.devices``) live here and nowhere else.

Shapes: the solver pads every problem of a call to one bucket (horizon, waypoint and
disc counts) and, without a mesh, the batch to one width (:data:`CPU_CALL_WIDTH` on a CPU,
:data:`GPU_CALL_WIDTH` elsewhere; larger batches in several calls); with a mesh to the solver's
:func:`lgpjax.nlp.sharding.batch_width`; each distinct padded shape compiles once.
With ``fixed_bucket`` the run's bucket is passed, so a whole run compiles one shape per
batch size (a power of two, times the device count when sharded).

Sharding: with ``devices = K`` every ranking and solving batch is split along its problem
axis over a one-axis mesh of the first K devices (:mod:`lgpjax.nlp.sharding`); the
candidates of all segments of a lockstep trigger are one batch, so segments and candidates
spread over the devices together. Results equal the unsharded ones up to rounding.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from lgpjax.errors import ConfigError
from lgpjax.nlp.problem import NLPProblem, NLPSolution


@dataclass(frozen=True)
class NLPSettings:
    """Solver settings of a planner run.

    Attributes:
      tol: feasibility tolerance on the largest constraint violation (m).
      dtype: ``float64`` (CPU) or ``float32`` (GPU).
      batch_size: the width of every solver and ranking call (lanes per padded batch; more run
        in further calls); None: without ``devices`` :data:`CPU_CALL_WIDTH` on a CPU and
        :data:`GPU_CALL_WIDTH` elsewhere, with ``devices`` the solver's default per call.
      fixed_bucket: pad every call of a run to the run's bucket (one compile per batch size
        for the run) when the solver takes ``bucket=``; False: each call pads to its own.
      search_starts: initialisations of a candidate's first solve in a search.
      retry_starts: a candidate whose first solve is infeasible is solved again from this
        many initialisations (multi-start: the straight initial path plus lateral detours,
        the best feasible one kept) before the next candidate in rank order; 1: no retry.
        From one start the solver ends a few crowded candidates just above ``tol``
        (violations of 1-4 mm where IPOPT converges); 4 starts recover them.
      reopt_starts: initialisations per re-solve of a running skeleton (warm-started).
      devices: split every batch over the first this many devices of ``jax.devices()``
        (the GPUs of the host; CPU devices with
        ``XLA_FLAGS=--xla_force_host_platform_device_count=K``); None: one device, no mesh.
      homotopy: the solver's homotopy starts (``SolverOptions.homotopy``): a candidate whose
        initial path threads a gap between discs is also solved round them on both sides.
        Off by default in the planner: it takes the first *feasible* skeleton in rank order,
        so a costlier local optimum changes which plan runs only through the waiting
        variants' cost comparison, while the extra starts cost about 2x the NLP time
        (``bench/nlp.py unseen``). ``lgpjax nlp solve`` and ``solve_problems`` keep them on.
      penalty_starts: the solver's second solve of every candidate at a soft initial penalty
        (``SolverOptions.penalty_starts``), the better kept. Off by default in the planner for the
        same reason as ``homotopy`` (it doubles the NLP work): the planner's solves use the one
        default penalty. ``lgpjax nlp solve`` and ``solve_problems`` keep it on.
      backend: ``jax`` (the batched solver) or ``ipopt`` (CasADi / IPOPT, one NLP after the
        other, from the same initial path; the baseline of ``bench/eval.py``; ``starts`` and
        ``homotopy`` / ``penalty_starts`` are the JAX solver's and are ignored by it).
    """

    tol: float = 1e-3
    dtype: Literal["float64", "float32"] = "float64"
    batch_size: int | None = None
    fixed_bucket: bool = True
    search_starts: int = 1
    retry_starts: int = 4
    reopt_starts: int = 1
    devices: int | None = None
    homotopy: bool = False
    penalty_starts: bool = False
    backend: Literal["jax", "ipopt"] = "jax"

    def __post_init__(self) -> None:
        if not self.tol > 0:
            raise ConfigError(f"nlp.tol must be > 0, got {self.tol!r}")
        if self.dtype not in ("float64", "float32"):
            raise ConfigError(f"nlp.dtype must be float64 or float32, got {self.dtype!r}")
        if self.batch_size is not None and (not isinstance(self.batch_size, int) or self.batch_size < 1):
            raise ConfigError(f"nlp.batch_size must be an integer >= 1 or null, got {self.batch_size!r}")
        for name in ("search_starts", "retry_starts", "reopt_starts"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"nlp.{name} must be an integer >= 1, got {value!r}")
        if self.devices is not None and (not isinstance(self.devices, int) or isinstance(self.devices, bool)
                                         or self.devices < 1):
            raise ConfigError(f"nlp.devices must be an integer >= 1 or null, got {self.devices!r}")
        for name in ("homotopy", "penalty_starts"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"nlp.{name} must be true or false, got {getattr(self, name)!r}")
        if self.backend not in ("jax", "ipopt"):
            raise ConfigError(f"nlp.backend must be jax or ipopt, got {self.backend!r}")


@functools.cache
def _mesh(devices: int):
    from lgpjax.nlp.sharding import batch_mesh

    return batch_mesh(devices)


def device_mesh(settings: NLPSettings):
    """The batch mesh of ``settings.devices`` (built once per count), or None for one device.

    Raises:
      ConfigError: more devices asked for than the process sees.
    """
    return None if settings.devices is None else _mesh(settings.devices)


CPU_CALL_WIDTH = 32
"""On a CPU without a mesh and without ``NLPSettings.batch_size``, every solver and ranking call of the
planner has this width: a batch of more lanes (problems times starts) runs as several calls of it, one
after the other (each split over the host threads by the solver). One width per run keeps the compiled
variants of an Experiment A run to one solver and one ranking shape per bucket: before, the lockstep
calls took widths 8, 32 and 128 for the solver and 512 for the ranking (6 variants over the run's two
buckets). In the CPU sorted solve padding lanes start finished and cost little."""


GPU_CALL_WIDTH = 512
"""On a GPU (any backend but the CPU) without a mesh and without ``NLPSettings.batch_size``, the width of
every solver and ranking call, each solver call one compiled program run to its end (no compaction between
chunks of steps, :func:`solver_options`). A planner call holds few NLPs (an Experiment A run of 8 segments
on an H200: 375 NLPs in 59 solver calls) and below a few hundred lanes a GPU batch step costs about the
same whatever its width (about 2 ms on an H100, latency), so compacting the finished problems away saved
nothing there, while every compaction width of every bucket compiled a program of its own: that run
compiled 37 variants and spent 298 of its 319 s in the NLP stage, mostly compiling."""


def call_width(settings: NLPSettings) -> int | None:
    """The fixed width of the planner's solver and ranking calls: ``settings.batch_size``, else without a mesh
    :data:`CPU_CALL_WIDTH` on a CPU and :data:`GPU_CALL_WIDTH` elsewhere; None (a mesh): the solver's own
    choice per call."""
    from lgpjax.backend import on_cpu

    if settings.batch_size is not None:
        return settings.batch_size
    if settings.devices is None:
        return CPU_CALL_WIDTH if on_cpu() else GPU_CALL_WIDTH
    return None


def _in_calls(items: list, per_call: int | None) -> list[list]:
    """``items`` in consecutive runs of at most ``per_call`` (all at once for None)."""
    if per_call is None or len(items) <= per_call:
        return [items]
    return [items[lo:lo + per_call] for lo in range(0, len(items), per_call)]


def run_bucket(problems: Sequence[NLPProblem]):
    """The padded shape holding every problem of ``problems`` (:func:`lgpjax.nlp.bucket_for`)."""
    from lgpjax.nlp import bucket_for

    return bucket_for(list(problems))


def solver_options(settings: NLPSettings, starts: int = 1):
    """The :class:`lgpjax.nlp.SolverOptions` of ``settings`` with ``starts`` initialisations; off the CPU every
    call is one program run to its end (``chunk_iterations=None``: no compaction, one compiled variant per
    bucket and width, see :data:`GPU_CALL_WIDTH`)."""
    from lgpjax.backend import on_cpu
    from lgpjax.nlp import SolverOptions

    chunks = SolverOptions.chunk_iterations if on_cpu() else None
    return SolverOptions(tol=settings.tol, dtype=settings.dtype, starts=starts, homotopy=settings.homotopy,
                         penalty_starts=SolverOptions.penalty_starts if settings.penalty_starts else (),
                         chunk_iterations=chunks)


def solve_batch(problems: Sequence[NLPProblem], settings: NLPSettings, bucket=None, *,
                starts: int = 1) -> list[NLPSolution]:
    """Solve ``problems`` in one batched solver call (sharded with ``settings.devices``); input order.

    ``starts``: initialisations per problem (multi-start).
    """
    from lgpjax.nlp import solve_problems

    problems = list(problems)
    if not problems:
        return []
    if settings.backend == "ipopt":
        from lgpjax.nlp.ipopt import solve_problems_ipopt

        return solve_problems_ipopt(problems, tol=settings.tol)
    width = call_width(settings)
    if width is not None and starts > width:
        raise ConfigError(f"nlp.batch_size={width} cannot hold the {starts} starts of one problem")
    per_call = None if width is None else width // starts  # problems per call
    options, mesh = solver_options(settings, starts), device_mesh(settings)
    return [s for chunk in _in_calls(problems, per_call)
            for s in solve_problems(chunk, options, bucket=bucket if settings.fixed_bucket else None,
                                    batch_size=width, mesh=mesh)]


def rank_batch(problems: Sequence[NLPProblem], settings: NLPSettings, bucket=None) -> np.ndarray:
    """``[N]``: the ranking cost (the objective on each problem's initial path), one batched call."""
    from lgpjax.nlp import ranking_costs

    problems = list(problems)
    if not problems:
        return np.zeros((0,), np.float64)
    width, mesh = call_width(settings), device_mesh(settings)
    return np.concatenate([ranking_costs(chunk, settings.dtype, bucket=bucket if settings.fixed_bucket else None,
                                         batch_size=width, mesh=mesh) for chunk in _in_calls(problems, width)])
