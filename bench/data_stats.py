"""Statistics of a MoGaze-format dataset (the generated default one unless a directory is given).

Prints and saves (``bench/results/data_stats_<seed or name>.json``, with the command line):
recordings, participants, minutes at 120 Hz, pick-and-place count (carry rows of the
segmentations), the selected set-table segments (count, carries, durations), how much the
selected segments differ (distinct starting arrangements of their objects, objects per
location at their start), the human's distance to the robot's start disc at every task
stretch's start, walking speeds of the pelvis path (10 Hz samples above 0.5 m/s) and the
standing base height. With the default dataset it also lists, from the schedule alone
(no synthesis), the selected count for seeds 1..10, to show that 63 is an outcome of seed
0, not a constant. For comparison, MoGaze: 180 min, 1627 pick-and-place actions,
recordings of 7 participants (p1..p7).

    .venv/bin/python bench/data_stats.py            # default synthetic dataset (seed 0)
    .venv/bin/python bench/data_stats.py /path/to/mogaze
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from lgpjax.data.cache import resolve_data_dir
from lgpjax.data.loader import load_dataset
from lgpjax.data.scene_from_data import scene_from_recording
from lgpjax.data.segments import carries, find_segments, task_stretches
from lgpjax.data.timelines import object_location_timeline, pelvis_xy, sample_frames
from lgpjax.geometry.scene import HUMAN_RADIUS, ROBOT_RADIUS, ROBOT_START

MOGAZE = {"minutes": 180, "pick_and_place": 1627, "participants": 7, "recordings": 11, "segments": 63}


def dataset_stats(directory: Path) -> dict:
    """The statistics of the dataset in ``directory`` (see the module docstring)."""
    dataset = load_dataset(directory, keep=False)
    minutes, n_carries, speeds, heights, participants = 0.0, 0, [], [], set()
    segments, arrangements, shapes, per_location = [], set(), Counter(), Counter()
    start_gap, start_gap_selected = np.inf, np.inf
    robot = np.asarray(ROBOT_START)
    for name in dataset:
        rec = dataset[name]
        participants.add(name.split("_")[0])
        minutes += rec.n_frames / rec.frame_rate / 60.0
        n_carries += len(carries(rec))
        frames = sample_frames(0, rec.n_frames - 1)
        xy = pelvis_xy(rec, frames)
        v = np.linalg.norm(np.diff(xy, axis=0), axis=1) * (rec.frame_rate / 12.0)
        speeds.append(v[v > 0.5])
        heights.append(rec.human[frames, 2])
        full_xy = pelvis_xy(rec)
        for s in task_stretches(rec):
            start_gap = min(start_gap, float(np.linalg.norm(full_xy[s.start] - robot)))
        for s in find_segments(rec):
            segments.append(s)
            start_gap_selected = min(start_gap_selected, float(np.linalg.norm(full_xy[s.start] - robot)))
            where = object_location_timeline(rec, scene_from_recording(rec, s.start), s.objects,
                                             np.array([s.start]))
            at = {o: str(where[o][0]) for o in s.objects}
            arrangements.add(tuple(sorted(at.items())))
            count = Counter(at.values())
            shapes[(count["big_shelf"], count["small_shelf"], count["table"])] += 1
            per_location.update(count)
    durations = np.array([s.duration_s for s in segments])
    speeds, heights = np.concatenate(speeds), np.concatenate(heights)
    n_seg = len(segments)
    return {
        "directory": str(directory),
        "recordings": len(dataset),
        "participants": len(participants),
        "minutes": round(minutes, 2),
        "pick_and_place": n_carries,
        "seconds_per_pick_and_place": round(minutes * 60 / max(n_carries, 1), 2),
        "segments": n_seg,
        "segments_by_task": {t: sum(s.task == t for s in segments) for t in sorted({s.task for s in segments})},
        "segments_by_carries": {str(k): sum(s.n_carries == k for s in segments) for k in range(4, 8)},
        "segment_duration_s": {"mean": float(durations.mean()), "min": float(durations.min()),
                               "max": float(durations.max())},
        "segment_variety": {
            "distinct_start_arrangements": len(arrangements),
            "distinct_objects_per_location": len(shapes),
            "objects_per_location_patterns": {
                f"big {b} small {m} table {t}": n for (b, m, t), n in sorted(shapes.items(), key=lambda kv: -kv[1])
            },
            "mean_objects_at_start": {loc: round(per_location[loc] / max(n_seg, 1), 2)
                                      for loc in ("big_shelf", "small_shelf", "table")},
        },
        "human_start_to_robot_start_m": {
            "min_over_task_stretches": round(start_gap, 3),
            "min_over_selected_segments": round(start_gap_selected, 3),
            "discs_touch_below": ROBOT_RADIUS + HUMAN_RADIUS,
        },
        "walking_speed_m_s": {"median": float(np.median(speeds)), "p10": float(np.percentile(speeds, 10)),
                              "p90": float(np.percentile(speeds, 90)), "max": float(speeds.max())},
        "base_height_m": {"median": float(np.median(heights)), "min": float(heights.min()),
                          "max": float(heights.max())},
        "mogaze_reference": MOGAZE,
    }


def selected_by_seed(seeds: range) -> dict[str, int]:
    """Selected stretches of the schedule (no motion synthesis) for each seed."""
    from lgpjax.data.synth.generator import plan_dataset

    return {str(s): sum(d.n_selected for d in plan_dataset(s).values()) for s in seeds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data_dir", nargs="?", default=None)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    t0 = time.perf_counter()
    directory = resolve_data_dir(args.data_dir)
    generated_s = time.perf_counter() - t0
    stats = dataset_stats(directory)
    if args.data_dir is None:
        from lgpjax.data.synth.generator import GENERATOR_VERSION, read_manifest

        manifest = read_manifest(directory) or {}
        stats["generator_version"] = GENERATOR_VERSION
        stats["generation_s_from_manifest"] = manifest.get("seconds")
        stats["selected_by_seed_schedule"] = selected_by_seed(range(0, 11))
    stats["command"] = " ".join(["python", *sys.argv])
    stats["elapsed_s"] = time.perf_counter() - t0
    stats["resolve_or_generate_s"] = generated_s
    print(json.dumps(stats, indent=1))
    out = args.out or Path(__file__).parent / "results" / (
        f"data_stats_{directory.name if args.data_dir else 'default_seed0'}.json")
    out.write_text(json.dumps(stats, indent=1) + "\n")
    print(f"saved {out}")


if __name__ == "__main__":
    main()
