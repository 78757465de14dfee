"""Task segments of a recording and the paper's selection rules.

A *carry* is one segmentation row labelled with an object (frames ``start..end``,
inclusive). A *task stretch* is one instruction of the recording (``set_table_2`` from
frame ``a`` to ``b``, inclusive) with the carries whose first frame lies in it.

Selection (the paper's experiment A): stretches of ``set_table_2`` or ``set_table_3`` with
4 to 7 carries. With the default generated dataset there are exactly 63. Experiment B uses a
fixed list of 8 of them (:func:`prediction_segments`).

Where the stretches come from, per recording (``TaskSegment.source``):

1. ``"instructions"``: the recording's instructions file (``pN_M_instructions.json``, written
   by this project's generator);
2. ``"labels"``: task labels the download itself carries, a ``tasks`` dataset in the
   segmentation file (``lgpjax.data.loader.read_task_labels``);
3. ``"heuristic"``: neither is present (a plain MoGaze download): :func:`infer_stretches`
   reconstructs them from where the carried objects go. It is a fallback with limits; the
   cases it cannot decide are listed in its docstring and reported per stretch in
   ``TaskSegment.notes``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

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
      source: where the stretch comes from: ``"instructions"``, ``"labels"`` or ``"heuristic"``.
      notes: for heuristic stretches, what the heuristic could not decide (one sentence each).
    """

    recording: str
    start: int
    end: int
    task: str
    objects: tuple[str, ...]
    n_carries: int
    carries: tuple[Carry, ...] = ()
    source: str = "instructions"
    notes: tuple[str, ...] = ()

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


def _stretch(recording: Recording, task: str, start: int, end: int, all_carries: list[Carry],
             source: str = "instructions", notes: tuple[str, ...] = ()) -> TaskSegment:
    inside = tuple(c for c in all_carries if start <= c.start <= end)
    objects = tuple(dict.fromkeys(c.obj for c in inside))
    return TaskSegment(recording.name, start, end, task, objects, len(inside), inside, source, notes)


def infer_stretches(recording: Recording) -> list[tuple[str, int, int]]:
    """``(task, start, end)`` stretches of a recording without task labels (see :func:`infer_stretches_noted`)."""
    return [(task, start, end) for task, start, end, _ in infer_stretches_noted(recording)]


def infer_stretches_noted(recording: Recording) -> list[tuple[str, int, int, tuple[str, ...]]]:
    """The heuristic fallback: ``(task, start, end, notes)`` from where the carried objects go.

    Each carry (an object row of the segmentation) is classified by the locations (area circles
    of the furniture at frame 0) holding the object at its first and last frame: shelf -> table
    sets, table -> shelf clears. A stretch is a maximal run of carries of one kind; it spans from
    the frame after the previous stretch's last carry to its own last carry's end. Persons =
    max(plates, cups) carried, clipped to 1..4 (the table's seats).

    What it cannot decide (each case is written into the stretch's ``notes``):

    * a carry that starts or ends outside every location's area circle (set down on a chair or
      the floor, tracking lost), or that stays within one kind of location (table -> table,
      shelf -> shelf: rearranging): it has no direction and joins no run; it is counted in
      the stretch its frames fall in, which for a cup re-placed right after setting the table
      is the following clearing stretch (one carry too many there, one too few in the setting);
    * two instructions of the same direction in a row (``set_table_1`` then ``set_table_2``
      with no clearing between) form one run: they come out as one stretch;
    * the number of persons when plates and cups disagree (2 plates and 3 cups: a
      ``set_table_2`` with a spare cup or a ``set_table_3`` missing a plate): the larger is
      taken;
    * more than 4 plates or cups in one run (two instructions merged): clipped to ``*_table_4``;
    * where a stretch starts: the instruction's onset is not in the files, so the idle time
      before the first carry is given to the stretch.
    """
    from lgpjax.geometry.scene import LOCATION_SPECS, Scene, make_location

    furniture = Scene(tuple(make_location(name, recording.objects[spec.body][0, :2])
                            for name, spec in LOCATION_SPECS.items()))
    runs: list[tuple[str, list[Carry]]] = []
    undecided: list[tuple[Carry, str]] = []
    for c in carries(recording):
        traj = recording.objects[c.obj]
        src = furniture.location_at(traj[c.start, :3])
        dst = furniture.location_at(traj[min(c.end, len(traj) - 1), :3])
        kind = "set" if dst == "table" and src != "table" else "clear" if src == "table" and dst != "table" else None
        if kind is None or src is None or dst is None:
            if src is None or dst is None:
                undecided.append((c, f"carry of {c.obj} at frame {c.start} {'starts' if src is None else 'ends'} "
                                     "outside every location area: no direction"))
            else:
                undecided.append((c, f"carry of {c.obj} at frame {c.start} goes {src} -> {dst}: no direction"))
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
        persons = min(fmt.MAX_PERSONS, max(1, plates, cups))
        task = f"{'set' if kind == 'set' else 'clear'}_table_{persons}"
        start = previous_end + 1
        end = run[-1].end
        notes = [why for c, why in undecided if start <= c.start <= end]
        if plates != cups:
            notes.append(f"{plates} plates but {cups} cups: persons taken as {persons}")
        if max(plates, cups) > fmt.MAX_PERSONS:
            notes.append(f"{max(plates, cups)} plates or cups in one run: clipped to {task}")
        stretches.append((task, start, end, tuple(notes)))
        previous_end = end
    trailing = [why + " (after the last stretch: in none)" for c, why in undecided if c.start > previous_end]
    if trailing and stretches:
        task, start, end, notes = stretches[-1]
        stretches[-1] = (task, start, end, notes + tuple(trailing))
    return stretches


def task_stretches(recording: Recording) -> list[TaskSegment]:
    """Every task stretch of ``recording``: from its task labels (instructions file or the
    segmentation file's ``tasks``), else from :func:`infer_stretches_noted`."""
    all_carries = carries(recording)
    if recording.tasks is not None:
        source = recording.extra.get("tasks_source") or "instructions"
        return [_stretch(recording, t["task"], int(t["start"]), int(t["end"]), all_carries, source)
                for t in recording.tasks]
    return [_stretch(recording, task, s, e, all_carries, "heuristic", notes)
            for task, s, e, notes in infer_stretches_noted(recording)]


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
