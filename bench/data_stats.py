"""Statistics of a MoGaze-format dataset (the generated default one unless a directory is given).

Prints and saves (``bench/results/data_stats_<seed or name>.json``, with the command line):
recordings, participants, minutes at 120 Hz, pick-and-place count (carry rows of the
segmentations), the selected set-table segments (count, carries, durations), walking
speeds of the pelvis path (10 Hz samples above 0.5 m/s) and the standing base height.
For comparison, MoGaze: 180 min, 1627 pick-and-place actions, 6 persons.

    .venv/bin/python bench/data_stats.py            # default synthetic dataset (seed 0)
    .venv/bin/python bench/data_stats.py /path/to/mogaze
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from lgpjax.data.cache import resolve_data_dir
from lgpjax.data.loader import load_dataset
from lgpjax.data.segments import carries, find_dataset_segments
from lgpjax.data.timelines import pelvis_xy, sample_frames


def dataset_stats(directory: Path) -> dict:
    """The statistics of the dataset in ``directory`` (see the module docstring)."""
    dataset = load_dataset(directory, keep=False)
    minutes, n_carries, speeds, heights, participants = 0.0, 0, [], [], set()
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
    segments = find_dataset_segments(load_dataset(directory, keep=False))
    durations = np.array([s.duration_s for s in segments])
    speeds, heights = np.concatenate(speeds), np.concatenate(heights)
    return {
        "directory": str(directory),
        "recordings": len(dataset),
        "participants": len(participants),
        "minutes": round(minutes, 2),
        "pick_and_place": n_carries,
        "segments": len(segments),
        "segments_by_task": {t: sum(s.task == t for s in segments) for t in sorted({s.task for s in segments})},
        "segments_by_carries": {str(k): sum(s.n_carries == k for s in segments) for k in range(4, 8)},
        "segment_duration_s": {"mean": float(durations.mean()), "min": float(durations.min()),
                               "max": float(durations.max())},
        "walking_speed_m_s": {"median": float(np.median(speeds)), "p10": float(np.percentile(speeds, 10)),
                              "p90": float(np.percentile(speeds, 90)), "max": float(speeds.max())},
        "base_height_m": {"median": float(np.median(heights)), "min": float(heights.min()),
                          "max": float(heights.max())},
        "mogaze_reference": {"minutes": 180, "pick_and_place": 1627, "persons": 6},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data_dir", nargs="?", default=None)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    t0 = time.perf_counter()
    directory = resolve_data_dir(args.data_dir)
    stats = dataset_stats(directory)
    stats["command"] = " ".join(["python", *sys.argv])
    stats["elapsed_s"] = time.perf_counter() - t0
    print(json.dumps(stats, indent=1))
    out = args.out or Path(__file__).parent / "results" / (
        f"data_stats_{directory.name if args.data_dir else 'default_seed0'}.json")
    out.write_text(json.dumps(stats, indent=1) + "\n")
    print(f"saved {out}")


if __name__ == "__main__":
    main()
