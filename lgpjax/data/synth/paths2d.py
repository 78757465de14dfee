"""Collision-free 2-D walking paths among disc obstacles (visibility graph + corner smoothing).

Obstacles are discs ``(x, y, r)`` already inflated by the walker's radius.
Nodes are ``n`` points on each disc at radius ``(r + margin) / cos(pi / n)``,
so the chord between neighbouring nodes stays ``margin`` outside the disc;
nodes inside another disc are dropped. Edges join mutually visible nodes (a
segment is blocked when its distance to a centre is below that disc's radius).
The shortest path (Dijkstra) from start to goal is then rounded by Chaikin
corner cutting (end points fixed) and kept only if it stays collision-free.

Start and goal may lie inside one disc each (a person standing at a table is
inside the table's inflated disc): for the segments leaving the start (and
reaching the goal) that disc counts with the smaller radius ``start_radius``
(``goal_radius``), i.e. the walker leaves radially outwards.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lgpjax.data.errors import DataError


def segment_disc_distance(a: np.ndarray, b: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """Distance from each segment ``a[..., 2] -> b[..., 2]`` to each centre ``[m, 2]``: ``[..., m]``."""
    ab = (b - a)[..., None, :]
    ac = centers - a[..., None, :]
    den = np.maximum(np.sum(ab * ab, -1), 1e-18)
    t = np.clip(np.sum(ac * ab, -1) / den, 0.0, 1.0)
    closest = a[..., None, :] + t[..., None] * ab
    return np.linalg.norm(centers - closest, axis=-1)


@dataclass
class DiscWorld:
    """Disc obstacles ``[m, 3]`` with the precomputed visibility graph of their boundary nodes."""

    discs: np.ndarray
    n_per_disc: int = 40
    margin: float = 0.03
    nodes: np.ndarray = field(init=False)
    node_disc: np.ndarray = field(init=False)
    adjacency: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        d = np.asarray(self.discs, dtype=float).reshape(-1, 3)
        self.discs = d
        ang = 2 * np.pi * np.arange(self.n_per_disc) / self.n_per_disc
        scale = 1.0 / np.cos(np.pi / self.n_per_disc)
        pts, owner = [], []
        for i, (x, y, r) in enumerate(d):
            rr = (r + self.margin) * scale
            pts.append(np.stack([x + rr * np.cos(ang), y + rr * np.sin(ang)], -1))
            owner.append(np.full(self.n_per_disc, i))
        nodes = np.concatenate(pts) if pts else np.zeros((0, 2))
        owner_arr = np.concatenate(owner) if owner else np.zeros(0, dtype=int)
        if len(d):
            inside = np.linalg.norm(nodes[:, None, :] - d[None, :, :2], axis=-1) < d[None, :, 2] + 1e-9
            keep = ~inside.any(axis=1)
        else:
            keep = np.zeros(0, dtype=bool)
        self.nodes, self.node_disc = nodes[keep], owner_arr[keep]
        n = len(self.nodes)
        a = np.repeat(self.nodes[:, None, :], n, 1)
        b = np.repeat(self.nodes[None, :, :], n, 0)
        free = self._free(a, b, d[:, 2])
        length = np.linalg.norm(a - b, axis=-1)
        self.adjacency = np.where(free, length, np.inf)
        np.fill_diagonal(self.adjacency, np.inf)

    def _free(self, a: np.ndarray, b: np.ndarray, radii: np.ndarray) -> np.ndarray:
        if len(self.discs) == 0:
            return np.ones(a.shape[:-1], dtype=bool)
        dist = segment_disc_distance(a, b, self.discs[:, :2])
        return np.all(dist >= radii - 1e-9, axis=-1)

    def _radii(self, relax: dict[int, float]) -> np.ndarray:
        r = self.discs[:, 2].copy()
        for i, rad in relax.items():
            r[i] = min(r[i], rad)
        return r

    def polyline_free(self, path: np.ndarray, start_relax: dict[int, float], goal_relax: dict[int, float]) -> bool:
        """True when every segment of ``path [k, 2]`` clears every disc (relaxed radii for the discs around start / goal)."""
        if len(self.discs) == 0 or len(path) < 2:
            return True
        radii = self._radii(_merge_relax(start_relax, goal_relax))
        dist = segment_disc_distance(path[:-1], path[1:], self.discs[:, :2])
        return bool(np.all(dist >= radii - 1e-9))

    def shortest_path(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        start_relax: dict[int, float] | None = None,
        goal_relax: dict[int, float] | None = None,
    ) -> np.ndarray:
        """Shortest collision-free polyline ``[k, 2]`` from ``start`` to ``goal`` through the visibility graph."""
        start, goal = np.asarray(start, float), np.asarray(goal, float)
        sr, gr = dict(start_relax or {}), dict(goal_relax or {})
        r_start, r_goal, r_both = self._radii(sr), self._radii(gr), self._radii(_merge_relax(sr, gr))
        direct = self._free(start, goal, r_both) if len(self.discs) else True
        if direct:
            return np.stack([start, goal])
        n = len(self.nodes)
        s_free = self._free(np.repeat(start[None], n, 0), self.nodes, r_start)
        g_free = self._free(self.nodes, np.repeat(goal[None], n, 0), r_goal)
        s_len = np.where(s_free, np.linalg.norm(self.nodes - start, axis=1), np.inf)
        g_len = np.where(g_free, np.linalg.norm(self.nodes - goal, axis=1), np.inf)
        # Dijkstra on the dense graph: nodes 0..n-1, then the goal (index n).
        dist = s_len.copy()
        prev = np.full(n, -1)
        done = np.zeros(n, dtype=bool)
        best_goal, best_goal_prev = np.inf, -1
        for _ in range(n):
            cand = np.where(done, np.inf, dist)
            u = int(np.argmin(cand))
            if not np.isfinite(cand[u]) or cand[u] >= best_goal:
                break
            done[u] = True
            if dist[u] + g_len[u] < best_goal:
                best_goal, best_goal_prev = dist[u] + g_len[u], u
            alt = dist[u] + self.adjacency[u]
            better = (alt < dist) & ~done
            dist[better] = alt[better]
            prev[better] = u
        if best_goal_prev < 0:
            raise DataError(
                f"no collision-free walking path from {start.round(3).tolist()} to {goal.round(3).tolist()}"
            )
        chain = []
        u = best_goal_prev
        while u >= 0:
            chain.append(u)
            u = prev[u]
        return np.concatenate([start[None], self.nodes[chain[::-1]], goal[None]])

    def smooth_path(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        start_relax: dict[int, float] | None = None,
        goal_relax: dict[int, float] | None = None,
        iterations: int = 4,
    ) -> tuple[np.ndarray, bool]:
        """:meth:`shortest_path` with corners rounded by Chaikin cutting.

        Returns ``(path, smoothed)``: the rounded path when it is still
        collision-free, else the raw polyline and False.
        """
        sr, gr = dict(start_relax or {}), dict(goal_relax or {})
        path = self.shortest_path(start, goal, sr, gr)
        smooth = chaikin(path, iterations)
        if self.polyline_free(smooth, sr, gr):
            return smooth, True
        for cut in (0.3, 0.15, 0.08, 0.04, 0.02):  # smaller roundings where Chaikin cuts into a disc
            smooth = round_corners(path, cut)
            if self.polyline_free(smooth, sr, gr):
                return smooth, True
        return path, False


def walking_path(
    worlds: tuple[DiscWorld, ...],
    start: np.ndarray,
    goal: np.ndarray,
    start_relax: dict[int, float] | None = None,
    goal_relax: dict[int, float] | None = None,
) -> np.ndarray:
    """The first smoothed collision-free path over ``worlds`` (same discs, decreasing node margins).

    A wide margin leaves room for the corner cutting; a tight one still finds
    narrow passages. When no smoothed path is free, the last world's raw polyline.
    """
    last = None
    for world in worlds:
        try:
            path, smoothed = world.smooth_path(start, goal, start_relax, goal_relax)
        except DataError:
            continue
        if smoothed:
            return path
        last = path
    if last is None:
        return worlds[-1].shortest_path(start, goal, start_relax, goal_relax)  # raises the DataError
    return last


def _merge_relax(a: dict[int, float], b: dict[int, float]) -> dict[int, float]:
    """Relaxed radii of both ends; a disc relaxed at both ends keeps the smaller radius."""
    out = dict(a)
    for k, v in b.items():
        out[k] = min(out.get(k, v), v)
    return out


def chaikin(path: np.ndarray, iterations: int) -> np.ndarray:
    """Chaikin corner cutting of a polyline ``[k, 2]``; the first and last points stay fixed."""
    p = np.asarray(path, dtype=float)
    for _ in range(iterations):
        if len(p) < 3:
            return p
        q = 0.75 * p[:-1] + 0.25 * p[1:]
        r = 0.25 * p[:-1] + 0.75 * p[1:]
        mid = np.stack([q, r], 1).reshape(-1, 2)[1:-1]
        p = np.concatenate([p[:1], mid, p[-1:]])
    return p


def round_corners(path: np.ndarray, cut: float, samples: int = 12) -> np.ndarray:
    """Replace each interior vertex ``v`` by a quadratic Bezier from ``v - d u_in`` to ``v + d u_out``.

    ``d = min(cut, |in| / 2.01, |out| / 2.01)``: a tangent-continuous path that
    stays inside the corner triangles (deviation from the polyline <= ``d``).
    """
    p = np.asarray(path, dtype=float)
    if len(p) < 3:
        return p
    out = [p[0]]
    t = np.linspace(0.0, 1.0, samples)[:, None]
    for i in range(1, len(p) - 1):
        a, v, b = p[i - 1], p[i], p[i + 1]
        la, lb = np.linalg.norm(v - a), np.linalg.norm(b - v)
        if la < 1e-9 or lb < 1e-9:
            continue
        d = min(cut, la / 2.01, lb / 2.01)
        q0, q2 = v - d * (v - a) / la, v + d * (b - v) / lb
        out.extend((1 - t) ** 2 * q0 + 2 * (1 - t) * t * v + t**2 * q2)
    out.append(p[-1])
    return np.asarray(out)


def resample_by_arclength(path: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points ``[n, 2]`` at arc lengths ``s [n]`` along ``path`` and the unit tangents there."""
    seg = np.diff(path, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    keep = seg_len > 1e-12
    seg, seg_len = seg[keep], seg_len[keep]
    pts = np.concatenate([path[:1], path[1:][keep]])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    xy = np.stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])], -1)
    idx = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    tangent = seg[idx] / seg_len[idx, None]
    return xy, tangent


def path_length(path: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
