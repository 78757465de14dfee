"""Symbol deduction from a geometric snapshot, checked against hand-placed positions."""

from __future__ import annotations

import math

import pytest

from lgpjax.geometry.scene import reference_scene
from lgpjax.symbolic import SymbolicError, deduce_facts, ground, load_domain, make_problem, search
from lgpjax.paths import configs_dir


@pytest.fixture(scope="module")
def scene():
    return reference_scene()


def _near(scene, name, distance, angle=0.3):
    """A point at ``distance`` from the centre of location ``name``."""
    c = scene.location(name).center
    return (c[0] + distance * math.cos(angle), c[1] + distance * math.sin(angle), 0.8)


def test_robot_and_objects_inside_area_circles(scene):
    big = scene.location("big_shelf")
    facts = deduce_facts(
        scene,
        robot_xy=_near(scene, "table", 1.19)[:2],  # table area radius 1.2
        object_xyz={
            "cup_red": _near(scene, "big_shelf", big.area_radius - 0.01),
            "plate_red": _near(scene, "small_shelf", 0.2),
            "jug": (3.0, -3.0, 0.0),  # on no location
        },
    )
    assert facts == {
        ("agent-at", "table"),
        ("on", "cup_red", "big_shelf"),
        ("on", "plate_red", "small_shelf"),
        ("agent-free",),
        ("agent-avoid-human",),
    }


def test_just_outside_the_area_is_nowhere(scene):
    facts = deduce_facts(
        scene,
        robot_xy=_near(scene, "table", 1.21)[:2],
        object_xyz={"cup_red": _near(scene, "small_shelf", 0.76)},  # small shelf area radius 0.75
        avoid_human=False,
    )
    assert facts == {("agent-free",)}


def test_carried_objects(scene):
    at_big = _near(scene, "big_shelf", 0.1)
    facts = deduce_facts(
        scene,
        robot_xy=at_big[:2],
        object_xyz={"Cup_Red": at_big, "bowl": at_big, "jug": _near(scene, "table", 0.0)},
        robot_carry="cup_red",
        human_carry={"bowl"},
    )
    assert facts == {
        ("agent-at", "big_shelf"),
        ("agent-carry", "cup_red"),
        ("human-carry", "bowl"),
        ("on", "jug", "table"),
        ("agent-avoid-human",),
    }


def test_unknown_or_conflicting_objects_raise(scene):
    with pytest.raises(SymbolicError, match="'plate_blue' is not among"):
        deduce_facts(scene, (0.0, 0.0), {"cup_red": (0, 0, 0)}, robot_carry="plate_blue")
    with pytest.raises(SymbolicError, match="'jug' is not among"):
        deduce_facts(scene, (0.0, 0.0), {"cup_red": (0, 0, 0)}, human_carry={"jug"})
    with pytest.raises(SymbolicError, match="both"):
        deduce_facts(scene, (0.0, 0.0), {"cup_red": (0, 0, 0)}, robot_carry="cup_red", human_carry={"cup_red"})
    with pytest.raises(SymbolicError, match="unknown object.*'mug'"):
        deduce_facts(scene, (0.0, 0.0), {"mug": (0, 0, 0)}, known_objects={"cup_red", "jug"})
    assert deduce_facts(scene, (0.0, 0.0), {"JUG": (0, 0, 0)}, known_objects={"cup_red", "jug"}, avoid_human=False) == {
        ("agent-at", "table"),
        ("on", "jug", "table"),
        ("agent-free",),
    }
    with pytest.raises(SymbolicError, match="finite"):
        deduce_facts(scene, (0.0, float("nan")), {})


def test_deduced_state_feeds_the_search(scene):
    """A snapshot mid-task: robot at the big shelf holding a plate, a cup still on the small shelf."""
    domain = load_domain(configs_dir() / "domains" / "set_table.pddl")
    at_big = _near(scene, "big_shelf", 0.1)
    state = deduce_facts(
        scene, at_big[:2], {"plate_red": at_big, "cup_red": _near(scene, "small_shelf", 0.1)}, robot_carry="plate_red"
    )
    goal = {("on", "plate_red", "table"), ("on", "cup_red", "table"), ("agent-at", "table")}
    problem = make_problem(domain, {"plate_red": "object", "cup_red": "object"}, state, goal)
    result = search(ground(domain, problem))
    assert (result.length, result.count) == (6, 1)
    assert list(result.skeletons()) == [
        (
            ("move", "table"),
            ("place", "plate_red", "table"),
            ("move", "small_shelf"),
            ("pick", "cup_red", "small_shelf"),
            ("move", "table"),
            ("place", "cup_red", "table"),
        )
    ]
