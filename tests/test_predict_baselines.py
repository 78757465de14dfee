"""The predictor's baselines and their metrics, against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from lgpjax.data.segments import TaskSegment
from lgpjax.geometry.scene import reference_scene
from predict.baselines import Moment, Prediction, nearest_object, score
from predict.features import TaskInstance


def _moment(future: np.ndarray, objects) -> Moment:
    segment = TaskSegment("p7_1", 0, 1000, "set_table_2", tuple(o for o, _ in objects), len(objects))
    return Moment("p7_1", segment, 0, future, tuple(objects))


def test_score_against_hand_computed_values():
    future = np.column_stack([np.arange(1, 41) * 0.1, np.zeros(40)])  # 4 s of walking at 1 m/s along x
    moment = _moment(future, [("cup_red", 5), ("plate_blue", 25), ("jug", 38)])
    # a prediction 0.5 m to the side all the way, objects: the right first one, a wrong second one
    pred = Prediction(future + [0.0, 0.5], (("cup_red", 4), ("bowl", 20), ("jug", 39)))
    one = score(pred, moment, 1.0)
    assert one["pelvis_error_m"] == pytest.approx(0.5)
    assert one["objects_right"] == 1.0 and one["order_accuracy"] == 1.0  # within 10 steps: cup_red only
    three = score(pred, moment, 3.0)
    assert three["objects_right"] == pytest.approx(0.5)  # cup_red right, bowl wrong
    assert three["order_accuracy"] == pytest.approx(0.5)  # recorded cup_red, plate_blue; predicted cup_red, bowl
    whole = score(pred, moment, None)
    assert whole["order_accuracy"] == pytest.approx(2 / 3)
    assert whole["objects_right"] == pytest.approx(2 / 3)
    # a shorter prediction stays at its last point
    short = Prediction(future[:10], (), has_objects=False)
    err = score(short, moment, 2.0)["pelvis_error_m"]
    assert err == pytest.approx(np.mean(np.abs(future[:20, 0] - np.minimum(future[:20, 0], 1.0))))
    assert score(short, moment, 2.0)["objects_right"] is None


def test_nearest_object_walks_straight_to_the_nearest_remaining_object_first():
    scene = reference_scene()
    shelf = scene.location("big_shelf").center
    small = scene.location("small_shelf").center
    instance = TaskInstance(("cup_red", "cup_green"), {"cup_red": "big_shelf", "cup_green": "small_shelf"},
                            {"cup_red": "table", "cup_green": "table"}, "elsewhere")
    here = np.asarray(small, float) + [0.6, 0.0]
    xyz = {"cup_red": np.array([*shelf, 0.9]), "cup_green": np.array([*small, 0.7])}
    pred = nearest_object(instance, scene, xyz, here, 2000, 1.0, 0.45, 1.0)
    assert [o for o, _ in pred.objects] == ["cup_green", "cup_red"]
    steps = np.linalg.norm(np.diff(np.vstack([here, pred.positions]), axis=0), axis=1)
    assert steps.max() <= 0.1 + 1e-9  # 1 m/s at 10 Hz
    first = pred.objects[0][1]
    # reached 0.45 m from the green cup after a straight walk of 0.15 m: 2 steps
    assert first == 2 and np.linalg.norm(pred.positions[first - 1] - small) == pytest.approx(0.45)


def test_plan_walk_sums_discounted_straight_legs():
    from predict.rollout import plan_walk

    scene = reference_scene()
    shelf = np.asarray(scene.location("big_shelf").center, float)
    table = scene.location("table")
    objects = ("cup_red", "cup_green")
    xy = {"cup_red": shelf + [0.3, 0.0], "cup_green": shelf + [-0.2, 0.0]}
    start = shelf + [1.0, 0.0]
    actions = ("go_big_shelf", "pick_cup", "go_table", "place", "go_big_shelf", "pick_cup", "go_table", "place")
    where = {"cup_red": "big_shelf", "cup_green": "big_shelf"}
    legs = [0.7]  # to the nearer cup, cup_red
    d_table = float(np.linalg.norm(np.asarray(table.center) - xy["cup_red"])) - table.obstacle_radius
    legs.append(d_table)
    # the place ends at the point of the table's edge towards cup_red, where the next leg starts
    c = np.asarray(table.center, float)
    edge = c + (xy["cup_red"] - c) / np.linalg.norm(xy["cup_red"] - c) * table.obstacle_radius
    legs.append(float(np.linalg.norm(xy["cup_green"] - edge)))
    legs.append(float(np.linalg.norm(c - xy["cup_green"])) - table.obstacle_radius)
    assert plan_walk(actions, objects, where, start, xy, scene) == pytest.approx(sum(legs))
    assert plan_walk(actions, objects, where, start, xy, scene, 0.5) == pytest.approx(
        sum(d * 0.5 ** i for i, d in enumerate(legs)))
    # a plan that starts with a pick where the human already is
    assert plan_walk(actions[1:2], objects, where, start, xy, scene, location="big_shelf") == pytest.approx(0.7)
