"""JSONL input and output of the ``lgpjax nlp solve`` contract.

Input, one JSON object a line (blank lines are skipped)::

    {"id": str, "dt": 0.1, "x0": [x, y], "T": int,
     "waypoints": [{"t": int, "center": [x, y], "radius": r, "t_end": null or int}, ...],
     "obstacles": [{"center": [x, y], "radius": r, "window": null or [t_from, t_to], "name": null or str}
                   or {"centers": [[x, y] x (T + 1)], "radius": r, ...}, ...],
     "robot_radius": 0.1,
     "weights": {"acceleration": 20, "velocity": 0, "obstacle": 1000, "alpha": 7, "gamma": 60},
     "margin": 0.0, "init": null or [[x, y] x T], "x_prev": null or [x, y],
     "init_multipliers": null or {"equality": [T numbers], "inequality": [T numbers]}}

Required keys: ``id``, ``x0``, ``T``, ``waypoints`` (non-empty; each holds its equality at
steps ``t .. t_end`` (``t_end`` defaults to ``t``), inside ``1..T``, and the waypoints'
steps increase strictly without overlapping) and ``obstacles`` (may be empty; a static
disc has ``center``, a moving one ``centers``, one per step ``0..T``; ``window`` limits a
disc to the steps ``t_from..t_to``). The others take the defaults of
:mod:`lgpjax.nlp.problem`, also each missing key of ``weights``. Every error (malformed
JSON, a missing, unknown or duplicate key, a wrong type, a non-finite number, ``T``
outside ``1..MAX_STEPS``, more than ``MAX_OBSTACLES`` discs, a coordinate or length outside
``+-MAX_COORDINATE`` (1e6 m), a step outside ``1..T``, a negative radius, ``init`` of the
wrong shape, a duplicate id, an empty file, a line longer than ``MAX_LINE_BYTES``) raises :class:`NLPInputError` naming the
file, the line and the field.

Output, one line per problem in input order, with the keys
``id, status, feasible, cost, max_violation, trajectory, iterations, time_s, warnings,
multipliers`` (``multipliers`` is null from the IPOPT backend; non-finite floats are
written as ``null``, so every line is standard JSON). Files are written atomically: a
temporary file in the target directory is renamed over the target with
:func:`os.replace`, so an error never leaves a partial file.
"""

from __future__ import annotations

import difflib
import json
import math
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from lgpjax.errors import LgpjaxError
from lgpjax.nlp.problem import (
    MAX_COORDINATE,
    MAX_OBSTACLES,
    MAX_STEPS,
    Multipliers,
    NLPProblem,
    NLPSolution,
    Obstacle,
    Waypoint,
    Weights,
    format_number,
)

MAX_LINE_BYTES = 32 * 2**20
"""Longest input line accepted (32 MiB; a T = 450 problem with four moving discs takes about 80 kB).
Lines are read with this limit, so a file without line breaks (``/dev/zero``) is refused after
reading at most this much instead of filling memory."""


class NLPInputError(LgpjaxError):
    """A problems file (JSONL) is malformed or describes an invalid NLP."""


PROBLEM_KEYS: tuple[str, ...] = (
    "id", "dt", "x0", "T", "waypoints", "obstacles", "robot_radius", "weights", "margin", "init", "x_prev",
    "init_multipliers",
)
REQUIRED_PROBLEM_KEYS: tuple[str, ...] = ("id", "x0", "T", "waypoints", "obstacles")
WAYPOINT_KEYS: tuple[str, ...] = ("t", "center", "radius", "t_end")
REQUIRED_WAYPOINT_KEYS: tuple[str, ...] = ("t", "center", "radius")
OBSTACLE_KEYS: tuple[str, ...] = ("center", "centers", "radius", "window", "name")
WEIGHT_KEYS: tuple[str, ...] = ("acceleration", "velocity", "obstacle", "alpha", "gamma")
MULTIPLIER_KEYS: tuple[str, ...] = ("equality", "inequality")
SOLUTION_KEYS: tuple[str, ...] = (
    "id", "status", "feasible", "cost", "max_violation", "trajectory", "iterations", "time_s", "warnings",
    "multipliers",
)

_DEFAULTS = NLPProblem(id="", x0=(0.0, 0.0), T=1, waypoints=(), obstacles=())


class _DuplicateKey(Exception):
    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _pairs_without_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


class _Line:
    """Error context of one input line: ``fail(field, message)`` raises a located NLPInputError."""

    def __init__(self, path: str, number: int) -> None:
        self.path = path
        self.number = number

    def fail(self, field: str | None, message: str) -> NoReturn:
        where = f"{self.path}:{self.number}"
        raise NLPInputError(f"{where}: field '{field}': {message}" if field else f"{where}: {message}")

    # -- typed readers --------------------------------------------------------------------------

    def number_(self, value: Any, field: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(field, f"must be a number, got {_describe(value)}")
        try:
            x = float(value)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            self.fail(field, f"must be a finite number, got {format_number(x) if isinstance(value, float) else 'a huge integer'}")
        return x

    def coordinate(self, value: Any, field: str) -> float:
        x = self.number_(value, field)
        if abs(x) > MAX_COORDINATE:
            self.fail(field, f"must lie within +-{format_number(MAX_COORDINATE)} m, got {format_number(x)}")
        return x

    def bounded(self, value: Any, field: str, *, minimum: float, strict: bool = False,
                maximum: float | None = None) -> float:
        x = self.number_(value, field)
        if x < minimum or (strict and x == minimum):
            self.fail(field, f"must be {'>' if strict else '>='} {minimum:g}, got {format_number(x)}")
        if maximum is not None and x > maximum:
            self.fail(field, f"must be <= {format_number(maximum)}, got {format_number(x)}")
        return x

    def integer(self, value: Any, field: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(field, f"must be an integer, got {_describe(value)}")
        return int(value)

    def point(self, value: Any, field: str) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            self.fail(field, f"must be a list [x, y] of two numbers, got {_describe(value)}")
        return (self.coordinate(value[0], f"{field}[0]"), self.coordinate(value[1], f"{field}[1]"))

    def points(self, rows: list, field: str) -> np.ndarray:
        """``[len(rows), 2]`` float: every row checked as :meth:`point` (``field[t]`` names a bad one)."""
        if all(type(row) is list and len(row) == 2 and type(row[0]) in (int, float) and type(row[1]) in (int, float)
               for row in rows):  # the usual case: checked at once, without a call per number
            try:
                array = np.array(rows, dtype=float).reshape(len(rows), 2)
            except OverflowError:  # an integer too large for a float: the row by row path names it
                array = None
            if array is not None and np.all(np.abs(array) <= MAX_COORDINATE):  # False for NaN and inf too
                return array
        return np.array([self.point(row, f"{field}[{t}]") for t, row in enumerate(rows)], dtype=float).reshape(len(rows), 2)

    def object_(self, value: Any, field: str, known: Sequence[str], required: Sequence[str]) -> dict[str, Any]:
        if not isinstance(value, dict):
            self.fail(field, f"must be a JSON object, got {_describe(value)}")
        for key in value:
            if key not in known:
                close = difflib.get_close_matches(key, known, n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                name = f"{field}.{key}" if field else key
                self.fail(name, f"unknown key{hint}; known keys: {', '.join(known)}")
        for key in required:
            if key not in value:
                self.fail(f"{field}.{key}" if field else key, "missing required key")
        return value


def _describe(value: Any) -> str:
    """A short description of a JSON value for messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"the boolean {json.dumps(value)}"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return f"the string {json.dumps(text)}"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, list):
        return f"a list of {len(value)} items"
    return "an object"


def _parse_problem(obj: Any, line: _Line) -> NLPProblem:
    """Validate one decoded JSON object and build the :class:`NLPProblem`."""
    obj = line.object_(obj, "", PROBLEM_KEYS, REQUIRED_PROBLEM_KEYS)
    problem_id = obj["id"]
    if not isinstance(problem_id, str) or not problem_id:
        line.fail("id", f"must be a non-empty string, got {_describe(problem_id)}")
    T = line.integer(obj["T"], "T")
    if not 1 <= T <= MAX_STEPS:
        line.fail("T", f"must be in 1..{MAX_STEPS} (the size limit of one NLP), got {T}")
    x0 = line.point(obj["x0"], "x0")
    dt = line.bounded(obj.get("dt", _DEFAULTS.dt), "dt", minimum=0.0, strict=True)
    robot_radius = line.bounded(obj.get("robot_radius", _DEFAULTS.robot_radius), "robot_radius", minimum=0.0,
                                maximum=MAX_COORDINATE)
    margin = line.coordinate(obj.get("margin", _DEFAULTS.margin), "margin")

    raw_weights = obj.get("weights", {})
    line.object_(raw_weights, "weights", WEIGHT_KEYS, ())
    default_weights = Weights()
    weight_values = {}
    for key in WEIGHT_KEYS:
        field = f"weights.{key}"
        value = raw_weights.get(key, getattr(default_weights, key))
        weight_values[key] = line.bounded(value, field, minimum=0.0, strict=key == "gamma")
    weights = Weights(**weight_values)

    raw_waypoints = obj["waypoints"]
    if not isinstance(raw_waypoints, list) or not raw_waypoints:
        line.fail("waypoints", f"must be a non-empty list of waypoint objects, got {_describe(raw_waypoints)}")
    waypoints = []
    last_step = 0
    for k, raw in enumerate(raw_waypoints):
        field = f"waypoints[{k}]"
        line.object_(raw, field, WAYPOINT_KEYS, REQUIRED_WAYPOINT_KEYS)
        t = line.integer(raw["t"], f"{field}.t")
        if not 1 <= t <= T:
            line.fail(f"{field}.t", f"must be in 1..T = 1..{T}, got {t}")
        if t <= last_step:
            line.fail(f"{field}.t", f"waypoint steps must increase strictly without overlap, got {t} after {last_step}")
        t_end = raw.get("t_end")
        if t_end is not None:
            t_end = line.integer(t_end, f"{field}.t_end")
            if not t <= t_end <= T:
                line.fail(f"{field}.t_end", f"must be in t..T = {t}..{T} (or null), got {t_end}")
        center = line.point(raw["center"], f"{field}.center")
        radius = line.bounded(raw["radius"], f"{field}.radius", minimum=0.0, maximum=MAX_COORDINATE)
        waypoints.append(Waypoint(t, center, radius, t_end))
        last_step = t if t_end is None else t_end

    raw_obstacles = obj["obstacles"]
    if not isinstance(raw_obstacles, list):
        line.fail("obstacles", f"must be a list of obstacle objects, got {_describe(raw_obstacles)}")
    if len(raw_obstacles) > MAX_OBSTACLES:
        line.fail("obstacles", f"{len(raw_obstacles)} discs, more than the limit of {MAX_OBSTACLES} per problem")
    obstacles = []
    for i, raw in enumerate(raw_obstacles):
        field = f"obstacles[{i}]"
        line.object_(raw, field, OBSTACLE_KEYS, ("radius",))
        radius = line.bounded(raw["radius"], f"{field}.radius", minimum=0.0, maximum=MAX_COORDINATE)
        window = raw.get("window")
        if window is not None:
            if not isinstance(window, list) or len(window) != 2:
                line.fail(f"{field}.window", f"must be null or [t_from, t_to], got {_describe(window)}")
            window = (line.integer(window[0], f"{field}.window[0]"), line.integer(window[1], f"{field}.window[1]"))
            if not 0 <= window[0] <= window[1]:
                line.fail(f"{field}.window", f"must satisfy 0 <= t_from <= t_to, got {list(window)}")
        name = raw.get("name")
        if name is not None and not isinstance(name, str):
            line.fail(f"{field}.name", f"must be null or a string, got {_describe(name)}")
        has_center, has_centers = raw.get("center") is not None, raw.get("centers") is not None
        if has_center == has_centers:
            line.fail(field, "needs exactly one of 'center' (a static disc) and 'centers' (a moving disc)")
        if has_center:
            obstacles.append(Obstacle(line.point(raw["center"], f"{field}.center"), radius, window, None, name))
        else:
            centers = raw["centers"]
            if not isinstance(centers, list) or len(centers) != T + 1:
                size = f"a list of {len(centers)} rows" if isinstance(centers, list) else _describe(centers)
                line.fail(f"{field}.centers", f"must be a list of T + 1 = {T + 1} points [x, y] (steps 0..T), got {size}")
            path = line.points(centers, f"{field}.centers")
            obstacles.append(Obstacle.moving(path, radius, window=window, name=name))

    init = None
    raw_init = obj.get("init")
    if raw_init is not None:
        if not isinstance(raw_init, list) or len(raw_init) != T:
            size = f"a list of {len(raw_init)} rows" if isinstance(raw_init, list) else _describe(raw_init)
            line.fail("init", f"must be null or a list of T = {T} points [x, y], got {size}")
        init = line.points(raw_init, "init")
    x_prev = None if obj.get("x_prev") is None else line.point(obj["x_prev"], "x_prev")
    init_multipliers = None
    raw_mult = obj.get("init_multipliers")
    if raw_mult is not None:
        line.object_(raw_mult, "init_multipliers", MULTIPLIER_KEYS, MULTIPLIER_KEYS)
        values = {}
        for key in MULTIPLIER_KEYS:
            field = f"init_multipliers.{key}"
            row = raw_mult[key]
            if not isinstance(row, list) or len(row) != T:
                size = f"a list of {len(row)} numbers" if isinstance(row, list) else _describe(row)
                line.fail(field, f"must be a list of T = {T} numbers, got {size}")
            values[key] = np.array([line.number_(v, f"{field}[{t}]") for t, v in enumerate(row)], dtype=float)
        if np.any(values["inequality"] < 0):
            line.fail("init_multipliers.inequality", "must be >= 0 (inequality multipliers)")
        init_multipliers = Multipliers(values["equality"], values["inequality"])

    return NLPProblem(
        id=problem_id,
        x0=x0,
        T=T,
        waypoints=tuple(waypoints),
        obstacles=tuple(obstacles),
        dt=dt,
        robot_radius=robot_radius,
        weights=weights,
        margin=margin,
        init=init,
        init_multipliers=init_multipliers,
        x_prev=x_prev,
    )


def iter_parse_problems(lines: Iterable[tuple[int, str]], source: str = "<input>") -> Iterator[NLPProblem]:
    """Parse numbered JSONL lines ``(number, text)`` one by one into validated problems (duplicate ids refused).

    Only the ids seen so far are kept, so a file of any length is parsed in bounded memory.
    """
    first_line_of: dict[str, int] = {}
    for number, text in lines:
        if not text.strip():
            continue
        line = _Line(source, number)
        try:
            obj = json.loads(text, object_pairs_hook=_pairs_without_duplicates)
        except _DuplicateKey as error:
            line.fail(error.key, "duplicate key in the JSON object")
        except json.JSONDecodeError as error:
            line.fail(None, f"malformed JSON at column {error.colno}: {error.msg}")
        except RecursionError:
            line.fail(None, "malformed JSON: nesting too deep")
        problem = _parse_problem(obj, line)
        if problem.id in first_line_of:
            line.fail("id", f"duplicate id {problem.id!r} (first used on line {first_line_of[problem.id]})")
        first_line_of[problem.id] = number
        yield problem


def parse_problems(lines: Iterable[str], source: str = "<input>") -> list[NLPProblem]:
    """Parse JSONL ``lines`` (``source`` names the file in messages) into validated problems."""
    problems = list(iter_parse_problems(enumerate(lines, start=1), source))
    if not problems:
        raise NLPInputError(f"{source}: no problems: the file is empty (expected one JSON object a line)")
    return problems


def _read_lines(source: str, max_line_bytes: int) -> Iterator[tuple[int, str]]:
    """``(number, text)`` of every line of ``source``, each read with the limit ``max_line_bytes``."""
    try:
        handle = open(source, "rb")
    except FileNotFoundError:
        raise NLPInputError(f"{source}: no such file") from None
    except IsADirectoryError:
        raise NLPInputError(f"{source}: is a directory, expected a JSONL file") from None
    except OSError as error:
        raise NLPInputError(f"{source}: cannot read: {error.strerror}") from None
    with handle:
        number = 0
        while True:
            try:
                data = handle.readline(max_line_bytes + 1)
            except IsADirectoryError:
                raise NLPInputError(f"{source}: is a directory, expected a JSONL file") from None
            except OSError as error:
                raise NLPInputError(f"{source}: cannot read: {error.strerror}") from None
            if not data:
                return
            number += 1
            if len(data) > max_line_bytes and not data.endswith(b"\n"):
                raise NLPInputError(f"{source}:{number}: line longer than the limit of "
                                    f"{max_line_bytes // 2**20} MiB (MAX_LINE_BYTES): not a problems file?")
            try:
                text = data.decode("utf-8")
            except UnicodeDecodeError as error:
                raise NLPInputError(f"{source}:{number}: not UTF-8 text ({error.reason})") from None
            yield number, text


def iter_problems(path: str | os.PathLike[str], max_line_bytes: int = MAX_LINE_BYTES) -> Iterator[NLPProblem]:
    """The validated problems of a JSONL file, one at a time (bounded memory); raises :class:`NLPInputError`
    on the first defect, and on a file that holds no problem (once it is exhausted)."""
    source = os.fspath(path)
    empty = True
    for problem in iter_parse_problems(_read_lines(source, max_line_bytes), source):
        empty = False
        yield problem
    if empty:
        raise NLPInputError(f"{source}: no problems: the file is empty (expected one JSON object a line)")


def read_problems(path: str | os.PathLike[str], max_line_bytes: int = MAX_LINE_BYTES) -> list[NLPProblem]:
    """Read and validate a JSONL problems file; raises :class:`NLPInputError` on any defect."""
    return list(iter_problems(path, max_line_bytes))


# -- output --------------------------------------------------------------------------------------


def _finite_or_none(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def solution_to_json(solution: NLPSolution) -> dict[str, Any]:
    """The output record of one solution, with exactly :data:`SOLUTION_KEYS` in contract order."""
    trajectory = np.asarray(solution.trajectory, dtype=float)
    record = {
        "id": solution.id,
        "status": solution.status,
        "feasible": bool(solution.feasible),
        "cost": _finite_or_none(solution.cost),
        "max_violation": _finite_or_none(solution.max_violation),
        "trajectory": [[_finite_or_none(v) for v in row] for row in trajectory.reshape(-1, 2)],
        "iterations": int(solution.iterations),
        "time_s": _finite_or_none(solution.time_s),
        "warnings": list(solution.warnings),
        "multipliers": None if solution.multipliers is None else {
            "equality": [_finite_or_none(v) for v in np.asarray(solution.multipliers.equality, float)],
            "inequality": [_finite_or_none(v) for v in np.asarray(solution.multipliers.inequality, float)],
        },
    }
    assert tuple(record) == SOLUTION_KEYS
    return record


def _obstacle_to_json(o: Obstacle) -> dict[str, Any]:
    record: dict[str, Any] = {}
    if o.centers is None:
        record["center"] = [float(o.center[0]), float(o.center[1])]
    else:
        record["centers"] = np.asarray(o.centers, dtype=float).tolist()
    record["radius"] = float(o.radius)
    record["window"] = None if o.window is None else [int(o.window[0]), int(o.window[1])]
    record["name"] = o.name
    return record


def problem_to_json(problem: NLPProblem) -> dict[str, Any]:
    """The input record of ``problem`` with every key written out (defaults included)."""
    w = problem.weights
    m = problem.init_multipliers
    return {
        "id": problem.id,
        "dt": float(problem.dt),
        "x0": [float(problem.x0[0]), float(problem.x0[1])],
        "T": int(problem.T),
        "waypoints": [
            {"t": int(wp.t), "center": [float(wp.center[0]), float(wp.center[1])], "radius": float(wp.radius),
             "t_end": None if wp.t_end is None else int(wp.t_end)}
            for wp in problem.waypoints
        ],
        "obstacles": [_obstacle_to_json(o) for o in problem.obstacles],
        "robot_radius": float(problem.robot_radius),
        "weights": {key: float(getattr(w, key)) for key in WEIGHT_KEYS},
        "margin": float(problem.margin),
        "init": None if problem.init is None else np.asarray(problem.init, dtype=float).tolist(),
        "x_prev": None if problem.x_prev is None else [float(problem.x_prev[0]), float(problem.x_prev[1])],
        "init_multipliers": None if m is None else {
            "equality": np.asarray(m.equality, float).tolist(), "inequality": np.asarray(m.inequality, float).tolist()},
    }


def check_output_path(path: str | os.PathLike[str]) -> None:
    """Fail early (before a long solve) when ``path`` cannot be written: missing directory, a directory."""
    target = Path(path)
    if target.is_dir():
        raise NLPInputError(f"{target}: output path is a directory")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise NLPInputError(f"{target}: output directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise NLPInputError(f"{target}: output directory {parent} is not writable")


def write_jsonl_atomic(path: str | os.PathLike[str], records: Iterable[dict[str, Any]]) -> None:
    """Write one compact JSON object a line to ``path`` atomically (:func:`lgpjax.fileio.atomic_write_text`).

    An existing file keeps its permission bits, a new one gets the umask's; on any error the
    temporary file is removed and ``path`` is left as it was.
    """
    from lgpjax.fileio import atomic_write_text

    check_output_path(path)
    atomic_write_text(path, (json.dumps(r, allow_nan=False, separators=(",", ":")) + "\n" for r in records))


def write_solutions(path: str | os.PathLike[str], solutions: Sequence[NLPSolution]) -> None:
    """Write ``solutions`` (in the given order) as the contract's JSONL, atomically."""
    write_jsonl_atomic(path, [solution_to_json(s) for s in solutions])


def write_problems(path: str | os.PathLike[str], problems: Sequence[NLPProblem]) -> None:
    """Write ``problems`` as a JSONL problems file (readable by :func:`read_problems`), atomically."""
    write_jsonl_atomic(path, [problem_to_json(p) for p in problems])


__all__ = [
    "NLPInputError",
    "OBSTACLE_KEYS",
    "PROBLEM_KEYS",
    "REQUIRED_PROBLEM_KEYS",
    "SOLUTION_KEYS",
    "WAYPOINT_KEYS",
    "WEIGHT_KEYS",
    "MAX_LINE_BYTES",
    "check_output_path",
    "iter_problems",
    "parse_problems",
    "problem_to_json",
    "read_problems",
    "solution_to_json",
    "write_jsonl_atomic",
    "write_problems",
    "write_solutions",
]
