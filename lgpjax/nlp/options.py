"""Solver settings: static structure (shapes, loop budgets, modes) apart from traced numbers.

:class:`SolverOptions` is what users set (one frozen dataclass, every field documented).
The solver splits it in two:

* :class:`SolverStatic` (hashable, the ``jit`` key): loop budgets, dtype, linear solver,
  Hessian mode, block size: changing one compiles a new solver;
* :class:`SolverParams` (a pytree of scalars, traced): tolerances, penalty schedule,
  damping: changing one reuses the compiled solver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from lgpjax.errors import ConfigError
from lgpjax.nlp.problem import DEFAULT_TOL

HESSIAN_MODES = ("hybrid", "exact", "newton", "gauss_newton")
LINE_SEARCHES = ("auto", "backtracking", "interpolating", "parallel")
LINEAR_SOLVERS = ("auto", "scan", "cyclic", "lapack", "kernel", "steps")


class SolverStatic(NamedTuple):
    """The compile-time part of :class:`SolverOptions` (see its field docs)."""

    outer_iterations: int
    inner_iterations: int
    line_search_steps: int
    line_search: str
    dtype: str
    block_size: int
    linear_solver: str
    hessian: str
    scan_unroll: int
    distance_method: str
    distance_dtype: str
    chunk_lanes: int | None


class SolverParams(NamedTuple):
    """The traced part of :class:`SolverOptions` (scalars; see its field docs)."""

    tol: object
    violation_target: object
    mu_init: object
    mu_init_eq: object
    mu_increase: object
    mu_max: object
    damping_init: object
    inner_rtol: object
    cost_rtol: object
    correction_from_outer: object


@dataclass(frozen=True)
class SolverOptions:
    """Solver configuration.

    Attributes (static: a change compiles a new solver):
      outer_iterations: budget of augmented-Lagrangian (multiplier) updates.
      inner_iterations: budget of damped Newton steps per outer iteration. (12 took 4-8 % fewer
        Newton steps on 192 benchmark and example NLPs, but stopped an obstacle-free problem
        1 mm from its exact optimum, where 8 stops within 0.05 mm.)
      line_search_steps: number of candidate step lengths (``1, 1/2, ..., 2^{1-n}`` when halving).
      line_search: how a passing step length is found: ``"backtracking"`` (the first of the halving
        lengths, one after the other, while a problem of the batch, or on CPUs of its chunk of lanes,
        still fails), ``"parallel"`` (the same choice: the full step, then every other halving length
        at once in one more round, only when a problem rejects the full step: two rounds of kernel
        launches on a GPU instead of up to ``line_search_steps``), ``"interpolating"`` (like
        ``"backtracking"``, but after a rejected length the minimiser of the quadratic through the
        merit, its slope and the rejected value, kept within a tenth to a half of that length:
        fewer candidates, :func:`lgpjax.nlp.newton.interpolated_length`) or ``"auto"`` (default:
        interpolating on CPUs, parallel on GPUs and any other backend).
      dtype: ``"float64"`` (default, CPU) or ``"float32"`` (GPU).
      block_size: steps per block of the block-tridiagonal Cholesky (>= 2, divides
        ``step_multiple``): 2 on CPU, 4..16 on GPU (fewer sequential steps).
      linear_solver: ``"auto"`` (default: ``"kernel"`` on GPUs; on CPUs ``"steps"`` for batches
        of 32 and more, else ``"scan"``), ``"scan"`` (sequential block Cholesky over blocks of ``block_size``
        steps), ``"cyclic"`` (block cyclic reduction, ``log2`` depth), ``"lapack"`` (per-block
        LAPACK / cuSOLVER calls), ``"kernel"`` (the whole 2x2-block banded Cholesky of every
        lane in one Pallas kernel: for GPUs; interpreted elsewhere, slowly) or ``"steps"``
        (the same recursion as a ``lax.scan`` over steps). See :mod:`lgpjax.nlp.banded_kernel`.
      hessian: ``"hybrid"`` (default), ``"exact"``, ``"newton"`` or ``"gauss_newton"``
        (see :mod:`lgpjax.nlp.derivatives`).
      scan_unroll: unroll factor of the Cholesky scans.
      distance_method: ``"online"`` (one fused pass over the discs, an online log-sum-exp:
        fastest on CPU) or ``"planes"`` (``[discs, steps]`` planes reduced over the disc axis).
      distance_dtype: precision of the disc sums (``"float64"`` / ``"float32"``; None: ``dtype``).
      chunk_lanes: the per-problem work (disc sums, assembly, line-search candidates, outer
        update) runs over the batch in chunks of this many problems (``lax.map``), which
        keeps the working set in cache on CPUs (measured: 64 problems' disc sums 6-15 ms in
        chunks of 4 against 60-110 ms for the whole batch at once; in the CPU sorted solve,
        where each chunk of 8 lanes takes its step on its own, chunks of 2 solved 64 mixed NLPs
        in 1.5 s of CPU time against 2.1 s with 4 and 1.7 s with 1); 0: the whole batch at
        once (``vmap``); None: 2 on CPUs, 0 on GPUs and any other backend.
      step_multiple: padded horizons are multiples of this (shape buckets; host side).
      chunk_iterations: :func:`lgpjax.nlp.solver.solve` regroups the problems still running
        during the solve, so that finished ones stop costing (None: no regrouping, one call
        running every lane to the end). On CPUs (lanes in chunks, no mesh) the running lanes are
        sorted first every ``sort_iterations`` steps inside one call and chunks without a
        running lane are skipped; otherwise (GPUs, a mesh) the batch-level loop runs in calls of
        this many Newton steps and, between them, the running problems are gathered into a
        smaller batch (a power of two).
      sort_iterations: on CPUs, Newton steps between two sorts of the running lanes (see
        ``chunk_iterations``; measured on 64 mixed NLPs, process CPU time: 2 / 4 / 8 steps
        1.95 / 2.06 / 2.24 s with lane chunks of 4, 1.48 / 1.48 s for 2 / 4 with chunks of 2).
      starts: multi-start: every problem is solved from this many initialisations in the
        same batch (the given / default path and ``starts - 1`` detours,
        :mod:`lgpjax.nlp.multistart`) and the best feasible result is kept.
      homotopy: a problem whose initial path threads a gap between static discs, or meets a moving
        disc, gets two more starts in the same batch, round those discs on the left and on the right
        (:func:`lgpjax.nlp.multistart.homotopy_paths`); the best feasible result is kept.
        Host side only (it changes the batch, not the compiled solver).
      penalty_starts: initial inequality penalties of further solves: every problem (with all its
        starts) is solved again from the same paths with ``mu_init`` replaced by each value, in further
        calls of the same compiled solver (the penalty is traced), and the best feasible result is kept.
        The first outer iterations, soft or stiff, decide which way round the discs a path settles;
        no single penalty avoids every bad basin. Default: ``mu_init`` 3e4 and a second solve at 1e3.
        Measured against IPOPT on 64 ``lgpjax nlp example`` NLPs of each of the seeds 909, 1010, 1111,
        1212 (never used to choose it): worst cost gap +56.6 % with the former single penalty 1e4, +12.6 %
        with the pair; on the seeds it was chosen on (101, 202, 303, 404, 606, 707, 808) +528 % and
        +29 %. It doubles the Newton steps (1.75x the wall time on the 64 mixed benchmark NLPs, whose
        summed cost fell 2.7 %). ``()``: one solve. Host side only.
      horizon_split: :func:`lgpjax.nlp.solver.solve_problems` without a ``bucket`` pads the lanes
        (problems and their starts) in up to two buckets of horizon, the short ones to a shorter
        padded horizon, when that saves at least a fifth of the padded steps
        (:func:`lgpjax.nlp.solver.horizon_classes`; one more compiled shape). Host side only.
      threads: :func:`lgpjax.nlp.solver.solve_problems` on CPUs (sorted solve, no mesh) splits a
        batch of at least 16 lanes into up to this many parts (of 8 lanes at least) of similar
        horizons and solves them at once in as many host threads, one XLA computation per core
        (one solve runs on one core: its ops are too small for XLA's own threads). None: the
        cores this process may run on (``os.sched_getaffinity``); 1: one part. Measured on 2
        cores: 64 mixed NLPs (84 lanes with their homotopy starts, before the moving-disc starts)
        in 1.5 s against 3.1 s in one part. Host side only: a part is a batch like any other
        (results equal up to rounding, as for any width).

    Attributes (traced: a change reuses the compiled solver):
      tol: feasibility tolerance on ``max_violation`` (m).
      violation_target: convergence also needs ``max_violation <= violation_target * tol``.
      mu_init: initial penalty of every inequality.
      mu_init_eq: initial penalty of every equality (None: ``mu_init``). The equalities start
        stiffer: the initial paths meet them already, and a stiff start saves outer iterations.
      mu_increase: factor applied to a constraint's penalty when its violation stalls.
      mu_max: penalty cap (None: 1e8; float32 needs the same cap, with 1e6 it gives up on
        feasible problems); reaching it on a
        violated constraint is the infeasibility verdict.
      damping_init: initial Levenberg-Marquardt damping (relative to ``diag(H)``).
      inner_rtol: an inner loop stops when a step lowers the merit, or predicts to lower it,
        by less than this fraction.
      cost_rtol: an outer loop converges (when feasible) once the cost changes by less
        than this fraction between outer iterations.
      correction_from_outer: from this outer iteration on the line-search candidates get the
        second-order correction of the waypoint circles
        (:func:`lgpjax.nlp.newton.second_order_correction`); a large number: never. Measured on
        the 64 mixed benchmark NLPs and 128 ``lgpjax nlp example`` NLPs (seeds 202, 303), against
        no correction: 16-21 % fewer Newton steps, the 95th percentile 26-32 % fewer, the worst
        cost gap to IPOPT unchanged. From outer iteration 0 (or 1) it takes 28-32 % (22-27 %) fewer
        steps but sent one problem of a set into a basin 64 % (40 %) costlier than IPOPT's: the
        first outer iterations choose the way round the discs, from soft penalties.
      (``inner_rtol`` 1e-5, against 1e-6 before, takes 13 % fewer Newton steps on the 64 mixed
      benchmark NLPs for a 0.03 % higher summed cost; ``cost_rtol`` 1e-3 would take 21 % fewer
      but moves the solution of an obstacle-free problem 1.8 mm off its exact optimum.)
    """

    outer_iterations: int = 32
    inner_iterations: int = 8
    line_search_steps: int = 6
    line_search: str = "auto"
    dtype: str = "float64"
    block_size: int = 2
    linear_solver: str = "auto"
    hessian: str = "hybrid"
    scan_unroll: int = 1
    distance_method: str = "online"
    distance_dtype: str | None = None
    chunk_lanes: int | None = None
    step_multiple: int = 64
    chunk_iterations: int | None = 32
    sort_iterations: int = 4
    starts: int = 1
    homotopy: bool = True
    penalty_starts: tuple[float, ...] = (1e3,)
    horizon_split: bool = True
    threads: int | None = None
    tol: float = DEFAULT_TOL
    violation_target: float = 0.1
    mu_init: float = 3e4
    mu_init_eq: float | None = 1e5
    mu_increase: float = 10.0
    mu_max: float | None = None
    damping_init: float = 1e-4
    inner_rtol: float = 1e-5
    cost_rtol: float = 1e-4
    correction_from_outer: int = 2

    def __post_init__(self) -> None:
        def bad(name: str, value, expected: str) -> ConfigError:
            return ConfigError(f"SolverOptions.{name} must be {expected}, got {value!r}")

        for name in ("outer_iterations", "inner_iterations", "line_search_steps", "block_size", "step_multiple",
                     "scan_unroll", "starts", "sort_iterations"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise bad(name, value, "an integer >= 1")
        if (not isinstance(self.correction_from_outer, int) or isinstance(self.correction_from_outer, bool)
                or self.correction_from_outer < 0):
            raise bad("correction_from_outer", self.correction_from_outer, "an integer >= 0")
        if self.threads is not None and (
            not isinstance(self.threads, int) or isinstance(self.threads, bool) or self.threads < 1
        ):
            raise bad("threads", self.threads, "None or an integer >= 1")
        if (not isinstance(self.penalty_starts, tuple)
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
                           for v in self.penalty_starts)):
            raise bad("penalty_starts", self.penalty_starts, "a tuple of numbers > 0")
        for name in ("homotopy", "horizon_split"):
            if not isinstance(getattr(self, name), bool):
                raise bad(name, getattr(self, name), "True or False")
        if self.chunk_iterations is not None and (
            not isinstance(self.chunk_iterations, int) or isinstance(self.chunk_iterations, bool)
            or self.chunk_iterations < 1
        ):
            raise bad("chunk_iterations", self.chunk_iterations, "None or an integer >= 1")
        if self.chunk_lanes is not None and (
            not isinstance(self.chunk_lanes, int) or isinstance(self.chunk_lanes, bool) or self.chunk_lanes < 0
        ):
            raise bad("chunk_lanes", self.chunk_lanes, "None or an integer >= 0")
        if self.dtype not in ("float64", "float32"):
            raise bad("dtype", self.dtype, "'float64' or 'float32'")
        if self.distance_dtype not in (None, "float64", "float32"):
            raise bad("distance_dtype", self.distance_dtype, "None, 'float64' or 'float32'")
        if self.distance_method not in ("online", "planes"):
            raise bad("distance_method", self.distance_method, "'online' or 'planes'")
        if self.linear_solver not in LINEAR_SOLVERS:
            raise bad("linear_solver", self.linear_solver, "one of " + ", ".join(map(repr, LINEAR_SOLVERS)))
        if self.line_search not in LINE_SEARCHES:
            raise bad("line_search", self.line_search, "one of " + ", ".join(map(repr, LINE_SEARCHES)))
        if self.hessian not in HESSIAN_MODES:
            raise bad("hessian", self.hessian, "one of " + ", ".join(map(repr, HESSIAN_MODES)))
        if self.block_size < 2 or self.step_multiple % self.block_size:
            raise bad("block_size", self.block_size, f">= 2 and a divisor of step_multiple={self.step_multiple}")

        def number(name: str, *, optional: bool = False) -> float | None:
            value = getattr(self, name)
            if value is None and optional:
                return None
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value or abs(value) == float("inf"):
                raise bad(name, value, ("None or " if optional else "") + "a finite number")
            return float(value)

        for name in ("tol", "mu_init", "damping_init", "cost_rtol"):
            if not number(name) > 0:
                raise bad(name, getattr(self, name), "a finite number > 0")
        if not 0 < number("violation_target") <= 1:
            raise bad("violation_target", self.violation_target, "in (0, 1]")
        if not number("mu_increase") > 1:
            raise bad("mu_increase", self.mu_increase, "> 1")
        if not 0 < number("inner_rtol") < 1:
            raise bad("inner_rtol", self.inner_rtol, "in (0, 1)")
        mu_eq = number("mu_init_eq", optional=True)
        if mu_eq is not None and not mu_eq > 0:
            raise bad("mu_init_eq", self.mu_init_eq, "None or > 0")
        mu_max = number("mu_max", optional=True)
        if mu_max is not None and not mu_max >= max(self.mu_init, mu_eq or 0.0, *self.penalty_starts):
            raise bad("mu_max", self.mu_max, "None or >= mu_init, mu_init_eq and every penalty_starts value")
        if self.mu_max is None and any(v > self.penalty_cap for v in self.penalty_starts):
            raise bad("penalty_starts", self.penalty_starts, f"values <= the penalty cap {self.penalty_cap:g}")

    @property
    def static(self) -> SolverStatic:
        """The compile-time part."""
        return SolverStatic(self.outer_iterations, self.inner_iterations, self.line_search_steps, self.line_search,
                            self.dtype, self.block_size, self.linear_solver, self.hessian, self.scan_unroll,
                            self.distance_method, self.distance_dtype or self.dtype, self.chunk_lanes)

    @property
    def penalty_cap(self) -> float:
        """``mu_max`` or its dtype default."""
        if self.mu_max is not None:
            return float(self.mu_max)
        return 1e8


    def params(self) -> SolverParams:
        """The traced part, as Python floats (converted to the solve's dtype inside ``jit``)."""
        return SolverParams(float(self.tol), float(self.violation_target), float(self.mu_init),
                            float(self.mu_init if self.mu_init_eq is None else self.mu_init_eq),
                            float(self.mu_increase), self.penalty_cap, float(self.damping_init),
                            float(self.inner_rtol), float(self.cost_rtol), float(self.correction_from_outer))
