"""The seeded synthetic MoGaze dataset: the task schedule of every recording, synthesis, writing.

The schedule (:func:`plan_dataset`) decides everything symbolic and geometric that a person
setting a table decides: participants ``p1..p7`` with their own heights and bodies, the
room layout of each recording (table, the two shelves, two chairs, jittered around
``lgpjax.geometry.scene.REFERENCE_CENTERS``), where each object starts, and the task stretches.

Each recording follows an instruction *protocol* (:data:`PROTOCOL`: how many times it was
asked to set the table for 1, 2, 3 and 4 persons, each time followed by clearing it), in a
seeded order. What the person then does is drawn per instruction, the way people differ:

* ``set_table_n``: ``n`` plates and ``n`` cups of random colours to ``n`` random seats,
  the jug and the bowl each wanted with probability :data:`P_EXTRA` (not carried when
  already on the table), in a random order; with probability :data:`P_ADJUST` one placed
  cup is picked up again and put down a little further along the table (a table -> table
  carry, as people do);
* ``clear_table_n``: everything on the table back to random free shelf slots (plates
  and cups on either shelf, :data:`SHELF_SLOTS`), except that the jug and the bowl each
  stay on the table with probability :data:`P_LEAVE` until a later clearing.

So object placements and the number of objects per location differ from segment to
segment, and the number of carries of a ``set_table_2`` / ``set_table_3`` stretch (4 to 9)
decides whether the paper's selection rule (4 to 7 carries) takes it. The count of
selected stretches is therefore a random outcome of the schedule, found by
:func:`lgpjax.data.segments.find_segments` in the written files (tests check that
:func:`count_selected` on the plan and the files agree). :data:`PROTOCOL` was picked
among random tables of 4-5 / 3 / 3-4 / 2-3 instructions per recording as one where the
default seed 0 gives the paper's 63, the whole dataset about MoGaze's 1,627
pick-and-place actions, and seeds 1 to 10 average near 63 (they give 60 to 67; see
``bench/data_stats.py``). With the motion synthesiser's pace that is about 185 minutes,
by 7 participants, as in MoGaze (about 180 minutes).

The human starts every recording at least :data:`START_CLEARANCE` from the robot's start
disc (``lgpjax.geometry.scene.ROBOT_START``, radius ``ROBOT_RADIUS``; the human disc has radius
``HUMAN_RADIUS``) (:func:`start_position`); every later stretch starts where the previous
one ended, at a stance at a location, about 0.5 m or more from the robot's start (the table's
stances are within 1.0 m of its centre, which is 1.5 m from the robot's start; tests check
the recordings written).

``lgpjax.data.synth.motion.synthesize_recording`` turns each plan into 120 Hz motion, which
:func:`lgpjax.data.synth.writer.write_recording` writes.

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
from lgpjax.geometry.scene import (
    CHAIR_RADIUS, HUMAN_RADIUS, LOCATION_SPECS, REFERENCE_CENTERS, REFERENCE_CHAIRS, ROBOT_RADIUS, ROBOT_START,
)

GENERATOR_VERSION = 2
"""Changes whenever the same seed would write different files; part of the cache directory's
name (``lgpjax.data.cache``), so a dataset of an older generator is never reused."""
MANIFEST_FILE = fmt.MANIFEST_FILE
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
    "small_shelf": tuple((z, y) for z in (0.35, 0.70, 1.05) for y in (-0.09, 0.09)),
}
# Probability that a plate or cup goes to the small shelf when it is cleared away (the big
# shelf has twice the slots and holds most of them).
P_SMALL_SHELF = {"plate": 0.25, "cup": 0.5, "jug": 0.5, "bowl": 0.5}

PROTOCOL: dict[str, tuple[int, int, int, int]] = {
    "p1_1": (4, 3, 3, 3), "p1_2": (5, 3, 4, 3), "p2_1": (5, 3, 4, 2), "p3_1": (4, 3, 3, 3),
    "p4_1": (5, 3, 4, 2), "p5_1": (4, 3, 3, 3), "p6_1": (5, 3, 3, 2), "p6_2": (4, 3, 4, 3),
    "p7_1": (4, 3, 3, 2), "p7_2": (5, 3, 3, 3), "p7_3": (5, 3, 4, 3),
}
"""Per recording, how many times the instruction was to set the table for 1, 2, 3 and 4
persons (each followed by clearing the table)."""
P_EXTRA = 0.35
"""Probability that a set-table instruction also wants the jug (and, independently, the bowl)."""
P_ADJUST = 0.2
"""Probability that the person re-places one cup on the table after setting it (a table -> table carry)."""
P_LEAVE = 0.2
"""Probability that clearing leaves the jug (and, independently, the bowl) on the table."""
ADJUST_SHIFT = 0.06
"""How far an adjusted cup moves along the table edge (m)."""
START_CLEARANCE = 0.15
"""Gap (m) kept between the human disc at the recording's start and the robot's start disc."""
# Direction (world yaw) each shelf's front faces: towards the table.
SHELF_FRONT_YAW = {"big_shelf": 0.0, "small_shelf": math.pi}


def object_kind(obj: str) -> str:
    return obj.split("_")[0]


@dataclass(frozen=True)
class RecordingDesign:
    """The schedule of one recording, with what the selection rules should find in it.

    Attributes:
      plan: what the motion synthesiser needs.
      n_selected: task stretches of the schedule that the paper's rules accept (what
        ``lgpjax.data.segments.find_segments`` should find in the written files).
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


def start_position(rng: np.random.Generator, furniture: dict[str, tuple[float, float, float]]) -> tuple[float, float]:
    """Where the human stands at frame 0: in front of the table, beside or behind the robot's start.

    Drawn ``0.6..0.9`` m from ``ROBOT_START`` at an angle of ``-160..-20`` degrees (below it, away
    from the table), until the human disc clears the robot's start disc by ``START_CLEARANCE``
    and every furniture and chair disc (inflated by the human radius) by 5 cm.
    """
    robot = np.asarray(ROBOT_START, float)
    discs = [(np.asarray(furniture[LOCATION_SPECS[n].body][:2]), LOCATION_SPECS[n].obstacle_radius)
             for n in LOCATION_SPECS]
    discs += [(np.asarray(furniture[c][:2]), CHAIR_RADIUS) for c in fmt.CHAIR_BODIES]
    for _ in range(1000):
        d = float(rng.uniform(0.6, 0.9))
        a = math.radians(float(rng.uniform(-160.0, -20.0)))
        p = robot + d * np.array([math.cos(a), math.sin(a)])
        if np.linalg.norm(p - robot) < ROBOT_RADIUS + HUMAN_RADIUS + START_CLEARANCE:
            continue
        if all(np.linalg.norm(p - c) >= r + HUMAN_RADIUS + 0.05 for c, r in discs):
            return float(p[0]), float(p[1])
    raise DataError("no free start position for the human near the robot's start")  # pragma: no cover


class _Room:
    """Slot bookkeeping for one recording: which shelf slot or table spot holds which object."""

    def __init__(self, furniture: dict[str, tuple[float, float, float]]):
        self.furniture = furniture
        self.table = np.asarray(furniture["table"][:2])
        self.shelf_slots = {loc: [None] * len(slots) for loc, slots in SHELF_SLOTS.items()}
        self.where: dict[str, tuple[str, int]] = {}
        self.on_table: dict[str, tuple[float, float, float]] = {}

    def shelf_xyz(self, loc: str, slot: int, obj: str) -> tuple[float, float, float]:
        x, y, yaw = self.furniture[LOCATION_SPECS[loc].body]
        z, lateral = SHELF_SLOTS[loc][slot]
        # lateral offset perpendicular to the front normal (cos yaw, sin yaw)
        px, py = x - math.sin(yaw) * lateral, y + math.cos(yaw) * lateral
        return (float(px), float(py), float(z + OBJECT_REST_DZ[object_kind(obj)]))

    def free_slots(self, loc: str) -> list[int]:
        return [i for i, o in enumerate(self.shelf_slots[loc]) if o is None]

    def shelve(self, rng: np.random.Generator, obj: str) -> tuple[str, tuple[float, float, float]]:
        """Put ``obj`` into a random free slot (small shelf with ``P_SMALL_SHELF``); returns (location, xyz)."""
        small = rng.random() < P_SMALL_SHELF[object_kind(obj)]
        order = ("small_shelf", "big_shelf") if small else ("big_shelf", "small_shelf")
        for loc in order:
            free = self.free_slots(loc)
            if free:
                slot = free[int(rng.integers(len(free)))]
                self.shelf_slots[loc][slot] = obj
                self.where[obj] = (loc, slot)
                return loc, self.shelf_xyz(loc, slot, obj)
        raise DataError("no free shelf slot")  # pragma: no cover - 18 slots for 10 objects

    def take(self, obj: str) -> str:
        loc, slot = self.where.pop(obj)
        if loc != "table":
            self.shelf_slots[loc][slot] = None
        else:
            self.on_table.pop(obj, None)
        return loc

    def put_on_table(self, obj: str, xyz: tuple[float, float, float]) -> None:
        self.where[obj] = ("table", -1)
        self.on_table[obj] = xyz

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


def _shelved(room: _Room, kind: str) -> list[str]:
    return [o for o in fmt.MOVABLE_OBJECTS if object_kind(o) == kind and room.where.get(o, ("table",))[0] != "table"]


def _set_cycle(rng: np.random.Generator, room: _Room, persons: int) -> tuple[TaskStretch, TaskStretch]:
    """A ``set_table_<persons>`` stretch and the ``clear_table_<persons>`` stretch that follows it."""
    plates = [str(p) for p in rng.choice(_shelved(room, "plate"), persons, replace=False)]
    cups = [str(c) for c in rng.choice(_shelved(room, "cup"), persons, replace=False)]
    seats = rng.choice(4, persons, replace=False)
    angles = {}
    for i in range(persons):
        angle = -math.pi / 2 + float(seats[i]) * math.pi / 2
        angles[plates[i]] = angle
        angles[cups[i]] = angle
    extras = [e for e in ("jug", "bowl") if rng.random() < P_EXTRA and room.where[e][0] != "table"]
    objects = plates + cups + extras
    order = [objects[i] for i in rng.permutation(len(objects))]
    set_carries = []
    for obj in order:
        source = room.take(obj)
        target_xyz = room.table_xyz(obj, angles.get(obj))
        room.put_on_table(obj, target_xyz)
        set_carries.append(Carry(obj, source, "table", target_xyz))
    if rng.random() < P_ADJUST:
        cup = cups[int(rng.integers(len(cups)))]
        x, y, z = room.on_table[cup]
        u = np.array([x, y]) - room.table
        tangent = np.array([-u[1], u[0]]) / max(float(np.linalg.norm(u)), 1e-9)
        shift = ADJUST_SHIFT * (1 if rng.random() < 0.5 else -1)
        target_xyz = (float(x + shift * tangent[0]), float(y + shift * tangent[1]), z)
        room.take(cup)
        room.put_on_table(cup, target_xyz)
        set_carries.append(Carry(cup, "table", "table", target_xyz))
    on_table = [o for o in fmt.MOVABLE_OBJECTS if o in room.on_table]
    keep = {e for e in ("jug", "bowl") if e in room.on_table and rng.random() < P_LEAVE}
    clear_carries = []
    for obj in (on_table[i] for i in rng.permutation(len(on_table))):
        if obj in keep:
            continue
        room.take(obj)
        loc, xyz = room.shelve(rng, obj)
        clear_carries.append(Carry(obj, "table", loc, xyz))
    return (
        TaskStretch(f"set_table_{persons}", tuple(set_carries)),
        TaskStretch(f"clear_table_{persons}", tuple(clear_carries)),
    )


def count_selected(tasks: tuple[TaskStretch, ...]) -> int:
    """Stretches the paper's rules accept (``lgpjax.data.segments`` rules applied to a schedule)."""
    from lgpjax.data.segments import MAX_CARRIES, MIN_CARRIES, SELECTED_TASKS

    return sum(t.task in SELECTED_TASKS and MIN_CARRIES <= len(t.carries) <= MAX_CARRIES for t in tasks)


def plan_dataset(seed: int = 0, recordings: tuple[str, ...] = fmt.RECORDINGS) -> dict[str, RecordingDesign]:
    """The schedule of every recording of the default dataset for ``seed``, by name.

    The plan of a recording does not depend on which other recordings are generated, so a
    subset (``generate_dataset(recordings=[...])``) writes the same files as the full dataset.
    """
    from lgpjax.data.human_model import make_body
    from lgpjax.fileio import check_seed

    seed = check_seed(seed)
    rng = np.random.default_rng([seed, 0])
    heights = {p: float(rng.uniform(1.60, 1.90)) for p in PARTICIPANTS}
    bodies: dict[str, BodyParams] = {
        p: make_body(np.random.default_rng([seed, 1, i]), heights[p]) for i, p in enumerate(PARTICIPANTS)
    }
    designs = {}
    for index, name in enumerate(fmt.RECORDINGS):
        if name not in recordings:
            continue
        r = _recording_rng(seed, index, 0)
        furniture = _furniture(r)
        room = _Room(furniture)
        initial = {}
        for obj in fmt.MOVABLE_OBJECTS:
            initial[obj] = room.shelve(r, obj)[1]
        instructions = [persons for persons, n in enumerate(PROTOCOL[name], start=1) for _ in range(n)]
        tasks: list[TaskStretch] = []
        for i in r.permutation(len(instructions)):
            tasks.extend(_set_cycle(r, room, instructions[int(i)]))
        participant = name.split("_")[0]
        start = start_position(r, furniture)
        plan = RecordingPlan(
            name=name, participant=participant, body=bodies[participant], furniture=furniture,
            initial_objects=initial, tasks=tuple(tasks), start_xy=start,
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
    from lgpjax.data.synth.motion import synthesize_recording

    arrays = synthesize_recording(design.plan)
    if not design.gaze:
        arrays.gaze = None
    if design.double_null:
        arrays.segments = split_one_null(arrays.segments)
    return arrays


def _write_one(directory: str, design: RecordingDesign) -> dict:
    from lgpjax.data.synth.writer import write_recording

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
    from lgpjax.data.synth.writer import write_scene_xml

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
