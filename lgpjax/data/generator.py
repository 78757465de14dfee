"""The seeded synthetic MoGaze dataset: the task schedule of every recording, synthesis, writing.

The schedule (:func:`plan_dataset`) decides everything symbolic and geometric that a person
setting a table decides: participants ``p1..p7`` with their own heights and bodies, the
room layout of each recording (table, the two shelves, two chairs, jittered around
``lgpjax.scene.REFERENCE_CENTERS``), where each object starts (plates on the big shelf,
cups, jug and bowl on either shelf), and the task stretches:

* *cycles* of ``set_table_n`` (carry n plates, n cups and possibly the jug and/or the bowl
  from the shelves to n seats of the table, one object at a time, in a random order)
  followed by ``clear_table_n`` (carry everything back to free shelf slots);
* per recording a seeded number of *selected* cycles (``set_table_2`` with 4-6 carries,
  ``set_table_3`` with 6-7 carries), summing to :data:`N_SELECTED` = 63 over the default
  11 recordings, plus one ``set_table_1`` cycle (2-3 carries) per recording and, in about a
  third of the recordings, a ``set_table_3`` cycle with both jug and bowl (8 carries); the
  selection rules reject these.

``lgpjax.data.motion.synthesize_recording`` turns each plan into 120 Hz motion, which
:func:`lgpjax.data.writer.write_recording` writes. The selected count is a consequence of
the schedule; :func:`lgpjax.data.segments.find_segments` finds the segments again from the
written files (the tests check that both agree).

Two quirks of the real files are reproduced so that readers are exercised on them: p3_1
has no gaze file, and p6_1 / p7_2 contain one double ``null`` segmentation row.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.records import BodyParams, Carry, RecordingArrays, RecordingPlan, TaskStretch
from lgpjax.scene import LOCATION_SPECS, REFERENCE_CENTERS, REFERENCE_CHAIRS

GENERATOR_VERSION = 1
MANIFEST_FILE = "lgpjax_dataset.json"
N_SELECTED = 63
PARTICIPANTS: tuple[str, ...] = ("p1", "p2", "p3", "p4", "p5", "p6", "p7")
DOUBLE_NULL_RECORDINGS: tuple[str, ...] = ("p6_1", "p7_2")

TABLE_TOP_Z = 0.73
# Rest height of an object's origin above the surface it stands on (m).
OBJECT_REST_DZ = {"cup": 0.04, "plate": 0.0, "jug": 0.15, "bowl": 0.05}
SEAT_RADIUS = 0.24  # plate centre from the table centre
CUP_SIDE = 0.13  # cup offset from its plate, along the table edge
SERVING_SPOTS = {"jug": (0.07, 0.06), "bowl": (-0.07, -0.06)}  # from the table centre
# Shelf slots: (board height, lateral offset along the shelf front) per location.
SHELF_SLOTS: dict[str, tuple[tuple[float, float], ...]] = {
    "big_shelf": tuple((z, y) for z in (0.45, 0.85, 1.25) for y in (-0.21, -0.07, 0.07, 0.21)),
    "small_shelf": tuple((z, y) for z in (0.35, 0.70) for y in (-0.09, 0.09)),
}
# Direction (world yaw) each shelf's front faces: towards the table.
SHELF_FRONT_YAW = {"big_shelf": 0.0, "small_shelf": math.pi}


def object_kind(obj: str) -> str:
    return obj.split("_")[0]


@dataclass(frozen=True)
class RecordingDesign:
    """The schedule of one recording, with what the selection rules should find in it.

    Attributes:
      plan: what the motion synthesiser needs.
      n_selected: task stretches passing the paper's rules, by construction of the schedule.
      gaze: whether a gaze file is written.
      double_null: whether one ``null`` row is split in two, as in some real files.
    """

    plan: RecordingPlan
    n_selected: int
    gaze: bool
    double_null: bool


@dataclass
class DatasetSummary:
    """What :func:`generate_dataset` wrote.

    Attributes:
      directory: the dataset directory.
      seed: the seed.
      recordings: one dict per recording (name, participant, height, frames, minutes,
        n_carries, n_selected, tasks).
      seconds: wall-clock generation time.
      bytes: total size of the written files.
    """

    directory: Path
    seed: int
    recordings: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    bytes: int = 0

    @property
    def minutes(self) -> float:
        return sum(r["minutes"] for r in self.recordings)

    @property
    def n_carries(self) -> int:
        return sum(r["n_carries"] for r in self.recordings)

    @property
    def n_selected(self) -> int:
        return sum(r["n_selected"] for r in self.recordings)

    def to_json(self) -> dict:
        return {
            "directory": str(self.directory), "seed": self.seed, "minutes": round(self.minutes, 3),
            "n_carries": self.n_carries, "n_selected": self.n_selected, "seconds": round(self.seconds, 2),
            "bytes": self.bytes, "recordings": self.recordings,
        }


def _recording_rng(seed: int, index: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([seed, index, stream])


def _split_selected(rng: np.random.Generator, n_recordings: int, total: int) -> list[int]:
    """``total`` selected cycles spread over the recordings: at least 3 each, the rest at random."""
    base = min(3, total // max(n_recordings, 1))
    counts = np.full(n_recordings, base)
    extra = rng.multinomial(total - base * n_recordings, np.full(n_recordings, 1.0 / n_recordings))
    return (counts + extra).tolist()


def _furniture(rng: np.random.Generator) -> dict[str, tuple[float, float, float]]:
    jitter = lambda: rng.normal(0.0, 0.03, size=2)  # noqa: E731
    out = {}
    for loc, center in REFERENCE_CENTERS.items():
        x, y = np.asarray(center) + jitter()
        yaw = SHELF_FRONT_YAW.get(loc, 0.0) + float(rng.normal(0.0, 0.03))
        out[LOCATION_SPECS[loc].body] = (float(x), float(y), float(yaw))
    for chair, center in REFERENCE_CHAIRS.items():
        x, y = np.asarray(center) + jitter()
        yaw = math.atan2(-y, -x)  # facing the table
        out[chair] = (float(x), float(y), float(yaw))
    return out


class _Room:
    """Slot bookkeeping for one recording: which shelf slot or table spot holds which object."""

    def __init__(self, furniture: dict[str, tuple[float, float, float]]):
        self.furniture = furniture
        self.table = np.asarray(furniture["table"][:2])
        self.shelf_slots = {loc: [None] * len(slots) for loc, slots in SHELF_SLOTS.items()}
        self.where: dict[str, tuple[str, int]] = {}

    def shelf_xyz(self, loc: str, slot: int, obj: str) -> tuple[float, float, float]:
        x, y, yaw = self.furniture[LOCATION_SPECS[loc].body]
        z, lateral = SHELF_SLOTS[loc][slot]
        # lateral offset perpendicular to the front normal (cos yaw, sin yaw)
        px, py = x - math.sin(yaw) * lateral, y + math.cos(yaw) * lateral
        return (float(px), float(py), float(z + OBJECT_REST_DZ[object_kind(obj)]))

    def free_slots(self, obj: str) -> list[tuple[str, int]]:
        shelves = ("big_shelf",) if object_kind(obj) == "plate" else ("big_shelf", "small_shelf")
        return [(loc, i) for loc in shelves for i, o in enumerate(self.shelf_slots[loc]) if o is None]

    def put_on_shelf(self, obj: str, loc: str, slot: int) -> tuple[float, float, float]:
        self.shelf_slots[loc][slot] = obj
        self.where[obj] = (loc, slot)
        return self.shelf_xyz(loc, slot, obj)

    def take(self, obj: str) -> str:
        loc, slot = self.where.pop(obj)
        if loc != "table":
            self.shelf_slots[loc][slot] = None
        return loc

    def table_xyz(self, obj: str, seat_angle: float | None) -> tuple[float, float, float]:
        kind = object_kind(obj)
        z = TABLE_TOP_Z + OBJECT_REST_DZ[kind]
        if seat_angle is None:
            dx, dy = SERVING_SPOTS[kind]
            return (float(self.table[0] + dx), float(self.table[1] + dy), float(z))
        u = np.array([math.cos(seat_angle), math.sin(seat_angle)])
        t = np.array([-u[1], u[0]])
        p = self.table + SEAT_RADIUS * u + (CUP_SIDE * t if kind == "cup" else 0.0)
        return (float(p[0]), float(p[1]), float(z))


def _set_cycle(rng: np.random.Generator, room: _Room, persons: int, extras: tuple[str, ...]):
    """A ``set_table_<persons>`` stretch and the ``clear_table_<persons>`` stretch that undoes it."""
    plates = [str(p) for p in rng.choice([o for o in fmt.MOVABLE_OBJECTS if o.startswith("plate")], persons, replace=False)]
    cups = [str(c) for c in rng.choice([o for o in fmt.MOVABLE_OBJECTS if o.startswith("cup")], persons, replace=False)]
    seats = rng.choice(4, persons, replace=False)
    angles = {}
    for i in range(persons):
        angle = -math.pi / 2 + float(seats[i]) * math.pi / 2
        angles[plates[i]] = angle
        angles[cups[i]] = angle
    objects = plates + cups + list(extras)
    order = [objects[i] for i in rng.permutation(len(objects))]
    set_carries = []
    for obj in order:
        source = room.take(obj)
        target_xyz = room.table_xyz(obj, angles.get(obj))
        room.where[obj] = ("table", -1)
        set_carries.append(Carry(obj, source, "table", target_xyz))
    clear_carries = []
    for obj in (order[i] for i in rng.permutation(len(order))):
        room.take(obj)
        free = room.free_slots(obj)
        loc, slot = free[int(rng.integers(len(free)))]
        clear_carries.append(Carry(obj, "table", loc, room.put_on_shelf(obj, loc, slot)))
    return (
        TaskStretch(f"set_table_{persons}", tuple(set_carries)),
        TaskStretch(f"clear_table_{persons}", tuple(clear_carries)),
    )


def _selected_cycle(rng: np.random.Generator) -> tuple[int, tuple[str, ...]]:
    """Persons and extra objects of a cycle the selection rules accept (4..7 carries)."""
    if rng.random() < 0.55:
        k = int(rng.integers(0, 3))  # set_table_2 with 4, 5 or 6 carries
        return 2, tuple(str(e) for e in rng.permutation(["jug", "bowl"])[:k])
    k = int(rng.integers(0, 2))  # set_table_3 with 6 or 7 carries
    return 3, tuple(str(e) for e in rng.permutation(["jug", "bowl"])[:k])


def count_selected(tasks: tuple[TaskStretch, ...]) -> int:
    """Stretches the paper's rules accept (``lgpjax.data.segments`` rules applied to a schedule)."""
    from lgpjax.data.segments import MAX_CARRIES, MIN_CARRIES, SELECTED_TASKS

    return sum(t.task in SELECTED_TASKS and MIN_CARRIES <= len(t.carries) <= MAX_CARRIES for t in tasks)


def plan_dataset(seed: int = 0, recordings: tuple[str, ...] = fmt.RECORDINGS,
                 n_selected: int = N_SELECTED) -> dict[str, RecordingDesign]:
    """The schedule of every recording of the default dataset for ``seed``, by name.

    The plan of a recording does not depend on which other recordings are generated, so a
    subset (``generate_dataset(recordings=[...])``) writes the same files as the full dataset.
    """
    from lgpjax.data.human_model import make_body

    rng = np.random.default_rng([seed, 0])
    heights = {p: float(rng.uniform(1.60, 1.90)) for p in PARTICIPANTS}
    bodies: dict[str, BodyParams] = {
        p: make_body(np.random.default_rng([seed, 1, i]), heights[p]) for i, p in enumerate(PARTICIPANTS)
    }
    selected_counts = _split_selected(rng, len(fmt.RECORDINGS), n_selected)
    designs = {}
    for index, name in enumerate(fmt.RECORDINGS):
        if name not in recordings:
            continue
        r = _recording_rng(seed, index, 0)
        furniture = _furniture(r)
        room = _Room(furniture)
        initial = {}
        for obj in sorted(fmt.MOVABLE_OBJECTS, key=lambda o: object_kind(o) != "plate"):
            free = room.free_slots(obj)
            loc, slot = free[int(r.integers(len(free)))]
            initial[obj] = room.put_on_shelf(obj, loc, slot)
        cycles = [_selected_cycle(r) for _ in range(selected_counts[index])]
        cycles.append((1, tuple(str(e) for e in r.permutation(["jug", "bowl"])[: int(r.integers(0, 2))])))
        if r.random() < 0.35:
            cycles.append((3, ("jug", "bowl")))
        tasks: list[TaskStretch] = []
        for i in r.permutation(len(cycles)):
            tasks.extend(_set_cycle(r, room, *cycles[int(i)]))
        participant = name.split("_")[0]
        start = np.array([0.0, -1.25]) + r.normal(0.0, 0.05, size=2)
        plan = RecordingPlan(
            name=name, participant=participant, body=bodies[participant], furniture=furniture,
            initial_objects=initial, tasks=tuple(tasks), start_xy=(float(start[0]), float(start[1])),
            seed=int(_recording_rng(seed, index, 1).integers(2**31 - 1)),
        )
        designs[name] = RecordingDesign(
            plan=plan, n_selected=count_selected(plan.tasks),
            gaze=name not in fmt.RECORDINGS_WITHOUT_GAZE, double_null=name in DOUBLE_NULL_RECORDINGS,
        )
    return designs


def split_one_null(segments: list[tuple[int, int, str]]) -> list[tuple[int, int, str]]:
    """Split the longest ``null`` row (end-exclusive ranges) in two at its middle: a double ``null``."""
    nulls = [i for i, (s, e, label) in enumerate(segments) if label == fmt.NULL_LABEL and e - s >= 4]
    if not nulls:
        return list(segments)
    i = max(nulls, key=lambda k: segments[k][1] - segments[k][0])
    s, e, label = segments[i]
    mid = (s + e) // 2
    return list(segments[:i]) + [(s, mid, label), (mid, e, label)] + list(segments[i + 1:])


def synthesize(design: RecordingDesign) -> RecordingArrays:
    """The recording's 120 Hz content with the file quirks of :class:`RecordingDesign` applied."""
    from lgpjax.data.motion import synthesize_recording

    arrays = synthesize_recording(design.plan)
    if not design.gaze:
        arrays.gaze = None
    if design.double_null:
        arrays.segments = split_one_null(arrays.segments)
    return arrays


def _write_one(directory: str, design: RecordingDesign) -> dict:
    from lgpjax.data.writer import write_recording

    arrays = synthesize(design)
    write_recording(directory, design.plan.name, arrays, design.plan.body.offsets)
    n = int(arrays.human.shape[0])
    tasks: dict[str, int] = {}
    for t in design.plan.tasks:
        tasks[t.task] = tasks.get(t.task, 0) + 1
    return {
        "name": design.plan.name, "participant": design.plan.participant,
        "height": round(design.plan.body.height, 4), "frames": n,
        "minutes": round(n / fmt.FRAME_RATE_HZ / 60.0, 4),
        "n_carries": sum(len(t.carries) for t in design.plan.tasks),
        "n_selected": design.n_selected, "tasks": tasks,
    }


def _dir_bytes(directory: Path) -> int:
    return sum(p.stat().st_size for p in directory.iterdir() if p.is_file())


def generate_dataset(out_dir: str | Path, seed: int = 0, recordings: list[str] | tuple[str, ...] | None = None,
                     *, progress: bool = False, workers: int = 1) -> DatasetSummary:
    """Write a complete MoGaze-format dataset into ``out_dir`` (created if missing; must be empty).

    Args:
      out_dir: target directory.
      seed: the dataset seed; the same seed gives the same files.
      recordings: names to generate (default all of ``format.RECORDINGS``).
      progress: show a tqdm progress bar on stderr.
      workers: processes synthesising recordings in parallel (1 = in this process).

    Returns:
      A :class:`DatasetSummary`; the same information is written to ``lgpjax_dataset.json``.
    """
    names = tuple(fmt.RECORDINGS if recordings is None else recordings)
    unknown = [n for n in names if n not in fmt.RECORDINGS]
    if unknown:
        raise DataError(f"unknown recordings {unknown}; the dataset has {', '.join(fmt.RECORDINGS)}")
    out = Path(out_dir)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise DataError(f"{out}: output directory exists and is not empty")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    from lgpjax.data.writer import write_scene_xml

    designs = plan_dataset(seed, names)
    write_scene_xml(out)
    summary = DatasetSummary(directory=out, seed=seed)
    ordered = [designs[n] for n in fmt.RECORDINGS if n in designs]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(ordered), desc="generating MoGaze-format recordings", unit="rec")
    try:
        if workers > 1 and len(ordered) > 1:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            ctx = mp.get_context("spawn")
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                futures = [pool.submit(_write_one, str(out), d) for d in ordered]
                results = []
                for f in futures:
                    results.append(f.result())
                    if bar is not None:
                        bar.update(1)
        else:
            results = []
            for d in ordered:
                results.append(_write_one(str(out), d))
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    summary.recordings = results
    summary.seconds = time.perf_counter() - t0
    manifest = {"generator": "lgpjax", "version": GENERATOR_VERSION, "complete": True, **summary.to_json()}
    manifest.pop("directory")
    (out / MANIFEST_FILE).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
    summary.bytes = _dir_bytes(out)
    return summary


def read_manifest(directory: str | Path) -> dict | None:
    """The generator's manifest of ``directory`` (None for a directory the generator did not complete)."""
    path = Path(directory) / MANIFEST_FILE
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise DataError(f"{path}: unreadable generator manifest ({error})") from None
    return doc if isinstance(doc, dict) and doc.get("complete") is True else None


def default_workers() -> int:
    """Processes for generation: the CPU count, at most 4."""
    return max(1, min(4, os.cpu_count() or 1))
