"""Goal heuristics of the long-term prediction: where the hand goes, where the human stands, how it walks.

* hand target of a pick: the object's position; of a place: the *closest free point* of the
  location's surface (a grid over its footprint at the height objects rest there), "free" =
  no resting object within ``free_spacing``, "closest" = nearest to the human's pelvis;
* stance: ``reach_distance`` from the hand target towards the human, pushed out of the furniture
  footprint inflated by the human radius;
* walking path: the shortest polyline around the furniture and chair circles (visibility graph);
* walking schedule: cruise speed ``v`` with cosine ramps of ``ramp_s`` at both ends. The pelvis
  sub-goal of each one-second network call lies as far along the path beyond the human's actual
  progress as the schedule advances in one second from that progress (so a human that lags
  behind the schedule is never asked to cover more than a second's walk).
"""

from __future__ import annotations

import itertools

import numpy as np

from lgpjax.geometry.regions import location_mask
from lgpjax.geometry.scene import Location, Scene
from predict.errors import PredictError

# Height (m) at which objects rest on a location when none is observed there.
DEFAULT_REST_HEIGHT = {"table": 0.75, "big_shelf": 0.85, "small_shelf": 0.7}


def surface_points(location: Location, height: float, grid: int, inset: float = 0.08) -> np.ndarray:
    """``[grid^2, 3]`` points on a ``grid x grid`` lattice over the footprint (inset from its edges), rotated by its yaw."""
    w, d = location.spec.footprint
    u = np.linspace(-max(w / 2 - inset, 0.0), max(w / 2 - inset, 0.0), grid)
    v = np.linspace(-max(d / 2 - inset, 0.0), max(d / 2 - inset, 0.0), grid)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    c, s = np.cos(location.yaw), np.sin(location.yaw)
    x = location.center[0] + c * uu - s * vv
    y = location.center[1] + s * uu + c * vv
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, height)], axis=1)


def rest_height(location: Location, resting: np.ndarray) -> float:
    """Median height of the objects ``resting [M, 3]`` inside the location's area, else a default."""
    if len(resting):
        inside = location_mask(resting, [location])[:, 0]
        if inside.any():
            return float(np.median(resting[inside, 2]))
    return DEFAULT_REST_HEIGHT.get(location.name, 0.75)


def closest_free_point(candidates: np.ndarray, occupied: np.ndarray, spacing: float, near: np.ndarray) -> np.ndarray:
    """The candidate nearest to ``near`` (xy) whose xy distance to every ``occupied`` point is ``>= spacing``;
    when none is free, the candidate farthest from the occupied points."""
    if len(occupied):
        gap = np.min(np.linalg.norm(candidates[:, None, :2] - occupied[None, :, :2], axis=-1), axis=1)
    else:
        gap = np.full(len(candidates), np.inf)
    free = gap >= spacing
    if not free.any():
        return candidates[int(np.argmax(gap))].copy()
    dist = np.linalg.norm(candidates[:, :2] - np.asarray(near)[:2], axis=1)
    dist[~free] = np.inf
    return candidates[int(np.argmin(dist))].copy()


def _inside_footprint(location: Location, point: np.ndarray, margin: float) -> bool:
    w, d = location.spec.footprint
    c, s = np.cos(location.yaw), np.sin(location.yaw)
    dx, dy = point[0] - location.center[0], point[1] - location.center[1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return abs(lx) < w / 2 + margin and abs(ly) < d / 2 + margin


def stance(location: Location, target_xy: np.ndarray, from_xy: np.ndarray, reach: float, margin: float) -> np.ndarray:
    """Where the pelvis stands to reach ``target_xy``: ``reach`` from it towards ``from_xy``, out of the
    footprint inflated by ``margin`` (moved on along the same direction, 1 cm at a time)."""
    target_xy = np.asarray(target_xy, float)[:2]
    u = np.asarray(from_xy, float)[:2] - target_xy
    if np.linalg.norm(u) < 1e-6:
        u = target_xy - np.asarray(location.center)
    if np.linalg.norm(u) < 1e-6:
        u = np.array([0.0, -1.0])
    u = u / np.linalg.norm(u)
    p = target_xy + reach * u
    for _ in range(200):
        if not _inside_footprint(location, p, margin):
            break
        p = p + 0.01 * u
    return p


def _segment_clear(a: np.ndarray, b: np.ndarray, circles: np.ndarray) -> bool:
    """True when the segment ``a b`` stays outside every circle ``[n, 3]`` (x, y, r)."""
    if not len(circles):
        return True
    ab = b - a
    L2 = float(ab @ ab)
    c = circles[:, :2]
    t = np.clip(((c - a) @ ab) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(c))
    closest = a[None] + t[:, None] * ab[None]
    return bool(np.all(np.linalg.norm(closest - c, axis=1) >= circles[:, 2] - 1e-9))


def walking_path(start: np.ndarray, goal: np.ndarray, scene: Scene, clearance: float,
                 points_per_circle: int = 24) -> np.ndarray:
    """``[P, 2]`` shortest polyline from ``start`` to ``goal`` around the furniture and chair circles.

    The circles are the obstacle circles inflated by the human radius and ``clearance``; circles
    that hold the start or the goal are ignored (stances may lie in them). The path is the
    shortest one in the visibility graph of the start, the goal and ``points_per_circle`` points
    on every circle enlarged by 10 % (Dijkstra); without a connection, the straight line.
    """
    start, goal = np.asarray(start, float)[:2], np.asarray(goal, float)[:2]
    rows = []
    for x, y, r in scene.static_obstacles():
        c = np.array([x, y])
        rr = r + scene.human_radius + clearance
        if np.linalg.norm(start - c) < rr or np.linalg.norm(goal - c) < rr:
            continue
        rows.append((x, y, rr))
    circles = np.array(rows, float).reshape(-1, 3)
    if _segment_clear(start, goal, circles):
        return np.array([start, goal])
    angles = np.linspace(0, 2 * np.pi, points_per_circle, endpoint=False)
    nodes = [start, goal]
    for x, y, r in circles:
        for a in angles:
            p = np.array([x, y]) + 1.1 * r * np.array([np.cos(a), np.sin(a)])
            if np.all(np.linalg.norm(p - circles[:, :2], axis=1) >= circles[:, 2]):
                nodes.append(p)
    nodes = np.array(nodes)
    n = len(nodes)
    dist = np.full(n, np.inf)
    prev = np.full(n, -1)
    dist[0] = 0.0
    done = np.zeros(n, bool)
    for _ in range(n):
        i = int(np.argmin(np.where(done, np.inf, dist)))
        if not np.isfinite(dist[i]) or i == 1:
            break
        done[i] = True
        for j in range(n):
            if done[j]:
                continue
            d = dist[i] + float(np.linalg.norm(nodes[j] - nodes[i]))
            if d < dist[j] and _segment_clear(nodes[i], nodes[j], circles):
                dist[j], prev[j] = d, i
    if not np.isfinite(dist[1]):
        return np.array([start, goal])
    path, k = [], 1
    while k != -1:
        path.append(nodes[k])
        k = int(prev[k])
    return np.array(path[::-1])


def path_length(path: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))


def point_at(path: np.ndarray, s: float) -> np.ndarray:
    """The point at arc length ``s`` (clipped to the path)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    if seg.sum() <= 0 or s <= 0:
        return path[0].copy()
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if s >= cum[-1]:
        return path[-1].copy()
    i = int(np.searchsorted(cum, s, side="right") - 1)
    return path[i] + (s - cum[i]) / seg[i] * (path[i + 1] - path[i])


def walk_duration(length: float, speed: float, ramp_s: float) -> tuple[float, float]:
    """``(duration, cruise speed)`` of a walk of ``length``: ramps of ``ramp_s`` cover ``v ramp_s``; a walk too
    short to reach ``speed`` is two ramps at the lower speed ``length / ramp_s``."""
    if speed <= 0 or ramp_s <= 0:
        raise PredictError(f"walking speed and ramp must be > 0, got {speed}, {ramp_s}")
    v = min(speed, length / ramp_s) if length > 0 else speed
    return (length / v + ramp_s if length > 0 else 0.0), v


def walked_distance(t: float, length: float, speed: float, ramp_s: float) -> float:
    """Distance walked after ``t`` s: ``v(t) = v (1 - cos(pi t / T_a)) / 2`` up, cruise, the mirror image down."""
    if length <= 0:
        return 0.0
    duration, v = walk_duration(length, speed, ramp_s)
    t = float(np.clip(t, 0.0, duration))

    def up(tau: float) -> float:
        return v / 2 * (tau - ramp_s / np.pi * np.sin(np.pi * tau / ramp_s))

    if t <= ramp_s:
        return up(t)
    if t >= duration - ramp_s:
        return length - up(duration - t)
    return v * ramp_s / 2 + v * (t - ramp_s)


def walk_time_at(distance: float, length: float, speed: float, ramp_s: float) -> float:
    """Inverse of :func:`walked_distance`: the schedule time at which ``distance`` is reached (bisection)."""
    duration, _ = walk_duration(length, speed, ramp_s)
    lo, hi = 0.0, duration
    if distance <= 0:
        return 0.0
    if distance >= length:
        return duration
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if walked_distance(mid, length, speed, ramp_s) < distance:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def arc_length_of(path: np.ndarray, point: np.ndarray) -> float:
    """Arc length of the point of ``path`` closest to ``point``."""
    point = np.asarray(point, float)[:2]
    best, best_d, s0 = 0.0, np.inf, 0.0
    for a, b in itertools.pairwise(path):
        ab = b - a
        L = float(np.linalg.norm(ab))
        t = float(np.clip((point - a) @ ab / (L * L), 0.0, 1.0)) if L > 0 else 0.0
        d = float(np.linalg.norm(a + t * ab - point))
        if d < best_d:
            best, best_d = s0 + t * L, d
        s0 += L
    return best
