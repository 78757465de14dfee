"""JSONL problems / solutions of the ``lgpjax nlp solve`` contract: validation, round trips, atomic writes."""

from __future__ import annotations

import copy
import json
import math
import os

import numpy as np
import pytest

from lgpjax.errors import LgpjaxError
from lgpjax.nlp.instances import example_problems, mixed_batch_problems, single_benchmark_problem, skeleton_phases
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
from lgpjax.nlp.problem import NLPProblem, NLPSolution, Weights


def _record() -> dict:
    """A complete, valid input record (T = 4)."""
    return {
        "id": "p0",
        "dt": 0.1,
        "x0": [0.0, -1.5],
        "T": 4,
        "waypoints": [
            {"t": 2, "center": [0.0, 0.0], "radius": 1.0},
            {"t": 4, "center": [2.2, 0.6], "radius": 0.7},
        ],
        "obstacles": [{"center": [0.0, 0.0], "radius": 0.8}],
        "robot_radius": 0.1,
        "weights": {"acceleration": 20, "velocity": 0, "obstacle": 1000, "alpha": 7, "gamma": 60},
        "margin": 0.0,
        "init": None,
    }


def _write(tmp_path, lines: list[str], name: str = "problems.jsonl"):
    path = tmp_path / name
    path.write_text("".join(line + "\n" for line in lines), encoding="utf-8")
    return path


def _error_for(tmp_path, record_or_text, *, line_before: bool = True) -> str:
    """The message of the NLPInputError raised for a file whose line 2 is the bad record."""
    bad = record_or_text if isinstance(record_or_text, str) else json.dumps(record_or_text)
    good = dict(_record(), id="good")
    path = _write(tmp_path, [json.dumps(good), bad] if line_before else [bad])
    with pytest.raises(NLPInputError) as info:
        read_problems(path)
    assert isinstance(info.value, LgpjaxError)
    message = str(info.value)
    assert str(path) in message
    return message


def test_a_complete_record_parses_to_the_problem_it_describes(tmp_path):
    record = _record()
    record["init"] = [[0.1 * t, -1.5] for t in range(1, 5)]
    (problem,) = read_problems(_write(tmp_path, [json.dumps(record)]))
    assert problem.id == "p0" and problem.T == 4 and problem.x0 == (0.0, -1.5)
    assert [(w.t, w.center, w.radius) for w in problem.waypoints] == [(2, (0.0, 0.0), 1.0), (4, (2.2, 0.6), 0.7)]
    assert [(o.center, o.radius) for o in problem.obstacles] == [((0.0, 0.0), 0.8)]
    assert problem.weights == Weights(20.0, 0.0, 1000.0, 7.0, 60.0)
    np.testing.assert_array_equal(problem.init, np.array(record["init"]))


def test_missing_optional_keys_take_the_issue_defaults(tmp_path):
    record = {k: v for k, v in _record().items() if k in ("id", "x0", "T", "waypoints", "obstacles")}
    record["weights"] = {"obstacle": 50}
    (problem,) = read_problems(_write(tmp_path, [json.dumps(record)]))
    assert problem.dt == 0.1 and problem.robot_radius == 0.1 and problem.margin == 0.0 and problem.init is None
    assert problem.weights == Weights(acceleration=20.0, velocity=0.0, obstacle=50.0, alpha=7.0, gamma=60.0)


def test_blank_lines_are_skipped_and_line_numbers_count_them(tmp_path):
    bad = dict(_record(), id="b", T=0)
    path = _write(tmp_path, [json.dumps(_record()), "", "   ", json.dumps(bad)])
    with pytest.raises(NLPInputError, match=r":4: field 'T'"):
        read_problems(path)


def _mutated(**changes):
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


_DELETE = object()

BAD_RECORDS = {
    # missing required keys
    "missing id": (_mutated(id=_DELETE), "'id': missing required key"),
    "missing x0": (_mutated(x0=_DELETE), "'x0': missing required key"),
    "missing T": (_mutated(T=_DELETE), "'T': missing required key"),
    "missing waypoints": (_mutated(waypoints=_DELETE), "'waypoints': missing required key"),
    "missing obstacles": (_mutated(obstacles=_DELETE), "'obstacles': missing required key"),
    "missing waypoint radius": (_mutated(waypoints__0__radius=_DELETE), "'waypoints[0].radius': missing"),
    "missing obstacle center": (_mutated(obstacles__0__center=_DELETE), "'obstacles[0].center': missing"),
    # unknown (misspelt) keys
    "misspelt top-level key": (_mutated(robot_raduis=0.1), "'robot_raduis': unknown key (did you mean 'robot_radius'?)"),
    "misspelt weight": (_mutated(weights__obstacles=1.0), "'weights.obstacles': unknown key (did you mean 'obstacle'?)"),
    "unknown waypoint key": (_mutated(waypoints__1__time=3), "'waypoints[1].time': unknown key"),
    "unknown obstacle key": (_mutated(obstacles__0__r=1), "'obstacles[0].r': unknown key"),
    # wrong types
    "id not a string": (_mutated(id=3), "'id': must be a non-empty string, got the number 3"),
    "empty id": (_mutated(id=""), "'id': must be a non-empty string"),
    "T a float": (_mutated(T=4.0), "'T': must be an integer, got the number 4.0"),
    "T a string": (_mutated(T="4"), "'T': must be an integer, got the string \"4\""),
    "T a boolean": (_mutated(T=True), "'T': must be an integer, got the boolean true"),
    "x0 of three numbers": (_mutated(x0=[0, 0, 0]), "'x0': must be a list [x, y] of two numbers"),
    "x0 a string": (_mutated(x0="0,0"), "'x0': must be a list [x, y]"),
    "x0 with a string": (_mutated(x0=[0, "1"]), "'x0[1]': must be a number"),
    "dt a boolean": (_mutated(dt=False), "'dt': must be a number, got the boolean false"),
    "waypoints an object": (_mutated(waypoints={"t": 4}), "'waypoints': must be a non-empty list"),
    "waypoints empty": (_mutated(waypoints=[]), "'waypoints': must be a non-empty list"),
    "waypoint a list": (_mutated(waypoints__0=[2, [0, 0], 1.0]), "'waypoints[0]': must be a JSON object"),
    "waypoint t a float": (_mutated(waypoints__0__t=2.5), "'waypoints[0].t': must be an integer"),
    "obstacles null": (_mutated(obstacles=None), "'obstacles': must be a list"),
    "weights a list": (_mutated(weights=[20, 0]), "'weights': must be a JSON object"),
    "weight a string": (_mutated(weights__alpha="7"), "'weights.alpha': must be a number"),
    "init a number": (_mutated(init=3), "'init': must be null or a list of T = 4 points"),
    "record is a list": ([1, 2, 3], "must be a JSON object"),
    "record is a number": (7, "must be a JSON object"),
    # ranges
    "T zero": (_mutated(T=0), "'T': must be >= 1, got 0"),
    "T negative": (_mutated(T=-3), "'T': must be >= 1, got -3"),
    "waypoint t zero": (_mutated(waypoints__0__t=0), "'waypoints[0].t': must be in 1..T = 1..4, got 0"),
    "waypoint t beyond T": (_mutated(waypoints__1__t=5), "'waypoints[1].t': must be in 1..T = 1..4, got 5"),
    "waypoint times not increasing": (
        _mutated(waypoints__0__t=4), "'waypoints[1].t': waypoint times must increase strictly, got 4 after 4"
    ),
    "last waypoint before T": (_mutated(waypoints__1__t=3), "'waypoints[1].t': the last waypoint is the goal manifold"),
    "negative waypoint radius": (_mutated(waypoints__1__radius=-0.7), "'waypoints[1].radius': must be >= 0, got -0.7"),
    "negative obstacle radius": (_mutated(obstacles__0__radius=-1), "'obstacles[0].radius': must be >= 0, got -1"),
    "negative robot radius": (_mutated(robot_radius=-0.1), "'robot_radius': must be >= 0"),
    "zero dt": (_mutated(dt=0), "'dt': must be > 0, got 0"),
    "negative dt": (_mutated(dt=-0.1), "'dt': must be > 0"),
    "negative weight": (_mutated(weights__acceleration=-1), "'weights.acceleration': must be >= 0"),
    "zero gamma": (_mutated(weights__gamma=0), "'weights.gamma': must be > 0"),
    # init shape
    "init too short": (_mutated(init=[[0, 0]] * 3), "'init': must be null or a list of T = 4 points [x, y], got a list of 3 rows"),
    "init too long": (_mutated(init=[[0, 0]] * 5), "'init': must be null or a list of T = 4 points"),
    "init row of three": (_mutated(init=[[0, 0]] * 3 + [[0, 0, 0]]), "'init[3]': must be a list [x, y]"),
}


@pytest.mark.parametrize("case", sorted(BAD_RECORDS))
def test_every_bad_record_is_rejected_naming_line_and_field(tmp_path, case):
    record, expected = BAD_RECORDS[case]
    message = _error_for(tmp_path, record)
    assert ":2:" in message, message
    assert expected in message, message


NON_FINITE_TEXTS = {
    "NaN in x0": ('"x0": [0.0, -1.5]', '"x0": [NaN, -1.5]', "'x0[0]': must be a finite number, got nan"),
    "Infinity radius": ('"radius": 0.8', '"radius": Infinity', "'obstacles[0].radius': must be a finite number, got inf"),
    "-Infinity margin": ('"margin": 0.0', '"margin": -Infinity', "'margin': must be a finite number"),
    "overflowing float": ('"dt": 0.1', '"dt": 1e400', "'dt': must be a finite number"),
    "overflowing integer": ('"dt": 0.1', '"dt": ' + "9" * 400, "'dt': must be a finite number"),
    "NaN weight": ('"alpha": 7', '"alpha": NaN', "'weights.alpha': must be a finite number"),
    "NaN in init": ('"init": null', '"init": [[0, 0], [0, 0], [0, NaN], [0, 0]]', "'init[2][1]': must be a finite number"),
    "NaN waypoint center": ('"center": [2.2, 0.6]', '"center": [2.2, NaN]', "'waypoints[1].center[1]': must be a finite"),
}


@pytest.mark.parametrize("case", sorted(NON_FINITE_TEXTS))
def test_non_finite_numbers_are_rejected(tmp_path, case):
    old, new, expected = NON_FINITE_TEXTS[case]
    text = json.dumps(_record())
    assert old in text
    message = _error_for(tmp_path, text.replace(old, new, 1))
    assert ":2:" in message and expected in message, message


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
    message = _error_for(tmp_path, text)
    assert ":2:" in message and expected in message, message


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


def test_problems_round_trip_through_the_writer(tmp_path):
    problems = example_problems(4, seed=3)
    problems[1] = NLPProblem(**{**problems[1].__dict__, "init": np.linspace(0, 1, 2 * problems[1].T).reshape(-1, 2)})
    path = tmp_path / "out" / "problems.jsonl"
    path.parent.mkdir()
    write_problems(path, problems)
    again = read_problems(path)
    assert again == problems  # dataclass equality (init excluded from compare) ...
    np.testing.assert_array_equal(again[1].init, problems[1].init)  # ... so init checked here
    assert all(json.loads(line) == problem_to_json(p) for line, p in zip(path.read_text().splitlines(), problems))


def _solution(i: int, T: int = 3) -> NLPSolution:
    return NLPSolution(
        id=f"s{i}", status="solved", feasible=True, cost=1.5 + i, max_violation=1e-9,
        trajectory=np.arange(2 * (T + 1), dtype=float).reshape(T + 1, 2), iterations=np.int64(12), time_s=0.01,
    )


def test_solutions_are_written_with_exactly_the_contract_keys_in_order(tmp_path):
    path = tmp_path / "solutions.jsonl"
    bad = NLPSolution(
        id="nan", status="max_iter", feasible=False, cost=math.nan, max_violation=math.inf,
        trajectory=np.array([[0.0, 0.0], [np.nan, 1.0]]), iterations=3, time_s=0.2,
    )
    write_solutions(path, [_solution(0), bad, _solution(2)])
    lines = path.read_text().splitlines()
    assert len(lines) == 3
    records = [json.loads(line) for line in lines]  # strict JSON: no NaN / Infinity tokens
    assert all(list(r) == list(SOLUTION_KEYS) for r in records)
    assert [r["id"] for r in records] == ["s0", "nan", "s2"]
    assert records[0] == {
        "id": "s0", "status": "solved", "feasible": True, "cost": 1.5, "max_violation": 1e-9,
        "trajectory": [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0], [6.0, 7.0]], "iterations": 12, "time_s": 0.01,
    }
    assert records[1]["cost"] is None and records[1]["max_violation"] is None
    assert records[1]["trajectory"] == [[0.0, 0.0], [None, 1.0]]
    assert "NaN" not in path.read_text() and "Infinity" not in path.read_text()
    assert list(solution_to_json(_solution(5))) == list(SOLUTION_KEYS)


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
    problems = parse_problems(lines, source="memory")
    assert [p.id for p in problems] == ["p0", "second"]
    with pytest.raises(NLPInputError, match=r"^memory:1: field 'T'"):
        parse_problems([json.dumps(dict(_record(), T=-1))], source="memory")


# -- the shared instance generator (used by ``nlp example``, the tests and bench/nlp.py) --------


def test_skeleton_phases_alternate_and_stretch_to_the_requested_horizon():
    assert skeleton_phases(4) == [("move", 30), ("pick", 5), ("move", 30), ("place", 5)]
    phases = skeleton_phases(16, T=450)
    assert len(phases) == 16 and sum(s for _, s in phases) == 450
    assert [k for k, _ in phases[:4]] == ["move", "pick", "move", "place"]
    assert {s for k, s in phases if k != "move"} == {5} and {s for k, s in phases if k == "move"} == {51, 52}
    with pytest.raises(LgpjaxError, match="too short"):
        skeleton_phases(16, T=45)


def _check_instance(problem: NLPProblem) -> None:
    humans = [o for o in problem.obstacles if o.radius == 0.2]
    furniture = [o for o in problem.obstacles if o.radius != 0.2]
    assert len(furniture) == 5  # table, two shelves, two chairs
    for h in humans:  # humans stand clear of the furniture
        assert all(np.hypot(*np.subtract(h.center, f.center)) >= h.radius + f.radius for f in furniture)
    assert all(  # the start is clear of every obstacle
        np.hypot(*np.subtract(problem.x0, o.center)) > o.radius + problem.robot_radius for o in problem.obstacles
    )
    ts = [w.t for w in problem.waypoints]
    assert ts == sorted(set(ts)) and ts[-1] == problem.T
    assert all(w.radius in (1.0, 0.7, 0.8) for w in problem.waypoints)  # limit circles


def test_benchmark_instances_have_the_promised_shape():
    single = single_benchmark_problem()
    assert single.T == 450 and len(single.obstacles) == 8 and len(single.waypoints) == 9
    assert single.x0 == (0.0, -1.5)
    _check_instance(single)
    batch = mixed_batch_problems(16, seed=2)
    assert all(60 <= p.T <= 450 for p in batch) and len({p.T for p in batch}) > 8
    for p in batch + example_problems(6, seed=1):
        _check_instance(p)
    assert mixed_batch_problems(3, seed=2) == batch[:3]  # seeded: reproducible
