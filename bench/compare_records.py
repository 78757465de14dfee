"""Compare two ``segments.jsonl`` files run by run: outcomes equal, robot paths within a tolerance.

    python bench/compare_records.py BEFORE/segments.jsonl AFTER/segments.jsonl [--tol 1e-6]

A run is matched by its segment and mode. Equal means: success, failure reason, goal
reached, collision count, searches (replans) and the skeletons taken are the same, and
the robot paths have the same length with ``max |x_before - x_after| <= tol`` (m; the
records round positions to 1e-4 m, so a difference below that shows as 0). Prints one
line per run that differs and a summary; exit code 1 when any differs.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def _key(r: dict) -> tuple:
    seg = r.get("segment") or {}
    return (seg.get("recording", r["task"]), seg.get("start"), seg.get("end"), seg.get("run_seed"), r["mode"])


def _load(path: str) -> dict:
    with open(path, encoding="utf-8") as handle:
        return {_key(r): r for r in (json.loads(line) for line in handle if line.strip())}


def differences(a: dict, b: dict, tol: float) -> list[str]:
    """What differs between two records of the same run (empty: equal)."""
    out = []
    for field in ("success", "failure_reason", "goal_reached", "n_collisions", "n_replans"):
        if a.get(field) != b.get(field):
            out.append(f"{field}: {a.get(field)!r} vs {b.get(field)!r}")
    if [p["skeleton"] for p in a.get("plans", [])] != [p["skeleton"] for p in b.get("plans", [])]:
        out.append("skeletons taken differ")
    pa, pb = np.asarray(a["robot_path"], float), np.asarray(b["robot_path"], float)
    if pa.shape != pb.shape:
        out.append(f"robot path shapes {pa.shape} vs {pb.shape}")
    else:
        gap = float(np.max(np.abs(pa - pb))) if pa.size else 0.0
        if gap > tol:
            out.append(f"robot paths differ by up to {gap:.3g} m")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before")
    parser.add_argument("after")
    parser.add_argument("--tol", type=float, default=1e-6)
    args = parser.parse_args(argv)
    before, after = _load(args.before), _load(args.after)
    bad = 0
    for key in sorted(set(before) | set(after), key=str):
        if key not in before or key not in after:
            print(f"{key}: only in {'after' if key not in before else 'before'}")
            bad += 1
            continue
        diff = differences(before[key], after[key], args.tol)
        if diff:
            bad += 1
            print(f"{key}: " + "; ".join(diff))
    print(f"{len(set(before) & set(after))} runs compared, {bad} differ (tol {args.tol} m)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
