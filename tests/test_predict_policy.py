"""The symbolic task domain (states, actions, features) and the MaxEnt IRL task policy."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from predict.config import PolicyConfig
from predict.errors import PredictError
from predict.features import (
    ACTIONS,
    FEATURES,
    KIND_LOCATIONS,
    KINDS,
    POSITIONS,
    HumanState,
    TaskInstance,
    apply_action,
    build_mdp,
    strip_stays,
)
from predict.policy import (
    Demonstration,
    demo_states,
    evaluate_rollouts,
    fit_policy,
    leave_one_participant_out,
)


def _instance(objects, initial, position="elsewhere", goal=None):
    goal = goal or {o: "table" for o in objects}
    return TaskInstance(tuple(objects), dict(initial), goal, position)


def test_state_space_is_every_distribution_of_the_task_objects():
    inst = _instance(["cup_red", "cup_blue", "plate_red", "jug"],
                     {"cup_red": "big_shelf", "cup_blue": "small_shelf", "plate_red": "big_shelf", "jug": "small_shelf"})
    mdp = build_mdp(inst)
    # brute force: every assignment of each object to its kind's locations or to the hand (at most one held)
    kinds = {"cup_red": "cup", "cup_blue": "cup", "plate_red": "plate", "jug": "jugbowl"}
    states = set()
    for places in itertools.product(*[KIND_LOCATIONS[kinds[o]] + ("hand",) for o in inst.objects]):
        held = [o for o, p in zip(inst.objects, places) if p == "hand"]
        if len(held) > 1:
            continue
        counts = tuple(tuple(sum(1 for o, p in zip(inst.objects, places) if kinds[o] == k and p == loc)
                             for loc in KIND_LOCATIONS[k]) for k in KINDS)
        for pos in POSITIONS:
            states.add(HumanState(counts, pos, kinds[held[0]] if held else ""))
    assert set(mdp.states) == states
    assert all(len(s.as_tuple()) == 11 for s in mdp.states)
    assert mdp.features.shape == (len(states), len(FEATURES))
    goal_states = [s for s, g in zip(mdp.states, mdp.goal) if g]
    assert len(goal_states) == len(POSITIONS)  # everything on the table, hands free, the human anywhere
    assert all(s.counts == ((2, 0, 0), (1, 0, 0), (1, 0, 0)) and not s.carrying for s in goal_states)


def test_transitions_follow_the_pick_place_rules():
    s = HumanState(((0, 1, 0), (0, 1, 0), (0, 0, 0)), "elsewhere", "")
    assert apply_action(s, "pick_cup") is None  # not at a location
    at = apply_action(s, "go_big_shelf")
    assert at.position == "big_shelf" and at.counts == s.counts
    held = apply_action(at, "pick_plate")
    assert held.carrying == "plate" and held.counts == ((0, 1, 0), (0, 0, 0), (0, 0, 0))
    assert apply_action(held, "pick_cup") is None  # hands full
    small = apply_action(apply_action(held, "go_small_shelf"), "place")
    assert small.counts == ((0, 1, 0), (0, 0, 1), (0, 0, 0)) and small.carrying == ""
    assert apply_action(small, "place") is None  # nothing carried
    placed = apply_action(apply_action(apply_action(small, "pick_plate"), "go_table"), "place")
    assert placed.counts == ((0, 1, 0), (1, 0, 0), (0, 0, 0)) and placed.carrying == ""
    assert apply_action(placed, "go_table") == placed  # the no-op stay


def test_demo_states_pad_with_stays_and_reject_bad_demos():
    inst = _instance(["cup_red"], {"cup_red": "small_shelf"})
    mdp = build_mdp(inst)
    actions = ["go_small_shelf", "pick_cup", "go_table", "place"]
    states = demo_states(mdp, actions, 6)
    assert len(states) == 6 and states[4] == states[5] and mdp.goal[states[4]]
    with pytest.raises(PredictError, match="not applicable"):
        demo_states(mdp, ["pick_cup"], 6)
    with pytest.raises(PredictError, match="does not reach its goal"):
        demo_states(mdp, ["go_small_shelf"], 6)
    s0 = mdp.state_index(inst.initial_state())
    assert strip_stays(["go_table", "go_table", "go_small_shelf"], mdp, s0) == ["go_table", "go_small_shelf"]
    with pytest.raises(PredictError, match="must be on one of"):
        _instance(["plate_red"], {"plate_red": "elsewhere"})


def _demo(participant, first):
    inst = _instance(["cup_red", "plate_blue"], {"cup_red": "big_shelf", "plate_blue": "big_shelf"})
    kind = {"cup_red": "cup", "plate_blue": "plate"}
    order = [first, "plate_blue" if first == "cup_red" else "cup_red"]
    actions = []
    for obj in order:
        actions += ["go_big_shelf", f"pick_{kind[obj]}", "go_table", "place"]
    return Demonstration(inst, participant, tuple(actions))


def test_irl_policy_solves_and_learns_an_order_preference():
    demos = [_demo(f"p{i}", "plate_blue") for i in range(1, 6)]
    config = PolicyConfig(steps=300, rollouts_per_demo=40)
    policy = fit_policy(demos, config)
    theta = dict(zip(FEATURES, policy.theta))
    assert theta["plates_at_goal"] > theta["cups_at_goal"]  # plates first pays more while the cup waits
    rng = np.random.default_rng(0)
    result = evaluate_rollouts(policy, demos[:1], 200, rng)
    assert result["solved"] >= 0.7 * result["runs"]
    # the order of the demonstrations is imitated far more often than the other order
    mdp = build_mdp(demos[0].instance)
    cup_first = _demo("p9", "cup_red").actions
    other = sum(policy.rollout(mdp, rng).actions == cup_first for _ in range(200))
    assert result["exact"] > 2 * other
    report = leave_one_participant_out(demos, config)
    assert report["participants"] == ["p1", "p2", "p3", "p4", "p5"] and report["runs"] == 5 * 40
    assert 0.5 <= report["solved_share"] <= 1 and 0 < report["exact_share"] <= report["solved_share"]
    with pytest.raises(PredictError, match=">= 2 participants"):
        leave_one_participant_out(demos[:1], config)


def test_actions_are_the_seven_of_the_domain():
    assert ACTIONS == ("go_table", "go_big_shelf", "go_small_shelf", "pick_cup", "pick_plate", "pick_jugbowl", "place")
