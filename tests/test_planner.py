"""Planner runs on tiny scripted scenarios: a blocking human, an unreachable goal, batched vs one by one.

Every scenario is the reference scene with one object to fetch (T = 70 steps), so the
whole file compiles the solver for one padded shape and runs in a few minutes on 2 cores.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lgpjax.geometry.forecast import CarryInterval, HumanForecast
from lgpjax.lgp import (
    DYNAMIC,
    SINGLE,
    ExecutorConfig,
    ModeConfig,
    NLPSettings,
    PlannerConfig,
    make_task,
    plan,
    run_lockstep,
    run_segment,
)
from lgpjax.lgp.executor import World, execute_step
from lgpjax.lgp.human_obstacles import HumanObstacles
from lgpjax.lgp.skeleton_nlp import Phase
from lgpjax.paths import configs_dir
from lgpjax.geometry.scene import reference_scene
from lgpjax.symbolic import load_domain

DOMAIN = load_domain(configs_dir() / "domains" / "set_table.pddl")
SCENE = reference_scene()
SHELF = SCENE.location("big_shelf")
ON_SHELF = (-2.2, 0.45, 0.9)  # inside big_shelf's area
START = np.asarray(SCENE.robot_start, float)
# no multi-start retries keeps the file fast (these uncluttered scenes need none)
PLANNER = PlannerConfig(nlp=NLPSettings(retry_starts=1))


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


TOWARDS_START = _unit(START - np.asarray(SHELF.center))
FAR_AWAY = (3.0, -3.0)


def fetch_task(name: str, human_xy, *, steps: int = 80, obj: str = "cup_red", source=ON_SHELF, carries=()):
    human = HumanForecast(np.tile(np.asarray(human_xy, float), (steps, 1)), carries=tuple(carries))
    init = {("agent-free",), ("agent-avoid-human",)}
    if SCENE.location_at(np.asarray(source)) is not None:
        init.add(("on", obj, SCENE.location_at(np.asarray(source))))
    goal = {("on", obj, "table"), ("agent-at", "table")}
    return make_task(name, DOMAIN, SCENE, {obj: source}, init, goal, human)


def human_clearance(record) -> np.ndarray:
    robot = np.asarray(record["robot_path"], float)
    human = np.asarray(record["human_path"], float)
    n = min(len(robot), len(human))
    return np.linalg.norm(robot[:n] - human[:n], axis=1) - 0.2 - 0.1


def blocker_for(free_record) -> np.ndarray:
    """A human standing where the free run reaches the shelf (end of the first move, step 30).

    Pushed radially to 0.83 m from the shelf centre: just outside its limit circle (0.8 m),
    inside its area (0.85 m), so ``human-at big_shelf`` holds and single planning sees it.
    """
    arrival = np.asarray(free_record["robot_path"][30], float)
    return np.asarray(SHELF.center) + 0.83 * _unit(arrival - np.asarray(SHELF.center))


@pytest.fixture(scope="module")
def runs():
    out = {}
    for mode in (SINGLE, DYNAMIC):
        free = run_segment(fetch_task("free", FAR_AWAY), mode, PLANNER)
        blocker = blocker_for(free)
        task = fetch_task("blocked", blocker)
        out[mode.name] = {"free": free, "blocker": blocker, "task": task, "blocked": run_segment(task, mode, PLANNER)}
    return out


@pytest.mark.parametrize("mode", ["single", "dynamic"])
def test_robot_goes_around_a_blocking_human(runs, mode):
    free, blocked, blocker = runs[mode]["free"], runs[mode]["blocked"], runs[mode]["blocker"]
    assert free["success"] and blocked["success"], (free["failure_reason"], blocked["failure_reason"])
    assert blocked["robot_objects"] == ["cup_red"]
    robot_free = np.asarray(free["robot_path"], float)
    robot = np.asarray(blocked["robot_path"], float)
    assert SHELF.contains(blocker)  # human-at big_shelf: a placement disc for single planning
    # the human stands on the free run's path: that path would have collided with it
    assert np.min(np.linalg.norm(robot_free - blocker, axis=1)) < 0.3 - 0.02
    # the executed path keeps the robot disc off the human disc at every step
    assert np.min(human_clearance(blocked)) >= -2e-3
    # it reaches the shelf's limit circle at step 30 somewhere else, at least a disc's width from the human
    assert abs(math.dist(robot[30], SHELF.center) - SHELF.limit_radius) < 2e-3
    assert math.dist(robot[30], blocker) >= 0.3 - 2e-3
    c = np.asarray(SHELF.center)
    angle = math.acos(np.clip(np.dot(_unit(robot[30] - c), _unit(robot_free[30] - c)), -1, 1))
    assert angle > 0.3


def test_single_planning_uses_placement_discs_and_dynamic_the_current_position(runs):
    single = runs["single"]["blocked"]["scene"]["human_discs_first_plan"]
    dynamic = runs["dynamic"]["blocked"]["scene"]["human_discs_first_plan"]
    assert [d["name"] for d in single] == ["human@0"] and [d["name"] for d in dynamic] == ["human@0"]
    np.testing.assert_allclose(single[0]["center"], runs["single"]["blocker"])
    assert runs["dynamic"]["blocked"]["n_replans"] >= 1
    reopts = [e for e in runs["dynamic"]["blocked"]["nlp"] if e["kind"] == "reopt"]
    assert reopts and all(e["feasible"] for e in reopts)  # re-solved from the elapsed time every trigger
    assert [e["step"] for e in reopts][:3] == [10, 20, 30]


def test_unreachable_goal_is_a_failure_with_its_reason():
    task = fetch_task("nowhere", FAR_AWAY, source=(2.8, -2.8, 0.0))  # the cup rests in no location's area
    single = run_segment(task, SINGLE, PLANNER)
    assert not single["success"] and single["failure_reason"].startswith("goal unreachable")
    assert single["completion_steps"] == 0 and single["nlp"] == []
    dynamic = run_segment(task, DYNAMIC, PlannerConfig(timeout_steps=40, nlp=PLANNER.nlp))
    assert not dynamic["success"]
    assert dynamic["failure_reason"].startswith("timeout after 40 steps (goal unreachable")
    assert dynamic["n_replans"] == 4  # a search at every trigger (0, 10, 20, 30), none finds a skeleton
    assert np.allclose(dynamic["robot_path"], START)  # the robot never moved


def test_objects_the_human_carries_count_as_done():
    # the human carries the jug during steps 5..20: the robot fetches only the cup
    human = HumanForecast(np.tile([3.0, -3.0], (80, 1)), carries=(CarryInterval("jug", 5, 20),))
    init = {("agent-free",), ("agent-avoid-human",), ("on", "cup_red", "big_shelf"), ("on", "jug", "small_shelf")}
    goal = {("on", "cup_red", "table"), ("on", "jug", "table"), ("agent-at", "table")}
    jug_track = np.concatenate([np.tile([2.2, 0.6, 0.9], (5, 1)), np.linspace([2.2, 0.6, 0.9], [0.1, 0.1, 0.8], 16),
                                np.tile([0.1, 0.1, 0.8], (59, 1))])
    task = make_task("shared", DOMAIN, SCENE, {"cup_red": ON_SHELF, "jug": (2.2, 0.6, 0.9)}, init, goal, human,
                     object_tracks={"jug": jug_track}, human_objects=("jug",))
    result = plan(task, SINGLE, PLANNER)
    assert result.failure_reason is None
    assert [a[0] for a in result.skeleton] == ["move", "pick", "move", "place"]
    assert all("jug" not in a for a in result.skeleton)
    assert result.search["count"] == 1


def test_batched_equals_one_by_one(runs):
    for mode in (SINGLE, DYNAMIC):
        tasks = [runs[mode.name]["task"], fetch_task("free", FAR_AWAY)]
        together = run_lockstep(tasks, mode, PLANNER)
        for record, kind in zip(together, ("blocked", "free")):
            alone = runs[mode.name][kind]
            for key in ("success", "failure_reason", "completion_steps", "n_replans", "robot_objects"):
                assert record[key] == alone[key], key
            assert [p["skeleton"] for p in record["plans"]] == [p["skeleton"] for p in alone["plans"]]
            # the same local optimum: batched and single solves round differently (other XLA programs), and
            # the solver stops once the cost changes by < 1e-4 relative, so paths agree to millimetres
            np.testing.assert_allclose(record["robot_path"], alone["robot_path"], atol=1e-2)
            assert record["path_length"] == pytest.approx(alone["path_length"], rel=1e-3)


def test_moving_discs_are_planned_against():
    mode = ModeConfig("dynamic_moving", True, "nearest", HumanObstacles("moving"))
    blocker = np.asarray(SHELF.center) + 0.83 * TOWARDS_START
    task = fetch_task("moving", blocker, steps=20)
    result = plan(task, mode, PLANNER)
    assert result.failure_reason is None and result.trajectory.shape == (71, 2)
    # the human stands still for 20 steps and is gone after: the robot may use the nearest point later
    assert np.min(np.linalg.norm(result.trajectory[1:20] - blocker, axis=1)) >= 0.3 - 2e-3


def test_executor_attaches_on_pick_detaches_on_place_and_refuses_impossible_actions():
    task = fetch_task("exec", FAR_AWAY)
    world = World.start(task)
    cfg = ExecutorConfig()
    on_circle = np.asarray(SHELF.center) + SHELF.limit_radius * TOWARDS_START
    # a pick far from the shelf is refused
    execute_step(task, world, START, Phase(("pick", "cup_red", "big_shelf"), "big_shelf", 0, 1), cfg)
    assert world.carry is None and world.events[-1]["done"] is False
    assert "not inside big_shelf" in world.events[-1]["why"]
    execute_step(task, world, on_circle, Phase(("pick", "cup_red", "big_shelf"), "big_shelf", 1, 2), cfg)
    assert world.carry == "cup_red"
    table = np.asarray(SCENE.location("table").center)
    at_table = table + 1.0 * _unit(on_circle - table)
    execute_step(task, world, at_table, None, cfg)
    np.testing.assert_allclose(world.object_xyz(task)["cup_red"][:2], at_table)  # carried along
    execute_step(task, world, at_table, Phase(("place", "cup_red", "table"), "table", 3, 4), cfg)
    assert world.carry is None and world.placed == ["cup_red"]
    rest = world.object_xyz(task)["cup_red"][:2]
    np.testing.assert_allclose(rest, table + 0.5 * 0.8 * _unit(at_table - table))
    assert SCENE.location_at(rest) == "table"


def test_executor_reports_collisions_with_furniture_chairs_and_the_human():
    task = fetch_task("hits", (0.0, -1.9))
    world = World.start(task)
    cfg = ExecutorConfig()
    chair = next(c for c in SCENE.chairs)
    hits = execute_step(task, world, np.asarray(chair.center) + [0.3, 0.0], None, cfg)
    assert [(h.name, round(h.clearance, 6)) for h in hits] == [(chair.name, round(0.3 - 0.25 - 0.1, 6))]
    hits = execute_step(task, world, np.array([0.0, -1.65]), None, cfg)  # 0.25 m from the human centre
    assert [h.name for h in hits] == ["human"] and hits[0].clearance == pytest.approx(0.25 - 0.3)
    hits = execute_step(task, world, np.array([0.0, -1.55]), None, cfg)  # 0.35 m: clear
    assert hits == []
