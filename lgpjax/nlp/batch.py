"""Padded, fixed-shape problem batches and their shape buckets.

A :class:`ProblemBatch` is a pytree (NamedTuple) of arrays whose leading axis is the
problem; inside ``jax.vmap`` the same type holds one problem (no leading axis). Three
sizes are padded:

* steps ``S >= T``: per-step arrays cover steps ``1..S`` (index ``s - 1``); padded steps
  have ``step number > n_steps`` and are frozen by the solver (identity block in the
  Newton matrix, zero gradient); moving-disc centres cover steps ``0..S``;
* static discs ``M``: ``obs_mask`` False for padding;
* moving discs ``Mm`` (0 when no problem of the batch has one): ``mov_mask`` False for padding.

Every disc carries an inclusive activity window ``from <= t <= to`` in steps (default
``0..T``). Waypoint equalities are stored per step (``eq_mask``, ``eq_center``,
``eq_radius``): a hold ``t..t_end`` marks each of its steps.

Padding never changes a result: masked discs, steps and equalities enter no sum (they
are excluded, not given a large distance), so a problem's iterates do not depend on the
bucket or on the rest of the batch.

:func:`bucket_for` rounds sizes up to a small set (steps to a multiple of
``step_multiple``, disc counts to powers of two) so that one compiled solver serves
many batches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from lgpjax.nlp.init_path import initial_path
from lgpjax.nlp.problem import NLPProblem, ProblemError, validate_problem

__all__ = ["Bucket", "ProblemBatch", "ProblemError", "bucket_for", "build_batch", "merge_buckets", "take", "to_device"]


class Bucket(NamedTuple):
    """Static padded sizes of a batch.

    Attributes:
      steps: padded horizon ``S`` (>= every problem's ``T``).
      obstacles: padded static-disc count ``M``.
      moving: padded moving-disc count ``Mm`` (0: no moving discs).
    """

    steps: int
    obstacles: int
    moving: int = 0


class ProblemBatch(NamedTuple):
    """Traced arrays of ``N`` padded problems (shapes with the leading ``N``; inside vmap without it).

    Attributes:
      x0: ``[N, 2]`` fixed start ``x_0``; x_prev: ``[N, 2]`` fixed ``x_{-1}``.
      n_steps: ``[N]`` int, the real horizon ``T``.
      dt, robot_radius, margin: ``[N]``.
      w_acc, w_vel, w_obs, alpha, gamma: ``[N]`` weights (see :class:`lgpjax.nlp.problem.Weights`).
      eq_mask: ``[N, S]`` bool, an equality at step ``s``; eq_center ``[N, S, 2]``; eq_radius ``[N, S]``.
      obs_center: ``[N, M, 2]``; obs_radius, obs_from, obs_to (int): ``[N, M]``; obs_mask ``[N, M]`` bool.
      mov_center: ``[N, Mm, S + 1, 2]`` centres at steps ``0..S``; mov_radius, mov_from, mov_to, mov_mask: ``[N, Mm]``.
      init: ``[N, S, 2]`` initial ``x_1..x_S`` (padded steps repeat ``x_T``).
      lam_eq0, lam_in0: ``[N, S]`` initial multipliers (warm start; 0 by default).
    """

    x0: np.ndarray
    x_prev: np.ndarray
    n_steps: np.ndarray
    dt: np.ndarray
    robot_radius: np.ndarray
    margin: np.ndarray
    w_acc: np.ndarray
    w_vel: np.ndarray
    w_obs: np.ndarray
    alpha: np.ndarray
    gamma: np.ndarray
    eq_mask: np.ndarray
    eq_center: np.ndarray
    eq_radius: np.ndarray
    obs_center: np.ndarray
    obs_radius: np.ndarray
    obs_from: np.ndarray
    obs_to: np.ndarray
    obs_mask: np.ndarray
    mov_center: np.ndarray
    mov_radius: np.ndarray
    mov_from: np.ndarray
    mov_to: np.ndarray
    mov_mask: np.ndarray
    init: np.ndarray
    lam_eq0: np.ndarray
    lam_in0: np.ndarray

    @property
    def size(self) -> int:
        """Number of problems ``N``."""
        return int(self.x0.shape[0])

    @property
    def bucket(self) -> Bucket:
        """The padded sizes ``(S, M, Mm)``."""
        return Bucket(int(self.init.shape[-2]), int(self.obs_mask.shape[-1]), int(self.mov_mask.shape[-1]))


def pow2_at_least(n: int, minimum: int = 1) -> int:
    """The smallest power of two ``>= max(n, minimum)`` (``minimum`` itself if it is larger)."""
    return max(minimum, 1 << max(0, math.ceil(math.log2(max(n, 1)))))


def bucket_for(problems: Sequence[NLPProblem], step_multiple: int = 64) -> Bucket:
    """Smallest bucket holding every problem: ``S`` = max T rounded up to ``step_multiple``,
    static-disc count rounded up to a multiple of 4 (at least 8), moving-disc count to a
    multiple of 2 (0 when there are none):
    every Newton step touches every disc slot at every step, so padding discs costs time."""
    if not problems:
        raise ProblemError("no problems given")
    t_max = max(int(p.T) for p in problems)
    m_static = max(sum(o.centers is None for o in p.obstacles) for p in problems)
    m_moving = max(sum(o.centers is not None for o in p.obstacles) for p in problems)
    steps = step_multiple * math.ceil(max(t_max, 1) / step_multiple)
    return Bucket(steps, max(8, 4 * math.ceil(m_static / 4)), 2 * math.ceil(m_moving / 2))


def merge_buckets(*buckets: Bucket) -> Bucket:
    """The smallest bucket holding all of ``buckets`` (elementwise maximum)."""
    return Bucket(*(max(values) for values in zip(*buckets)))


def _fits(p: NLPProblem, bucket: Bucket) -> bool:
    moving = sum(o.centers is not None for o in p.obstacles)
    return p.T <= bucket.steps and len(p.obstacles) - moving <= bucket.obstacles and moving <= bucket.moving


def build_batch(problems: Sequence[NLPProblem], bucket: Bucket | None = None, step_multiple: int = 64, *,
                validated: bool = False) -> ProblemBatch:
    """Validate and pad ``problems`` into one host-side (numpy float64) :class:`ProblemBatch`.

    Args:
      problems: the NLPs; their order is the batch order.
      bucket: padded sizes (default :func:`bucket_for`); must hold every problem.
      step_multiple: step rounding used when ``bucket`` is None.
      validated: the caller has passed every problem through
        :func:`lgpjax.nlp.problem.validate_problem` already (the solver's starts: its checked
        problems with the initial paths it derived); they are not checked again.

    Returns:
      The batch; ``init`` is ``problem.init`` or :func:`lgpjax.nlp.init_path.initial_path`.
    """
    if not validated:
        for p in problems:
            validate_problem(p)
    if bucket is None:
        bucket = bucket_for(problems, step_multiple)
    S, M, Mm = bucket
    for p in problems:
        if not _fits(p, bucket):
            moving = sum(o.centers is not None for o in p.obstacles)
            raise ProblemError(
                f"problem {p.id!r}: (T, static discs, moving discs) = ({p.T}, {len(p.obstacles) - moving}, "
                f"{moving}) does not fit bucket {tuple(bucket)}"
            )
    n = len(problems)
    f = np.float64
    out = dict(
        x0=np.zeros((n, 2), f), x_prev=np.zeros((n, 2), f), n_steps=np.zeros((n,), np.int32),
        dt=np.zeros((n,), f), robot_radius=np.zeros((n,), f), margin=np.zeros((n,), f),
        w_acc=np.zeros((n,), f), w_vel=np.zeros((n,), f), w_obs=np.zeros((n,), f),
        alpha=np.zeros((n,), f), gamma=np.ones((n,), f),
        eq_mask=np.zeros((n, S), bool), eq_center=np.zeros((n, S, 2), f), eq_radius=np.zeros((n, S), f),
        obs_center=np.zeros((n, M, 2), f), obs_radius=np.zeros((n, M), f),
        obs_from=np.ones((n, M), np.int32), obs_to=np.zeros((n, M), np.int32), obs_mask=np.zeros((n, M), bool),
        mov_center=np.zeros((n, Mm, S + 1, 2), f), mov_radius=np.zeros((n, Mm), f),
        mov_from=np.ones((n, Mm), np.int32), mov_to=np.zeros((n, Mm), np.int32), mov_mask=np.zeros((n, Mm), bool),
        init=np.zeros((n, S, 2), f), lam_eq0=np.zeros((n, S), f), lam_in0=np.zeros((n, S), f),
    )
    for i, p in enumerate(problems):
        out["x0"][i] = p.x0
        out["x_prev"][i] = p.x0 if p.x_prev is None else p.x_prev
        out["n_steps"][i] = p.T
        out["dt"][i] = p.dt
        out["robot_radius"][i] = p.robot_radius
        out["margin"][i] = p.margin
        w = p.weights
        out["w_acc"][i], out["w_vel"][i], out["w_obs"][i] = w.acceleration, w.velocity, w.obstacle
        out["alpha"][i], out["gamma"][i] = w.alpha, w.gamma
        for wp in p.waypoints:
            out["eq_mask"][i, wp.t - 1 : wp.last] = True
            out["eq_center"][i, wp.t - 1 : wp.last] = wp.center
            out["eq_radius"][i, wp.t - 1 : wp.last] = wp.radius
        j = k = 0
        for ob in p.obstacles:
            t_from, t_to = (0, p.T) if ob.window is None else (int(ob.window[0]), min(int(ob.window[1]), p.T))
            if ob.centers is None:
                out["obs_center"][i, j] = ob.center
                out["obs_radius"][i, j] = ob.radius
                out["obs_from"][i, j], out["obs_to"][i, j] = t_from, t_to
                out["obs_mask"][i, j] = True
                j += 1
            else:
                centers = np.asarray(ob.centers, f)
                out["mov_center"][i, k, : p.T + 1] = centers
                out["mov_center"][i, k, p.T + 1 :] = centers[-1]
                out["mov_radius"][i, k] = ob.radius
                out["mov_from"][i, k], out["mov_to"][i, k] = t_from, t_to
                out["mov_mask"][i, k] = True
                k += 1
        init = initial_path(p) if p.init is None else np.asarray(p.init, dtype=f)
        out["init"][i, : p.T] = init
        out["init"][i, p.T :] = init[-1]
        if p.init_multipliers is not None:
            out["lam_eq0"][i, : p.T] = np.where(out["eq_mask"][i, : p.T], p.init_multipliers.equality, 0.0)
            out["lam_in0"][i, : p.T] = p.init_multipliers.inequality
    return ProblemBatch(**out)


def take(batch: ProblemBatch, index: np.ndarray) -> ProblemBatch:
    """The sub-batch (or re-ordered / repeated batch) ``batch[index]`` (host side)."""
    return ProblemBatch(*(np.asarray(a)[index] for a in batch))


def to_device(batch: ProblemBatch, dtype: str = "float64") -> ProblemBatch:
    """Host batch -> device arrays (floats in ``dtype``, ints int32, masks bool).

    Call under ``jax.enable_x64(True)`` for float64.
    """
    import jax.numpy as jnp

    fdtype = jnp.float64 if dtype == "float64" else jnp.float32

    def convert(a):
        a = np.asarray(a)
        if a.dtype == bool:
            return jnp.asarray(a)
        if np.issubdtype(a.dtype, np.integer):
            return jnp.asarray(a, jnp.int32)
        return jnp.asarray(a, fdtype)

    return ProblemBatch(*(convert(a) for a in batch))
