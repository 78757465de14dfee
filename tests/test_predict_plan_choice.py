"""The rollout's plan choice (facing-weighted first leg, first picks, cycles) against hand-computed and brute-force
values."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from lgpjax.geometry.scene import reference_scene
from predict.config import PredictConfig
from predict.features import GO_ACTIONS, PICK_ACTIONS, TaskInstance, build_mdp, strip_cycles
from predict.policy import TaskPolicy
from predict.rollout import (
    ModelBundle,
    ObservedHuman,
    choose_plan,
    facing_direction,
    first_leg_cost,
    first_picks,
    plan_legs,
    plan_walk,
)


def _pose(x: float, y: float, yaw: float) -> np.ndarray:
    pose = np.zeros(66)
    pose[0], pose[1], pose[5] = x, y, yaw
    return pose


def test_facing_is_the_base_frames_minus_y_axis():
    # the MoGaze body faces -y of its base frame: yaw 0 faces -y, yaw pi/2 faces +x
    assert facing_direction(_pose(0, 0, 0.0)) == pytest.approx([0.0, -1.0])
    assert facing_direction(_pose(3, -1, np.pi / 2)) == pytest.approx([1.0, 0.0])


def test_first_leg_cost_is_distance_times_one_plus_weight_times_one_minus_cos():
    facing = np.array([1.0, 0.0])
    start = np.array([1.0, 2.0])
    assert first_leg_cost(start + [2.0, 0.0], start, facing, 0.7) == pytest.approx(2.0)  # straight ahead
    assert first_leg_cost(start + [0.0, 2.0], start, facing, 0.7) == pytest.approx(2.0 * 1.7)  # to the side
    assert first_leg_cost(start + [-2.0, 0.0], start, facing, 0.7) == pytest.approx(2.0 * 2.4)  # behind
    assert first_leg_cost(start + [-2.0, 0.0], start, None, 0.7) == pytest.approx(2.0)


def test_plan_legs_take_the_object_the_human_faces_when_equally_near():
    scene = reference_scene()
    shelf = np.asarray(scene.location("big_shelf").center, float)
    table = scene.location("table")
    objects = ("cup_red", "cup_green")
    # both cups 1 m from the human, 2 rad apart; it faces 60 degrees off cup_red's direction (175 off cup_green's)
    start = shelf + [1.0, 0.0]
    xy = {"cup_red": start + [np.cos(2.0), np.sin(2.0)], "cup_green": start + [np.cos(4.0), np.sin(4.0)]}
    facing = np.array([np.cos(2.0 - np.pi / 3), np.sin(2.0 - np.pi / 3)])
    where = {o: "big_shelf" for o in objects}
    actions = ("go_big_shelf", "pick_cup", "go_table", "place")
    legs = plan_legs(actions, objects, where, start, xy, scene, facing=facing, facing_weight=1.0)
    assert [leg.obj for leg in legs] == ["", "cup_red", "", "cup_red"]
    assert legs[1].leg == pytest.approx(1.0 * (1 + (1 - 0.5)))
    # a place from the first pick: the plain distance to the table's edge
    d_table = float(np.linalg.norm(np.asarray(table.center) - xy["cup_red"])) - table.obstacle_radius
    assert legs[3].leg == pytest.approx(d_table)
    # facing the other way it takes cup_green; without a facing weight, by name on the tie
    flipped = np.array([np.cos(4.0 + np.pi / 3), np.sin(4.0 + np.pi / 3)])
    assert plan_legs(actions, objects, where, start, xy, scene, facing=flipped, facing_weight=1.0)[1].obj == "cup_green"
    assert plan_legs(actions, objects, where, start, xy, scene)[1].obj == "cup_green"  # "cup_green" < "cup_red"
    assert plan_walk(actions, objects, where, start, xy, scene, 0.5, facing=facing, facing_weight=1.0) == pytest.approx(
        1.5 + 0.5 * d_table)


def test_strip_cycles_drops_every_return_to_an_earlier_state():
    inst = TaskInstance(("cup_red", "plate_red"), {"cup_red": "big_shelf", "plate_red": "small_shelf"},
                        {"cup_red": "table", "plate_red": "table"}, "table")
    mdp = build_mdp(inst)
    s0 = mdp.state_index(inst.initial_state())
    # a wander (table -> small shelf -> table), a cup picked and put back, then the real work
    actions = ["go_small_shelf", "go_table", "go_big_shelf", "pick_cup", "place", "pick_cup", "go_table", "place",
               "go_small_shelf", "pick_plate", "go_table", "place"]
    assert strip_cycles(actions, mdp, s0) == ["go_big_shelf", "pick_cup", "go_table", "place", "go_small_shelf",
                                              "pick_plate", "go_table", "place"]
    # brute force: the stripped plan visits no state twice and ends where the plan ends
    def states(acts):
        out = [s0]
        for a in acts:
            out.append(mdp.step(out[-1], a))
        return out
    kept = states(strip_cycles(actions, mdp, s0))
    assert len(set(kept)) == len(kept) and kept[-1] == states(actions)[-1]


def test_first_picks_are_every_location_and_kind_with_an_object_to_move():
    inst = TaskInstance(("cup_red", "cup_blue", "plate_red", "jug"),
                        {"cup_red": "big_shelf", "cup_blue": "table", "plate_red": "big_shelf", "jug": "small_shelf"},
                        {o: "table" for o in ("cup_red", "cup_blue", "plate_red", "jug")}, "big_shelf")
    assert sorted(first_picks(inst)) == sorted([("pick_cup",), ("pick_plate",), ("go_small_shelf", "pick_jugbowl")])
    assert first_picks(dataclasses.replace(inst, held="cup_red")) == []


def test_choose_plan_starts_with_the_object_of_least_first_leg_cost_whatever_the_policy_prefers():
    """With a vanishing walk discount the chosen plan's first pick is, by brute force over the task's objects, the one
    of least ``d (1 + w (1 - cos))`` from the observed human, although the policy (rewarding plates at the table most)
    draws no plan that starts with a cup."""
    scene = reference_scene()
    big = np.asarray(scene.location("big_shelf").center, float)
    small = np.asarray(scene.location("small_shelf").center, float)
    objects = ("cup_red", "cup_blue", "plate_red", "plate_blue")
    initial = {"cup_red": "big_shelf", "plate_red": "big_shelf", "cup_blue": "small_shelf", "plate_blue": "small_shelf"}
    inst = TaskInstance(objects, initial, {o: "table" for o in objects}, "elsewhere")
    xyz = {"cup_red": [*(big + [0.0, 0.3]), 0.85], "plate_red": [*(big + [0.0, -0.3]), 0.85],
           "cup_blue": [*(small + [0.0, 0.1]), 0.7], "plate_blue": [*(small + [0.0, -0.1]), 0.7]}
    xyz = {o: np.asarray(p, float) for o, p in xyz.items()}
    theta = np.zeros(12)
    theta[[0, 1, 2, 11]] = 1.0, 3.0, 1.0, 8.0  # cups / plates / jug-bowl at goal, goal reached: plates first
    policy = TaskPolicy(theta, 2)
    weight = 1.0
    base = PredictConfig()
    config = dataclasses.replace(base, rollout=dataclasses.replace(
        base.rollout, plan_samples=4, first_pick_samples=2, walk_discount=1e-6, facing_weight=weight, lead_s=0.0))
    bundle = ModelBundle(config, policy, None)
    mdp = build_mdp(inst)
    for (x, y, yaw), seed in itertools.product([(0.3, 0.2, 1.0), (0.5, -0.6, -2.0), (-0.4, 1.0, 2.5)], range(3)):
        pose = _pose(x, y, yaw)
        observed = ObservedHuman(np.repeat(pose[None], 11, axis=0), xyz, {})
        plan = choose_plan(bundle, mdp, inst, observed, scene, np.random.default_rng(seed))
        start, facing = np.array([x, y]), np.array([np.sin(yaw), -np.cos(yaw)])

        def cost(o):
            gap = xyz[o][:2] - start
            d = np.linalg.norm(gap)
            return d * (1 + weight * (1 - gap @ facing / d))

        expected = min(objects, key=cost)
        first_pick = next(i for i, a in enumerate(plan.actions) if a in PICK_ACTIONS)
        assert plan.actions[first_pick] == f"pick_{expected.split('_')[0]}"
        assert plan.actions[first_pick - 1] == f"go_{initial[expected]}" and "go_" + initial[expected] in GO_ACTIONS
        legs = plan_legs(plan.actions, objects, dict(initial), start, {o: p[:2] for o, p in xyz.items()}, scene,
                         facing=facing, facing_weight=weight)
        assert next(leg.obj for leg in legs if leg.action in PICK_ACTIONS) == expected
        assert plan.solved
