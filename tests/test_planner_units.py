"""Planner pieces without the solver: human discs, ranking ties, re-solve from elapsed time, intention."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

from lgpjax.errors import ConfigError
from lgpjax.geometry.forecast import CarryInterval, HumanForecast
from lgpjax.lgp import DYNAMIC, PlannerConfig, make_task
from lgpjax.lgp.human_obstacles import HumanObstacles, human_at_onsets, human_obstacles
from lgpjax.lgp.phases import remaining_phases
from lgpjax.lgp.planner import rank_order, remaining_problem
from lgpjax.lgp.skeleton_nlp import skeleton_phases
from lgpjax.lgp.state import planning_state
from lgpjax.nlp.problem import NLPSolution
from lgpjax.paths import configs_dir
from lgpjax.geometry.scene import reference_scene
from lgpjax.symbolic import load_domain

SCENE = reference_scene()
DOMAIN = load_domain(configs_dir() / "domains" / "set_table.pddl")
FETCH = (("move", "big_shelf"), ("pick", "cup_red", "big_shelf"), ("move", "table"), ("place", "cup_red", "table"))


def walk(n: int = 60) -> HumanForecast:
    """A human walking from the small shelf across the table area to the big shelf and back out."""
    xs = np.concatenate([np.linspace(2.2, -2.2, n // 2), np.linspace(-2.2, -0.5, n - n // 2)])
    return HumanForecast(np.stack([xs, np.full(n, 0.35)], axis=1))


def test_human_at_onsets_match_a_direct_loop():
    f = walk()
    inside_before = False
    expected = []
    for k, p in enumerate(f.positions):
        inside = any(np.hypot(*(p - np.asarray(loc.center))) <= loc.area_radius for loc in SCENE.locations)
        if inside and not inside_before:
            expected.append(k)
        inside_before = inside
    assert list(human_at_onsets(f, SCENE)) == expected
    assert len(expected) >= 4  # small shelf, table, big shelf, table again on the way back
    discs = human_obstacles(f, SCENE, HumanObstacles("placements"), 100)
    assert [d.name for d in discs] == [f"human@{k}" for k in expected]
    for d, k in zip(discs, expected):
        assert d.center == pytest.approx(tuple(f.positions[k])) and d.window is None and d.radius == 0.2


def test_current_moving_and_sampled_discs():
    f = walk(40)
    (current,) = human_obstacles(f, SCENE, HumanObstacles("current"), 100)
    assert current.center == pytest.approx(tuple(f.positions[0]))
    (moving,) = human_obstacles(f, SCENE, HumanObstacles("moving"), 100)
    assert moving.centers.shape == (101, 2) and moving.window == (0, 39)  # gone after the forecast's last step
    np.testing.assert_allclose(moving.centers[:40], f.positions)
    (short,) = human_obstacles(f, SCENE, HumanObstacles("moving"), 25)
    assert short.window is None and short.centers.shape == (26, 2)
    sampled = human_obstacles(f, SCENE, HumanObstacles("sampled", stride=10, half_window=4), 30)
    assert [d.window for d in sampled] == [(0, 4), (6, 14), (16, 24), (26, 30)]
    assert human_obstacles(HumanForecast(np.zeros((0, 2))), SCENE, HumanObstacles("current"), 10) == ()
    assert human_obstacles(f, SCENE, HumanObstacles("none"), 10) == ()
    with pytest.raises(ConfigError, match="kind"):
        HumanObstacles("everywhere")


def test_rank_order_breaks_ties_by_lexicographic_position():
    costs = [1.0, 1.0 + 1e-12, 0.5, 2.0, 0.5]
    lex = [3, 1, 4, 0, 2]
    # the two 0.5 (lex 4, 2) first, lex 2 before lex 4; then the near-tie at 1.0 (lex 3, 1) by lex; then 2.0
    assert rank_order(costs, lex, 1e-9) == [4, 2, 1, 0, 3]
    assert rank_order(costs, lex, 0.0) == [4, 2, 0, 1, 3]  # no tolerance: 1.0 < 1.0 + 1e-12
    assert rank_order([np.nan, 1.0], [0, 1], 1e-9) == [1, 0]  # a failed cost ranks last


def test_remaining_problem_from_the_elapsed_time_and_its_warm_start():
    task = make_task("t", DOMAIN, SCENE, {"cup_red": (-2.2, 0.45, 0.9)},
                     {("on", "cup_red", "big_shelf"), ("agent-free",)}, {("on", "cup_red", "table")},
                     HumanForecast(np.tile([3.0, -3.0], (100, 1))))
    config = PlannerConfig()
    phases = skeleton_phases(FETCH, config.durations)
    assert [(p.start, p.end) for p in phases] == [(0, 30), (30, 35), (35, 65), (65, 70)]
    assert remaining_phases(phases, 12) == (0, 12) and remaining_phases(phases, 32) == (1, 2)
    assert remaining_phases(phases, 70) == (4, 0)
    traj = np.stack([np.linspace(0, 7, 71), np.zeros(71)], axis=1)  # a previous solution from step 0
    previous = NLPSolution("p", "solved", True, 1.0, 0.0, traj, 10, 0.1)
    x0 = np.array([-1.0, 0.0])
    # mid-move: 12 steps done; the move now ends at step 18, its pick holds to 23
    p, rest = remaining_problem(task, phases, 12, x0, x0, task.human, DYNAMIC, config, previous, 12, "r")
    assert [q.action for q in rest] == [tuple(a) for a in FETCH] and p.T == 58
    assert [(w.t, w.last) for w in p.waypoints] == [(18, 23), (53, 58)]
    np.testing.assert_allclose(p.init, traj[13:71])  # init'[s - 1] = x_{s + tau}
    assert p.x0 == (-1.0, 0.0)
    assert [o.name for o in p.obstacles][-1] == "human@0" and len(p.obstacles) == len(SCENE.static_obstacles()) + 1
    # mid-pick: 2 of its 5 steps done; the hold continues from step 1 to 3, then move and place
    p, rest = remaining_problem(task, phases, 32, x0, x0, task.human, DYNAMIC, config, previous, 32, "r")
    assert [q.action for q in rest] == [tuple(a) for a in FETCH[1:]] and p.T == 38
    assert [(w.t, w.last) for w in p.waypoints] == [(1, 3), (33, 38)]
    np.testing.assert_allclose(p.init, traj[33:71])


def test_planning_state_counts_objects_the_human_carries_in_the_window_as_done():
    human = HumanForecast(np.tile([3.0, -3.0], (50, 1)), carries=(CarryInterval("jug", 30, 40),))
    init = {("on", "cup_red", "big_shelf"), ("on", "jug", "small_shelf"), ("agent-free",), ("agent-avoid-human",)}
    goal = {("on", "cup_red", "table"), ("on", "jug", "table"), ("agent-at", "table")}
    task = make_task("t", DOMAIN, SCENE, {"cup_red": (-2.2, 0.45, 0.9), "jug": (2.2, 0.6, 0.9)}, init, goal, human)
    xyz = {"cup_red": np.array([-2.2, 0.45, 0.9]), "jug": np.array([2.2, 0.6, 0.9])}
    robot = np.array([0.0, -1.5])
    whole = planning_state(task, robot, xyz, None, human, None)
    assert ("on", "jug", "table") in whole and ("on", "jug", "small_shelf") not in whole
    assert ("on", "cup_red", "big_shelf") in whole and ("agent-free",) in whole
    short = planning_state(task, robot, xyz, None, human, 20)  # the carry starts at step 30: outside
    assert ("on", "jug", "small_shelf") in short and ("on", "jug", "table") not in short
    carried = planning_state(task, robot, xyz, "jug", human, None)  # the robot holds it: not replaced
    assert ("agent-carry", "jug") in carried and not any(f[0] == "on" and f[1] == "jug" for f in carried)
    now = planning_state(task, robot, xyz, None, human.shifted(35), 1)  # carried right now
    assert ("human-carry", "jug") in now and ("on", "jug", "table") in now


TWO_INIT = {("on", "cup_red", "big_shelf"), ("on", "jug", "small_shelf"), ("agent-free",), ("agent-avoid-human",)}
TWO_GOAL = {("on", "cup_red", "table"), ("on", "jug", "table"), ("agent-at", "table")}


def _rank_round_moment(width: int):
    """A single-planning moment of a two-object task driven by hand (no solver): ``(moment, ranked, request)``.

    The ranking is answered so that the second skeleton ranks first; ``request`` is the first rank round.
    """
    from dataclasses import replace

    from lgpjax.lgp import SINGLE
    from lgpjax.lgp.dynamic import Run
    from lgpjax.lgp.moment import ROUND, Rank, Solve

    task = make_task("two", DOMAIN, SCENE, {"cup_red": (-2.2, 0.45, 0.9), "jug": (2.2, 0.6, 0.9)}, TWO_INIT, TWO_GOAL,
                     HumanForecast(np.tile([3.0, -3.0], (10, 1))))
    config = replace(PlannerConfig(), candidates_per_round=width)
    moment = Run(task, SINGLE, config).moment(lambda name: contextlib.nullcontext())
    rank = next(moment)
    assert isinstance(rank, Rank) and len(rank.problems) == 2
    request = moment.send((np.array([2.0, 1.0]), 0.0))
    assert isinstance(request, Solve) and request.stage == ROUND
    return moment, rank.problems, request


def _solution(feasible: bool, T: int = 140) -> NLPSolution:
    return NLPSolution("s", "solved" if feasible else "max_iter", feasible, 1.0, 0.0 if feasible else 0.004,
                       np.zeros((T + 1, 2)), 1, 0.1)


def _send(moment, answer):
    """The moment's next request, or its outcome once it returns."""
    try:
        return moment.send(answer)
    except StopIteration as stop:
        return stop.value


def test_rank_rounds_retry_a_failed_candidate_with_multi_start_before_taking_a_later_one():
    from lgpjax.lgp.moment import Outcome, Solve

    # width 2: the first-ranked fails, the second is feasible: the second is held, the first retried
    moment, ranked, request = _rank_round_moment(2)
    assert request.problems == (ranked[1], ranked[0]) and request.starts == 1
    retry = moment.send([_solution(False), _solution(True)])
    assert isinstance(retry, Solve) and retry.starts == 4 and retry.problems == (ranked[1],)  # four starts
    outcome = _send(moment, [_solution(True)])
    assert isinstance(outcome, Outcome) and outcome.taken[0]["rank"] == 0  # rank order wins
    # the same, but the retry fails too: the held second candidate is taken
    moment, ranked, request = _rank_round_moment(2)
    moment.send([_solution(False), _solution(True)])
    outcome = _send(moment, [_solution(False)])
    assert outcome.taken[0]["rank"] == 1 and outcome.nlp_events[-1]["nlps_solved"] == 3
    assert outcome.plan is not None and not outcome.give_up
    # width 1, everything fails: first, its retry, second, its retry, then no plan
    moment, ranked, request = _rank_round_moment(1)
    seen = []
    while isinstance(request, Solve):
        seen.append([(ranked.index(p), request.starts) for p in request.problems])
        request = _send(moment, [_solution(False)] * len(request.problems))
    assert seen == [[(1, 1)], [(1, 4)], [(0, 1)], [(0, 4)]]
    assert request.give_up and request.plan is None
    assert request.failure.startswith("no feasible skeleton among the 2 ranked")
