"""Random, realistic trajectory-NLP instances on the reference scene (for examples, tests, benchmarks).

An instance is the Level-3 NLP of one action skeleton of the set-table task
(DESIGN.md sections 3 and 4): the robot alternates ``move L`` phases with
``pick`` / ``place`` phases; every move ends with a waypoint equality on the
limit circle of its destination ``L``, and the last waypoint, at ``t = T``, is the
goal manifold. Obstacles are the furniture and chair discs of
:func:`lgpjax.scene.reference_scene` plus a few human placements (discs of radius
``HUMAN_RADIUS``). Phase lengths are the paper's (move 30, pick 5, place 5 steps at
10 Hz) unless a total horizon ``T`` is requested, in which case the move phases
are stretched evenly so that the phases sum to ``T``.

Everything is seeded numpy: the same ``(seed, arguments)`` always gives the same
problems, so the CLI's ``nlp example``, the tests and ``bench/nlp.py`` share
instances.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lgpjax.errors import LgpjaxError
from lgpjax.nlp.problem import NLPProblem, Obstacle, Waypoint
from lgpjax.scene import HUMAN_RADIUS, Scene, reference_scene

PHASE_STEPS: dict[str, int] = {"move": 30, "pick": 5, "place": 5}
"""Paper's phase durations in steps (10 Hz)."""

_HUMAN_CLEARANCE = 0.15  # free gap (m) kept between a human disc and any other obstacle disc
_START_CLEARANCE = 0.1  # free gap (m) between the robot disc at x_0 and every obstacle


def skeleton_phases(n_actions: int, T: int | None = None) -> list[tuple[str, int]]:
    """Phases ``[(kind, steps), ...]`` of a skeleton of ``n_actions`` alternating move / pick-or-place.

    Actions are ``move, pick, move, place, move, pick, ...``. With ``T`` given, the
    pick / place phases keep 5 steps and the move phases share the rest as evenly as
    possible (the later moves get the remainder), so the phases sum to ``T`` exactly.
    """
    if n_actions < 1:
        raise LgpjaxError(f"a skeleton needs at least one action, got n_actions={n_actions}")
    kinds = []
    for i in range(n_actions):
        if i % 2 == 0:
            kinds.append("move")
        else:
            kinds.append("pick" if (i // 2) % 2 == 0 else "place")
    steps = [PHASE_STEPS[k] for k in kinds]
    if T is not None:
        n_moves = kinds.count("move")
        fixed = sum(s for k, s in zip(kinds, steps) if k != "move")
        free = T - fixed
        if free < n_moves:
            raise LgpjaxError(
                f"T={T} is too short for {n_actions} actions ({fixed} steps of pick/place "
                f"leave {free} for {n_moves} moves)"
            )
        base, extra = divmod(free, n_moves)
        move_steps = [base] * (n_moves - extra) + [base + 1] * extra
        it = iter(move_steps)
        steps = [next(it) if k == "move" else s for k, s in zip(kinds, steps)]
    return list(zip(kinds, steps))


def _static_obstacles(scene: Scene) -> list[Obstacle]:
    return [Obstacle((float(x), float(y)), float(r)) for x, y, r in scene.static_obstacles()]


def _is_clear(point: np.ndarray, radius: float, obstacles: Sequence[Obstacle], gap: float) -> bool:
    """True when the disc ``(point, radius)`` keeps ``gap`` from every obstacle disc."""
    return all(
        np.linalg.norm(point - np.asarray(o.center)) >= o.radius + radius + gap for o in obstacles
    )


def _random_free_point(
    rng: np.random.Generator, scene: Scene, radius: float, obstacles: Sequence[Obstacle], gap: float
) -> np.ndarray:
    lim = scene.half_extent - 0.4
    for _ in range(1000):
        p = rng.uniform(-lim, lim, size=2)
        if _is_clear(p, radius, obstacles, gap):
            return p
    raise LgpjaxError("could not place a disc in free space after 1000 tries")  # pragma: no cover


def _human_on_route(
    rng: np.random.Generator,
    scene: Scene,
    route: Sequence[str],
    obstacles: Sequence[Obstacle],
) -> np.ndarray | None:
    """A human standing in the gap between the limit circles of two consecutive destinations.

    Such a human blocks the straight route, so the obstacle constraint is active at the
    optimum (a "tight" instance). Returns None when no clear spot is found.
    """
    pairs = [(a, b) for a, b in zip(route[:-1], route[1:]) if a != b]
    rng.shuffle(pairs)
    for a, b in pairs:
        la, lb = scene.location(a), scene.location(b)
        ca, cb = np.asarray(la.center), np.asarray(lb.center)
        u = (cb - ca) / np.linalg.norm(cb - ca)
        lo, hi = la.limit_radius, np.linalg.norm(cb - ca) - lb.limit_radius
        if hi <= lo:
            continue
        for _ in range(20):
            s = rng.uniform(lo + 0.25 * (hi - lo), lo + 0.75 * (hi - lo))
            offset = rng.uniform(-0.15, 0.15)
            p = ca + s * u + offset * np.array([-u[1], u[0]])
            if _is_clear(p, HUMAN_RADIUS, obstacles, _HUMAN_CLEARANCE):
                return p
    return None


def skeleton_problem(
    rng: np.random.Generator,
    *,
    n_actions: int = 16,
    T: int | None = None,
    n_humans: int = 2,
    humans_on_route: int = 0,
    scene: Scene | None = None,
    problem_id: str = "instance",
    start: tuple[float, float] | None = None,
) -> NLPProblem:
    """One random skeleton NLP on ``scene`` (default: the reference scene).

    Args:
      rng: numpy random generator (all randomness comes from it).
      n_actions: number of actions of the skeleton (``move, pick, move, place, ...``).
      T: total horizon; None uses the paper's phase lengths (move 30, pick / place 5).
      n_humans: number of human placements (discs of radius 0.2) added as obstacles.
      humans_on_route: how many of those humans stand in the gap between two consecutive
        destinations (blocking the straight route, so the obstacle constraint is active).
      scene: the scene; its furniture and chairs are obstacles, its locations destinations.
      problem_id: the problem's id.
      start: ``x_0``; None draws a random point at least 0.1 m clear of every obstacle.

    Returns:
      An :class:`NLPProblem` with default weights, ``init=None``.
    """
    scene = scene or reference_scene()
    phases = skeleton_phases(n_actions, T)
    names = list(scene.location_names)
    # Destinations: a pick at any location, the following place at another one.
    route: list[str] = []
    previous = None
    for kind, _ in phases:
        if kind == "move":
            choices = [n for n in names if n != previous]
            previous = choices[int(rng.integers(len(choices)))]
            route.append(previous)
    obstacles = _static_obstacles(scene)
    humans: list[Obstacle] = []
    for i in range(n_humans):
        p = _human_on_route(rng, scene, route, obstacles + humans) if i < humans_on_route else None
        if p is None:
            p = _random_free_point(rng, scene, HUMAN_RADIUS, obstacles + humans, _HUMAN_CLEARANCE)
        humans.append(Obstacle((float(p[0]), float(p[1])), HUMAN_RADIUS))
    obstacles += humans
    if start is None:
        x0 = _random_free_point(rng, scene, scene.robot_radius, obstacles, _START_CLEARANCE)
    else:
        x0 = np.asarray(start, dtype=float)
    waypoints: list[Waypoint] = []
    t = 0
    moves = iter(route)
    last = None
    for kind, steps in phases:
        t += steps
        if kind == "move":
            last = scene.location(next(moves))
            waypoints.append(Waypoint(t, (float(last.center[0]), float(last.center[1])), last.limit_radius))
    if waypoints[-1].t != t:  # the skeleton ends with a pick / place: stay on the last limit circle
        waypoints.append(Waypoint(t, waypoints[-1].center, waypoints[-1].radius))
    return NLPProblem(
        id=problem_id,
        x0=(float(x0[0]), float(x0[1])),
        T=t,
        waypoints=tuple(waypoints),
        obstacles=tuple(obstacles),
        dt=0.1,
        robot_radius=scene.robot_radius,
    )


def example_problems(n: int, seed: int = 0) -> list[NLPProblem]:
    """``n`` varied instances with the paper's phase lengths: 2..8 actions, 1..3 humans.

    About half of them have a human standing on the route (an active obstacle constraint).
    """
    if n < 1:
        raise LgpjaxError(f"the number of instances must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    problems = []
    for k in range(n):
        n_humans = int(rng.integers(1, 4))
        problems.append(
            skeleton_problem(
                rng,
                n_actions=int(rng.integers(2, 9)),
                n_humans=n_humans,
                humans_on_route=int(rng.integers(0, 2)),
                problem_id=f"example-{seed}-{k}",
            )
        )
    return problems


def single_benchmark_problem(seed: int = 0) -> NLPProblem:
    """The ``bench/nlp.py single`` instance: a 16-action skeleton stretched to T = 450.

    8 moves (51-52 steps each) alternate with 8 pick / place phases of 5 steps, so the
    horizon is the paper's ~450 steps of a 16-action skeleton; 8 obstacles: table, two
    shelves, two chairs and three human placements (one standing on the route).
    """
    rng = np.random.default_rng(seed)
    return skeleton_problem(
        rng, n_actions=16, T=450, n_humans=3, humans_on_route=1, problem_id=f"single-{seed}",
        start=reference_scene().robot_start,
    )


def mixed_batch_problems(n: int = 64, seed: int = 0, t_min: int = 60, t_max: int = 450) -> list[NLPProblem]:
    """``n`` skeleton NLPs with horizons drawn uniformly in ``[t_min, t_max]``.

    The number of actions grows with the horizon (``2 round(T / 56)``, 2..16, so moves
    last ~50 steps), each with 2-3 humans, one of them on the route for every other problem.
    """
    rng = np.random.default_rng(seed)
    problems = []
    for k in range(n):
        T = int(rng.integers(t_min, t_max + 1))
        n_actions = 2 * min(8, max(1, round(T / 56)))
        problems.append(
            skeleton_problem(
                rng, n_actions=n_actions, T=T, n_humans=int(rng.integers(2, 4)),
                humans_on_route=k % 2, problem_id=f"mixed-{seed}-{k}",
            )
        )
    return problems


def infeasible_problem(T: int = 40, problem_id: str = "infeasible-goal-in-table") -> NLPProblem:
    """A problem with no feasible point: the goal circle lies inside the table's obstacle disc.

    Goal circle: centre = table centre, radius 0.4; every point on it has smooth distance
    ``d <= 0.4 - 0.8 - 0.1 = -0.5`` to the table, so ``|h_T| + max(0, -d(x_T)) >= 0.5`` and
    the max violation is at least 0.25 m at any trajectory.
    """
    scene = reference_scene()
    table = scene.location("table")
    return NLPProblem(
        id=problem_id,
        x0=scene.robot_start,
        T=T,
        waypoints=(Waypoint(T, (float(table.center[0]), float(table.center[1])), 0.4),),
        obstacles=tuple(_static_obstacles(scene)),
    )


__all__ = [
    "PHASE_STEPS",
    "example_problems",
    "infeasible_problem",
    "mixed_batch_problems",
    "single_benchmark_problem",
    "skeleton_phases",
    "skeleton_problem",
]
