"""The runs of an evaluation as the viewer page needs them (:mod:`lgpjax.eval.viewer`).

:func:`read_results` reads ``DIR/segments.jsonl`` (read only), :func:`page_data` turns its
records into the JSON the page embeds: per run the recorded paths, plans, planning events,
collisions, picks and places, and the table's metrics (:func:`run_metrics`). The
interference numbers are the record's ``interference`` where it has them, else computed
here from its paths and collisions (older records):

* clearance to the human ``c_t = ||x_t - p_t|| - rho - r_h`` at the steps ``t`` with a
  human (``x_t`` robot, ``p_t`` human, ``rho`` and ``r_h`` their radii); the run's
  minimum ``min_t c_t`` and the number of steps with ``c_t < 0.5`` m;
* collisions with the human while the robot's task runs (``step <= robot_done_step``;
  every one when the robot never finished) and after it.

Coordinates are rounded to 1 mm; a scene and a human path shared by several runs are
stored once.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lgpjax.errors import LgpjaxError
from lgpjax.eval.metrics import failure_kind, segment_key
from lgpjax.eval.records import SEGMENTS_FILE, check_record

NEAR_HUMAN_M = 0.5
"""A step counts as near the human when the clearance to it is below this (m)."""


class ViewerError(LgpjaxError):
    """The evaluation directory cannot be shown (the message names the file and line)."""


# ---------------------------------------------------------------------------------------------- reading

def read_results(directory: str | Path) -> list[dict]:
    """The records of ``directory/segments.jsonl``, read only (the file is never changed).

    A last line without a newline that is not JSON is a run still being written: it is left
    out with a note on stderr. Any other damaged line is an error naming the file and line.
    """
    directory = Path(directory)
    if not directory.exists():
        raise ViewerError(f"{directory}: no such directory (expected an `lgpjax eval --out` directory)")
    if not directory.is_dir():
        raise ViewerError(f"{directory}: not a directory (expected an `lgpjax eval --out` directory)")
    path = directory / SEGMENTS_FILE
    if not path.is_file():
        raise ViewerError(f"{directory}: no {SEGMENTS_FILE} (not an evaluation output directory, or no run finished yet)")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise ViewerError(f"{path}: not UTF-8 text (byte {error.start})") from None
    except OSError as error:
        raise ViewerError(f"{path}: cannot be read ({error.strerror})") from None
    lines = text.split("\n")
    records: list[dict] = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as error:
            if number == len(lines) and not text.endswith("\n"):
                print(f"lgpjax view: note: {path}:{number}: an unfinished last line is left out", file=sys.stderr)
                break
            raise ViewerError(f"{path}:{number}: not a JSON record ({error.msg} at column {error.colno})") from None
        check_record(record, f"{path}:{number}")  # the fields the summary reads, typed as lgpjax eval writes them
        problem = _record_problem(record)
        if problem:
            raise ViewerError(f"{path}:{number}: not a segment record ({problem})")
        records.append(record)
    if not records:
        raise ViewerError(f"{path}: no finished run in the file")
    return records


def _record_problem(record) -> str | None:
    """Why ``record`` cannot be drawn, or None."""
    if not isinstance(record, dict):
        return f"a JSON {type(record).__name__}, expected an object"
    for key in ("segment", "task", "mode", "success", "robot_path", "scene"):
        if key not in record:
            return f"missing field {key!r}"
    if not isinstance(record["mode"], str) or not isinstance(record["task"], str):
        return "'mode' and 'task' must be strings"
    for key in ("robot_path", "human_path"):
        if _points(record.get(key, [])) is None:
            return f"{key!r} must be a list of [x, y] points"
    scene = record["scene"]
    if not isinstance(scene, dict) or not isinstance(scene.get("obstacles", []), list):
        return "'scene' must be an object with a list of obstacles"
    return None


def _points(value) -> np.ndarray | None:
    """``[n, 2]`` floats (non-finite entries as NaN), or None when ``value`` is not a list of pairs."""
    if not isinstance(value, list):
        return None
    try:
        out = np.asarray([[_num(p[0]), _num(p[1])] for p in value], dtype=float).reshape(-1, 2)
    except (TypeError, IndexError, KeyError, ValueError):
        return None
    return out


def _num(value) -> float:
    if isinstance(value, (bool, str)) or value is None:
        raise TypeError
    return float(value)


# ---------------------------------------------------------------------------------------------- metrics

def human_clearances(record: dict) -> np.ndarray:
    """``c_t = ||x_t - p_t|| - rho - r_h`` at the steps with both a robot and a human position (module docstring)."""
    robot = _points(record.get("robot_path", []))
    human = _points(record.get("human_path", []))
    if robot is None or human is None:
        return np.zeros((0,))
    n = min(len(robot), len(human))
    scene = record.get("scene") or {}
    radii = float(scene.get("robot_radius", 0.1)) + float(scene.get("human_radius", 0.2))
    return np.linalg.norm(robot[:n] - human[:n], axis=1) - radii


def _first(record: dict, *paths: tuple[str, ...]):
    """The first of the nested fields ``paths`` present in ``record`` (a number), or None."""
    for path in paths:
        value = record
        for key in path:
            value = value.get(key) if isinstance(value, dict) else None
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return value
    return None


def run_metrics(record: dict) -> dict:
    """The table's numbers of one run: recorded values where the record has them, else computed (module docstring)."""
    gaps = human_clearances(record)
    finite = gaps[np.isfinite(gaps)]
    min_clear = _first(record, ("interference", "min_human_clearance"), ("min_clearance", "human"))
    if min_clear is None and finite.size:
        min_clear = float(finite.min())
    near = _first(record, ("interference", "steps_near_human"))
    if near is None:
        near = int(np.sum(finite < NEAR_HUMAN_M))
    collisions = [c for c in record.get("collisions") or [] if isinstance(c, dict)]
    during = _first(record, ("interference", "human_collisions_during_task"))
    after = _first(record, ("interference", "human_collisions_after_task"))
    if during is None or after is None:  # from the record's (first 20) collisions
        done = record.get("robot_done_step")
        steps = [int(c["step"]) for c in collisions if c.get("name") == "human" and _is_int(c.get("step"))]
        during = sum(1 for t in steps if not _is_int(done) or t <= done)
        after = len(steps) - during
    reason = record.get("failure_reason")
    kind = record.get("failure_kind") if isinstance(record.get("failure_kind"), str) else failure_kind(
        reason if isinstance(reason, str) or reason is None else str(reason))
    if kind == "collision" and collisions:
        kind = "collision: human" if any(c.get("name") == "human" for c in collisions) else "collision: furniture"
    if record.get("success"):
        kind = "none"
    return {
        "failure_kind": kind,
        "min_clearance_human": _finite(min_clear, 3),
        "steps_near_human": near,
        "collisions": int(record.get("n_collisions", len(collisions))),
        "human_collision_steps_during": during,
        "human_collision_steps_after": after,
        "replans": record.get("n_replans"),
        "task_time_reduction": _finite(record.get("task_time_reduction"), 3),
        "path_length": _finite(record.get("path_length"), 2),
        "completion_steps": record.get("completion_steps"),
    }


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _finite(value, digits: int):
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        return None
    return round(float(value), digits)


# ---------------------------------------------------------------------------------------------- page data

def _xy(points: np.ndarray) -> list:
    """Rounded to 1 mm; a non-finite point becomes null."""
    out = []
    for x, y in np.round(points, 3).tolist():
        out.append([x, y] if math.isfinite(x) and math.isfinite(y) else None)
    return out


def _clean(value):
    """``value`` as strict JSON (NaN / inf -> null), recursively."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def _segment_label(record: dict) -> str:
    seg = record.get("segment") or {}
    if isinstance(seg, dict) and "recording" in seg:
        label = f"{seg['recording']} {seg.get('start')}-{seg.get('end')}"
        return label if seg.get("run_seed") is None else f"{label} seed {seg['run_seed']}"
    return str(record.get("task"))


def _segment_id(record: dict) -> str:
    try:
        return json.dumps(list(segment_key(record)))
    except (KeyError, TypeError, ValueError):
        return json.dumps([record.get("task")])


def _plans(record: dict) -> list[dict]:
    out = []
    for p in record.get("plans") or []:
        if not isinstance(p, dict) or not _is_int(p.get("step")):
            continue
        x = _points(p.get("x", p.get("trajectory", [])))
        out.append({"step": p["step"], "skeleton": [" ".join(map(str, a)) for a in p.get("skeleton") or []],
                    "cost": _finite(p.get("cost"), 3), "rank": p.get("rank"),
                    "x": _xy(x) if x is not None else []})
    return out


def _planning_events(record: dict) -> list[dict]:
    """Every planning moment's NLP event: kind, step, feasible, NLPs solved, and a re-solved trajectory if recorded."""
    out = []
    for e in record.get("nlp") or []:
        if not isinstance(e, dict) or not _is_int(e.get("step")):
            continue
        item = {"kind": str(e.get("kind")), "step": e["step"], "feasible": bool(e.get("feasible")),
                "nlps": e.get("nlps_solved"), "length": e.get("skeleton_length")}
        x = _points(e.get("x", []))
        if x is not None and len(x):
            item["x"] = _xy(x)
        out.append(item)
    return out


def _objects(record: dict) -> dict:
    out = {}
    for name, pts in (record.get("object_paths") or {}).items():
        if isinstance(pts, list):
            out[str(name)] = [[int(p[0]), round(float(p[1]), 3), round(float(p[2]), 3)] for p in pts
                              if isinstance(p, list) and len(p) >= 3 and all(isinstance(v, (int, float)) for v in p[:3])]
    return out


def _scene(record: dict) -> dict:
    scene = record.get("scene") or {}
    return _clean({
        "obstacles": [{"name": o.get("name"), "center": list(o.get("center", [0, 0]))[:2], "radius": o.get("radius")}
                      for o in scene.get("obstacles", []) if isinstance(o, dict)],
        "locations": [{"name": loc.get("name"), "center": list(loc.get("center", [0, 0]))[:2],
                       "obstacle_radius": loc.get("obstacle_radius"), "area_radius": loc.get("area_radius"),
                       "limit_radius": loc.get("limit_radius")}
                      for loc in scene.get("locations", []) if isinstance(loc, dict)],
        "robot_radius": scene.get("robot_radius", 0.1), "human_radius": scene.get("human_radius", 0.2),
    })


class _Pool:
    """Equal values stored once; :meth:`index` gives a value's position."""

    def __init__(self) -> None:
        self.items: list = []
        self._seen: dict[str, int] = {}

    def index(self, value) -> int:
        key = json.dumps(value, sort_keys=True)
        if key not in self._seen:
            self._seen[key] = len(self.items)
            self.items.append(value)
        return self._seen[key]


def page_data(records: Sequence[dict], title: str = "") -> dict:
    """The JSON the page embeds: one entry per run (in file order), scenes and human paths pooled.

    A record whose fields have unexpected types is a :class:`ViewerError` naming the run.
    """
    scenes, humans = _Pool(), _Pool()
    runs = []
    for i, r in enumerate(records):
        try:
            runs.append(_run_data(i, r, scenes, humans))
        except (TypeError, ValueError, KeyError, IndexError, AttributeError) as error:
            raise ViewerError(f"run {i + 1} ({r.get('task')!s:.60} {r.get('mode')!s:.20}): a field of an unexpected "
                              f"form ({type(error).__name__}: {str(error)[:120]})") from None
    return {"title": title, "near_human_m": NEAR_HUMAN_M, "runs": runs, "scenes": scenes.items,
            "human_paths": humans.items}


def _run_data(i: int, r: dict, scenes: _Pool, humans: _Pool) -> dict:
    """One run's entry of :func:`page_data`."""
    robot = _points(r.get("robot_path", []))
    human = _points(r.get("human_path", []))
    predicted = _points(r.get("predicted_human_path", []))
    return _clean({
        "id": i,
        "segment": _segment_label(r),
        "segment_id": _segment_id(r),
        "task": r.get("task"),
        "mode": r.get("mode"),
        "success": bool(r.get("success")),
        "dt": _finite(r.get("dt"), 6) or 0.1,  # planner step (s); records without one are 10 Hz
        "failure_reason": None if r.get("failure_reason") is None else str(r.get("failure_reason")),
        "metrics": run_metrics(r),
        "robot": _xy(robot if robot is not None else np.zeros((0, 2))),
        "human": humans.index(_xy(human if human is not None else np.zeros((0, 2)))),
        "predicted": _xy(predicted) if predicted is not None and len(predicted) else None,
        "objects": _objects(r),
        "plans": _plans(r),
        "planning": _planning_events(r),
        "collisions": [{"step": c["step"], "name": str(c.get("name")), "clearance": _finite(c.get("clearance"), 4)}
                       for c in r.get("collisions") or [] if isinstance(c, dict) and _is_int(c.get("step"))],
        "events": [{"step": e["step"], "action": " ".join(map(str, e.get("action") or [])),
                    "done": bool(e.get("done")), "why": None if e.get("why") is None else str(e.get("why"))}
                   for e in r.get("events") or [] if isinstance(e, dict) and _is_int(e.get("step"))],
        "robot_done_step": r.get("robot_done_step") if _is_int(r.get("robot_done_step")) else None,
        "human_end_step": r.get("human_end_step") if _is_int(r.get("human_end_step")) else None,
        "scene": scenes.index(_scene(r)),
    })
