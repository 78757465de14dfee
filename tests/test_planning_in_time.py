"""Planning in time: the final park phase keeps the robot out of the human's way, waits, re-search, time base."""

from __future__ import annotations

import numpy as np
import pytest

from lgpjax.errors import ConfigError
from lgpjax.geometry.forecast import CarryInterval, HumanForecast
from lgpjax.lgp import DYNAMIC, ModeConfig, NLPSettings, PlannerConfig, make_task, run_segment
from lgpjax.lgp.human_obstacles import HumanObstacles
from lgpjax.lgp.phases import timed_phases
from lgpjax.lgp.planner import candidate_variants
from lgpjax.paths import configs_dir
from lgpjax.geometry.scene import reference_scene
from lgpjax.symbolic import load_domain

DOMAIN = load_domain(configs_dir() / "domains" / "set_table.pddl")
SCENE = reference_scene()
TABLE = np.asarray(SCENE.location("table").center, float)
ON_SHELF = (-2.2, 0.45, 0.9)  # inside big_shelf's area
FAR_AWAY = np.array([3.0, -3.0])
PLANNER = PlannerConfig(nlp=NLPSettings(retry_starts=1))
IN_TIME = ModeConfig("dynamic_in_time", True, "nearest", HumanObstacles("moving"), park=True, waits=(0, 10, 20, 40))
FETCH = (("move", "big_shelf"), ("pick", "cup_red", "big_shelf"), ("move", "table"), ("place", "cup_red", "table"))


def fetch_task(name: str, human_xy: np.ndarray, carries=(), **kwargs):
    init = {("agent-free",), ("agent-avoid-human",), ("on", "cup_red", "big_shelf")}
    goal = {("on", "cup_red", "table"), ("agent-at", "table")}
    human = HumanForecast(np.asarray(human_xy, float), carries=tuple(carries))
    return make_task(name, DOMAIN, SCENE, {"cup_red": ON_SHELF}, init, goal, human, **kwargs)


def human_gaps(record) -> np.ndarray:
    robot = np.asarray(record["robot_path"], float)
    human = np.asarray(record["human_path"], float)
    n = min(len(robot), len(human))
    return np.linalg.norm(robot[:n] - human[:n], axis=1) - 0.2 - 0.1


@pytest.fixture(scope="module")
def parking():
    """The human walks through the spot where the robot parks after its task (a free run finds the spot)."""
    free = run_segment(fetch_task("free", np.tile(FAR_AWAY, (150, 1))), DYNAMIC, PLANNER)
    assert free["success"] and free["robot_done_step"] == 70
    spot = np.asarray(free["robot_path"][-1], float)
    radial = (spot - TABLE) / np.linalg.norm(spot - TABLE)
    tangent = np.array([-radial[1], radial[0]])
    # far away until step 80 (after the robot's task), then at 1 m/s along the table's limit circle's
    # tangent through the parking spot (steps 80..120), then far away again until step 150
    walk = spot + np.linspace(-2.0, 2.0, 41)[:, None] * tangent + 0.05 * radial
    path = np.concatenate([np.tile(FAR_AWAY, (80, 1)), walk, np.tile(FAR_AWAY, (29, 1))])
    task = fetch_task("parking", path)
    return {"spot": spot, "task": task, "paper": run_segment(task, DYNAMIC, PLANNER),
            "in_time": run_segment(task, IN_TIME, PLANNER)}


def test_the_robot_gets_out_of_the_way_of_a_human_walking_through_its_parking_spot(parking):
    paper, in_time = parking["paper"], parking["in_time"]
    # the paper's Dynamic LGP stops planning at its goal: the human walks into the parked robot
    assert paper["goal_reached"] and not paper["success"]
    assert paper["interference"]["human_collisions_after_task"] > 0
    assert paper["interference"]["collisions_during_task"] == 0
    # planning in time: the park phase (re-optimised every trigger against the moving disc) dodges it
    assert in_time["success"], in_time["failure_reason"]
    assert in_time["robot_objects"] == ["cup_red"]
    assert np.min(human_gaps(in_time)) >= -2e-3
    assert in_time["interference"]["min_human_clearance"] >= -2e-3
    robot = np.asarray(in_time["robot_path"], float)
    assert np.max(np.linalg.norm(robot[70:] - parking["spot"], axis=1)) > 0.25  # it moved off the spot
    parks = [e for e in in_time["nlp"] if e["kind"] == "reopt" and e["step"] >= 80]
    assert parks and all(e["feasible"] for e in parks)
    assert in_time["completion_steps"] == 150  # done when the human's part is over, as before


def test_dynamic_lgp_searches_again_when_the_human_takes_an_object_the_robot_had_planned():
    # the robot is told only what the human carries now (look-ahead 1): at step 0 it plans both objects;
    # the human picks the jug at step 15 and carries it to the table
    human_xy = np.concatenate([np.tile([2.9, 1.3], (15, 1)), np.linspace([2.9, 1.3], [1.2, 1.0], 30),
                               np.tile([1.2, 1.0], (35, 1))])
    jug = np.concatenate([np.tile([2.2, 0.6, 0.9], (15, 1)), np.linspace([2.2, 0.6, 0.9], [0.3, 0.3, 0.8], 30),
                          np.tile([0.3, 0.3, 0.8], (35, 1))])
    human = HumanForecast(human_xy, carries=(CarryInterval("jug", 15, 44),))
    init = {("agent-free",), ("agent-avoid-human",), ("on", "cup_red", "big_shelf"), ("on", "jug", "small_shelf")}
    goal = {("on", "cup_red", "table"), ("on", "jug", "table"), ("agent-at", "table")}
    task = make_task("taken", DOMAIN, SCENE, {"cup_red": ON_SHELF, "jug": (2.2, 0.6, 0.9)}, init, goal, human,
                     object_tracks={"jug": jug}, human_objects=("jug",))
    config = PlannerConfig(lookahead_steps=1, nlp=NLPSettings(retry_starts=1))
    record = run_segment(task, DYNAMIC, config)
    first, *later = record["plans"]
    assert any("jug" in a for a in first["skeleton"])  # planned while the jug was still on the shelf
    assert later and all("jug" not in a for p in later for a in p["skeleton"])
    assert record["n_replans"] >= 2 and record["searches"][1]["step"] == 20  # the first trigger after the take
    assert record["goal_reached"] and record["robot_objects"] == ["cup_red"]


def test_waiting_variants_only_where_the_forecast_human_occupies_a_destination():
    # the human stands at the big shelf: the move there gets variants waiting 0 / 10 / 20 / 40 steps
    at_shelf = fetch_task("busy", np.tile([-2.2, 1.0], (100, 1)))
    variants = candidate_variants(at_shelf, FETCH, np.array(SCENE.robot_start), None, at_shelf.human, IN_TIME,
                                  PLANNER, "v")
    assert [p.T for _, p in variants] == [99, 99, 99, 110]  # actions 70 (+ wait), then park to step 99
    waits = [[q.end - q.start for q in phases if q.action[0] == "wait"] for phases, _ in variants]
    assert waits == [[], [10], [20], [40]]
    assert all(phases[-1].action == ("park",) for phases, _ in variants[:1])
    # far away: no variants
    away = fetch_task("away", np.tile(FAR_AWAY, (100, 1)))
    assert len(candidate_variants(away, FETCH, np.array(SCENE.robot_start), None, away.human, IN_TIME, PLANNER,
                                  "v")) == 1
    # a wait phase shifts the rest and adds no waypoint
    phases = timed_phases(FETCH, PLANNER.durations, wait_before=2, wait=10, park_until=120)
    assert [(p.action[0], p.start, p.end) for p in phases] == [
        ("move", 0, 30), ("pick", 30, 35), ("wait", 35, 45), ("move", 45, 75), ("place", 75, 80), ("park", 80, 120)]


def test_a_forecast_off_the_planners_time_base_is_an_error():
    task = fetch_task("dt", np.tile(FAR_AWAY, (20, 1)))
    with pytest.raises(ConfigError, match="dt = 0.2 s but the planner plans at dt = 0.1 s"):
        run_segment(task, DYNAMIC, PLANNER, forecaster=lambda t, step: HumanForecast(np.zeros((5, 2)), dt=0.2))
    with pytest.raises(ConfigError, match="whole number of frames"):
        PlannerConfig(dt=0.125, recording_rate_hz=100.0)


def test_interference_numbers_by_hand():
    from lgpjax.lgp.record import interference

    robot = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    human = np.array([[0.0, 1.0], [1.0, 0.2], [2.0, 0.9]])  # gaps 0.7, -0.1, 0.6 (radii 0.2 + 0.1)
    hits = [{"step": 1, "name": "human"}, {"step": 3, "name": "table"}]
    x = interference(robot, human, 0.2, 0.1, hits, done_step=2)
    assert x["min_human_clearance"] == pytest.approx(-0.1)
    assert x["steps_near_human"] == 1
    assert (x["collisions_during_task"], x["collisions_after_task"]) == (1, 1)
    assert (x["human_collisions_during_task"], x["human_collisions_after_task"]) == (1, 0)
    never = interference(robot, human, 0.2, 0.1, hits, done_step=None)  # never finished: all during
    assert (never["collisions_during_task"], never["collisions_after_task"]) == (2, 0)
