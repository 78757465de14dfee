"""The paper's table from the per-segment records (``segments.jsonl``).

Per mode, over the evaluated segments:

* **success rate**: runs that reached the goal without a collision or a timeout;
  ``success_rate_ignoring_collisions`` also counts runs whose only fault was a collision
  (the reference implementation does not check clearance against the true human);
* **symbolic plan time**: mean / std over every symbolic search of the mode (all
  segments pooled, the first search included);
* **task time reduction**: robot-assisted completion time / the human's original
  segment duration, both in 120 Hz frames (a planner step is 12 frames), over the
  successful runs;
* **path ratio**: this mode's executed path length / the reference mode's (single
  planning), over the segments where both succeed (1 for the reference mode itself);
* **replans**: symbolic searches per run (the first plan included), over the successful
  runs;
* **IoU as the reference computes it**: mean over every segment of the selected tasks
  *before* the carry-count filter of ``carries_kept / n`` (uncapped) with ``n`` the
  segment's carry count (the ground-truth human does ``carries_kept`` of them; for
  Experiment A, 3 / n); not a set IoU. ``iou_reference_capped`` (``min(carries_kept, n) /
  n``) is given beside it: the two differ only when some segment has fewer carries than
  the human keeps;
* **interference** (:mod:`lgpjax.lgp.record`): per run the minimum clearance to the true
  human, the steps within 0.5 m of it, and collisions during the robot's task vs after it
  finished; per mode their statistics and the runs with a collision in each part;
* ``ignoring_collisions``: success rate, task time reduction, path ratio and replans
  counted as the reference implementation does, without the clearance check against the
  true human (a run whose only fault was a collision counts as a success);
* **collisions**: runs with one, with the human / furniture, those where the robot stood
  (< 0.1 m/s) when the human first reached it, and how deep the overlaps were;
* **set IoU**: per evaluated run, ``|H ∩ O| / |H ∪ O|`` between the objects the
  human carries (``H``; with a predicted human, Experiment B, the objects the *predicted*
  human carries) and the task's objects (``O``);
* **prediction** (Experiment B runs only): how often the predicted task plan reaches the
  goal, the predicted-vs-actual pelvis error, the predicted human's objects (all / also
  carried by the actual human), the actual human's objects it missed, and how long each
  human is present.

Means and standard deviations are population statistics (``numpy.std``, ddof 0).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np

PAPER_EXPERIMENT_A: dict[str, dict[str, tuple[float, float] | float | None]] = {
    "single": {
        "success_rate": 0.841, "symbolic_plan_time": (0.032, 0.036), "task_time_reduction": (0.577, 0.107),
        "path_ratio": (1.0, 0.0), "replans": None, "iou_reference": (0.64, 0.30),
    },
    "dynamic": {
        "success_rate": 0.952, "symbolic_plan_time": (0.045, 0.053), "task_time_reduction": (0.683, 0.099),
        "path_ratio": (0.584, 0.148), "replans": (4.83, 2.21), "iou_reference": (0.64, 0.30),
    },
}
"""The paper's Experiment A (human ground truth, degraded): success, mean +- std of the rest."""

PAPER_EXPERIMENT_B: dict[str, dict[str, tuple[float, float] | float | None]] = {
    "single": {
        "success_rate": 0.912, "symbolic_plan_time": 0.0005, "task_time_reduction": 0.298,
        "path_ratio": (1.0, 0.0), "replans": None, "iou_set": (0.34, 0.13),
    },
    "dynamic": {
        "success_rate": 1.0, "symbolic_plan_time": 0.0006, "task_time_reduction": 0.300,
        "path_ratio": (0.626, 0.155), "replans": (3.0, 0.87), "iou_set": (0.34, 0.13),
    },
}
"""The paper's Experiment B (long-term prediction, 8 segments x 5 runs); its IoU is a set IoU
between the predicted human's objects and the task's; no spread is printed for the symbolic
time and the task time reduction."""


def _stats(values: Sequence[float]) -> dict:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"mean": None, "std": None, "n": 0}
    return {"mean": float(v.mean()), "std": float(v.std()), "n": int(v.size)}


def failure_kind(reason: str | None) -> str:
    """A short category of a failure reason (``collision``, ``timeout``, ...)."""
    if reason is None:
        return "none"
    for prefix, kind in (
        ("collision", "collision"), ("timeout", "timeout"), ("no feasible skeleton", "no feasible skeleton"),
        ("goal unreachable", "goal unreachable"), ("the plan ended", "plan ended without the goal"),
    ):
        if reason.startswith(prefix):
            return kind
    return "other"


def segment_key(record: dict) -> tuple:
    """The identity of a record's run: ``(recording, start, end)`` or its task name, then the
    prediction seed when the run has one (Experiment B: one run per segment and seed)."""
    seg = record.get("segment") or {}
    key = (seg["recording"], int(seg["start"]), int(seg["end"])) if "recording" in seg else (record["task"],)
    return key if seg.get("run_seed") is None else (*key, int(seg["run_seed"]))


def human_clearance(record: dict) -> float | None:
    """The smallest ``||x_t - p_t|| - r_h - rho`` over the steps with a human, from the record's paths."""
    robot = np.asarray(record.get("robot_path", []), float).reshape(-1, 2)
    human = np.asarray(record.get("human_path", []), float).reshape(-1, 2)
    n = min(len(robot), len(human))
    if n == 0:
        return None
    scene = record.get("scene", {})
    gap = np.linalg.norm(robot[:n] - human[:n], axis=1) - scene.get("human_radius", 0.2) - scene.get("robot_radius", 0.1)
    return float(gap.min())


def _succeeded(record: dict) -> bool:
    return bool(record["success"])


def _reached(record: dict) -> bool:
    """Success, or a run whose only fault was a collision (it reached the goal)."""
    return bool(record["success"]) or (bool(record.get("goal_reached")) and failure_kind(record["failure_reason"]) == "collision")


def _path_ratios(runs: dict[tuple, dict], reference: dict[tuple, dict], ok) -> list[float]:
    out = []
    for key, r in runs.items():
        base = reference.get(key)
        if base is not None and ok(r) and ok(base) and base["path_length"] > 0:
            out.append(r["path_length"] / base["path_length"])
    return out


def reference_iou(carry_counts: Sequence[int], carries_kept: int, *, capped: bool = False) -> dict:
    """Mean / std of ``carries_kept / n`` (``capped``: ``min(carries_kept, n) / n``) over segments with
    ``n >= 1`` carries (module docstring)."""
    return _stats([(min(carries_kept, n) if capped else carries_kept) / n for n in carry_counts if n >= 1])


def run_interference(record: dict) -> dict:
    """The record's interference numbers (computed from its paths and collisions for older records)."""
    if "interference" in record:
        return record["interference"]
    from lgpjax.lgp.record import interference

    scene = record.get("scene", {})
    return interference(np.asarray(record.get("robot_path", []), float).reshape(-1, 2),
                        np.asarray(record.get("human_path", []), float).reshape(-1, 2),
                        scene.get("human_radius", 0.2), scene.get("robot_radius", 0.1), record.get("collisions", []),
                        record.get("robot_done_step"))


def _interference_stats(runs: Sequence[dict]) -> dict:
    """Per-mode interference (module docstring)."""
    values = [run_interference(r) for r in runs]
    clear = [v["min_human_clearance"] for v in values if v["min_human_clearance"] is not None]
    return {
        "min_human_clearance": _stats(clear),
        "min_human_clearance_lowest": min(clear) if clear else None,
        "steps_near_human": _stats([v["steps_near_human"] for v in values]),
        "runs_with_collisions_during_task": sum(1 for v in values if v["collisions_during_task"] > 0),
        "runs_with_collisions_after_task": sum(1 for v in values if v["collisions_after_task"] > 0),
        "collisions_during_task": int(sum(v["collisions_during_task"] for v in values)),
        "collisions_after_task": int(sum(v["collisions_after_task"] for v in values)),
        "runs_with_human_collisions_during_task": sum(1 for v in values if v["human_collisions_during_task"] > 0),
        "runs_with_human_collisions_after_task": sum(1 for v in values if v["human_collisions_after_task"] > 0),
    }


def summarize(
    records: Sequence[dict],
    modes: Sequence[str],
    reference_mode: str,
    *,
    reference_carry_counts: Sequence[int] = (),
    carries_kept: int = 3,
) -> dict:
    """The per-mode table (module docstring) from the records of every (segment, mode) run."""
    by_mode: dict[str, dict[tuple, dict]] = {m: {} for m in modes}
    for r in records:
        if r["mode"] in by_mode:
            by_mode[r["mode"]][segment_key(r)] = r
    ref = by_mode.get(reference_mode, {})
    iou_ref = reference_iou(reference_carry_counts, carries_kept)
    iou_capped = reference_iou(reference_carry_counts, carries_kept, capped=True)
    out: dict = {}
    for mode in modes:
        runs = list(by_mode[mode].values())
        ok = [r for r in runs if r["success"]]
        only_collided = [r for r in runs if not r["success"] and r.get("goal_reached")
                         and failure_kind(r["failure_reason"]) == "collision"]
        ratios = _path_ratios(by_mode[mode], ref, _succeeded)
        loose = [r for r in runs if _reached(r)]
        loose_ratios = _path_ratios(by_mode[mode], ref, _reached)
        collided = [r for r in runs if r.get("n_collisions", 0) > 0]
        first_human = [next((c for c in r.get("collisions", []) if c["name"] == "human"), None) for r in collided]
        first_human = [c for c in first_human if c is not None]
        searches = [t for r in runs for t in r["symbolic_plan_times"]]
        nlp_events = [e for r in runs for e in r["nlp"]]
        out[mode] = {
            "n_segments": len(runs),
            "n_success": len(ok),
            "success_rate": len(ok) / len(runs) if runs else None,
            "success_rate_ignoring_collisions": (len(ok) + len(only_collided)) / len(runs) if runs else None,
            "runs_with_collisions": sum(1 for r in runs if r.get("n_collisions", 0) > 0),
            "symbolic_plan_time": _stats(searches),
            "task_time_reduction": _stats([r["task_time_reduction"] for r in ok]),
            "task_time_reduction_all_runs": _stats([r["task_time_reduction"] for r in runs]),
            "path_ratio": _stats(ratios),
            "path_length": _stats([r["path_length"] for r in ok]),
            "replans": _stats([r["n_replans"] for r in ok]),
            "replans_all_runs": _stats([r["n_replans"] for r in runs]),
            "ignoring_collisions": {
                "success_rate": len(loose) / len(runs) if runs else None,
                "task_time_reduction": _stats([r["task_time_reduction"] for r in loose]),
                "path_ratio": _stats(loose_ratios),
                "replans": _stats([r["n_replans"] for r in loose]),
            },
            "iou_reference": iou_ref,
            "iou_reference_capped": iou_capped,
            "interference": _interference_stats(runs),
            "iou_set": _stats([r["iou"] for r in runs]),
            "failure_reasons": dict(Counter(failure_kind(r["failure_reason"]) for r in runs if not r["success"])),
            "collisions": {
                "runs": len(collided),
                "with_human": len(first_human),
                "with_furniture_or_chairs": sum(1 for r in collided
                                                if any(c["name"] != "human" for c in r.get("collisions", []))),
                "robot_still_at_first_human_collision": sum(1 for c in first_human if c.get("robot_speed", 1) < 0.1),
                "first_human_collision_after_the_robot_finished": sum(
                    1 for r in collided for c in r.get("collisions", [])[:1]
                    if c["name"] == "human" and r.get("robot_done_step") is not None and c["step"] > r["robot_done_step"]),
                "first_human_collision_clearance": _stats([c["clearance"] for c in first_human]),
                "deepest_human_clearance": _stats([human_clearance(r) for r in collided]),
            },
            "searches": {
                "total": sum(len(r.get("searches", [])) for r in runs),
                "capped": sum(1 for r in runs for x in r.get("searches", []) if x["ranked"] < x["count"]),
                "largest_count": max((x["count"] for r in runs for x in r.get("searches", [])), default=0),
            },
            "nlp": {
                "planning_events": len(nlp_events),
                "nlps_solved": int(sum(e.get("nlps_solved", 0) for e in nlp_events)),
                "seconds": float(sum(e.get("seconds", 0.0) for e in nlp_events)),
            },
        }
        predicted = [r for r in runs if "prediction" in r]
        if predicted:
            out[mode]["prediction"] = _prediction_stats(predicted)
    return out


def _prediction_stats(runs: Sequence[dict]) -> dict:
    """The prediction part of the table (module docstring) over Experiment-B runs."""
    return {
        "plan_solved_rate": sum(1 for r in runs if r["prediction"]["solved"]) / len(runs),
        "position_error_mean_m": _stats([r["prediction_error_m"]["mean"] for r in runs]),
        "objects_predicted": _stats([len(r["predicted_human_objects"]) for r in runs]),
        "objects_right": _stats([len(r["prediction"]["objects_right"]) for r in runs]),
        "objects_missed": _stats([len(r["prediction"]["objects_missed"]) for r in runs]),
        "steps_predicted": _stats([r["prediction"]["n_steps"] for r in runs]),
        "steps_actual": _stats([r["human_end_step"] for r in runs]),
        "seconds": _stats([r["prediction"]["seconds"] for r in runs]),
    }
