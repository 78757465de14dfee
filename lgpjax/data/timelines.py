"""What the planner reads from a recording: 10 Hz samples, the pelvis path, objects, facts over time.

Resampling from 120 Hz to 10 Hz keeps every 12th frame (``frames = start, start + 12, ...``
up to ``end`` inclusive): positions are sampled, not averaged, so a sample is a pose the
person actually had. All functions are host-side numpy and take frame indices explicitly,
so a segment ``(start, end)`` is ``sample_frames(start, end)``.

Facts:

* ``human-carry X`` holds at frame f when a segmentation row labelled X covers f
  (``start <= f <= end``, end inclusive as in the files);
* ``human-at L`` holds when the human's pelvis (x, y) lies in L's area circle
  ``||p - c_L|| <= r_area`` (``lgpjax.geometry.scene``).
"""

from __future__ import annotations

import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.records import Recording
from lgpjax.geometry.regions import location_index, location_mask
from lgpjax.geometry.scene import Scene


def resample_step(src_rate: float = fmt.FRAME_RATE_HZ, dst_rate: float = fmt.PLANNER_RATE_HZ) -> int:
    """Frames of the source between two samples (12 for 120 Hz -> 10 Hz); rates must divide."""
    step = src_rate / dst_rate
    if abs(step - round(step)) > 1e-9 or step < 1:
        raise ValueError(f"cannot resample {src_rate} Hz to {dst_rate} Hz by keeping every k-th frame")
    return int(round(step))


def sample_frames(start: int, end: int, src_rate: float = fmt.FRAME_RATE_HZ,
                  dst_rate: float = fmt.PLANNER_RATE_HZ) -> np.ndarray:
    """120 Hz frame indices of the 10 Hz samples of ``start..end`` (inclusive): ``start + 12 k <= end``."""
    if end < start:
        raise ValueError(f"empty frame range {start}..{end}")
    return np.arange(start, end + 1, resample_step(src_rate, dst_rate), dtype=np.int64)


def resample(array: np.ndarray, start: int = 0, end: int | None = None, *,
             src_rate: float = fmt.FRAME_RATE_HZ, dst_rate: float = fmt.PLANNER_RATE_HZ) -> np.ndarray:
    """Rows of ``array [T, ...]`` at the 10 Hz samples of ``start..end`` (``end`` defaults to the last frame)."""
    end = array.shape[0] - 1 if end is None else end
    return np.asarray(array)[sample_frames(start, end, src_rate, dst_rate)]


def _column(recording: Recording, name: str) -> np.ndarray:
    return recording.human[:, recording.human_columns.index(name)]


def pelvis_from_base(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, offsets: dict[str, float]) -> np.ndarray:
    """``[N, 2]``: the pelvis in the plane, the base translation ``(x, y)`` plus the fixed pelvis offset
    ``o = (pelvisTransX, pelvisTransY)`` of ``offsets`` (0 where missing) turned by the base yaw:
    ``(x + cos(yaw) o_x - sin(yaw) o_y, y + sin(yaw) o_x + cos(yaw) o_y)``."""
    ox, oy = offsets.get("pelvisTransX", 0.0), offsets.get("pelvisTransY", 0.0)
    return np.stack([x + np.cos(yaw) * ox - np.sin(yaw) * oy, y + np.sin(yaw) * ox + np.cos(yaw) * oy], axis=1)


def pelvis_xy(recording: Recording, frames: np.ndarray | None = None) -> np.ndarray:
    """The human pelvis path in the plane ``[N, 2]`` at ``frames`` (all frames if None).

    :func:`pelvis_from_base` of the base columns (``baseTransX/Y``, ``baseRotZ``); the offset is
    ~1e-10 m in the real data, so this is the base position.
    """
    x, y = _column(recording, "baseTransX"), _column(recording, "baseTransY")
    path = pelvis_from_base(x, y, _column(recording, "baseRotZ"), recording.fixed_offsets)
    return path if frames is None else path[np.asarray(frames)]


def object_positions(recording: Recording, names: tuple[str, ...] | list[str] | None = None,
                     frames: np.ndarray | None = None) -> np.ndarray:
    """Positions ``[N, k, 3]`` of objects ``names`` (default ``format.MOVABLE_OBJECTS``) at ``frames``."""
    names = tuple(fmt.MOVABLE_OBJECTS if names is None else names)
    missing = [n for n in names if n not in recording.objects]
    if missing:
        raise DataError(f"recording {recording.name} has no objects {missing}")
    pos = np.stack([recording.objects[n][:, :3] for n in names], axis=1)
    return pos if frames is None else pos[np.asarray(frames)]


def carried_label(recording: Recording) -> np.ndarray:
    """Per frame, the object being carried (``""`` when none): ``object [T]``."""
    out = np.full(recording.n_frames, "", dtype=object)
    seg = recording.segments
    for s, e, label in zip(seg["start"], seg["end"], seg["label"]):
        if label != fmt.NULL_LABEL:
            out[int(s): int(e) + 1] = label
    return out


def human_carry_timeline(recording: Recording, frames: np.ndarray | None = None,
                         names: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """``human-carry X`` for each object X: ``bool [N]`` at ``frames`` (all frames if None)."""
    names = tuple(fmt.MOVABLE_OBJECTS if names is None else names)
    label = carried_label(recording)
    if frames is not None:
        label = label[np.asarray(frames)]
    return {n: label == n for n in names}


def human_at_timeline(recording: Recording, scene: Scene,
                      frames: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """``human-at L`` for each location L of ``scene``: pelvis inside L's area circle, ``bool [N]``."""
    held = location_mask(pelvis_xy(recording, frames), scene)  # [N, L]
    return {loc.name: held[:, i] for i, loc in enumerate(scene.locations)}


def object_location_timeline(recording: Recording, scene: Scene, names: tuple[str, ...] | None = None,
                             frames: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """For each object, the location whose area holds it (nearest centre), ``""`` if none: ``object [N]``."""
    names = tuple(fmt.MOVABLE_OBJECTS if names is None else names)
    nearest = location_index(object_positions(recording, names, frames), scene)  # [N, k]
    loc_names = np.array([loc.name for loc in scene.locations] + [""], dtype=object)
    idx = np.where(nearest >= 0, nearest, len(scene.locations))
    return {n: loc_names[idx[:, i]] for i, n in enumerate(names)}
