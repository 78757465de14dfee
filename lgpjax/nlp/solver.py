"""The batched augmented-Lagrangian Newton solver: the batch loop, compaction, and the public entry points.

One flat batch-level loop of Newton steps (:mod:`lgpjax.nlp.newton`): every running problem
takes a step; a problem whose inner loop ended (converged, or ``inner_iterations`` steps)
gets its outer update (behind a batch-level ``lax.cond``: only when some problem needs
one) and restarts its inner loop, unless it is done or used its ``outer_iterations``.
Every problem follows its own sequence (outer iterations are not synchronised across the
batch); its iterates do not depend on the rest of the batch up to floating-point
rounding (XLA compiles other batch widths with other instruction orders).

Entry points:

* :func:`solve_problems`: host level, ``NLPProblem`` in, ``NLPSolution`` out, optional
  fixed shapes (``bucket=``, ``batch_size=``) and multi-start;
* :func:`solve`: a padded :class:`~lgpjax.nlp.batch.ProblemBatch`; finished problems stop
  costing: on CPUs in one call at one width (lane chunks without a running problem skipped,
  running lanes sorted first every ``sort_iterations`` steps), elsewhere by compaction between
  calls of ``chunk_iterations`` steps;
* :func:`solve_device`: a device-resident batch, one jitted call, no host copies.

Precision: float64 by default, enabled in a scope (``jax.enable_x64``) inside these calls
only: penalties up to 1e8 on 1e-3 m violations next to 1e3-weighted exponentials need it
for 1e-3 m feasibility and 1 % cost agreement with IPOPT. ``dtype="float32"`` is for GPUs
(the same penalty cap; it resolves violations to about 1e-4 m, within the 1e-3 m tolerance).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from lgpjax.backend import on_cpu
from lgpjax.errors import ConfigError
from lgpjax.nlp import terms
from lgpjax.nlp.batch import (
    Bucket,
    ProblemBatch,
    bucket_for,
    build_batch,
    take,
    to_device,
)
from lgpjax.nlp.compile_cache import enable_compile_cache
from lgpjax.nlp.multistart import expand_starts
from lgpjax.nlp.newton import (
    SolverState,
    init_state,
    lane_chunk,
    newton_step_batch,
    outer_update,
    per_problem,
)
from lgpjax.nlp.options import SolverOptions, SolverParams, SolverStatic
from lgpjax.nlp.program_cache import cached_jit, register_types
from lgpjax.nlp.problem import Multipliers, NLPProblem, NLPSolution, problem_warnings, validate_problem
from lgpjax.nlp.sharding import batch_width, padded_width, shard, sorted_width

Array = jax.Array

STATUS_NAMES: tuple[str, ...] = ("solved", "infeasible", "max_iter")
"""``BatchSolution.status`` codes: index into this tuple."""

__all__ = ["STATUS_NAMES", "BatchSolution", "solve", "solve_device", "solve_problems", "to_device"]


class BatchSolution(NamedTuple):
    """Result of :func:`solve` (leading batch axis).

    Attributes:
      x: ``[N, S, 2]`` returned ``x_1..x_S`` (padded steps meaningless).
      cost: ``[N]`` ``f`` at ``x``.
      max_violation: ``[N]``.
      feasible: ``[N]`` bool, ``max_violation <= tol``.
      status: ``[N]`` int, index into :data:`STATUS_NAMES`.
      iterations: ``[N]`` Newton steps; outer_iterations: ``[N]``.
      lam_eq: ``[N, S]`` equality multipliers at ``x``; lam_in: ``[N, S]`` inequality multipliers.
    """

    x: Array
    cost: Array
    max_violation: Array
    feasible: Array
    status: Array
    iterations: Array
    outer_iterations: Array
    lam_eq: Array
    lam_in: Array


register_types((ProblemBatch, SolverParams, BatchSolution))  # the arguments and results of the kept programs


# --- batch loop ------------------------------------------------------------------------------


def tick_batch(st: SolverState, batch: ProblemBatch, static: SolverStatic, prm: SolverParams) -> SolverState:
    """One Newton step of every running problem, then the outer update of those whose inner loop just ended."""
    running = ~st.done & ~st.inner_done
    st = newton_step_batch(st, batch, static, prm)
    inner = st.inner + running.astype(st.inner.dtype)
    end = running & (st.inner_done | (inner >= static.inner_iterations))
    st = st._replace(inner=inner)

    def update(st):
        with jax.named_scope("outer_update"):
            new = per_problem(static, lambda s, p: outer_update(s, p, prm), st, batch, active=end)
        new = new._replace(inner=jnp.zeros_like(new.inner),
                           inner_done=new.done | (new.outer >= static.outer_iterations))
        mask = lambda a: end.reshape(end.shape + (1,) * (a.ndim - 1))  # noqa: E731
        return jax.tree.map(lambda old, nw: jnp.where(mask(old), nw, old), st, new)

    return jax.lax.cond(jnp.any(end), update, lambda st: st, st)


def max_ticks(static: SolverStatic) -> int:
    """The batch loop's budget: ``outer_iterations x inner_iterations`` Newton steps."""
    return static.outer_iterations * static.inner_iterations


TICK_LANES = 8
"""Lanes per chunk of :func:`tick_in_chunks` (the CPU sorted solve)."""


def tick_in_chunks(st: SolverState, batch: ProblemBatch, static: SolverStatic, prm: SolverParams,
                   lanes: int = TICK_LANES) -> SolverState:
    """:func:`tick_batch` of every chunk of ``lanes`` consecutive lanes that holds a running problem, one
    chunk after the other (a ``fori_loop`` updating the state in place); chunks without one are skipped.

    Every array op of a step (line search included) then runs on one chunk: a step costs in
    proportion to the chunks holding a running problem, and a chunk's line search stops once its
    own problems pass (the problems do not depend on each other either way)."""
    width = st.x.shape[0]

    def body(i, st):
        part = jax.tree.map(lambda a: jax.lax.dynamic_slice_in_dim(a, i * lanes, lanes), st)
        sub = jax.tree.map(lambda a: jax.lax.dynamic_slice_in_dim(a, i * lanes, lanes), batch)
        part = jax.lax.cond(jnp.any(~part.inner_done), lambda p: tick_batch(p, sub, static, prm), lambda p: p, part)
        return jax.tree.map(lambda a, b: jax.lax.dynamic_update_slice_in_dim(a, b, i * lanes, 0), st, part)

    return jax.lax.fori_loop(0, width // lanes, body, st)


def run_ticks(state: SolverState, batch: ProblemBatch, static: SolverStatic, prm: SolverParams, ticks: int,
              chunked: bool = False) -> SolverState:
    """Up to ``ticks`` batch steps (:func:`tick_batch`, or :func:`tick_in_chunks` when ``chunked``),
    stopping early once no problem is running."""
    tick = tick_in_chunks if chunked else tick_batch

    def cond(carry):
        t, st = carry
        return (t < ticks) & jnp.any(~st.inner_done)

    def body(carry):
        t, st = carry
        return t + 1, tick(st, batch, static, prm)

    _, state = jax.lax.while_loop(cond, body, (0, state))
    return state


def finish(st: SolverState, p: ProblemBatch, prm: SolverParams) -> BatchSolution:
    """The reported solution of one problem: its best iterate, cost and violation recomputed from the terms."""
    x = st.best_x
    f = terms.cost(x, p)
    violation = terms.max_violation(x, p)
    feasible = violation <= prm.tol
    at_cap = jnp.maximum(jnp.max(st.mu_eq, initial=0.0), jnp.max(st.mu_in, initial=0.0)) >= prm.mu_max
    status = jnp.where(feasible & st.converged, 0, jnp.where(~feasible & at_cap, 1, 2))
    return BatchSolution(x=x, cost=f, max_violation=violation, feasible=feasible, status=status.astype(jnp.int32),
                         iterations=st.iterations, outer_iterations=st.outer, lam_eq=st.best_lam_eq,
                         lam_in=st.best_lam_in)


def _params(prm: SolverParams, dtype) -> SolverParams:
    return SolverParams(*(jnp.asarray(v, dtype) for v in prm))


@cached_jit(static_argnums=(2,))
def _solve_jit(batch: ProblemBatch, prm: SolverParams, static: SolverStatic) -> BatchSolution:
    prm = _params(prm, batch.init.dtype)
    state = per_problem(static, lambda p: init_state(p, prm, static), batch)
    state = run_ticks(state, batch, static, prm, max_ticks(static))
    return jax.vmap(lambda s, p: finish(s, p, prm))(state, batch)


@partial(jax.jit, static_argnums=2)
def _init_jit(batch: ProblemBatch, prm: SolverParams, static: SolverStatic) -> SolverState:
    prm = _params(prm, batch.init.dtype)
    return per_problem(static, lambda p: init_state(p, prm, static), batch)


@partial(jax.jit, static_argnums=(3, 4))
def _ticks_jit(state: SolverState, batch: ProblemBatch, prm: SolverParams, static: SolverStatic, ticks: int) -> SolverState:
    return run_ticks(state, batch, static, _params(prm, batch.init.dtype), ticks)


@partial(jax.jit, static_argnums=3)
def _finish_jit(state: SolverState, batch: ProblemBatch, prm: SolverParams, static: SolverStatic) -> BatchSolution:
    prm = _params(prm, batch.init.dtype)
    return jax.vmap(lambda s, p: finish(s, p, prm))(state, batch)


def compiled_variants() -> int:
    """Number of compiled variants of the solver's jitted functions (for no-recompile checks)."""
    return sum(f._cache_size() for f in (_solve_jit, _solve_sorted_jit, _init_jit, _ticks_jit, _finish_jit, _compact_jit, _store_jit))


def _check_blocks(batch: ProblemBatch, options: SolverOptions) -> None:
    S = batch.init.shape[-2]
    if S % options.block_size:
        raise ConfigError(f"SolverOptions.block_size={options.block_size} must divide the padded steps S={S}")


def solve_device(batch: ProblemBatch, options: SolverOptions = SolverOptions()) -> BatchSolution:
    """Device-level entry point: solve a batch that is already on the device (see :func:`to_device`).

    No host copies: the result is a :class:`BatchSolution` of device arrays (block on it with
    ``jax.block_until_ready`` to time it). Compiled once per bucket, batch size and
    :class:`~lgpjax.nlp.options.SolverStatic`. Call under ``jax.enable_x64(True)`` for
    float64 (the dtype of ``batch``'s floats must match ``options.dtype``).
    """
    _check_blocks(batch, options)
    return _solve_jit(batch, options.params(), options.static)


@partial(jax.jit, static_argnums=3)
def _compact_jit(state: SolverState, batch: ProblemBatch, lanes: Array, width: int):
    """The running lanes first (stable order), cut to ``width``; the lanes past them are frozen padding (-1)."""
    running = ~state.inner_done & (lanes >= 0)
    sel = jnp.argsort(~running, stable=True)[:width]
    pad = ~running[sel]
    take_ = lambda a: a[sel]  # noqa: E731
    state = jax.tree.map(take_, state)
    state = state._replace(done=state.done | pad, inner_done=state.inner_done | pad)
    return state, jax.tree.map(take_, batch), jnp.where(pad, -1, lanes[sel])


@jax.jit
def _store_jit(final: SolverState, state: SolverState, lanes: Array) -> SolverState:
    """``final[lanes] = state`` for the real lanes (padding lanes, -1, are dropped)."""
    idx = jnp.where(lanes >= 0, lanes, final.x.shape[0])
    return jax.tree.map(lambda f, s: f.at[idx].set(s, mode="drop"), final, state)


def _sort_pays(finished: Array, chunk: int) -> Array:
    """Sorting the running lanes first would leave fewer chunks of ``chunk`` lanes to compute: the chunks
    holding a running lane outnumber ``ceil(running / chunk)``."""
    running = ~finished
    chunks = jnp.sum(jnp.any(running.reshape(-1, chunk), axis=1))
    return chunks > (jnp.sum(running) + chunk - 1) // chunk


def _running_first(st: SolverState, batch: ProblemBatch, lanes: Array):
    """State, problems and lane numbers permuted so that the running lanes come first (stable)."""
    order = jnp.argsort(st.inner_done, stable=True)
    take_ = lambda a: a[order]  # noqa: E731
    return jax.tree.map(take_, st), jax.tree.map(take_, batch), lanes[order]


@cached_jit(static_argnums=(3, 4))
def _solve_sorted_jit(batch: ProblemBatch, prm: SolverParams, live: Array, static: SolverStatic,
                      round_ticks: int) -> BatchSolution:
    """The whole solve in one call at one width, the running lanes gathered first every ``round_ticks``.

    Rounds of up to ``round_ticks`` batch steps; after each, when that leaves fewer chunks to
    compute (:func:`_sort_pays`), the lanes (state and problem data) are permuted so that the
    running ones come first (a stable sort on ``inner_done``). Each step runs chunk by chunk
    (:func:`tick_in_chunks`, :data:`TICK_LANES` lanes; a width that is not a multiple of it takes
    whole-batch steps whose per-lane work skips idle chunks, :func:`lgpjax.nlp.newton.per_problem`),
    so a round costs about ``ceil(running / TICK_LANES)`` chunks, without compiling smaller widths.
    Lanes where ``live`` is False (padding) start done. At the end the lanes are put back in their
    order.
    """
    prm = _params(prm, batch.init.dtype)
    width = batch.init.shape[0]
    chunked = width % TICK_LANES == 0
    group = TICK_LANES if chunked else lane_chunk(static)  # the lanes that are computed or skipped together
    state = per_problem(static, lambda p: init_state(p, prm, static), batch, active=live)
    state = state._replace(done=state.done | ~live, inner_done=state.inner_done | ~live)
    budget = max_ticks(static)

    def cond(carry):
        t, st, _, _ = carry
        return (t < budget) & jnp.any(~st.inner_done)

    def body(carry):
        t, st, b, lanes = carry
        ticks = jnp.minimum(round_ticks, budget - t)
        st = run_ticks(st, b, static, prm, ticks, chunked=chunked)
        return (t + ticks,) + jax.lax.cond(_sort_pays(st.inner_done, group), _running_first, lambda *c: c, st, b, lanes)

    lanes = jnp.arange(width, dtype=jnp.int32)
    _, state, _, lanes = jax.lax.while_loop(cond, body, (jnp.zeros((), jnp.int32), state, batch, lanes))
    state = jax.tree.map(lambda a: a[jnp.argsort(lanes)], state)
    return jax.vmap(lambda s, p: finish(s, p, prm))(state, batch)


def _solve_compacting(batch: ProblemBatch, options: SolverOptions, mesh=None) -> BatchSolution:
    """:func:`solve` in chunks of ``options.chunk_iterations`` batch steps, compacting on the device between chunks.

    After each chunk every lane's state is stored at its problem's index of a full-width
    state, the number of problems still running is read (one scalar), and when it fits
    a smaller width (a power of two; times the device count with a mesh) the running
    lanes are gathered into a batch of that width (on the device: no array leaves it).
    """
    static, prm = options.static, options.params()
    place = (lambda tree: tree) if mesh is None else (lambda tree: shard(tree, mesh))  # noqa: E731
    batch = place(batch)
    final = _init_jit(batch, prm, static)
    state, cur_batch = final, batch
    lanes = place(jnp.arange(batch.init.shape[0], dtype=jnp.int32))
    width = batch.init.shape[0]
    left = max_ticks(static)
    while True:
        ticks = min(options.chunk_iterations, left)
        state = _ticks_jit(state, cur_batch, prm, static, ticks)
        left -= ticks
        final = _store_jit(final, state, lanes)
        running = int(jnp.sum(~state.inner_done & (lanes >= 0)))
        if left <= 0 or running == 0:
            break
        size = padded_width(running, mesh)
        if size < width:
            state, cur_batch, lanes = (place(t) for t in _compact_jit(state, cur_batch, lanes, size))
            width = size
    return _finish_jit(final, batch, prm, static)


def _sorts(options: SolverOptions, mesh, width: int | None = None) -> bool:
    """A batch (of ``width`` lanes) is solved by :func:`_solve_sorted_jit`: CPU lanes in chunks, no mesh,
    regrouping on (``chunk_iterations``), and the batch wider than a chunk."""
    chunk = lane_chunk(options.static)
    return (options.chunk_iterations is not None and mesh is None and chunk > 0
            and (width is None or chunk < width))


def solve(batch: ProblemBatch, options: SolverOptions = SolverOptions(), *, mesh=None,
          live: int | None = None) -> BatchSolution:
    """Solve a padded batch with the jitted, vmapped solver.

    With ``options.chunk_iterations`` (the default) the problems still running are regrouped
    during the solve, so that finished problems stop costing:

    * on CPUs (lanes in chunks, :func:`lgpjax.nlp.newton.lane_chunk` > 0, no mesh) in one call
      at one width: every ``sort_iterations`` steps the running lanes are sorted first, and the
      chunks without a running lane are skipped (:func:`_solve_sorted_jit`; one compiled variant
      per bucket and width);
    * otherwise (GPUs, a mesh) by compaction into a smaller batch (a power of two) between
      calls of ``chunk_iterations`` steps (:func:`_solve_compacting`).

    The results are those of the uncompacted solve up to rounding (``chunk_iterations=None``,
    or a batch of one: one call, as :func:`solve_device`).

    Args:
      batch: host (numpy) or device batch from :func:`lgpjax.nlp.batch.build_batch`.
      options: solver configuration; ``options.block_size`` must divide the padded steps.
      mesh: optional one-axis device mesh (:func:`lgpjax.nlp.sharding.batch_mesh`): the
        batch is split over its devices (its size must be a multiple of the device count).
      live: the first ``live`` lanes are problems, the rest padding that need not be solved
        (their results are meaningless); None: every lane.

    Returns:
      :class:`BatchSolution` of device arrays (float64 when ``options.dtype == "float64"``).
    """
    _check_blocks(batch, options)
    width = batch.init.shape[0]
    if mesh is not None and width % mesh.devices.size:
        raise ConfigError(f"a batch of {width} problems cannot be split over {mesh.devices.size} devices")
    if live is not None and not 1 <= live <= width:
        raise ConfigError(f"live={live} must be between 1 and the batch width {width}")
    with jax.enable_x64(options.dtype == "float64"):
        device_batch = to_device(batch, options.dtype)
        if options.chunk_iterations is None or width == 1:
            placed = device_batch if mesh is None else shard(device_batch, mesh)
            return _solve_jit(placed, options.params(), options.static)
        if _sorts(options, mesh, width):
            mask = jnp.arange(width) < (width if live is None else live)
            return _solve_sorted_jit(device_batch, options.params(), mask, options.static, options.sort_iterations)
        return _solve_compacting(device_batch, options, mesh)


def _solution(problem: NLPProblem, out: BatchSolution, j: int, seconds: float, warnings: tuple[str, ...]) -> NLPSolution:
    T = problem.T
    trajectory = np.concatenate([np.asarray(problem.x0, np.float64)[None], np.asarray(out.x[j, :T], np.float64)])
    return NLPSolution(
        id=problem.id, status=STATUS_NAMES[int(out.status[j])], feasible=bool(out.feasible[j]),
        cost=float(out.cost[j]), max_violation=float(out.max_violation[j]), trajectory=trajectory,
        iterations=int(out.iterations[j]), time_s=seconds,
        multipliers=Multipliers(np.asarray(out.lam_eq[j, :T], np.float64), np.asarray(out.lam_in[j, :T], np.float64)),
        warnings=warnings,
    )


class _Verdict(NamedTuple):
    """What :func:`_better` compares of one lane's result."""

    feasible: bool
    cost: float
    max_violation: float


def _verdict(out: BatchSolution, j: int) -> _Verdict:
    return _Verdict(bool(out.feasible[j]), float(out.cost[j]), float(out.max_violation[j]))


def _better(a: _Verdict, b: _Verdict) -> bool:
    """``a`` beats ``b``: feasible first, then lower cost; among infeasible, lower violation."""
    if a.feasible != b.feasible:
        return a.feasible
    return a.cost < b.cost if a.feasible else a.max_violation < b.max_violation


_DISPATCH = threading.Lock()
"""Held by a thread of :func:`solve_problems` while it dispatches its part, so that a new shape is traced
(Python, under the GIL) by one thread and found cached by the others, instead of traced by each; the
execution, after the asynchronous dispatch, runs outside the lock. (Its effect on a cold call was
within this machine's run-to-run noise.)"""

MIN_THREAD_LANES = TICK_LANES
"""A CPU batch is split over threads (:func:`_thread_groups`) into parts of at least this many lanes (one
chunk of :data:`TICK_LANES`): a batch of fewer than twice as many stays whole."""


def _threads(options: SolverOptions, mesh) -> int:
    """Host threads for :func:`solve_problems`: ``options.threads`` (None: the cores this process may
    use) on a CPU sorted solve without a mesh, else 1."""
    if not on_cpu() or not _sorts(options, mesh):  # _sorts: no mesh, lanes in chunks
        return 1
    if options.threads is not None:
        return options.threads
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _thread_groups(horizons: Sequence[int], threads: int) -> list[np.ndarray]:
    """The lanes ``0..n-1`` split into ``k = min(threads, n // MIN_THREAD_LANES)`` groups (at least one) of
    similar work: sorted by decreasing horizon and dealt out in a snake order (0, 1, .., k-1, k-1, .., 0,
    ...), each group in increasing lane order. One group holds every lane."""
    n = len(horizons)
    k = max(1, min(threads, n // MIN_THREAD_LANES))
    if k == 1:
        return [np.arange(n)]
    ranked = np.argsort(-np.asarray(horizons), kind="stable")
    turn = np.arange(n) % (2 * k)
    owner = np.where(turn < k, turn, 2 * k - 1 - turn)
    return [np.sort(ranked[owner == g]) for g in range(k)]


MIN_SPLIT_SAVING = 0.2
""":func:`horizon_classes` splits the lanes in two only when that saves at least this fraction of the padded
steps (a second shape is one more compile: about 7 s on this project's 2-core CPU)."""


def horizon_classes(horizons: Sequence[int], step_multiple: int = 64) -> list[np.ndarray]:
    """The lanes ``0..n-1`` (of horizons ``T_j``) in at most two classes of padded horizon: the long lanes
    padded to ``S = step_multiple * ceil(max T / step_multiple)`` and the short ones (``T_j <= s``) to the
    cut ``s`` (a multiple of ``step_multiple``) that minimises the padded steps
    ``n_short s + n_long S``; one class when the best cut saves less than :data:`MIN_SPLIT_SAVING` of
    ``n S`` or leaves fewer than :data:`MIN_THREAD_LANES` short lanes. Each class is a batch of its own
    bucket (its own disc counts too): every Newton step costs in proportion to the padded steps, and
    a short problem padded to the longest horizon pays for steps it does not have.
    The long class comes first; each lists its lanes in increasing order."""
    T = np.asarray(horizons, dtype=np.int64)
    n = T.size
    S = step_multiple * -(-int(T.max(initial=1)) // step_multiple)
    best, cut = n * S, None
    for s in range(step_multiple, S, step_multiple):
        short = int(np.sum(T <= s))
        work = short * s + (n - short) * S
        if short >= MIN_THREAD_LANES and short < n and work < best:
            best, cut = work, s
    if cut is None or best > (1.0 - MIN_SPLIT_SAVING) * n * S:
        return [np.arange(n)]
    return [np.flatnonzero(T > cut), np.flatnonzero(T <= cut)]


def solve_problems(
    problems: Sequence[NLPProblem],
    options: SolverOptions = SolverOptions(),
    *,
    bucket: Bucket | None = None,
    batch_size: int | None = None,
    mesh=None,
) -> list[NLPSolution]:
    """Solve NLPs in padded batches with :func:`solve`; results in input order.

    Without a ``bucket`` the lanes (problems and their starts) are padded in up to two buckets of
    horizon (``options.horizon_split``, :func:`horizon_classes`). On CPUs the lanes of a bucket, 16
    or more, are split into up to ``options.threads`` parts of similar horizons
    (:func:`_thread_groups`), and the parts are solved at once in host threads (one XLA computation
    per core), the longest first; with ``penalty_starts`` the threads are shared out over the
    penalties first (two cores, two penalties: each penalty's lanes of a bucket in one part).

    Args:
      problems: the NLPs.
      options: solver configuration (``options.starts > 1`` or ``options.homotopy``: multi-start;
        ``options.penalty_starts``: every lane solved again at each of those initial penalties, in
        further calls of the same compiled solver; the best feasible of all is returned, its
        ``iterations`` summed over them).
      bucket: padded sizes for the batch (default: :func:`lgpjax.nlp.batch.bucket_for`
        of the lanes of each horizon class). Fixing it (and ``batch_size``) for a whole run compiles
        the solver once.
      batch_size: padded width of every call (default: on CPUs :func:`lgpjax.nlp.sharding.sorted_width`
        of the largest thread part, elsewhere :func:`lgpjax.nlp.sharding.batch_width` of the number of
        problems and their starts); must hold the problems times ``starts``; the homotopy starts
        beyond it run in further calls of the same width.
      mesh: optional device mesh to split the batch over (:mod:`lgpjax.nlp.sharding`).

    Returns:
      One :class:`NLPSolution` per problem. ``time_s`` is the batch's wall time (host
      transfers included) divided by the number of problems.
    """
    problems = list(problems)
    if not problems:
        return []
    enable_compile_cache()
    start = time.perf_counter()
    for p in problems:
        validate_problem(p)  # before the starts are derived from them
    expanded, owner = expand_starts(problems, options.starts, options.homotopy)
    if batch_size is not None and batch_size < len(problems) * options.starts:
        raise ConfigError(f"batch_size={batch_size} cannot hold {len(problems) * options.starts} problems "
                          f"({len(problems)} x {options.starts} starts)")
    variants = [options] + [replace(options, mu_init=float(mu)) for mu in options.penalty_starts]
    threads = _threads(options, mesh)
    plan = _plan_calls(expanded, options, len(variants), threads, bucket, batch_size, mesh)

    def solve_call(job: tuple[int, int, np.ndarray]) -> BatchSolution:
        k, ci, rows = job
        batch = take(plan.hosts[ci], np.concatenate([rows, np.zeros(plan.widths[ci] - rows.size, int)]))
        with _DISPATCH:  # one thread traces and compiles a new shape, the others then find it cached
            out = solve(batch, variants[k], mesh=mesh, live=rows.size)  # returns once dispatched (asynchronous)
        return jax.device_get(out)

    if len(plan.jobs) > 1 and threads > 1:
        with ThreadPoolExecutor(min(len(plan.jobs), threads)) as pool:
            parts = list(pool.map(solve_call, plan.jobs))
    else:
        parts = [solve_call(job) for job in plan.jobs]
    found = {(k, int(plan.classes[ci][r])): (out, q)
             for (k, ci, rows), out in zip(plan.jobs, parts) for q, r in enumerate(rows)}
    return _best_of(problems, owner, found, len(variants), (time.perf_counter() - start) / len(problems))


class _CallPlan(NamedTuple):
    """The calls of :func:`solve_problems`: its lanes in horizon classes, each class one padded batch."""

    classes: list[np.ndarray]  # the lane numbers (into the expanded problems) of each class
    hosts: list[ProblemBatch]  # each class's host batch, its rows in the order of ``classes``
    widths: list[int]  # each class's call width
    jobs: list[tuple[int, int, np.ndarray]]  # (penalty variant, class, rows of its batch), the most work first


def _plan_calls(expanded: Sequence[NLPProblem], options: SolverOptions, variants: int, threads: int,
                bucket: Bucket | None, batch_size: int | None, mesh) -> _CallPlan:
    """The horizon classes (:func:`horizon_classes`, one class with a given ``bucket``), their buckets and
    host batches, the call width of each, and the calls: every class's thread groups
    (:func:`_thread_groups`, the threads shared out over the ``variants`` penalties) cut to the width,
    once per penalty variant."""
    n = len(expanded)
    horizons = [p.T for p in expanded]
    if bucket is not None:
        classes, buckets = [np.arange(n)], [bucket]
    else:
        classes = horizon_classes(horizons, options.step_multiple) if options.horizon_split else [np.arange(n)]
        buckets = [bucket_for([expanded[j] for j in c], options.step_multiple) for c in classes]
    per_variant = max(1, -(-threads // variants))  # threads per variant
    groups = [_thread_groups([horizons[j] for j in c], per_variant) for c in classes]  # rows of the class's batch
    if batch_size is not None:
        widths = [int(batch_size)] * len(classes)
    elif _sorts(options, mesh):
        widths = [sorted_width(max(g.size for g in gs)) for gs in groups]
    else:
        widths = [batch_width(c.size, mesh) for c in classes]
    # a fixed width too narrow for a group (the homotopy starts): several calls of it
    jobs = [(k, ci, g[lo:lo + widths[ci]]) for k in range(variants) for ci, gs in enumerate(groups)
            for g in gs for lo in range(0, g.size, widths[ci])]
    jobs.sort(key=lambda job: -buckets[job[1]].steps * job[2].size)  # so that the threads finish together
    # the lanes are the problems solve_problems validated, with the start paths derived from them
    hosts = [build_batch([expanded[j] for j in c], b, validated=True) for c, b in zip(classes, buckets)]
    return _CallPlan(classes, hosts, widths, jobs)


def _best_of(problems: Sequence[NLPProblem], owner: Sequence[int], found: dict, variants: int,
             seconds: float) -> list[NLPSolution]:
    """Per problem the best (:func:`_better`) of its lanes' solutions over every penalty variant, its
    ``iterations`` summed over them; ``found[k, j]`` is ``(output, row)`` of lane ``j`` at variant ``k``.
    Only the winner of each problem is converted into an :class:`NLPSolution`."""
    best: list[tuple[_Verdict, BatchSolution, int] | None] = [None] * len(problems)
    iterations = [0] * len(problems)
    for k in range(variants):  # variant by variant, lane by lane: the order that breaks ties
        for j, i in enumerate(owner):
            out, q = found[k, j]
            iterations[i] += int(out.iterations[q])
            verdict = _verdict(out, q)
            if best[i] is None or _better(verdict, best[i][0]):
                best[i] = (verdict, out, q)
    return [replace(_solution(problem, out, q, seconds, problem_warnings(problem)), iterations=iterations[i])
            for i, (problem, (_, out, q)) in enumerate(zip(problems, best))]
