"""The forecast-uncertainty margin of the human discs (``human_obstacles.margin``): discs, validation, effect."""

from __future__ import annotations

import numpy as np
import pytest

from lgpjax.errors import ConfigError
from lgpjax.eval.config import load_experiment_config
from lgpjax.geometry.forecast import HumanForecast
from lgpjax.lgp import ModeConfig, NLPSettings, PlannerConfig, make_task, run_segment
from lgpjax.lgp.human_obstacles import HumanObstacles, human_obstacles, margin_at
from lgpjax.geometry.scene import reference_scene
from lgpjax.paths import configs_dir
from lgpjax.symbolic import load_domain

DOMAIN = load_domain(configs_dir() / "domains" / "set_table.pddl")
SCENE = reference_scene()
PLANNER = PlannerConfig(nlp=NLPSettings(retry_starts=1))
SCHEDULE = ((0.0, 0.3), (2.0, 0.5))


def walking(n: int) -> HumanForecast:
    """A forecast walking along x at 1 m/s (dt 0.1 s)."""
    return HumanForecast(np.stack([0.1 * np.arange(n), np.zeros(n)], axis=1))


def disc_at(obstacles, t: int):
    """``(centre, radius)`` of every disc present at step ``t`` (independent of the windows' layout)."""
    return [(o.center_at(t), o.radius) for o in obstacles if o.active_at(t)]


def test_moving_disc_is_split_into_lead_windows_of_growing_radius():
    forecast = walking(60)
    config = HumanObstacles("moving", margin=((0.0, 0.1), (1.0, 0.2), (2.5, 0.4)))
    discs = human_obstacles(forecast, SCENE, config, horizon=40)
    for t in range(41):
        present = disc_at(discs, t)
        assert len(present) == 1, t  # exactly one disc at every step: the windows tile the horizon
        centre, radius = present[0]
        np.testing.assert_allclose(centre, [0.1 * t, 0.0])
        lead = 0.1 * t
        expected = 0.2 + (0.1 if lead < 1.0 - 1e-9 else 0.2 if lead < 2.5 - 1e-9 else 0.4)
        assert radius == pytest.approx(expected), t
    # the forecast ends before the horizon: no disc after its last step
    short = human_obstacles(walking(15), SCENE, config, horizon=40)
    assert [len(disc_at(short, t)) for t in (14, 15, 40)] == [1, 0, 0]
    assert {round(o.radius, 6) for o in short} == {0.3, 0.4}  # up to lead 1.4 s only


def test_without_a_margin_the_moving_disc_is_the_plain_one():
    forecast = walking(60)
    (disc,) = human_obstacles(forecast, SCENE, HumanObstacles("moving"), horizon=40)
    assert disc.radius == pytest.approx(0.2) and disc.window is None
    np.testing.assert_allclose(disc.centers, forecast.positions[:41])


def test_sampled_discs_get_the_margin_of_their_lead():
    config = HumanObstacles("sampled", stride=10, half_window=5, margin=SCHEDULE)
    discs = human_obstacles(walking(60), SCENE, config, horizon=50)
    assert [round(o.radius, 6) for o in discs] == [0.5, 0.5, 0.7, 0.7, 0.7, 0.7]  # leads 0, 1, 2, 3, 4, 5 s
    np.testing.assert_allclose(margin_at(SCHEDULE, np.array([0.0, 1.99, 2.0, 9.0])), [0.3, 0.3, 0.5, 0.5])


@pytest.mark.parametrize("margin, message", [
    (((0.5, 0.1),), "must start at lead 0"),
    (((0.0, 0.1), (1.0, 0.2), (1.0, 0.3)), "strictly increasing"),
    (((0.0, -0.1),), "extra_m must be >= 0"),
    (((0.0, float("nan")),), "finite number"),
])
def test_a_bad_margin_schedule_is_a_config_error(margin, message):
    with pytest.raises(ConfigError, match=message):
        HumanObstacles("moving", margin=margin)


def test_a_margin_needs_discs_in_time():
    with pytest.raises(ConfigError, match="needs kind moving or sampled"):
        HumanObstacles("current", margin=((0.0, 0.1),))


def test_the_margin_in_a_yaml_config(tmp_path):
    path = tmp_path / "exp.yaml"
    path.write_text("modes:\n  - name: single\n    replan: false\n    human_obstacles: {kind: moving, margin: "
                    "[[0, 0.1], [1.5, 0.3]]}\n", encoding="utf-8")
    mode = load_experiment_config(path).modes[0]
    assert mode.human_obstacles.margin == ((0.0, 0.1), (1.5, 0.3))
    path.write_text("modes:\n  - name: single\n    human_obstacles: {kind: moving, margin: [[0, 0.1, 2]]}\n",
                    encoding="utf-8")
    with pytest.raises(ConfigError, match="human_obstacles.margin"):
        load_experiment_config(path)
    path.write_text("modes:\n  - name: single\n    human_obstacles: {kind: moving, margin: [[1, 0.1]]}\n",
                    encoding="utf-8")
    with pytest.raises(ConfigError, match=r"exp\.yaml.*must start at lead 0"):
        load_experiment_config(path)


def test_the_margin_keeps_the_robot_clear_of_a_human_the_forecast_misplaces():
    """The real human stands 0.1 m beside the robot's free path to the big shelf; the forecast puts it
    0.25 m further out (0.35 m from the path: the plain moving disc does not make the robot deviate).
    Single planning in time against the forecast: with the plain disc the robot touches the real human;
    with a margin of at least the error (0.3 m) it keeps the robot and human discs apart."""
    # the robot's free path (no human near) at step 8, where it passes between the start and the blue chair
    p8, ahead = np.array([-0.5284, -1.0616]), np.array([-0.6161, 0.7877])
    side = np.array([ahead[1], -ahead[0]])  # the path's side towards the blue chair
    real = p8 + 0.1 * side
    told = real + 0.25 * side
    init = {("agent-free",), ("agent-avoid-human",), ("on", "cup_red", "big_shelf")}
    goal = {("on", "cup_red", "table"), ("agent-at", "table")}
    task = make_task("misplaced", DOMAIN, SCENE, {"cup_red": (-2.2, 0.45, 0.9)}, init, goal,
                     HumanForecast(np.tile(real, (100, 1))))
    forecast = HumanForecast(np.tile(told, (100, 1)))

    def run(margin):
        mode = ModeConfig("single_in_time", False, "nearest", HumanObstacles("moving", margin=margin), park=True,
                          waits=(0, 10, 20, 40))
        record = run_segment(task, mode, PLANNER, forecaster=lambda t, step: forecast.shifted(min(step, 100)))
        robot = np.asarray(record["robot_path"], float)
        to_real = np.linalg.norm(robot[:100] - real, axis=1) - 0.2 - 0.1
        to_told = np.linalg.norm(robot[:100] - told, axis=1) - 0.2 - 0.1
        return record, to_real.min(), to_told.min()

    plain, plain_real, plain_told = run(())
    assert plain_told >= -2e-3  # clear of the disc it was told about ...
    assert plain_real < -0.02 and not plain["success"]  # ... and into the real human
    assert plain["interference"]["collisions_during_task"] > 0
    safe, safe_real, safe_told = run(SCHEDULE)
    assert safe["success"], safe["failure_reason"]
    assert safe_told >= 0.3 - 2e-3  # the margin of lead 0 .. 2 s held against the forecast
    assert safe_real >= 0.3 - 0.25 - 2e-3  # so the real human (0.25 m off) is at least 0.05 m clear
    assert safe["robot_objects"] == ["cup_red"]


def test_with_evade_a_robot_without_a_plan_gets_out_of_the_way():
    """No skeleton reaches the goal (the cup is nowhere the robot could pick it); the human walks through
    the robot's start. Without ``evade`` Dynamic LGP stands still and is walked into; with it the robot
    plans a park phase alone at every trigger and keeps clear."""
    walk = np.stack([np.linspace(-2.0, 2.0, 41), np.full(41, -1.5)], axis=1)
    human = HumanForecast(np.concatenate([walk, np.tile(walk[-1], (19, 1))]))
    init = {("agent-free",), ("agent-avoid-human",)}
    task = make_task("stuck", DOMAIN, SCENE, {"cup_red": (3.0, -3.0, 0.9)}, init, {("on", "cup_red", "table")},
                     human)
    config = PlannerConfig(timeout_steps=60, nlp=NLPSettings(retry_starts=1))
    kept = ModeConfig("dynamic_in_time", True, "nearest", HumanObstacles("moving"), park=True)
    still = run_segment(task, kept, config)
    assert not still["goal_reached"] and not still["plans"]
    assert np.ptp(np.asarray(still["robot_path"]), axis=0).max() == 0  # it never moved
    assert still["interference"]["min_human_clearance"] < -0.1
    evading = run_segment(task, ModeConfig("evading", True, "nearest", HumanObstacles("moving"), park=True,
                                           evade=True), config)
    assert not evading["goal_reached"]  # still no plan for the task ...
    assert any(e["kind"] == "evade" and e["feasible"] for e in evading["nlp"])
    robot = np.asarray(evading["robot_path"], float)
    gaps = np.linalg.norm(robot[:60] - human.positions[:60], axis=1) - 0.2 - 0.1
    assert gaps.min() >= -2e-3  # ... but out of the human's way
    assert evading["interference"]["collisions_during_task"] == 0


def test_evade_needs_dynamic_lgp_with_a_park_phase():
    with pytest.raises(ConfigError, match="evade needs replan: true and park: true"):
        ModeConfig("x", replan=True, park=False, evade=True)
    with pytest.raises(ConfigError, match="evade needs"):
        ModeConfig("x", replan=False, park=True, evade=True)
