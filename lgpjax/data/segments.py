"""Task segments of a recording and the paper's selection rules.

A *carry* is one segmentation row labelled with an object (frames ``start..end``,
inclusive). A *task stretch* is one instruction of the recording (``set_table_2`` from
frame ``a`` to ``b``, inclusive) with the carries whose first frame lies in it.

Selection (the paper's experiment A): stretches of ``set_table_2`` or ``set_table_3`` with
4 to 7 carries. With the default generated dataset there are exactly 63. Experiment B uses a
fixed list of 8 of them (:func:`prediction_segments`).

Recordings without an instructions file (a real MoGaze download) get their stretches from
:func:`infer_stretches`: maximal runs of carries in one direction (shelf -> table is setting,
table -> shelf is clearing), the number of persons being the larger of the numbers of plates
and cups carried.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data.records import Recording

SELECTED_TASKS: tuple[str, ...] = ("set_table_2", "set_table_3")
MIN_CARRIES = 4
MAX_CARRIES = 7
N_PREDICTION_SEGMENTS = 8


@dataclass(frozen=True)
class Carry:
    """One carried-object row of a segmentation: ``obj`` moves during frames ``start..end`` (inclusive)."""

    obj: str
    start: int
    end: int


@dataclass(frozen=True)
class TaskSegment:
    """One task stretch of a recording (120 Hz frames, ``end`` inclusive).

    Attributes:
      recording: recording name (``p1_1``).
      start: first frame of the stretch.
      end: last frame of the stretch.
      task: ``set_table_2``, ``clear_table_1``, ...
      objects: the carried objects, in the order of their first carry.
      n_carries: number of carries (pick-and-place actions) in the stretch.
      carries: the carries themselves.
    """

    recording: str
    start: int
    end: int
    task: str
    objects: tuple[str, ...]
    n_carries: int
    carries: tuple[Carry, ...] = ()

    @property
    def duration_s(self) -> float:
        return (self.end - self.start + 1) / fmt.FRAME_RATE_HZ

    def to_json(self) -> dict:
        """The listing record ``{"recording", "start", "end", "task", "objects", "n_carries"}``."""
        return {
            "recording": self.recording, "start": int(self.start), "end": int(self.end),
            "task": self.task, "objects": list(self.objects), "n_carries": int(self.n_carries),
        }


def carries(recording: Recording) -> list[Carry]:
    """Every object-labelled segmentation row of ``recording``, in frame order (``null`` rows skipped)."""
    seg = recording.segments
    return [
        Carry(str(label), int(s), int(e))
        for s, e, label in zip(seg["start"], seg["end"], seg["label"])
        if label != fmt.NULL_LABEL
    ]


def _stretch(recording: Recording, task: str, start: int, end: int, all_carries: list[Carry]) -> TaskSegment:
    inside = tuple(c for c in all_carries if start <= c.start <= end)
    objects = tuple(dict.fromkeys(c.obj for c in inside))
    return TaskSegment(recording.name, start, end, task, objects, len(inside), inside)


def _location_of(point: np.ndarray, centers: dict[str, np.ndarray]) -> str | None:
    from lgpjax.scene import LOCATION_SPECS

    best, best_d = None, np.inf
    for name, c in centers.items():
        d = float(np.linalg.norm(point[:2] - c))
        if d <= LOCATION_SPECS[name].area_radius and d < best_d:
            best, best_d = name, d
    return best


def infer_stretches(recording: Recording) -> list[tuple[str, int, int]]:
    """``(task, start, end)`` stretches of a recording without instructions, from where objects go.

    Each carry is classified by the locations (area circles of the furniture at frame 0)
    holding the object at its first and last frame: shelf -> table sets, table -> shelf
    clears. A stretch is a maximal run of carries of one kind; it spans from the frame after
    the previous stretch's last carry to its own last carry's end. Persons = max(plates, cups)
    carried, clipped to 1..3.
    """
    from lgpjax.scene import LOCATION_SPECS

    centers = {
        name: recording.objects[spec.body][0, :2] for name, spec in LOCATION_SPECS.items()
    }
    runs: list[tuple[str, list[Carry]]] = []
    for c in carries(recording):
        traj = recording.objects[c.obj]
        src = _location_of(traj[c.start, :3], centers)
        dst = _location_of(traj[min(c.end, len(traj) - 1), :3], centers)
        kind = "set" if dst == "table" and src != "table" else "clear" if src == "table" and dst != "table" else None
        if kind is None:
            continue
        if runs and runs[-1][0] == kind:
            runs[-1][1].append(c)
        else:
            runs.append((kind, [c]))
    stretches = []
    previous_end = -1
    for kind, run in runs:
        plates = len({c.obj for c in run if c.obj.startswith("plate")})
        cups = len({c.obj for c in run if c.obj.startswith("cup")})
        persons = min(3, max(1, plates, cups))
        task = f"{'set' if kind == 'set' else 'clear'}_table_{persons}"
        start = previous_end + 1
        end = run[-1].end
        stretches.append((task, start, end))
        previous_end = end
    return stretches


def task_stretches(recording: Recording) -> list[TaskSegment]:
    """Every task stretch of ``recording`` (from its instructions, else :func:`infer_stretches`)."""
    all_carries = carries(recording)
    if recording.tasks is not None:
        spans = [(t["task"], int(t["start"]), int(t["end"])) for t in recording.tasks]
    else:
        spans = infer_stretches(recording)
    return [_stretch(recording, task, s, e, all_carries) for task, s, e in spans]


def is_selected(segment: TaskSegment, tasks: Iterable[str] = SELECTED_TASKS,
                min_carries: int = MIN_CARRIES, max_carries: int = MAX_CARRIES) -> bool:
    """The paper's rule: task in ``tasks`` and ``min_carries <= n_carries <= max_carries``."""
    return segment.task in tuple(tasks) and min_carries <= segment.n_carries <= max_carries


def find_segments(recording: Recording, *, tasks: Iterable[str] = SELECTED_TASKS,
                  min_carries: int = MIN_CARRIES, max_carries: int = MAX_CARRIES) -> list[TaskSegment]:
    """The stretches of ``recording`` that pass the selection rules, in frame order."""
    tasks = tuple(tasks)
    return [s for s in task_stretches(recording) if is_selected(s, tasks, min_carries, max_carries)]


def find_dataset_segments(dataset: Mapping[str, Recording], **rules) -> list[TaskSegment]:
    """:func:`find_segments` over every recording of ``dataset``, in recording then frame order."""
    out: list[TaskSegment] = []
    for name in dataset:
        out.extend(find_segments(dataset[name], **rules))
    return out


def prediction_indices(n_segments: int, count: int = N_PREDICTION_SEGMENTS) -> list[int]:
    """Indices of the fixed prediction list: ``round(i (n - 1) / (count - 1))`` for ``i = 0..count-1``.

    Evenly spread over the ordered selected segments, so every part of the dataset (and most
    participants) is represented; deterministic given the list.
    """
    if n_segments <= count:
        return list(range(n_segments))
    return [int(round(i * (n_segments - 1) / (count - 1))) for i in range(count)]


def prediction_segments(segments: list[TaskSegment], count: int = N_PREDICTION_SEGMENTS) -> list[TaskSegment]:
    """The fixed list of ``count`` segments for the prediction experiment (see :func:`prediction_indices`)."""
    return [segments[i] for i in prediction_indices(len(segments), count)]
