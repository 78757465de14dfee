"""From data segments and skeletons to symbolic problems and NLPs, checked against direct geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lgpjax.data.synth.generator import generate_dataset
from lgpjax.data.loader import load_recording
from lgpjax.data.scene_from_data import scene_from_recording
from lgpjax.data.segments import find_segments
from lgpjax.errors import LgpjaxError
from lgpjax.lgp import PhaseDurations, segment_problem, skeleton_nlp
from lgpjax.paths import configs_dir
from lgpjax.geometry.scene import reference_scene
from lgpjax.symbolic import ground, load_domain, search

SKELETON = [
    ("move", "big_shelf"), ("pick", "cup_red", "big_shelf"),
    ("move", "table"), ("place", "cup_red", "table"),
    ("move", "small_shelf"), ("pick", "jug", "small_shelf"),
    ("move", "table"), ("place", "jug", "table"),
]


@pytest.mark.parametrize("mode", ["outer", "nearest"])
def test_skeleton_nlp_phases_waypoints_and_initial_path(mode):
    scene = reference_scene()
    x0 = np.array([0.0, -1.5])
    p = skeleton_nlp(SKELETON, scene, x0, init_mode=mode, durations=PhaseDurations(30, 5, 5))
    assert p.T == 4 * 30 + 4 * 5
    # each move ends on its location's limit circle (step 30, 65, ...) and the pick / place after it
    # holds the robot on that circle through its last step (35, 70, ...)
    assert [(w.t, w.t_end) for w in p.waypoints] == [(30, 35), (65, 70), (100, 105), (135, 140)]
    locations = ["big_shelf", "table", "small_shelf", "table"]
    for w, name in zip(p.waypoints, locations):
        loc = scene.location(name)
        assert w.center == pytest.approx(loc.center) and w.radius == loc.limit_radius
    # the initial path sits on every waypoint circle at every step it constrains and is piecewise straight
    path = np.vstack([x0, p.init])
    for w in p.waypoints:
        for s in range(w.t, w.last + 1):
            assert math.dist(path[s], w.center) == pytest.approx(w.radius)
    if mode == "outer":
        np.testing.assert_allclose(path[30], scene.location("big_shelf").landmark())
        np.testing.assert_allclose(path[100], scene.location("small_shelf").landmark())
    else:  # nearest: the table point is the one closest to the big-shelf point
        loc = scene.location("table")
        angles = np.linspace(0, 2 * np.pi, 40001)
        circle = np.asarray(loc.center) + loc.limit_radius * np.stack([np.cos(angles), np.sin(angles)], 1)
        np.testing.assert_allclose(path[65], circle[np.argmin(np.linalg.norm(circle - path[30], axis=1))], atol=1e-3)
    steps = np.diff(path[:31], axis=0)
    np.testing.assert_allclose(steps, np.broadcast_to(steps[0], steps.shape), atol=1e-12)
    np.testing.assert_allclose(path[30:36], np.broadcast_to(path[30], (6, 2)))  # pick holds the point
    assert len(p.obstacles) == len(scene.static_obstacles())


def test_skeleton_nlp_starting_with_a_pick_holds_from_step_one():
    scene = reference_scene()
    shelf = scene.location("big_shelf")
    x0 = shelf.nearest_limit_point(np.array([0.0, -1.5]))
    p = skeleton_nlp(SKELETON[1:4], scene, x0, durations=PhaseDurations(30, 5, 5))
    assert p.T == 5 + 30 + 5
    assert [(w.t, w.t_end) for w in p.waypoints] == [(1, 5), (35, 40)]
    assert p.waypoints[0].center == pytest.approx(shelf.center)


def test_skeleton_nlp_rejects_bad_actions():
    with pytest.raises(LgpjaxError, match="cannot place action"):
        skeleton_nlp([("fly", "table")], reference_scene(), (0, -1.5))
    with pytest.raises(LgpjaxError, match="unknown location 'garage'"):
        skeleton_nlp([("move", "garage")], reference_scene(), (0, -1.5))
    with pytest.raises(LgpjaxError, match="empty skeleton"):
        skeleton_nlp([], reference_scene(), (0, -1.5))


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    directory = tmp_path_factory.mktemp("data")
    generate_dataset(directory, seed=0, recordings=["p2_1"])
    return directory


@pytest.fixture(scope="module")
def recording(dataset_dir):
    return load_recording(dataset_dir, "p2_1")


def test_segment_problem_matches_object_positions(recording):
    domain = load_domain(configs_dir() / "domains" / "set_table.pddl")
    segments = find_segments(recording)
    assert segments
    for segment in segments:
        scene = scene_from_recording(recording, segment.start)
        problem = segment_problem(domain, scene, recording, segment)
        for obj in segment.objects:
            for frame, facts in ((segment.start, problem.init), (segment.end, problem.goal_pos)):
                xy = recording.objects[obj][frame, :2]
                # direct: the location whose area circle holds the object, nearest centre first
                inside = sorted(
                    (math.dist(xy, loc.center), loc.name) for loc in scene.locations
                    if math.dist(xy, loc.center) <= loc.area_radius
                )
                assert ("on", obj, inside[0][1]) in facts
        assert ("agent-at", "table") in problem.goal_pos
        result = search(ground(domain, problem))
        moved = sum(1 for obj in segment.objects
                    if ("on", obj, "table") in problem.goal_pos and ("on", obj, "table") not in problem.init)
        assert result.length == 4 * moved and result.count == math.factorial(moved)


def test_ground_truth_task_degrades_the_human_after_its_third_carry(recording):
    from lgpjax.lgp.ground_truth import GroundTruthHuman, ground_truth_task

    domain = load_domain(configs_dir() / "domains" / "set_table.pddl")
    segment = find_segments(recording)[0]
    task = ground_truth_task(domain, recording, segment, GroundTruthHuman(carries_kept=3))
    third = segment.carries[2]
    # present at the 10 Hz samples start + 12 k up to the end of the 3rd carry, absent after
    n = (third.end - segment.start) // 12 + 1
    assert task.human.n_steps == n
    base = recording.human_columns.index("baseTransX")
    np.testing.assert_allclose(task.human.positions[:, 0], recording.human[segment.start:third.end + 1:12, base],
                               atol=1e-6)
    # carries in steps: the samples each carry covers
    expected = []
    for c in segment.carries[:3]:
        steps = [k for k in range(n) if c.start <= segment.start + 12 * k <= c.end]
        expected.append((c.obj, steps[0], steps[-1]))
    assert [(c.obj, c.start, c.end) for c in task.human.carries] == sorted(expected, key=lambda e: (e[1], e[2], e[0]))
    assert task.human_objects == tuple(c.obj for c in segment.carries[:3])
    assert set(task.robot_objects) == set(segment.objects) - set(task.human_objects)
    # the human's objects follow their recorded track up to the cut, then rest there
    obj = task.human_objects[0]
    np.testing.assert_allclose(task.object_position(obj, 0), recording.objects[obj][segment.start, :3])
    np.testing.assert_allclose(task.object_position(obj, 10_000), recording.objects[obj][segment.start + 12 * (n - 1), :3])
    robot_obj = task.robot_objects[0]
    np.testing.assert_allclose(task.object_position(robot_obj, 50), recording.objects[robot_obj][segment.start, :3])
    assert task.human_duration_frames == segment.end - segment.start + 1
