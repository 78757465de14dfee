"""Procedural motion: plausibility of a small hand-made plan, checked with the numpy FK."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.human_model import RIGHT_HAND_POINT, forward_kinematics_numpy, make_body, point_in_frame
from lgpjax.data.synth.motion import synthesize_recording, synthesize_recording_with_stats
from lgpjax.data.synth.paths2d import DiscWorld, chaikin, segment_disc_distance
from lgpjax.data.records import Carry, RecordingPlan, TaskStretch
from lgpjax.geometry.scene import (
    CHAIR_RADIUS, HUMAN_RADIUS, LOCATION_SPECS, REFERENCE_CENTERS, REFERENCE_CHAIRS,
)

FPS = fmt.FRAME_RATE_HZ


def _plan(seed: int = 11) -> RecordingPlan:
    furniture = {LOCATION_SPECS[n].body: (*c, {"big_shelf": 0.0, "small_shelf": math.pi}.get(n, 0.0))
                 for n, c in REFERENCE_CENTERS.items()}
    furniture.update({n: (*c, 0.0) for n, c in REFERENCE_CHAIRS.items()})
    big, small = REFERENCE_CENTERS["big_shelf"], REFERENCE_CENTERS["small_shelf"]
    initial = {o: (big[0], big[1] - 0.25 + 0.05 * i, 0.85) for i, o in enumerate(fmt.MOVABLE_OBJECTS)}
    initial["cup_red"] = (small[0], small[1] + 0.09, 0.39)  # low board: the person bends down
    initial["plate_red"] = (big[0], big[1] + 0.21, 1.25)
    tasks = (
        TaskStretch("set_table_1", (
            Carry("cup_red", "small_shelf", "table", (0.37, 0.13, 0.77)),
            Carry("plate_red", "big_shelf", "table", (0.24, 0.0, 0.73)),
            Carry("jug", "big_shelf", "table", (0.07, 0.06, 0.88)),
        )),
        TaskStretch("clear_table_1", (Carry("cup_red", "table", "small_shelf", (small[0], small[1] - 0.09, 0.74)),)),
    )
    return RecordingPlan(
        name="p9_1", participant="p9", body=make_body(np.random.default_rng(5), 1.68), furniture=furniture,
        initial_objects=initial, tasks=tasks, start_xy=(0.0, -1.25), seed=seed,
    )


@pytest.fixture(scope="module")
def plan():
    return _plan()


@pytest.fixture(scope="module")
def result(plan):
    return synthesize_recording_with_stats(plan)


@pytest.fixture(scope="module")
def arrays(result):
    return result[0]


@pytest.fixture(scope="module")
def fk(plan, arrays):
    return forward_kinematics_numpy(arrays.human, plan.body.offsets, ("rWrist", "head"))


def _carries(plan):
    return [c for t in plan.tasks for c in t.carries]


def test_shapes_dtypes_and_bodies(arrays):
    t = arrays.human.shape[0]
    assert arrays.human.shape == (t, 66) and arrays.human.dtype == np.float64
    assert set(arrays.objects) == set(fmt.BODIES)
    for body, a in arrays.objects.items():
        assert a.shape == (t, 7) and a.dtype == np.float64 and np.all(np.isfinite(a)), body
        np.testing.assert_allclose(np.linalg.norm(a[:, 3:], axis=1), 1.0, atol=1e-9)
    assert arrays.gaze.shape == (t, fmt.GAZE_COLUMNS)
    assert np.all(np.isfinite(arrays.human))


def test_segments_cover_frames_and_alternate_with_the_carries(plan, arrays):
    t = arrays.human.shape[0]
    segs = arrays.segments
    assert segs[0][0] == 0 and segs[-1][1] == t
    assert all(a[1] == b[0] for a, b in zip(segs, segs[1:]))
    labels = [s[2] for s in segs]
    expect = [fmt.NULL_LABEL]
    for c in _carries(plan):
        expect += [c.obj, fmt.NULL_LABEL]
    assert labels == expect
    tasks = arrays.tasks
    assert [x["task"] for x in tasks] == [s.task for s in plan.tasks]
    assert tasks[0]["start"] == 0 and tasks[-1]["end"] == t
    assert all(a["end"] == b["start"] for a, b in zip(tasks, tasks[1:]))


def test_pause_per_pick_and_place(arrays):
    speed = np.linalg.norm(np.diff(arrays.human[:, :2], axis=0), axis=1) * FPS
    for s, e, label in arrays.segments:
        if label == fmt.NULL_LABEL:
            continue
        for frame in (s, e):  # the grasp / release frame lies in a standing pause of 0.5-1 s
            lo = frame
            while lo > 0 and speed[lo - 1] < 1e-9:
                lo -= 1
            hi = frame
            while hi < len(speed) and speed[hi] < 1e-9:
                hi += 1
            assert 0.45 <= (hi - lo) / FPS, (label, frame, (hi - lo) / FPS)


def test_walking_speed_and_base_height_bounds(plan, arrays):
    xy = arrays.human[:, :2]
    speed = np.linalg.norm(np.diff(xy, axis=0), axis=1) * FPS
    assert speed.max() <= 1.45 + 1e-6
    acc = np.abs(np.diff(speed)) * FPS
    assert acc.max() < 3.0  # smooth ramps, no jumps
    moving = speed > 0.05
    edges = np.flatnonzero(np.diff(moving.astype(int)))
    runs = list(zip(edges[::2] + 1, edges[1::2] + 1)) if moving[0] == 0 else []
    long_walks = [(a, b) for a, b in runs if speed[a:b].sum() / FPS > 2.5]
    assert long_walks
    for a, b in long_walks:
        assert 1.1 <= speed[a:b].max() <= 1.45 + 1e-6
    z = arrays.human[:, 2]
    assert 0.55 <= z.min() and z.max() <= 0.95
    standing = np.concatenate([[False], speed < 1e-9])
    assert np.median(z[standing]) == pytest.approx(0.49 * plan.body.height, abs=0.01)


def test_pelvis_clears_chairs_footprints_and_discs(plan, arrays):
    xy = arrays.human[:, :2]
    for chair in fmt.CHAIR_BODIES:
        c = np.asarray(plan.furniture[chair][:2])
        assert np.linalg.norm(xy - c, axis=1).min() >= CHAIR_RADIUS + HUMAN_RADIUS - 1e-6
    speed = np.concatenate([[0.0], np.linalg.norm(np.diff(xy, axis=0), axis=1) * FPS])
    for loc, spec in LOCATION_SPECS.items():
        x, y, yaw = plan.furniture[spec.body]
        v = xy - (x, y)
        lx = v @ (math.cos(yaw), math.sin(yaw))
        ly = v @ (-math.sin(yaw), math.cos(yaw))
        gap = np.hypot(np.maximum(np.abs(lx) - spec.footprint[0] / 2, 0), np.maximum(np.abs(ly) - spec.footprint[1] / 2, 0))
        assert gap.min() >= HUMAN_RADIUS - 1e-6, loc
        # inside the inflated obstacle disc only to stand there: every run of frames inside holds a stance
        inside = np.linalg.norm(v, axis=1) < spec.obstacle_radius + HUMAN_RADIUS - 1e-6
        padded = np.concatenate([[0], inside.astype(int), [0]])
        edges = np.flatnonzero(np.diff(padded))
        for a, b in zip(edges[::2], edges[1::2]):
            assert (speed[a:b] < 1e-9).any(), (loc, a, b)


def test_carried_objects_follow_the_right_hand_and_end_at_target(plan, arrays, fk, result):
    assert result[1]["ik_residual_max"] < 1e-6
    wrist = fk["rWrist"][:, :3, 3]
    hand = point_in_frame(fk["rWrist"], RIGHT_HAND_POINT)
    carries = iter(_carries(plan))
    for s, e, label in arrays.segments:
        if label == fmt.NULL_LABEL:
            continue
        carry = next(carries)
        obj = arrays.objects[label]
        assert np.linalg.norm(obj[s:e, :3] - wrist[s:e], axis=1).max() < 0.1
        np.testing.assert_allclose(obj[s:e, :3], hand[s:e], atol=1e-9)
        # grasp and release: hand on the resting object, no jump
        np.testing.assert_allclose(obj[s - 1, :3], hand[s], atol=1e-6)
        np.testing.assert_allclose(hand[e - 1], carry.target_xyz, atol=1e-6)
        nxt = next((a for a, _, lab in arrays.segments if lab == label and a > s), arrays.human.shape[0])
        assert np.array_equal(obj[e:nxt, :3], np.broadcast_to(carry.target_xyz, (nxt - e, 3)))
    # objects never moved stay at their initial position
    moved = {c.obj for c in _carries(plan)}
    for o in set(fmt.MOVABLE_OBJECTS) - moved:
        assert np.array_equal(arrays.objects[o][:, :3], np.broadcast_to(plan.initial_objects[o], arrays.objects[o][:, :3].shape))
    for body in fmt.FURNITURE_BODIES:
        assert np.all(arrays.objects[body] == arrays.objects[body][0])
        np.testing.assert_allclose(arrays.objects[body][0, :2], plan.furniture[body][:2])


def test_goggles_follow_head_and_gaze_points_at_next_object(plan, arrays, fk):
    head = fk["head"][:, :3, 3]
    d = np.linalg.norm(arrays.objects[fmt.GOGGLES][:, :3] - head, axis=1)
    assert d.max() < 0.2 and d.min() > 0.05
    first_pick = arrays.segments[1][0]
    gaze = arrays.gaze[:first_pick, fmt.GAZE_POINT]
    assert np.abs(gaze - plan.initial_objects["cup_red"]).max() < 0.06
    assert np.all((arrays.gaze[:, -1] >= 0) & (arrays.gaze[:, -1] <= 1))


def test_deterministic_for_a_seed(plan, arrays):
    again = synthesize_recording(plan)
    assert np.array_equal(again.human, arrays.human)
    assert again.segments == arrays.segments
    assert all(np.array_equal(again.objects[b], arrays.objects[b]) for b in fmt.BODIES)
    other = synthesize_recording(dataclasses.replace(plan, seed=12))
    assert other.human.shape != arrays.human.shape or not np.array_equal(other.human, arrays.human)


def test_bad_plans_raise_data_errors(plan):
    bad = dataclasses.replace(plan, furniture={**plan.furniture, "sofa": (0, 0, 0)})
    with pytest.raises(DataError, match="sofa"):
        synthesize_recording(bad)
    tasks = (TaskStretch("set_table_1", (Carry("spoon", "big_shelf", "table", (0, 0, 0.8)),)),)
    with pytest.raises(DataError, match="spoon"):
        synthesize_recording(dataclasses.replace(plan, tasks=tasks))
    tasks = (TaskStretch("set_table_1", (Carry("jug", "kitchen", "table", (0, 0, 0.8)),)),)
    with pytest.raises(DataError, match="kitchen"):
        synthesize_recording(dataclasses.replace(plan, tasks=tasks))
    partial = {k: v for k, v in plan.initial_objects.items() if k != "bowl"}
    with pytest.raises(DataError, match="bowl"):
        synthesize_recording(dataclasses.replace(plan, initial_objects=partial))


def test_visibility_path_is_free_and_matches_the_geodesic_around_one_disc():
    world = DiscWorld(np.array([[0.0, 0.0, 1.0]]), n_per_disc=180, margin=0.0)
    a, b = np.array([-2.0, 0.0]), np.array([2.0, 0.0])
    path = world.shortest_path(a, b)
    # geodesic: two tangents of length sqrt(d^2 - r^2) and the arc between the tangent points
    tangent = math.sqrt(4.0 - 1.0)
    arc = math.pi - 2 * math.acos(1.0 / 2.0)
    length = np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))
    assert length == pytest.approx(2 * tangent + arc, rel=2e-3)
    assert segment_disc_distance(path[:-1], path[1:], np.zeros((1, 2))).min() >= 1.0 - 1e-9
    rng = np.random.default_rng(0)
    discs = np.column_stack([rng.uniform(-1.5, 1.5, (6, 2)), rng.uniform(0.2, 0.45, 6)])
    world = DiscWorld(discs)
    for _ in range(5):
        s, g = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        if (np.linalg.norm(discs[:, :2] - s, axis=1) < discs[:, 2]).any() or (np.linalg.norm(discs[:, :2] - g, axis=1) < discs[:, 2]).any():
            continue
        p, _ = world.smooth_path(s, g)
        assert world.polyline_free(p, {}, {})
        assert np.allclose(p[0], s) and np.allclose(p[-1], g)
    np.testing.assert_allclose(chaikin(np.array([[0, 0], [1, 0], [1, 1.0]]), 1),
                               [[0, 0], [0.75, 0], [1, 0.25], [1, 1]])
