"""Random skeleton NLPs on a scene, for examples, tests and benchmarks: random skeletons through the builder.

An instance is the trajectory NLP (:func:`lgpjax.lgp.skeleton_nlp`) of a random
set-table skeleton: ``n_objects`` pick-and-place pairs ``move S, pick X S, move D,
place X D`` (source and destination are different random locations), optionally
followed by one more ``move``, plus human discs of radius ``HUMAN_RADIUS``:

* ``static``: a person standing still (half of them in the gap between two consecutive
  destinations of the route where that gap has a clear spot, so the obstacle constraint
  binds; else, and for the other half, at a random free point);
* ``window``: a person standing on the route (where a clear spot exists, else at a random
  free point) during a random window of 20..80 steps only;
* ``moving``: a person walking at 1 m/s between two random free points, standing at
  the first before and at the second after (one centre per step ``0..T``).

With the paper's phase lengths (move 30, pick / place 5 steps) a skeleton of ``k``
objects has ``T = 70 k`` (+30 with the final move). Everything is seeded numpy: the same
``(seed, arguments)`` always give the same problems.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lgpjax.errors import LgpjaxError
from lgpjax.lgp.skeleton_nlp import PhaseDurations, skeleton_nlp, skeleton_phases
from lgpjax.nlp.problem import NLPProblem, Obstacle, Waypoint
from lgpjax.geometry.scene import HUMAN_RADIUS, Scene, reference_scene

DISC_KINDS = ("static", "window", "moving")
OBJECTS = ("cup_red", "cup_green", "cup_blue", "cup_pink", "plate_red", "plate_green", "plate_blue",
           "plate_pink", "jug", "bowl")
_HUMAN_CLEARANCE = 0.15  # free gap (m) between a human disc and furniture / other humans
_START_CLEARANCE = 0.1  # free gap (m) between the robot disc at x_0 and every disc
WALK_SPEED = 1.0  # m/s of a moving human


def random_skeleton(rng: np.random.Generator, n_objects: int, scene: Scene, *, final_move: bool = False) -> list[tuple[str, ...]]:
    """``n_objects`` pick-and-place pairs between random distinct locations (+ one ``move`` when ``final_move``)."""
    if not 1 <= n_objects <= len(OBJECTS):
        raise LgpjaxError(f"n_objects must be in 1..{len(OBJECTS)}, got {n_objects}")
    names = list(scene.location_names)
    skeleton: list[tuple[str, ...]] = []
    for obj in rng.permutation(OBJECTS)[:n_objects]:
        source = names[int(rng.integers(len(names)))]
        target = [n for n in names if n != source][int(rng.integers(len(names) - 1))]
        skeleton += [("move", source), ("pick", str(obj), source), ("move", target), ("place", str(obj), target)]
    if final_move:
        last = skeleton[-1][-1]
        skeleton.append(("move", [n for n in names if n != last][int(rng.integers(len(names) - 1))]))
    return skeleton


def _static_discs(scene: Scene) -> list[tuple[np.ndarray, float]]:
    return [(np.array([x, y]), float(r)) for x, y, r in scene.static_obstacles()]


def _is_clear(point: np.ndarray, radius: float, discs: Sequence[tuple[np.ndarray, float]], gap: float) -> bool:
    return all(np.linalg.norm(point - c) >= r + radius + gap for c, r in discs)


def _free_point(rng: np.random.Generator, scene: Scene, radius: float, discs, gap: float) -> np.ndarray:
    lim = scene.half_extent - 0.4
    for _ in range(1000):
        p = rng.uniform(-lim, lim, size=2)
        if _is_clear(p, radius, discs, gap):
            return p
    raise LgpjaxError("could not place a disc in free space after 1000 tries")  # pragma: no cover


def _on_route(rng: np.random.Generator, scene: Scene, route: Sequence[str], discs) -> np.ndarray | None:
    """A point in the gap between the limit circles of two consecutive destinations (blocks the straight route)."""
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
            p = ca + s * u + rng.uniform(-0.15, 0.15) * np.array([-u[1], u[0]])
            if _is_clear(p, HUMAN_RADIUS, discs, _HUMAN_CLEARANCE):
                return p
    return None


def walking_path(a: np.ndarray, b: np.ndarray, t_start: int, T: int, dt: float = 0.1, speed: float = WALK_SPEED) -> np.ndarray:
    """``[T + 1, 2]``: at ``a`` until step ``t_start``, then straight to ``b`` at ``speed``, then at ``b``."""
    length = float(np.linalg.norm(b - a))
    steps = max(1, int(round(length / (speed * dt))))
    t = np.arange(T + 1)
    frac = np.clip((t - t_start) / steps, 0.0, 1.0)[:, None]
    return a[None] + frac * (b - a)[None]


def human_discs(rng: np.random.Generator, scene: Scene, route: Sequence[str], T: int, kinds: Sequence[str]) -> list[Obstacle]:
    """One human disc per entry of ``kinds`` (``static`` / ``window`` / ``moving``; module docstring)."""
    discs = _static_discs(scene)
    out: list[Obstacle] = []
    for i, kind in enumerate(kinds):
        if kind not in DISC_KINDS:
            raise LgpjaxError(f"unknown human disc kind {kind!r}; known: {', '.join(DISC_KINDS)}")
        if kind == "moving":
            a = _free_point(rng, scene, HUMAN_RADIUS, discs, _HUMAN_CLEARANCE)
            b = _free_point(rng, scene, HUMAN_RADIUS, discs, _HUMAN_CLEARANCE)
            start = int(rng.integers(0, max(1, T // 2)))
            out.append(Obstacle.moving(walking_path(a, b, start, T), HUMAN_RADIUS, name=f"human{i}"))
            continue
        point = _on_route(rng, scene, route, discs) if (kind == "window" or i % 2 == 0) else None
        if point is None:
            point = _free_point(rng, scene, HUMAN_RADIUS, discs, _HUMAN_CLEARANCE)
        discs.append((point, HUMAN_RADIUS))
        window = None
        if kind == "window":
            length = int(rng.integers(20, 81))
            first = int(rng.integers(0, max(1, T - length)))
            window = (first, min(T, first + length))
        out.append(Obstacle((float(point[0]), float(point[1])), HUMAN_RADIUS, window=window, name=f"human{i}"))
    return out


def random_instance(
    rng: np.random.Generator,
    *,
    n_objects: int,
    humans: Sequence[str] = ("static", "static"),
    final_move: bool = False,
    scene: Scene | None = None,
    problem_id: str = "instance",
    start: tuple[float, float] | None = None,
    init_mode: str = "nearest",
    durations: PhaseDurations = PhaseDurations(),
) -> NLPProblem:
    """The NLP of a random skeleton of ``n_objects`` with human discs of the given kinds.

    ``start`` None draws a random point at least 0.1 m clear of every static disc.
    """
    scene = scene or reference_scene()
    skeleton = random_skeleton(rng, n_objects, scene, final_move=final_move)
    T = skeleton_phases(skeleton, durations)[-1].end
    route = [a[1] for a in skeleton if a[0] == "move"]
    extra = human_discs(rng, scene, route, T, humans)
    if start is None:
        discs = _static_discs(scene) + [(np.asarray(o.center), o.radius) for o in extra if o.centers is None]
        x0 = _free_point(rng, scene, scene.robot_radius, discs, _START_CLEARANCE)
    else:
        x0 = np.asarray(start, dtype=float)
    return skeleton_nlp(skeleton, scene, x0, problem_id=problem_id, durations=durations, init_mode=init_mode,
                        extra_obstacles=extra)


def _kinds(rng: np.random.Generator, n: int, disc_kinds: Sequence[str]) -> tuple[str, ...]:
    return tuple(disc_kinds[int(rng.integers(len(disc_kinds)))] for _ in range(n))


def example_problems(n: int, seed: int = 0, disc_kinds: Sequence[str] = DISC_KINDS) -> list[NLPProblem]:
    """``n`` varied instances: 1..4 objects, 1..3 human discs of the given kinds."""
    if n < 1:
        raise LgpjaxError(f"the number of instances must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    return [
        random_instance(rng, n_objects=int(rng.integers(1, 5)), humans=_kinds(rng, int(rng.integers(1, 4)), disc_kinds),
                        final_move=bool(rng.integers(2)), problem_id=f"example-{seed}-{k}")
        for k in range(n)
    ]


def single_benchmark_problem(seed: int = 0, disc_kinds: Sequence[str] = ("static",)) -> NLPProblem:
    """The one-NLP benchmark: 6 pick-and-place pairs and a final move (25 actions, T = 450) from the robot start,
    with three human discs of the given kinds (cycled)."""
    rng = np.random.default_rng(seed)
    kinds = tuple(disc_kinds[i % len(disc_kinds)] for i in range(3))
    return random_instance(rng, n_objects=6, humans=kinds, final_move=True, problem_id=f"single-{seed}",
                           start=reference_scene().robot_start)


def mixed_batch_problems(n: int = 64, seed: int = 0, disc_kinds: Sequence[str] = ("static",)) -> list[NLPProblem]:
    """``n`` skeleton NLPs of 1..6 objects (T 70..450), 2..4 human discs of the given kinds."""
    rng = np.random.default_rng(seed)
    return [
        random_instance(rng, n_objects=int(rng.integers(1, 7)), humans=_kinds(rng, int(rng.integers(2, 5)), disc_kinds),
                        final_move=bool(rng.integers(2)), problem_id=f"mixed-{seed}-{k}")
        for k in range(n)
    ]


def infeasible_problem(T: int = 40, problem_id: str = "infeasible-goal-in-table") -> NLPProblem:
    """A problem with no feasible point: the goal circle lies inside the table's obstacle disc.

    Goal circle: centre = table centre, radius 0.4; every point on it has smooth distance
    ``d <= 0.4 - 0.8 - 0.1 = -0.5`` to the table, so the max violation is at least 0.25 m.
    """
    scene = reference_scene()
    table = scene.location("table")
    return NLPProblem(
        id=problem_id, x0=scene.robot_start, T=T,
        waypoints=(Waypoint(T, (float(table.center[0]), float(table.center[1])), 0.4),),
        obstacles=tuple(Obstacle((float(c[0]), float(c[1])), r) for c, r in _static_discs(scene)),
    )
