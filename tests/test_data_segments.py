"""Segment selection on hand-built recordings whose answer is known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from lgpjax.data import format as fmt
from lgpjax.data.loader import load_recording
from lgpjax.data.records import Recording, RecordingArrays
from lgpjax.data.segments import (
    TaskSegment, carries, find_dataset_segments, find_segments, infer_stretches, infer_stretches_noted,
    is_selected, prediction_indices, prediction_segments, task_stretches,
)
from lgpjax.data.synth.writer import write_recording, write_scene_xml
from lgpjax.geometry.scene import REFERENCE_CENTERS

CARRY = 30  # frames per carry row
GAP = 20  # frames per null row


def _build(stretch_specs, *, double_null_after: int | None = None):
    """Segments, tasks and object tracks for stretches ``[(task, [obj, ...]), ...]``.

    Objects of a set stretch move from the big shelf to the table, of a clear stretch back.
    Returns end-exclusive segments and tasks (RecordingArrays convention) and object tracks.
    """
    table = np.array([*REFERENCE_CENTERS["table"], 0.75])
    shelf = np.array([*REFERENCE_CENTERS["big_shelf"], 1.0])
    segments, tasks = [], []
    t = 0
    track_events = []  # (obj, start, end, from, to)
    row = 0
    for task, objs in stretch_specs:
        start = t
        for obj in objs:
            segments.append((t, t + GAP, "null"))
            if double_null_after is not None and row == double_null_after:
                segments[-1] = (t, t + GAP // 2, "null")
                segments.append((t + GAP // 2, t + GAP, "null"))
            row += 1
            t += GAP
            src, dst = (shelf, table) if task.startswith("set") else (table, shelf)
            segments.append((t, t + CARRY, obj))
            track_events.append((obj, t, t + CARRY, src, dst))
            t += CARRY
        segments.append((t, t + GAP, "null"))
        t += GAP
        tasks.append({"task": task, "start": start, "end": t})
    n = t
    objects = {}
    for k, body in enumerate(fmt.BODIES):
        traj = np.zeros((n, 7))
        traj[:, 6] = 1.0
        if body in fmt.MOVABLE_OBJECTS:
            traj[:, :3] = shelf
        else:
            traj[:, :3] = (10.0 + k, 10.0, 0.0)
        objects[body] = traj
    objects["table"][:, :3] = [*REFERENCE_CENTERS["table"], 0.73]
    objects["laiva_shelf"][:, :3] = [*REFERENCE_CENTERS["big_shelf"], 0.8]
    objects["vesken_shelf"][:, :3] = [*REFERENCE_CENTERS["small_shelf"], 0.5]
    for obj, s, e, src, dst in track_events:
        w = np.linspace(0.0, 1.0, e - s)[:, None]
        objects[obj][s:e, :3] = (1 - w) * src + w * dst
        objects[obj][e:, :3] = dst
    human = np.zeros((n, 66))
    human[:, 2] = 0.8
    return RecordingArrays(human=human, objects=objects, segments=segments, gaze=None, tasks=tasks)


SPECS = [
    ("set_table_2", ["plate_red", "plate_blue", "cup_red", "cup_blue"]),  # selected, 4
    ("clear_table_2", ["plate_red", "plate_blue", "cup_red", "cup_blue"]),
    ("set_table_3", ["plate_red", "plate_blue", "plate_green", "cup_red", "cup_blue", "cup_green", "jug", "bowl"]),  # 8
    ("clear_table_3", ["plate_red", "plate_blue", "plate_green", "cup_red", "cup_blue", "cup_green", "jug", "bowl"]),
    ("set_table_1", ["plate_pink", "cup_pink", "jug", "bowl"]),  # 4 carries but one person
    ("clear_table_1", ["plate_pink", "cup_pink", "jug", "bowl"]),
    ("set_table_3", ["plate_red", "plate_blue", "plate_green", "cup_red", "cup_blue", "cup_green", "jug"]),  # 7
    ("clear_table_3", ["plate_red", "plate_blue", "plate_green", "cup_red", "cup_blue", "cup_green", "jug"]),
    ("set_table_2", ["plate_red", "cup_red", "plate_red"]),  # 3 carries (one object twice)
]


@pytest.fixture
def recording(tmp_path) -> Recording:
    write_scene_xml(tmp_path)
    write_recording(tmp_path, "p4_1", _build(SPECS, double_null_after=5), {k: 0.0 for k in fmt.FIXED_KEYS})
    return load_recording(tmp_path, "p4_1")


def test_selected_segments_are_exactly_the_constructed_ones(recording):
    found = find_segments(recording)
    assert [(s.task, s.n_carries) for s in found] == [("set_table_2", 4), ("set_table_3", 7)]
    first = found[0]
    assert first.objects == ("plate_red", "plate_blue", "cup_red", "cup_blue")
    assert (first.start, first.end) == (recording.tasks[0]["start"], recording.tasks[0]["end"])
    assert first.to_json() == {
        "recording": "p4_1", "start": first.start, "end": first.end, "task": "set_table_2",
        "objects": ["plate_red", "plate_blue", "cup_red", "cup_blue"], "n_carries": 4,
    }
    assert first.duration_s == pytest.approx((first.end - first.start + 1) / 120.0)


def test_all_stretches_count_carries_and_dedupe_objects(recording):
    stretches = task_stretches(recording)
    assert [s.n_carries for s in stretches] == [len(objs) for _, objs in SPECS]
    assert stretches[-1].objects == ("plate_red", "cup_red") and stretches[-1].n_carries == 3
    # the double null does not add a carry; every carry lies inside its stretch
    assert sum(s.n_carries for s in stretches) == len(carries(recording))
    for s in stretches:
        assert all(s.start <= c.start and c.end <= s.end for c in s.carries)


@pytest.mark.parametrize(
    "task, n, selected",
    [("set_table_2", 3, False), ("set_table_2", 4, True), ("set_table_3", 7, True),
     ("set_table_3", 8, False), ("set_table_1", 5, False), ("clear_table_2", 5, False)],
)
def test_rule_boundaries(task, n, selected):
    assert is_selected(TaskSegment("p1_1", 0, 10, task, (), n)) is selected


def test_inferred_stretches_without_instructions(recording):
    recording.tasks = None
    inferred = infer_stretches(recording)
    tasks = [t for t, _, _ in inferred]
    # persons = max(distinct plates, distinct cups): the last stretch moves one plate (twice)
    # and one cup, so it reads as one person although its instruction said two
    assert tasks == [t for t, _ in SPECS[:-1]] + ["set_table_1"]
    last = np.cumsum([len(objs) for _, objs in SPECS]) - 1
    assert [e for _, _, e in inferred] == [carries(recording)[i].end for i in last]
    found = find_segments(recording)
    assert [(s.task, s.n_carries) for s in found] == [("set_table_2", 4), ("set_table_3", 7)]


def test_heuristic_reports_what_it_cannot_decide(tmp_path):
    """The fallback for downloads without task labels: each undecidable case ends up in the notes."""
    specs = [
        ("set_table_1", ["plate_red", "cup_red"]),  # two instructions of one direction in a row ...
        ("set_table_1", ["plate_blue", "cup_blue", "cup_green"]),  # ... merge; 2 plates vs 3 cups
        ("clear_table_2", ["plate_red", "cup_red", "plate_blue", "cup_blue", "cup_green"]),
    ]
    arrays = _build(specs)
    # the last carry of cup_green ends on the floor, outside every location area
    last = [seg for seg in arrays.segments if seg[2] == "cup_green"][-1]
    arrays.objects["cup_green"][last[0] + 5:, :3] = (0.0, 3.0, 0.0)
    write_scene_xml(tmp_path)
    (tmp_path / "p5_1_instructions.json").unlink(missing_ok=True)
    write_recording(tmp_path, "p5_1", arrays, {k: 0.0 for k in fmt.FIXED_KEYS})
    (tmp_path / "p5_1_instructions.json").unlink()
    rec = load_recording(tmp_path, "p5_1")
    assert rec.tasks is None and rec.extra["tasks_source"] is None
    noted = infer_stretches_noted(rec)
    assert [t for t, _, _, _ in noted] == ["set_table_3", "clear_table_2"]  # the two set_table_1 merged
    set_notes, clear_notes = noted[0][3], noted[1][3]
    assert any("2 plates but 3 cups" in n for n in set_notes)
    assert any("cup_green" in n and "outside every location area" in n for n in clear_notes)
    stretches = task_stretches(rec)
    assert {s.source for s in stretches} == {"heuristic"} and stretches[0].notes == set_notes


def test_prediction_list_is_fixed_and_spread():
    assert prediction_indices(63) == [0, 9, 18, 27, 35, 44, 53, 62]
    assert prediction_indices(5) == [0, 1, 2, 3, 4]
    segs = [TaskSegment("p1_1", i, i, "set_table_2", (), 4) for i in range(63)]
    assert [s.start for s in prediction_segments(segs)] == [0, 9, 18, 27, 35, 44, 53, 62]


def test_dataset_segments_in_recording_order(tmp_path):
    write_scene_xml(tmp_path)
    for name in ("p2_1", "p1_1"):
        write_recording(tmp_path, name, _build(SPECS[:2]), {k: 0.0 for k in fmt.FIXED_KEYS})
    from lgpjax.data.loader import load_dataset

    found = find_dataset_segments(load_dataset(tmp_path))
    assert [s.recording for s in found] == ["p1_1", "p2_1"]
