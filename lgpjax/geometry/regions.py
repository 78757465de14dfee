"""Which location holds a point, and the nearest point of a circle: the scene's regions, vectorised.

A location ``L`` (centre ``c_L``) has three circles (:mod:`lgpjax.geometry.scene`); ``radius`` picks
one of them, ``r_L`` = ``area_radius`` (the default: ``(on X L)``, ``(agent-at L)``, ``human-at L``),
``limit_radius`` or ``obstacle_radius``. With ``d_L(p) = ||p_xy - c_L||``:

* :func:`location_mask`: ``d_L(p) <= r_L`` for every point and location;
* :func:`location_index`: ``argmin_{L : d_L(p) <= r_L} d_L(p)`` (the first location of the scene's
  order on a tie), ``-1`` where no circle holds ``p``;
* :func:`nearest_circle_point`: ``c + r (p - c) / ||p - c||``, the point of a circle closest to ``p``.

Host-side numpy; a point with a NaN coordinate is held by no location.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from lgpjax.errors import LgpjaxError

if TYPE_CHECKING:
    from lgpjax.geometry.scene import Location, Scene

RADII = ("area", "limit", "obstacle")


def _locations(where: "Scene | Sequence[Location]") -> tuple["Location", ...]:
    return tuple(getattr(where, "locations", where))


def location_distances(points: np.ndarray, where: "Scene | Sequence[Location]") -> np.ndarray:
    """``float [..., L]``: ``d_L(p) = ||p_xy - c_L||`` of ``points [..., >=2]`` (extra coordinates ignored)."""
    p = np.asarray(points, dtype=float)
    if p.ndim < 1 or p.shape[-1] < 2:
        raise LgpjaxError(f"points must have shape [..., 2] or [..., 3], got {list(p.shape)}")
    centers = np.array([loc.center for loc in _locations(where)], dtype=float).reshape(-1, 2)  # [L, 2]
    return np.linalg.norm(p[..., None, :2] - centers, axis=-1)


def location_radii(where: "Scene | Sequence[Location]", radius: str = "area") -> np.ndarray:
    """``float [L]``: the ``radius`` (``area``, ``limit`` or ``obstacle``) circle's radius of each location."""
    if radius not in RADII:
        raise LgpjaxError(f"radius must be one of {', '.join(RADII)}, got {radius!r}")
    return np.array([getattr(loc, f"{radius}_radius") for loc in _locations(where)], dtype=float)


def location_mask(points: np.ndarray, where: "Scene | Sequence[Location]", radius: str = "area") -> np.ndarray:
    """``bool [..., L]``: ``d_L(p) <= r_L``, whether location ``L``'s ``radius`` circle holds each point."""
    return location_distances(points, where) <= location_radii(where, radius)


def location_index(points: np.ndarray, where: "Scene | Sequence[Location]", radius: str = "area") -> np.ndarray:
    """``int [...]``: the index (scene order) of the nearest-centred location whose ``radius`` circle holds
    each point, ``-1`` for none; ``points [..., >=2]``."""
    d = location_distances(points, where)
    d = np.where(d <= location_radii(where, radius), d, np.inf)
    if d.shape[-1] == 0:
        return np.full(d.shape[:-1], -1, dtype=np.int64)
    return np.where(np.isfinite(d).any(axis=-1), np.argmin(d, axis=-1), -1).astype(np.int64)


def nearest_circle_point(point: np.ndarray, center: np.ndarray, radius: float,
                         fallback: np.ndarray | None = None) -> np.ndarray:
    """``float [2]``: ``c + r (p - c) / ||p - c||``, the point of the circle ``(center, radius)`` closest to
    ``point`` (its first two coordinates); where ``||p - c|| < 1e-12`` every point of the circle is about
    as close and ``fallback`` is returned (default ``c + (r, 0)``)."""
    c = np.asarray(center, dtype=float)
    d = np.asarray(point, dtype=float)[:2] - c
    n = float(np.linalg.norm(d))
    if n < 1e-12:
        return c + np.array([radius, 0.0]) if fallback is None else np.asarray(fallback, dtype=float)
    return c + radius * d / n
