"""The generated dataset against the MoGaze format rules and plausibility bounds.

One recording (p6_1: among the shortest of the default schedule, 15 minutes, with a double
``null`` as in the real p6_1) is generated once per module and read back through the loader; the full default
dataset (63 segments) is the slow test.
"""

from __future__ import annotations

import dataclasses
import json

import h5py
import numpy as np
import pytest

from lgpjax.data import format as fmt
from lgpjax.data.synth.generator import (
    MANIFEST_FILE, count_selected, generate_dataset, plan_dataset, split_one_null, synthesize,
)
from lgpjax.data.loader import list_recordings, load_recording
from lgpjax.data.segments import carries, find_segments, task_stretches
from lgpjax.data.timelines import pelvis_xy, sample_frames
from lgpjax.geometry.scene import LOCATION_SPECS

pytest.importorskip("lgpjax.data.synth.motion")

NAME = "p6_1"


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    out = tmp_path_factory.mktemp("gen") / "data"
    summary = generate_dataset(out, seed=0, recordings=[NAME])
    return out, summary, plan_dataset(0, (NAME,))[NAME], load_recording(out, NAME)


def test_files_and_names(generated):
    out, summary, design, rec = generated
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([
        MANIFEST_FILE, "scene.xml", f"{NAME}_human_data.hdf5", f"{NAME}_object_data.hdf5",
        f"{NAME}_segmentations.hdf5", f"{NAME}_gaze_data.hdf5", f"{NAME}_instructions.json",
    ])
    assert list_recordings(out) == [NAME]
    manifest = json.loads((out / MANIFEST_FILE).read_text())
    assert manifest["complete"] is True and manifest["seed"] == 0
    assert summary.recordings[0]["frames"] == rec.n_frames and summary.bytes > 0


def test_dtypes_and_attributes(generated):
    out, _, _, rec = generated
    with h5py.File(out / f"{NAME}_human_data.hdf5", "r") as h5:
        d = h5["data"]
        assert d.dtype == np.float64 and d.shape == (rec.n_frames, 66)
        assert set(d.attrs) == {"description", "startframe", "keys_fixed", "values_fixed"}
        assert d.attrs["description"].dtype.kind == "S"
    with h5py.File(out / f"{NAME}_object_data.hdf5", "r") as h5:
        assert len(h5["bodies"]) == len(fmt.BODIES)
        assert all(h5["bodies"][k].dtype == np.float64 for k in h5["bodies"])
    with h5py.File(out / f"{NAME}_segmentations.hdf5", "r") as h5:
        assert h5["segments"].dtype == fmt.SEGMENT_DTYPE
    with h5py.File(out / f"{NAME}_gaze_data.hdf5", "r") as h5:
        assert h5["gaze"].dtype == np.float64 and h5["gaze"].shape == (rec.n_frames, fmt.GAZE_COLUMNS)
    assert rec.fixed_offsets == pytest.approx(plan_dataset(0, (NAME,))[NAME].plan.body.offsets)


def test_segmentation_rows_are_consecutive_and_alternate(generated):
    _, _, design, rec = generated
    seg = rec.segments
    assert seg["start"][0] == 0 and seg["end"][-1] == rec.n_frames - 1
    np.testing.assert_array_equal(seg["start"][1:], seg["end"][:-1] + 1)  # inclusive ends
    labels = list(seg["label"])
    doubles = sum(a == b == "null" for a, b in zip(labels, labels[1:]))
    assert doubles == 1  # the quirk of the real p6_1
    merged = [lab for i, lab in enumerate(labels) if i == 0 or not (lab == labels[i - 1] == "null")]
    assert merged[0] == merged[-1] == "null"
    assert all((lab == "null") == (i % 2 == 0) for i, lab in enumerate(merged))
    planned = [c.obj for t in design.plan.tasks for c in t.carries]
    assert merged[1::2] == planned


def test_segments_found_from_files_equal_the_schedule(generated):
    _, _, design, rec = generated
    found = find_segments(rec)
    assert len(found) == design.n_selected == count_selected(design.plan.tasks) > 0
    stretches = task_stretches(rec)
    assert [s.task for s in stretches] == [t.task for t in design.plan.tasks]
    assert [s.n_carries for s in stretches] == [len(t.carries) for t in design.plan.tasks]


def test_objects_end_where_the_segmentation_says_and_rest_otherwise(generated):
    _, _, design, rec = generated
    planned = [c for t in design.plan.tasks for c in t.carries]
    rows = carries(rec)
    assert len(rows) == len(planned)
    for row, plan in zip(rows, planned):
        end_pos = rec.objects[row.obj][row.end, :3]
        np.testing.assert_allclose(end_pos, plan.target_xyz, atol=0.02)
    # outside its own carries an object does not move
    for obj in fmt.MOVABLE_OBJECTS:
        moving = np.zeros(rec.n_frames, bool)
        for r in rows:
            if r.obj == obj:
                moving[r.start: r.end + 2] = True
        step = np.linalg.norm(np.diff(rec.objects[obj][:, :3], axis=0), axis=1)
        assert step[~moving[1:]].max(initial=0.0) < 1e-6, obj
    first = {obj: design.plan.initial_objects[obj] for obj in fmt.MOVABLE_OBJECTS}
    for obj, xyz in first.items():
        np.testing.assert_allclose(rec.objects[obj][0, :3], xyz, atol=1e-6)


def test_carried_object_follows_a_hand_and_goggles_follow_the_head(generated):
    from lgpjax.data.human_model import joint_positions

    _, _, _, rec = generated
    frames = sample_frames(0, rec.n_frames - 1)
    joints = joint_positions(rec.human[frames], rec.fixed_offsets, ("lWrist", "rWrist", "head"))
    label = np.full(rec.n_frames, "", dtype=object)
    for r in carries(rec):
        mid = slice(r.start + (r.end - r.start) // 4, r.end - (r.end - r.start) // 4)
        label[mid] = r.obj
    checked = 0
    for k, f in enumerate(frames):
        if label[f]:
            p = rec.objects[label[f]][f, :3]
            d = min(np.linalg.norm(p - joints["lWrist"][k]), np.linalg.norm(p - joints["rWrist"][k]))
            assert d < 0.25, (f, label[f], d)
            checked += 1
    assert checked > 50
    head_gap = np.linalg.norm(rec.objects["goggles"][frames, :3] - joints["head"], axis=1)
    assert head_gap.max() < 0.25


def test_walking_speed_base_height_and_clearance(generated):
    _, _, design, rec = generated
    frames = sample_frames(0, rec.n_frames - 1)
    p = pelvis_xy(rec, frames)
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) * fmt.PLANNER_RATE_HZ
    walking = speed[speed > 0.5]
    assert 0.9 <= np.median(walking) <= 1.5 and speed.max() < 2.2
    z = rec.human[:, fmt.HUMAN_COLUMNS.index("baseTransZ")]
    assert 0.7 <= np.median(z) <= 1.0 and z.min() > 0.5
    table = np.asarray(design.plan.furniture["table"][:2])
    half = LOCATION_SPECS["table"].footprint[0] / 2
    assert np.all(np.max(np.abs(p - table), axis=1) > half + 0.1)  # never over the table
    for chair in fmt.CHAIR_BODIES:
        c = np.asarray(design.plan.furniture[chair][:2])
        assert np.linalg.norm(p - c, axis=1).min() > 0.25


def test_schedule_is_deterministic_and_independent_of_the_subset():
    a, b = plan_dataset(0), plan_dataset(0, ("p2_1", NAME))
    assert a[NAME] == b[NAME] and a["p2_1"] == b["p2_1"]
    assert sum(d.n_selected for d in a.values()) == 63
    assert a["p3_1"].gaze is False and a["p1_1"].gaze is True
    assert plan_dataset(1)["p1_1"] != a["p1_1"]
    for d in a.values():  # every object starts on one of the two shelves
        for obj, xyz in d.plan.initial_objects.items():
            near = {
                name: np.linalg.norm(np.asarray(xyz[:2]) - np.asarray(d.plan.furniture[spec.body][:2]))
                for name, spec in LOCATION_SPECS.items() if name != "table"
            }
            inside = [n for n, dist in near.items() if dist <= LOCATION_SPECS[n].area_radius]
            assert inside, (obj, near)


def test_selected_count_is_an_outcome_of_the_seed_not_a_constant():
    """63 with seed 0 (MoGaze's count) because of the draws, not because the schedule aims at it."""
    counts = [sum(d.n_selected for d in plan_dataset(seed).values()) for seed in range(1, 9)]
    assert len(set(counts)) > 2 and all(50 <= c <= 75 for c in counts), counts
    # stretches of set_table_2 / set_table_3 exist that the rule rejects (too many carries)
    tasks = [t for d in plan_dataset(0).values() for t in d.plan.tasks]
    rejected = [t for t in tasks if t.task in ("set_table_2", "set_table_3") and not 4 <= len(t.carries) <= 7]
    assert rejected


def test_schedule_sizes_and_variety_like_mogaze():
    designs = plan_dataset(0)
    tasks = [t for d in designs.values() for t in d.plan.tasks]
    n_carries = sum(len(t.carries) for t in tasks)
    assert 1550 <= n_carries <= 1700  # MoGaze: 1627 pick-and-place actions
    assert len({d.plan.participant for d in designs.values()}) == 7
    # segments differ: where their objects start, and how many start on each shelf
    selected = [t for t in tasks if t.task in ("set_table_2", "set_table_3") and 4 <= len(t.carries) <= 7]
    starts = [tuple(sorted((c.obj, c.source) for c in t.carries if c.source != "table")) for t in selected]
    assert len(set(starts)) >= 60
    per_shelf = {(sum(src == "big_shelf" for _, src in st), sum(src == "small_shelf" for _, src in st)) for st in starts}
    assert len(per_shelf) >= 10
    plates_small = sum(1 for t in tasks for c in t.carries if c.obj.startswith("plate") and c.source == "small_shelf")
    assert plates_small > 0  # plates are not tied to the big shelf
    adjust = [c for t in tasks for c in t.carries if c.source == c.target == "table"]
    assert adjust and all(c.obj.startswith("cup") for c in adjust)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_human_start_never_overlaps_the_robot_start_disc(seed):
    from lgpjax.data.synth.generator import START_CLEARANCE
    from lgpjax.geometry.scene import HUMAN_RADIUS, ROBOT_RADIUS, ROBOT_START

    for d in plan_dataset(seed).values():
        gap = np.linalg.norm(np.asarray(d.plan.start_xy) - np.asarray(ROBOT_START))
        assert gap >= ROBOT_RADIUS + HUMAN_RADIUS + START_CLEARANCE


def test_every_stretch_of_the_generated_recording_starts_clear_of_the_robot(generated):
    from lgpjax.geometry.scene import HUMAN_RADIUS, ROBOT_RADIUS, ROBOT_START

    _, _, _, rec = generated
    xy = pelvis_xy(rec)
    gaps = [np.linalg.norm(xy[s.start] - np.asarray(ROBOT_START)) for s in task_stretches(rec)]
    assert min(gaps) >= ROBOT_RADIUS + HUMAN_RADIUS


def test_synthesis_is_deterministic_for_a_plan():
    design = plan_dataset(0, (NAME,))[NAME]
    short = dataclasses.replace(design, plan=dataclasses.replace(design.plan, tasks=design.plan.tasks[:2]))
    x, y = synthesize(short), synthesize(short)
    np.testing.assert_array_equal(x.human, y.human)
    for body in fmt.BODIES:
        np.testing.assert_array_equal(x.objects[body], y.objects[body])
    assert x.segments == y.segments


def test_split_one_null_makes_one_double_null():
    rows = [(0, 10, "null"), (10, 20, "jug"), (20, 50, "null")]
    out = split_one_null(rows)
    assert out == [(0, 10, "null"), (10, 20, "jug"), (20, 35, "null"), (35, 50, "null")]


@pytest.mark.slow
def test_full_default_dataset_has_63_segments(tmp_path):
    from lgpjax.data.loader import load_dataset
    from lgpjax.data.segments import find_dataset_segments

    out = tmp_path / "full"
    summary = generate_dataset(out, seed=0, workers=2)
    assert summary.n_selected == 63
    assert 170 <= summary.minutes <= 195  # MoGaze: about 180 minutes
    found = find_dataset_segments(load_dataset(out, keep=False))
    assert len(found) == 63
    assert all(4 <= s.n_carries <= 7 and s.task in ("set_table_2", "set_table_3") for s in found)
    assert list_recordings(out) == list(fmt.RECORDINGS)
    assert not (out / "p3_1_gaze_data.hdf5").exists()
