"""Host-side description of one trajectory NLP: the formulation of the reference optimiser.

Free variables ``x_1..x_T`` in R^2; ``x_0`` is the fixed start and ``x_{-1}`` the
fixed previous position (``x_prev``, default ``x_0``: the robot starts at rest). With
the discs present at step ``t`` (static or moving, inside their time window),
``d_i(x, t) = ||x - c_i(t)|| - r_i - rho`` and the soft-min
``d(x, t) = -(1/gamma) log sum_{i present at t} exp(-gamma d_i(x, t))``:

* cost
  ``f(x) = w_acc dt sum_{t=0}^{T-1} ||x_{t+1} - 2x_t + x_{t-1}||^2 / dt^4
  + w_vel dt sum_{t=0}^{T-1} ||x_{t+1} - x_t||^2 / dt^2
  + w_obs dt sum_{t=0}^{T-1} exp(-alpha d(x_t, t)) ||x_{t+1} - x_t||^2 / dt^2``
  (the obstacle term is an isometric, CHOMP-style potential: charged only while the
  robot moves; a step where no disc is present contributes nothing to it);
* equalities ``||x_s - c_k|| - r_k = 0`` at every step ``s = t_k .. t_end_k`` of
  every waypoint ``k`` (a hold keeps the robot on the circle through a pick / place);
* inequalities ``d(x_t, t) >= margin`` for ``t = 1..T`` (steps with a disc present).

A solution is feasible when ``max(max |h|, max max(0, margin - d)) <= tol``.

This module is plain Python / numpy (static, validated on the host); the traced,
padded batch is built from a list of these by :mod:`lgpjax.nlp.batch`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lgpjax.errors import LgpjaxError

DEFAULT_TOL = 1e-3

MAX_STEPS = 20_000
"""Largest horizon ``T`` accepted. The padded batch holds about 60 floats per step and
problem (iterate, bands of the Newton matrix, multipliers, penalties) plus two per step and
moving disc; 20,000 steps (2,000 s at 10 Hz, twenty times the planner's 1,000-step timeout)
keep one problem below about 10 MB, so a size typo fails here instead of in an allocation."""

MAX_OBSTACLES = 4096
"""Largest number of discs in one problem. Every Newton step touches each disc at every step, so
time and memory grow linearly in the disc count (the solver folds large disc sets in chunks,
:func:`lgpjax.nlp.derivatives.fold_discs`); one problem of T = 70 with 4096 discs solves on a
2-core CPU in bounded memory (``bench/results/nlp_discs_*.json``)."""

MAX_COORDINATE = 1.0e6
"""Largest magnitude (m) of a coordinate (start, centres, initial path) or length (radii, margin)
accepted: a room-scale NLP lives within metres, and beyond 1e6 m squared distances in float32 and
the exponentials of the obstacle potential lose every digit."""


def format_number(x: float) -> str:
    """``x`` in at most 4 significant digits (``1.235e+308``, ``0.05``): numbers in messages stay short."""
    return f"{float(x):.4g}"


class ProblemError(LgpjaxError):
    """A problem handed to the solver is malformed (the message names the problem id and field)."""


@dataclass(frozen=True)
class Weights:
    """Cost weights and smoothing constants.

    Attributes:
      acceleration: ``w_acc``, weight of the squared acceleration term.
      velocity: ``w_vel``, weight of the squared velocity term.
      obstacle: ``w_obs``, weight of the isometric obstacle potential.
      alpha: decay rate of the obstacle potential ``exp(-alpha d)`` (1/m).
      gamma: sharpness of the soft-min over discs (1/m).
    """

    acceleration: float = 20.0
    velocity: float = 0.0
    obstacle: float = 1e3
    alpha: float = 7.0
    gamma: float = 60.0


@dataclass(frozen=True)
class Waypoint:
    """Equality ``||x_s - center|| - radius = 0`` at every step ``s = t .. t_end`` (``1 <= t <= t_end <= T``).

    ``t_end`` None means the single step ``t``. A hold (``t_end > t``) keeps the robot on
    the circle through a pick or place phase.
    """

    t: int
    center: tuple[float, float]
    radius: float
    t_end: int | None = None

    @property
    def last(self) -> int:
        """The last constrained step (``t_end``, or ``t``)."""
        return self.t if self.t_end is None else self.t_end


@dataclass(frozen=True)
class Obstacle:
    """A disc obstacle of ``radius``: static at ``center``, or moving along ``centers``.

    Attributes:
      center: ``(x, y)`` of a static disc (None for a moving one).
      radius: disc radius (m); the robot keeps ``radius + robot_radius`` from its centre.
      window: optional inclusive step window ``(t_from, t_to)``: the disc exists only at
        those steps (``0 <= t_from <= t_to``); None: at every step.
      centers: for a moving disc, ``[T + 1, 2]``: its centre at steps ``0 .. T`` (a
        recorded or predicted human path); None for a static disc.
      name: optional label (messages, reports).
    """

    center: tuple[float, float] | None
    radius: float
    window: tuple[int, int] | None = None
    centers: np.ndarray | None = field(default=None, compare=False)
    name: str | None = None

    @staticmethod
    def moving(centers, radius: float, *, window: tuple[int, int] | None = None, name: str | None = None) -> "Obstacle":
        """A disc whose centre at step ``t`` is ``centers[t]`` (``centers [T + 1, 2]``)."""
        return Obstacle(None, float(radius), window, np.asarray(centers, dtype=np.float64), name)

    def center_at(self, t: int) -> np.ndarray:
        """The centre at step ``t``."""
        if self.centers is not None:
            return np.asarray(self.centers[t], dtype=np.float64)
        return np.asarray(self.center, dtype=np.float64)

    def active_at(self, t: int) -> bool:
        """True when the disc exists at step ``t``."""
        return self.window is None or self.window[0] <= t <= self.window[1]


@dataclass(frozen=True)
class Multipliers:
    """Lagrange multipliers of one NLP, per step (a warm start for a re-solve).

    Attributes:
      equality: ``[T]`` multiplier of the waypoint equality at steps ``1..T`` (0 where none).
      inequality: ``[T]`` multiplier (>= 0) of the obstacle inequality at steps ``1..T``.
    """

    equality: np.ndarray = field(compare=False)
    inequality: np.ndarray = field(compare=False)


@dataclass(frozen=True)
class NLPProblem:
    """One trajectory NLP.

    Attributes:
      id: identifier echoed in the solution.
      x0: fixed start position ``x_0``.
      T: number of free steps.
      waypoints: waypoint equalities (steps must not overlap); the last one ends at
        ``t = T`` in every skeleton NLP (the goal manifold), but any layout is accepted.
      obstacles: disc obstacles (static, windowed, moving).
      dt: time step (s).
      robot_radius: ``rho``.
      weights: cost weights.
      margin: inequality margin on the smooth distance.
      init: optional initial trajectory ``[T, 2]`` for ``x_1..x_T`` (None: the straight
        path of :func:`lgpjax.nlp.init_path.initial_path`).
      init_multipliers: optional warm-start multipliers (e.g. those of a previous solution,
        shifted: :func:`lgpjax.nlp.warm.shifted_warm_start`); None: zero.
      x_prev: the fixed position ``x_{-1}`` one step before the start (None: ``x_0``, at
        rest). A re-solve from a moving robot passes its previous position, so the
        acceleration term sees its velocity.
    """

    id: str
    x0: tuple[float, float]
    T: int
    waypoints: tuple[Waypoint, ...]
    obstacles: tuple[Obstacle, ...]
    dt: float = 0.1
    robot_radius: float = 0.1
    weights: Weights = field(default_factory=Weights)
    margin: float = 0.0
    init: np.ndarray | None = field(default=None, compare=False)
    init_multipliers: Multipliers | None = field(default=None, compare=False)
    x_prev: tuple[float, float] | None = None


@dataclass(frozen=True)
class NLPSolution:
    """Result of one solve (the CLI's output record).

    Attributes:
      id: the problem's id.
      status: ``"solved"``, ``"infeasible"`` or ``"max_iter"``.
      feasible: ``max_violation <= tol``.
      cost: ``f`` at the returned trajectory.
      max_violation: largest equality / inequality violation (m).
      trajectory: ``[T+1, 2]`` including ``x_0``.
      iterations: Newton (JAX) or interior-point (IPOPT) iterations used.
      time_s: wall time attributed to this problem (batch time / batch size for batched solves).
      multipliers: the multipliers at ``trajectory`` (None from backends that do not report them).
      warnings: notes on answers that need care (e.g. the start ``x0`` lies inside an obstacle).
    """

    id: str
    status: str
    feasible: bool
    cost: float
    max_violation: float
    trajectory: np.ndarray
    iterations: int
    time_s: float
    multipliers: Multipliers | None = field(default=None, compare=False)
    warnings: tuple[str, ...] = ()


# --- validation (host side, before any allocation or tracing) ----------------------------------


def _first_bad(values: np.ndarray, bad: np.ndarray) -> str:
    """``values[i] = v`` for the first index where ``bad`` holds (compact, for messages)."""
    index = np.unravel_index(int(np.argmax(bad)), bad.shape) if values.ndim else ()
    at = "" if not index else "[" + ", ".join(str(int(i)) for i in index) + "]"
    return f"{at} = {format_number(values[index])}" if at else format_number(values)


def _finite(value, what: str, pid: str, *, limit: float | None = MAX_COORDINATE) -> None:
    """``value`` (a number or an array) finite, and with ``limit`` within ``[-limit, limit]``."""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        number = float(value)  # a scalar passes without building an array (most of the fields)
        if math.isfinite(number) and (limit is None or abs(number) <= limit):
            return
    values = np.asarray(value, dtype=float)
    bad = ~np.isfinite(values)
    if np.any(bad):
        raise ProblemError(f"problem {pid!r}: {what} must be finite, got {what}{_first_bad(values, bad)}")
    if limit is not None:
        bad = np.abs(values) > limit
        if np.any(bad):
            raise ProblemError(f"problem {pid!r}: {what} must lie within +-{format_number(limit)} m, "
                               f"got {what}{_first_bad(values, bad)}")


def _point(value, what: str, pid: str) -> None:
    if (isinstance(value, tuple) and len(value) == 2 and all(type(v) in (int, float) for v in value)
            and all(math.isfinite(v) and abs(v) <= MAX_COORDINATE for v in value)):
        return  # a valid (x, y) of Python numbers, the usual case, without building an array
    if np.shape(value) != (2,):
        raise ProblemError(f"problem {pid!r}: {what} must be [x, y], got an array of shape {list(np.shape(value))}")
    _finite(value, what, pid)


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def validate_problem(p: NLPProblem) -> None:
    """Host-side checks before tracing; raises :class:`ProblemError` naming the id and field.

    Sizes are bounded (:data:`MAX_STEPS`, :data:`MAX_OBSTACLES`) before anything is allocated.
    """
    pid = p.id
    if not _is_int(p.T) or not 1 <= p.T <= MAX_STEPS:
        raise ProblemError(
            f"problem {pid!r}: T must be an integer in 1..{MAX_STEPS} (the size limit of one NLP), got {p.T!r}"
        )
    _point(p.x0, "x0", pid)
    if p.x_prev is not None:
        _point(p.x_prev, "x_prev", pid)
    _finite(p.dt, "dt", pid, limit=None)
    for name in ("robot_radius", "margin"):
        _finite(getattr(p, name), name, pid)
    if p.dt <= 0:
        raise ProblemError(f"problem {pid!r}: dt must be > 0, got {p.dt}")
    if p.robot_radius < 0:
        raise ProblemError(f"problem {pid!r}: robot_radius must be >= 0, got {p.robot_radius}")
    w = p.weights
    for name in ("acceleration", "velocity", "obstacle", "alpha", "gamma"):
        value = getattr(w, name)
        _finite(value, f"weights.{name}", pid, limit=None)
        if value < 0 or (name == "gamma" and value <= 0):
            raise ProblemError(f"problem {pid!r}: weights.{name} must be {'> 0' if name == 'gamma' else '>= 0'}, got {value}")
    if w.acceleration <= 0 and w.velocity <= 0:
        raise ProblemError(f"problem {pid!r}: weights.acceleration or weights.velocity must be > 0")
    if not p.waypoints:
        raise ProblemError(f"problem {pid!r}: needs at least one waypoint (the goal at t = T)")
    owner = np.full(p.T + 1, -1, dtype=np.int64)
    for k, wp in enumerate(p.waypoints):
        if not _is_int(wp.t) or not 1 <= wp.t <= p.T:
            raise ProblemError(f"problem {pid!r}: waypoints[{k}].t must be an integer in 1..{p.T}, got {wp.t!r}")
        if wp.t_end is not None and (not _is_int(wp.t_end) or not wp.t <= wp.t_end <= p.T):
            raise ProblemError(
                f"problem {pid!r}: waypoints[{k}].t_end must be an integer in {wp.t}..{p.T} (or null), got {wp.t_end!r}"
            )
        _point(wp.center, f"waypoints[{k}].center", pid)
        _finite(wp.radius, f"waypoints[{k}].radius", pid)
        if wp.radius < 0:
            raise ProblemError(f"problem {pid!r}: waypoints[{k}].radius must be >= 0, got {wp.radius}")
        span = owner[wp.t : wp.last + 1]
        taken = np.flatnonzero(span >= 0)
        if taken.size:
            s = wp.t + int(taken[0])
            raise ProblemError(
                f"problem {pid!r}: waypoints[{k}] and waypoints[{int(span[taken[0]])}] both constrain step {s} "
                "(waypoint steps must not overlap)"
            )
        span[:] = k
    if len(p.obstacles) > MAX_OBSTACLES:
        raise ProblemError(f"problem {pid!r}: {len(p.obstacles)} obstacles, more than the limit {MAX_OBSTACLES}")
    for i, ob in enumerate(p.obstacles):
        what = f"obstacles[{i}]"
        if ob.centers is None:
            if ob.center is None:
                raise ProblemError(f"problem {pid!r}: {what} needs a center or centers")
            _point(ob.center, f"{what}.center", pid)
        else:
            if ob.center is not None:
                raise ProblemError(f"problem {pid!r}: {what} has both center and centers (a disc is static or moving)")
            centers = np.asarray(ob.centers, dtype=float)
            if centers.shape != (p.T + 1, 2):
                raise ProblemError(
                    f"problem {pid!r}: {what}.centers must have shape [T + 1, 2] = [{p.T + 1}, 2] "
                    f"(one centre per step 0..T), got {list(centers.shape)}"
                )
            _finite(centers, f"{what}.centers", pid)
        _finite(ob.radius, f"{what}.radius", pid)
        if ob.radius < 0:
            raise ProblemError(f"problem {pid!r}: {what}.radius must be >= 0, got {ob.radius}")
        if ob.window is not None:
            if (len(ob.window) != 2 or not all(_is_int(v) for v in ob.window)
                    or not 0 <= ob.window[0] <= ob.window[1]):
                raise ProblemError(
                    f"problem {pid!r}: {what}.window must be two integers 0 <= t_from <= t_to, got {ob.window!r}"
                )
    if p.init is not None:
        init = np.asarray(p.init, dtype=float)
        if init.shape != (p.T, 2):
            raise ProblemError(f"problem {pid!r}: init must have shape [T, 2] = [{p.T}, 2], got {list(init.shape)}")
        _finite(init, "init", pid)
    if p.init_multipliers is not None:
        for name in ("equality", "inequality"):
            values = np.asarray(getattr(p.init_multipliers, name), dtype=float)
            if values.shape != (p.T,):
                raise ProblemError(
                    f"problem {pid!r}: init_multipliers.{name} must have shape [T] = [{p.T}], got {list(values.shape)}"
                )
            _finite(values, f"init_multipliers.{name}", pid, limit=None)
        if np.any(np.asarray(p.init_multipliers.inequality) < 0):
            raise ProblemError(f"problem {pid!r}: init_multipliers.inequality must be >= 0")


def problem_warnings(p: NLPProblem) -> tuple[str, ...]:
    """Notes on a valid problem whose answer needs care (copied into its solution).

    * the start ``x_0`` inside a disc present at step 0 or 1 (the trajectory starts in
      collision: the first steps must leave the disc however costly);
    * a waypoint circle entirely inside a disc present at one of its steps (that
      equality cannot be met together with the inequality there).
    """
    notes: list[str] = []
    x0 = np.asarray(p.x0, dtype=float)
    for i, ob in enumerate(p.obstacles):
        for t in (0, 1):
            if not ob.active_at(t):
                continue
            gap = float(np.linalg.norm(x0 - ob.center_at(t)) - ob.radius - p.robot_radius)
            if gap < p.margin:
                label = f" ({ob.name})" if ob.name else ""
                notes.append(
                    f"x0 lies inside obstacles[{i}]{label} at step {t} (clearance {format_number(gap)} m < margin {format_number(p.margin)} m): "
                    "the trajectory starts in collision"
                )
                break
    groups = [[(i, ob) for i, ob in enumerate(p.obstacles) if ob.centers is None],
              [(i, ob) for i, ob in enumerate(p.obstacles) if ob.centers is not None]]
    arrays = []  # per group: indices, centres ([M, 2] static, [M, T + 1, 2] moving), reach, first and last step
    for group in groups:
        if group:
            index = np.array([i for i, _ in group])
            centers = np.stack([np.asarray(ob.center if ob.centers is None else ob.centers, dtype=float) for _, ob in group])
            reach = np.array([ob.radius for _, ob in group]) + p.robot_radius + p.margin
            lo = np.array([0 if ob.window is None else ob.window[0] for _, ob in group])
            hi = np.array([p.T if ob.window is None else ob.window[1] for _, ob in group])
            arrays.append((index, centers, reach, lo, hi))
    for k, wp in enumerate(p.waypoints):
        c = np.asarray(wp.center, dtype=float)
        steps = np.arange(wp.t, wp.last + 1)
        hits = []  # (obstacle index, first step at which the circle lies inside it)
        for index, centers, reach, lo, hi in arrays:
            if centers.ndim == 2:  # static: the same distance at every step of the window within the span
                far = np.hypot(*(c - centers).T) + wp.radius  # the circle's farthest point from the centre
                first = np.maximum(wp.t, lo)
                inside = (far < reach) & (first <= np.minimum(wp.last, hi))
                hits += [(int(i), int(t)) for i, t in zip(index[inside], first[inside])]
            else:
                far = np.hypot(*np.moveaxis(c - centers[:, steps], -1, 0)) + wp.radius  # [M, steps]
                inside = (lo[:, None] <= steps) & (steps <= hi[:, None]) & (far < reach[:, None])
                rows = np.flatnonzero(inside.any(axis=1))
                hits += [(int(index[r]), int(steps[np.argmax(inside[r])])) for r in rows]
        for i, t in sorted(hits):
            notes.append(f"waypoints[{k}]'s circle lies inside obstacles[{i}] at step {t}: "
                         "it cannot be reached without collision")
    return tuple(notes)
