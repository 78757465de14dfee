"""Top view of a recording: room, human pelvis path over time, where each carried object went.

Uses matplotlib's object API with the Agg canvas (no global backend switch, no display).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.records import Recording
from lgpjax.data.scene_from_data import scene_from_recording
from lgpjax.geometry.scene import Circle, Location, LocationSpec, Scene

OBJECT_COLORS = {"red": "#d62728", "green": "#2ca02c", "blue": "#1f77b4", "pink": "#e377c2"}
LOCATION_COLORS = {"table": "#8c564b", "small_shelf": "#7f7f7f", "big_shelf": "#bcbd22"}


def _label(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _object_color(name: str) -> str:
    for word, color in OBJECT_COLORS.items():
        if name.endswith(word):
            return color
    return "#ff7f0e" if name == "jug" else "#9467bd"


def footprint(center, yaw: float, size) -> np.ndarray:
    """``[5, 2]``: the closed outline of a ``size = (w, d)`` rectangle centred at ``center``, turned by ``yaw``."""
    w, d = size
    corners = np.array([[w, d], [-w, d], [-w, -d], [w, -d], [w, d]]) / 2
    c, s = math.cos(yaw), math.sin(yaw)
    return corners @ np.array([[c, s], [-s, c]]) + np.asarray(center)


def carried_stretches(recording: Recording, frames: tuple[int, int]) -> list[tuple[int, int, str]]:
    """Object segments ``(start, end, label)`` overlapping ``frames``, clipped to it."""
    a, b = frames
    out = []
    for row in recording.segments:
        label = _label(row["label"])
        s, e = int(row["start"]), int(row["end"])
        if label == fmt.NULL_LABEL or e <= a or s >= b:
            continue
        out.append((max(s, a), min(e, b), label))
    return out


CIRCLE_STYLES = {"obstacle": "-", "area": "--", "limit": ":"}
CHAIR_COLOR = "#17becf"


def draw_room(ax, scene: Scene, *, footprints: bool = True,
              circles: Sequence[str] = ("obstacle", "area", "limit")) -> None:
    """The room from above on ``ax``: each location's furniture outline (filled, in its colour; where
    ``footprints``), its ``circles`` (obstacle solid, area dashed, limit dotted) and its name below the
    area circle; each chair as a filled disc with its name."""
    for loc in scene.locations:
        color = LOCATION_COLORS.get(loc.name, "k")
        if footprints:
            poly = footprint(loc.center, loc.yaw, loc.spec.footprint)
            ax.fill(poly[:, 0], poly[:, 1], color=color, alpha=0.6, zorder=2)
        for kind in circles:
            ax.add_patch(_circle(loc.center, getattr(loc, f"{kind}_radius"), color, CIRCLE_STYLES[kind]))
        ax.text(loc.center[0], loc.center[1] - loc.area_radius - 0.12, loc.name, ha="center", fontsize=9, color=color)
    for chair in scene.chairs:
        ax.add_patch(_circle(chair.center, chair.radius, CHAIR_COLOR, "-", fill=True))
        ax.text(chair.center[0], chair.center[1], chair.name.replace("_", "\n"), ha="center", va="center", fontsize=6)


def room_from_record(scene: Mapping) -> Scene:
    """The drawable room of a run record's ``scene`` entry: its ``locations`` (name, centre, obstacle /
    area / limit radius; no furniture outline) and, as chairs, its ``obstacles`` that are not locations."""
    locations = tuple(
        Location(str(loc["name"]), (float(loc["center"][0]), float(loc["center"][1])),
                 LocationSpec("", (0.0, 0.0), float(loc["obstacle_radius"]), float(loc["area_radius"]),
                              float(loc["limit_radius"]), 0.0))
        for loc in scene["locations"])
    names = {loc.name for loc in locations}
    chairs = tuple(Circle(str(ob["name"]), (float(ob["center"][0]), float(ob["center"][1])), float(ob["radius"]))
                   for ob in scene["obstacles"] if ob["name"] not in names)
    return Scene(locations, chairs)


def frame_room(ax, scene, legend_size: int = 8) -> None:
    """Equal axes over the whole room (``scene.half_extent`` each way), metres, a grid and the legend."""
    ax.set_aspect("equal")
    h = scene.half_extent
    ax.set_xlim(-h, h)
    ax.set_ylim(-h, h)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=legend_size)


def plot_recording(recording: Recording, out: Path, frames: tuple[int, int] | None = None) -> None:
    """Write a PNG top view of ``recording`` (all frames, or ``frames = (start, end)``, end exclusive) to ``out``.

    The image is written atomically (:func:`lgpjax.fileio.atomic_write_bytes`): an existing
    ``out`` keeps its permissions and is replaced only once the image is complete.

    Draws furniture footprints with their obstacle (solid), area (dashed) and
    limit (dotted) circles, chairs, the pelvis path coloured by time, each
    carried object's path from pick (o) to place (square) with its name, and
    the human's start (triangle) and end (star).
    """
    from matplotlib.collections import LineCollection
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = recording.n_frames
    a, b = (0, n) if frames is None else (int(frames[0]), int(frames[1]))
    if not (0 <= a < b <= n):
        raise DataError(f"recording {recording.name}: frames ({a}, {b}) are not a range inside [0, {n}]")
    cols = list(recording.human_columns)
    try:
        ix, iy = cols.index("baseTransX"), cols.index("baseTransY")
    except ValueError:
        raise DataError(f"recording {recording.name}: human data has no baseTransX / baseTransY column") from None
    scene = scene_from_recording(recording, a)

    fig = Figure(figsize=(9, 8), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    draw_room(ax, scene)

    xy = np.asarray(recording.human[a:b][:, [ix, iy]], dtype=float)
    step = max(1, len(xy) // 4000)
    pts = xy[::step]
    t = (np.arange(a, b, step)[: len(pts)]) / recording.frame_rate
    if len(pts) >= 2:
        segs = np.stack([pts[:-1], pts[1:]], 1)
        lc = LineCollection(segs, cmap="viridis", linewidths=1.2, zorder=3)
        lc.set_array(t[:-1])
        ax.add_collection(lc)
        cbar = fig.colorbar(lc, ax=ax, fraction=0.035, pad=0.02)
        cbar.set_label("time (s)")
    ax.plot(*xy[0], marker="^", color="k", markersize=10, zorder=6, label="human start")
    ax.plot(*xy[-1], marker="*", color="k", markersize=13, zorder=6, label="human end")

    stretches = carried_stretches(recording, (a, b))
    for s, e, label in stretches:
        if label not in recording.objects:
            raise DataError(f"recording {recording.name}: segment label {label!r} is not a body of the object data")
        path = np.asarray(recording.objects[label][s:e, :2], dtype=float)
        color = _object_color(label)
        ax.plot(path[:, 0], path[:, 1], color=color, linewidth=1.8, alpha=0.85, zorder=4)
        ax.plot(*path[0], marker="o", color=color, markersize=6, zorder=5)
        ax.plot(*path[-1], marker="s", color=color, markersize=7, markeredgecolor="k", zorder=5)
        ax.annotate(label, path[-1], textcoords="offset points", xytext=(4, 4), fontsize=7, color=color, zorder=7)

    frame_room(ax, scene, legend_size=8)
    rate = recording.frame_rate
    ax.set_title(
        f"{recording.name}: frames {a}-{b} ({(b - a) / rate:.1f} s), {len(stretches)} carried objects\n"
        f"pick o -> place [] ; pelvis path coloured by time"
    )
    import io

    from lgpjax.fileio import atomic_write_bytes

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    atomic_write_bytes(Path(out), buffer.getvalue())


def _circle(center, radius: float, color: str, style: str, fill: bool = False):
    from matplotlib.patches import Circle as CirclePatch

    return CirclePatch(center, radius, fill=fill, edgecolor=color, facecolor=color if fill else "none",
                       linestyle=style, linewidth=0.9, alpha=0.5 if fill else 0.8, zorder=1)
