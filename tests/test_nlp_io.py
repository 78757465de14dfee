"""JSONL problems / solutions of the ``lgpjax nlp solve`` contract: validation, round trips, atomic writes.

Also the same validation for problems built in code (``build_batch``), and the size limit
checked before anything is allocated.
"""

from __future__ import annotations

import copy
import json
import math
import os
import tracemalloc
from dataclasses import replace

import numpy as np
import pytest

from lgpjax.errors import LgpjaxError
from lgpjax.lgp import instances
from lgpjax.nlp import Multipliers, NLPProblem, NLPSolution, Obstacle, ProblemError, Waypoint, Weights, build_batch
from lgpjax.nlp.io import (
    SOLUTION_KEYS,
    NLPInputError,
    parse_problems,
    problem_to_json,
    read_problems,
    solution_to_json,
    write_jsonl_atomic,
    write_problems,
    write_solutions,
)
from lgpjax.nlp.problem import MAX_STEPS


def _record() -> dict:
    """A complete, valid input record (T = 6) using every key: a hold, a window, a moving disc, x_prev, init."""
    return {
        "id": "p0",
        "dt": 0.1,
        "x0": [0.0, -1.5],
        "T": 6,
        "waypoints": [
            {"t": 2, "center": [0.0, 0.0], "radius": 1.0, "t_end": 3},
            {"t": 6, "center": [2.2, 0.6], "radius": 0.7, "t_end": None},
        ],
        "obstacles": [
            {"center": [0.0, 0.0], "radius": 0.8, "window": None, "name": "table"},
            {"center": [1.0, -1.0], "radius": 0.2, "window": [1, 4], "name": "human0"},
            {"centers": [[1.5, 0.1 * t] for t in range(7)], "radius": 0.2, "window": None, "name": "walker"},
        ],
        "robot_radius": 0.1,
        "weights": {"acceleration": 20, "velocity": 0, "obstacle": 1000, "alpha": 7, "gamma": 60},
        "margin": 0.0,
        "init": None,
        "x_prev": [0.0, -1.55],
        "init_multipliers": {"equality": [0, 1.5, -2, 0, 0, 3], "inequality": [0, 0, 0.5, 0, 0, 0]},
    }


def _write(tmp_path, lines: list[str], name: str = "problems.jsonl"):
    path = tmp_path / name
    path.write_text("".join(line + "\n" for line in lines), encoding="utf-8")
    return path


def _error_for(tmp_path, record_or_text) -> str:
    """The message of the NLPInputError raised for a file whose line 2 is the bad record."""
    bad = record_or_text if isinstance(record_or_text, str) else json.dumps(record_or_text)
    good = dict(_record(), id="good")
    path = _write(tmp_path, [json.dumps(good), bad])
    with pytest.raises(NLPInputError) as info:
        read_problems(path)
    assert isinstance(info.value, LgpjaxError)
    message = str(info.value)
    assert message.startswith(f"{path}:2:"), message
    assert "\n" not in message
    return message


def test_a_complete_record_parses_to_the_problem_it_describes(tmp_path):
    record = _record()
    record["init"] = [[0.1 * t, -1.5] for t in range(1, 7)]
    (p,) = read_problems(_write(tmp_path, [json.dumps(record)]))
    assert p.id == "p0" and p.T == 6 and p.x0 == (0.0, -1.5) and p.x_prev == (0.0, -1.55)
    assert [(w.t, w.t_end, w.center, w.radius) for w in p.waypoints] == [(2, 3, (0.0, 0.0), 1.0), (6, None, (2.2, 0.6), 0.7)]
    table, human, walker = p.obstacles
    assert (table.center, table.radius, table.window, table.name, table.centers) == ((0.0, 0.0), 0.8, None, "table", None)
    assert (human.center, human.window, human.name) == ((1.0, -1.0), (1, 4), "human0")
    assert walker.center is None and walker.name == "walker"
    np.testing.assert_array_equal(walker.centers, np.array(record["obstacles"][2]["centers"]))
    assert p.weights == Weights(20.0, 0.0, 1000.0, 7.0, 60.0)
    np.testing.assert_array_equal(p.init, np.array(record["init"]))
    np.testing.assert_array_equal(p.init_multipliers.equality, [0, 1.5, -2, 0, 0, 3])
    np.testing.assert_array_equal(p.init_multipliers.inequality, [0, 0, 0.5, 0, 0, 0])


def test_missing_optional_keys_take_the_defaults(tmp_path):
    record = {k: v for k, v in _record().items() if k in ("id", "x0", "T", "waypoints", "obstacles")}
    record["weights"] = {"obstacle": 50}
    record["waypoints"] = [{k: v for k, v in w.items() if k != "t_end"} for w in record["waypoints"]]
    record["obstacles"] = [{"center": [0.0, 0.0], "radius": 0.8}]
    (p,) = read_problems(_write(tmp_path, [json.dumps(record)]))
    assert p.dt == 0.1 and p.robot_radius == 0.1 and p.margin == 0.0 and p.init is None
    assert p.x_prev is None and p.init_multipliers is None
    assert [w.t_end for w in p.waypoints] == [None, None]
    assert p.obstacles == (Obstacle((0.0, 0.0), 0.8),)
    assert p.weights == Weights(acceleration=20.0, velocity=0.0, obstacle=50.0, alpha=7.0, gamma=60.0)


def test_blank_lines_are_skipped_and_line_numbers_count_them(tmp_path):
    bad = dict(_record(), id="b", T=0)
    path = _write(tmp_path, [json.dumps(_record()), "", "   ", json.dumps(bad)])
    with pytest.raises(NLPInputError, match=r":4: field 'T'"):
        read_problems(path)


_DELETE = object()


def _mutated(**changes):
    """``_record()`` with ``a__0__b=value`` meaning ``record["a"][0]["b"] = value`` (``_DELETE`` removes the key)."""
    record = _record()
    for dotted, value in changes.items():
        target = record
        keys = dotted.split("__")
        for key in keys[:-1]:
            target = target[int(key)] if isinstance(target, list) else target[key]
        last = keys[-1]
        if value is _DELETE:
            del target[last]
        elif isinstance(target, list):
            target[int(last)] = value
        else:
            target[last] = value
    return record


BAD_RECORDS = {
    # missing required keys
    "missing id": (_mutated(id=_DELETE), "field 'id': missing required key"),
    "missing x0": (_mutated(x0=_DELETE), "field 'x0': missing required key"),
    "missing T": (_mutated(T=_DELETE), "field 'T': missing required key"),
    "missing waypoints": (_mutated(waypoints=_DELETE), "field 'waypoints': missing required key"),
    "missing obstacles": (_mutated(obstacles=_DELETE), "field 'obstacles': missing required key"),
    "missing waypoint radius": (_mutated(waypoints__0__radius=_DELETE), "field 'waypoints[0].radius': missing"),
    "missing obstacle radius": (_mutated(obstacles__1__radius=_DELETE), "field 'obstacles[1].radius': missing"),
    "obstacle without center or centers": (
        _mutated(obstacles__0__center=_DELETE), "field 'obstacles[0]': needs exactly one of 'center'"),
    "obstacle with center and centers": (
        _mutated(obstacles__2__center=[1.0, 1.0]), "field 'obstacles[2]': needs exactly one of 'center'"),
    "missing multiplier row": (
        _mutated(init_multipliers__inequality=_DELETE), "field 'init_multipliers.inequality': missing required key"),
    # unknown (misspelt) keys
    "misspelt top-level key": (_mutated(robot_raduis=0.1), "'robot_raduis': unknown key (did you mean 'robot_radius'?)"),
    "misspelt weight": (_mutated(weights__obstacles=1.0), "'weights.obstacles': unknown key (did you mean 'obstacle'?)"),
    "misspelt t_end": (_mutated(waypoints__0__tend=3), "'waypoints[0].tend': unknown key (did you mean 't_end'?)"),
    "misspelt window": (_mutated(obstacles__1__windows=[1, 2]), "'obstacles[1].windows': unknown key (did you mean 'window'?)"),
    "unknown multiplier key": (_mutated(init_multipliers__eq=[0] * 6), "'init_multipliers.eq': unknown key"),
    # wrong types
    "id not a string": (_mutated(id=3), "field 'id': must be a non-empty string, got the number 3"),
    "empty id": (_mutated(id=""), "field 'id': must be a non-empty string"),
    "T a float": (_mutated(T=6.0), "field 'T': must be an integer, got the number 6.0"),
    "T a string": (_mutated(T="6"), "field 'T': must be an integer, got the string \"6\""),
    "T a boolean": (_mutated(T=True), "field 'T': must be an integer, got the boolean true"),
    "x0 of three numbers": (_mutated(x0=[0, 0, 0]), "field 'x0': must be a list [x, y] of two numbers"),
    "x0 with a string": (_mutated(x0=[0, "1"]), "field 'x0[1]': must be a number"),
    "x_prev of one number": (_mutated(x_prev=[0.0]), "field 'x_prev': must be a list [x, y] of two numbers"),
    "dt a boolean": (_mutated(dt=False), "field 'dt': must be a number, got the boolean false"),
    "waypoints empty": (_mutated(waypoints=[]), "field 'waypoints': must be a non-empty list"),
    "waypoint a list": (_mutated(waypoints__0=[2, [0, 0], 1.0]), "field 'waypoints[0]': must be a JSON object"),
    "t_end a float": (_mutated(waypoints__0__t_end=3.0), "field 'waypoints[0].t_end': must be an integer"),
    "window a number": (_mutated(obstacles__1__window=3), "field 'obstacles[1].window': must be null or [t_from, t_to]"),
    "window of three": (_mutated(obstacles__1__window=[1, 2, 3]), "field 'obstacles[1].window': must be null or [t_from, t_to]"),
    "window of floats": (_mutated(obstacles__1__window=[1.0, 2]), "field 'obstacles[1].window[0]': must be an integer"),
    "name a number": (_mutated(obstacles__1__name=7), "field 'obstacles[1].name': must be null or a string"),
    "centers a point": (_mutated(obstacles__2__centers=[1.0, 2.0]), "field 'obstacles[2].centers': must be a list of T + 1 = 7"),
    "centers row of three": (
        _mutated(obstacles__2__centers=[[0, 0]] * 6 + [[0, 0, 0]]), "field 'obstacles[2].centers[6]': must be a list [x, y]"),
    "multipliers a list": (_mutated(init_multipliers=[0] * 6), "field 'init_multipliers': must be a JSON object"),
    "weights a list": (_mutated(weights=[20, 0]), "field 'weights': must be a JSON object"),
    "init a number": (_mutated(init=3), "field 'init': must be null or a list of T = 6 points"),
    "record is a list": ([1, 2, 3], "must be a JSON object"),
    # ranges and layout
    "T zero": (_mutated(T=0), f"field 'T': must be in 1..{MAX_STEPS}"),
    "T above MAX_STEPS": (_mutated(T=MAX_STEPS + 1), f"field 'T': must be in 1..{MAX_STEPS} (the size limit of one NLP), got {MAX_STEPS + 1}"),
    "waypoint t zero": (_mutated(waypoints__0__t=0), "field 'waypoints[0].t': must be in 1..T = 1..6, got 0"),
    "waypoint t beyond T": (_mutated(waypoints__1__t=7), "field 'waypoints[1].t': must be in 1..T = 1..6, got 7"),
    "t_end before t": (_mutated(waypoints__0__t_end=1), "field 'waypoints[0].t_end': must be in t..T = 2..6 (or null), got 1"),
    "t_end beyond T": (_mutated(waypoints__1__t_end=7), "field 'waypoints[1].t_end': must be in t..T = 6..6 (or null), got 7"),
    "overlapping holds": (
        _mutated(waypoints__1__t=3), "field 'waypoints[1].t': waypoint steps must increase strictly without overlap, got 3 after 3"),
    "waypoints out of order": (
        _mutated(waypoints__0__t=6, waypoints__0__t_end=None, waypoints__1__t=2),
        "field 'waypoints[1].t': waypoint steps must increase strictly"),
    "window reversed": (_mutated(obstacles__1__window=[4, 1]), "field 'obstacles[1].window': must satisfy 0 <= t_from <= t_to, got [4, 1]"),
    "window negative": (_mutated(obstacles__1__window=[-1, 3]), "field 'obstacles[1].window': must satisfy 0 <= t_from"),
    "centers too short": (
        _mutated(obstacles__2__centers=[[0, 0]] * 6), "field 'obstacles[2].centers': must be a list of T + 1 = 7 points [x, y] (steps 0..T), got a list of 6 rows"),
    "centers too long": (_mutated(obstacles__2__centers=[[0, 0]] * 8), "field 'obstacles[2].centers': must be a list of T + 1 = 7"),
    "negative inequality multiplier": (
        _mutated(init_multipliers__inequality=[0, 0, -0.5, 0, 0, 0]), "field 'init_multipliers.inequality': must be >= 0"),
    "multiplier row too short": (
        _mutated(init_multipliers__equality=[0] * 5), "field 'init_multipliers.equality': must be a list of T = 6 numbers, got a list of 5"),
    "negative waypoint radius": (_mutated(waypoints__1__radius=-0.7), "field 'waypoints[1].radius': must be >= 0, got -0.7"),
    "negative obstacle radius": (_mutated(obstacles__2__radius=-1), "field 'obstacles[2].radius': must be >= 0, got -1"),
    "negative robot radius": (_mutated(robot_radius=-0.1), "field 'robot_radius': must be >= 0"),
    "zero dt": (_mutated(dt=0), "field 'dt': must be > 0, got 0"),
    "negative weight": (_mutated(weights__acceleration=-1), "field 'weights.acceleration': must be >= 0"),
    "zero gamma": (_mutated(weights__gamma=0), "field 'weights.gamma': must be > 0"),
    "init too short": (_mutated(init=[[0, 0]] * 5), "field 'init': must be null or a list of T = 6 points [x, y], got a list of 5 rows"),
    "init row of three": (_mutated(init=[[0, 0]] * 5 + [[0, 0, 0]]), "field 'init[5]': must be a list [x, y]"),
    # rows of points are checked at once; a bad one still names its row and coordinate
    "init with a string": (_mutated(init=[[0, 0]] * 5 + [[0, "1"]]), "field 'init[5][1]': must be a number, got the string"),
    "init with a boolean": (_mutated(init=[[0, 0]] * 4 + [[True, 0], [0, 0]]),
                            "field 'init[4][0]': must be a number, got the boolean true"),
    "init with a huge integer": (_mutated(init=[[0, 0]] * 5 + [[0, 10 ** 400]]),
                                 "field 'init[5][1]': must be a finite number, got a huge integer"),
    "centers beyond the coordinate limit": (
        _mutated(obstacles__2__centers=[[0, 0]] * 6 + [[2e6, 0]]), "field 'obstacles[2].centers[6][0]': must lie within +-1e+06 m"),
    "centers row a number": (_mutated(obstacles__2__centers=[[0, 0]] * 3 + [5] + [[0, 0]] * 3),
                             "field 'obstacles[2].centers[3]': must be a list [x, y] of two numbers, got the number 5"),
}


@pytest.mark.parametrize("case", sorted(BAD_RECORDS))
def test_every_bad_record_is_rejected_naming_line_and_field(tmp_path, case):
    record, expected = BAD_RECORDS[case]
    message = _error_for(tmp_path, record)
    assert expected in message, message


NON_FINITE_TEXTS = {
    "NaN in x0": ('"x0": [0.0, -1.5]', '"x0": [NaN, -1.5]', "'x0[0]': must be a finite number, got nan"),
    "Infinity radius": ('"radius": 0.8', '"radius": Infinity', "'obstacles[0].radius': must be a finite number, got inf"),
    "-Infinity margin": ('"margin": 0.0', '"margin": -Infinity', "'margin': must be a finite number"),
    "overflowing float": ('"dt": 0.1', '"dt": 1e400', "'dt': must be a finite number"),
    "overflowing integer": ('"dt": 0.1', '"dt": ' + "9" * 400, "'dt': must be a finite number"),
    "NaN in x_prev": ('"x_prev": [0.0, -1.55]', '"x_prev": [0.0, NaN]', "'x_prev[1]': must be a finite number"),
    "NaN in centers": ('[1.5, 0.2]', '[1.5, NaN]', "'obstacles[2].centers[2][1]': must be a finite number"),
    "NaN multiplier": ('"equality": [0, 1.5', '"equality": [NaN, 1.5', "'init_multipliers.equality[0]': must be a finite"),
}


@pytest.mark.parametrize("case", sorted(NON_FINITE_TEXTS))
def test_non_finite_numbers_are_rejected(tmp_path, case):
    old, new, expected = NON_FINITE_TEXTS[case]
    text = json.dumps(_record())
    assert old in text
    message = _error_for(tmp_path, text.replace(old, new, 1))
    assert expected in message, message


@pytest.mark.parametrize(
    "text, expected",
    [
        ('{"id": "a", "T": 4', "malformed JSON at column"),
        ("not json at all", "malformed JSON at column 1"),
        ('{"id": "a"} {"id": "b"}', "malformed JSON"),
        ('{"id": "a", "id": "b"}', "field 'id': duplicate key in the JSON object"),
        ("[" * 100000, "malformed JSON"),
    ],
)
def test_malformed_json_is_rejected_with_its_line(tmp_path, text, expected):
    assert expected in _error_for(tmp_path, text)


def _peak_bytes(fn) -> int:
    tracemalloc.start()
    try:
        fn()
    except LgpjaxError:
        pass
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def test_a_huge_horizon_is_refused_before_any_allocation(tmp_path):
    record = dict(_record(), T=10**12)
    record["init"] = [[0, 0]] * 3  # would be checked against T only later
    message = _error_for(tmp_path, record)
    assert f"field 'T': must be in 1..{MAX_STEPS}" in message and "1000000000000" in message
    assert _peak_bytes(lambda: parse_problems([json.dumps(record)])) < 2_000_000
    huge = NLPProblem("huge", (0.0, 0.0), 10**12, (Waypoint(1, (1.0, 0.0), 0.5),), ())
    with pytest.raises(ProblemError, match=r"'huge': T must be an integer in 1\.\.20000"):
        build_batch([huge])
    assert _peak_bytes(lambda: build_batch([huge])) < 2_000_000


def test_duplicate_ids_name_both_lines(tmp_path):
    path = _write(tmp_path, [json.dumps(_record()), json.dumps(dict(_record(), id="q")), json.dumps(_record())])
    with pytest.raises(NLPInputError, match=r":3: field 'id': duplicate id 'p0' \(first used on line 1\)"):
        read_problems(path)


@pytest.mark.parametrize("content", ["", "\n\n  \n"])
def test_an_empty_file_is_an_error(tmp_path, content):
    path = tmp_path / "empty.jsonl"
    path.write_text(content)
    with pytest.raises(NLPInputError, match="empty.jsonl: no problems"):
        read_problems(path)


def test_unreadable_files_are_input_errors(tmp_path):
    with pytest.raises(NLPInputError, match="no such file"):
        read_problems(tmp_path / "missing.jsonl")
    with pytest.raises(NLPInputError, match="is a directory"):
        read_problems(tmp_path)
    path = tmp_path / "latin1.jsonl"
    path.write_bytes(json.dumps(_record()).encode() + b"\n" + b'{"id": "\xe9"}\n')
    with pytest.raises(NLPInputError, match=r"latin1.jsonl:2: not UTF-8"):
        read_problems(path)


def _assert_same_problem(a: NLPProblem, b: NLPProblem) -> None:
    """Equal including the fields dataclass equality skips (init, init_multipliers, moving centres)."""
    assert a == b
    assert problem_to_json(a) == problem_to_json(b)
    for x, y in ((a.init, b.init), (None if a.init_multipliers is None else a.init_multipliers.equality,
                                    None if b.init_multipliers is None else b.init_multipliers.equality)):
        assert (x is None) == (y is None)
        if x is not None:
            np.testing.assert_array_equal(x, y)
    for oa, ob in zip(a.obstacles, b.obstacles):
        assert (oa.centers is None) == (ob.centers is None)
        if oa.centers is not None:
            np.testing.assert_array_equal(oa.centers, ob.centers)


def test_problems_with_every_new_key_round_trip_through_the_writer(tmp_path):
    rng = np.random.default_rng(3)
    problems = [instances.random_instance(rng, n_objects=1, humans=kinds, final_move=True, problem_id=f"i{k}")
                for k, kinds in enumerate([("static", "window"), ("moving",), ("window", "moving", "static")])]
    (hand,) = parse_problems([json.dumps(_record())])
    T = problems[1].T
    problems[1] = replace(problems[1], x_prev=(0.01, -1.49), init_multipliers=Multipliers(
        rng.normal(size=T), rng.uniform(0, 2, T)))
    problems.append(hand)
    assert any(w.t_end is not None for p in problems for w in p.waypoints)
    assert {("moving" if o.centers is not None else "window" if o.window else "static")
            for p in problems for o in p.obstacles} == {"static", "window", "moving"}
    path = tmp_path / "out" / "problems.jsonl"
    path.parent.mkdir()
    write_problems(path, problems)
    again = read_problems(path)
    for a, b in zip(problems, again):
        _assert_same_problem(a, b)
    np.testing.assert_array_equal(again[1].init_multipliers.inequality, problems[1].init_multipliers.inequality)
    assert [json.loads(line) for line in path.read_text().splitlines()] == [problem_to_json(p) for p in problems]
    assert problem_to_json(hand) == _record()  # every key written out, in the documented form


def _solution(i: int, T: int = 3, **changes) -> NLPSolution:
    base = dict(
        id=f"s{i}", status="solved", feasible=True, cost=1.5 + i, max_violation=1e-9,
        trajectory=np.arange(2 * (T + 1), dtype=float).reshape(T + 1, 2), iterations=np.int64(12), time_s=0.01,
    )
    base.update(changes)
    return NLPSolution(**base)


def test_solutions_are_written_with_exactly_the_contract_keys_in_order(tmp_path):
    path = tmp_path / "solutions.jsonl"
    bad = _solution(1, id="nan", status="max_iter", feasible=False, cost=math.nan, max_violation=math.inf,
                    trajectory=np.array([[0.0, 0.0], [np.nan, 1.0]]))
    warm = _solution(2, warnings=("x0 lies inside obstacles[0]", "second note"),
                     multipliers=Multipliers(np.array([0.0, 2.5, -1.0]), np.array([0.0, 0.0, 4.0])))
    write_solutions(path, [_solution(0), bad, warm])
    lines = path.read_text().splitlines()
    records = [json.loads(line) for line in lines]  # strict JSON: no NaN / Infinity tokens
    assert all(list(r) == list(SOLUTION_KEYS) for r in records)
    assert list(SOLUTION_KEYS)[-2:] == ["warnings", "multipliers"]
    assert records[0] == {
        "id": "s0", "status": "solved", "feasible": True, "cost": 1.5, "max_violation": 1e-9,
        "trajectory": [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0], [6.0, 7.0]], "iterations": 12, "time_s": 0.01,
        "warnings": [], "multipliers": None,
    }
    assert records[1]["cost"] is None and records[1]["max_violation"] is None
    assert records[1]["trajectory"] == [[0.0, 0.0], [None, 1.0]]
    assert records[2]["warnings"] == ["x0 lies inside obstacles[0]", "second note"]
    assert records[2]["multipliers"] == {"equality": [0.0, 2.5, -1.0], "inequality": [0.0, 0.0, 4.0]}
    assert "NaN" not in path.read_text() and "Infinity" not in path.read_text()
    assert solution_to_json(warm) == records[2]


def test_solution_multipliers_feed_the_next_problem(tmp_path):
    """A solution's multipliers, written as ``init_multipliers`` of the next problem, read back unchanged."""
    record = _record()
    m = _solution(0, T=6, multipliers=Multipliers(np.linspace(-1, 1, 6), np.linspace(0, 2, 6)))
    record["init_multipliers"] = solution_to_json(m)["multipliers"]
    (p,) = parse_problems([json.dumps(record)])
    np.testing.assert_allclose(p.init_multipliers.equality, np.linspace(-1, 1, 6), rtol=1e-15)
    np.testing.assert_allclose(p.init_multipliers.inequality, np.linspace(0, 2, 6), rtol=1e-15)


def test_a_failed_write_leaves_no_partial_file_and_keeps_the_old_one(tmp_path):
    path = tmp_path / "solutions.jsonl"

    def records():
        yield {"id": "first"}
        raise RuntimeError("solver exploded mid-write")

    with pytest.raises(RuntimeError):
        write_jsonl_atomic(path, records())
    assert os.listdir(tmp_path) == []  # neither the target nor the temporary file
    path.write_text("previous complete output\n")
    with pytest.raises(RuntimeError):
        write_jsonl_atomic(path, records())
    assert path.read_text() == "previous complete output\n"
    assert os.listdir(tmp_path) == ["solutions.jsonl"]


def test_output_paths_that_cannot_be_written_are_input_errors(tmp_path):
    with pytest.raises(NLPInputError, match="does not exist"):
        write_solutions(tmp_path / "no" / "such" / "dir.jsonl", [_solution(0)])
    with pytest.raises(NLPInputError, match="is a directory"):
        write_solutions(tmp_path, [_solution(0)])


def test_parse_problems_accepts_any_line_iterable():
    lines = [json.dumps(_record()), json.dumps(dict(copy.deepcopy(_record()), id="second"))]
    assert [p.id for p in parse_problems(lines, source="memory")] == ["p0", "second"]
    with pytest.raises(NLPInputError, match=r"^memory:1: field 'T'"):
        parse_problems([json.dumps(dict(_record(), T=-1))], source="memory")


# -- the same checks for problems built in code (the solver validates before padding) ----------


def _code_problem(**changes) -> NLPProblem:
    (p,) = parse_problems([json.dumps(_record())])
    return replace(p, **changes)


BAD_PROBLEMS = {
    "overlapping holds": (dict(waypoints=(Waypoint(2, (0.0, 0.0), 1.0, 4), Waypoint(4, (1.0, 0.0), 0.5))),
                          "waypoints[1] and waypoints[0] both constrain step 4"),
    "t_end before t": (dict(waypoints=(Waypoint(3, (0.0, 0.0), 1.0, 2),)), "waypoints[0].t_end must be an integer in 3..6"),
    "window reversed": (dict(obstacles=(Obstacle((0.0, 0.0), 0.5, window=(4, 2)),)),
                        "obstacles[0].window must be two integers 0 <= t_from <= t_to"),
    "centers of the wrong length": (dict(obstacles=(Obstacle.moving(np.zeros((6, 2)), 0.2),)),
                                    "obstacles[0].centers must have shape [T + 1, 2] = [7, 2]"),
    "center and centers": (dict(obstacles=(Obstacle((0.0, 0.0), 0.2, None, np.zeros((7, 2))),)),
                           "obstacles[0] has both center and centers"),
    "no center": (dict(obstacles=(Obstacle(None, 0.2),)), "obstacles[0] needs a center or centers"),
    "T above MAX_STEPS": (dict(T=MAX_STEPS + 1), f"T must be an integer in 1..{MAX_STEPS}"),
    "negative inequality multipliers": (dict(init_multipliers=Multipliers(np.zeros(6), -np.ones(6))),
                                        "init_multipliers.inequality must be >= 0"),
    "multipliers of the wrong length": (dict(init_multipliers=Multipliers(np.zeros(5), np.zeros(6))),
                                        "init_multipliers.equality must have shape [T] = [6]"),
    "x_prev not finite": (dict(x_prev=(0.0, math.nan)), "x_prev must be finite"),
    "no waypoint": (dict(waypoints=()), "needs at least one waypoint"),
    "no smoothing weight": (dict(weights=Weights(acceleration=0.0, velocity=0.0)), "weights.acceleration or weights.velocity"),
}


@pytest.mark.parametrize("case", sorted(BAD_PROBLEMS))
def test_bad_problems_built_in_code_are_problem_errors_naming_id_and_field(case):
    changes, expected = BAD_PROBLEMS[case]
    with pytest.raises(ProblemError) as info:
        build_batch([_code_problem(), _code_problem(id="bad", **changes)])
    assert "problem 'bad'" in str(info.value) and expected in str(info.value), str(info.value)
