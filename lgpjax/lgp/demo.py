"""The end-to-end run on the default data: segments -> skeletons -> ranking -> batched NLP solves.

For every selected set-table segment of a MoGaze-format dataset (63 with the
default synthetic data):

1. build the scene from the recording at the segment start and the symbolic
   problem of the segment (:func:`lgpjax.lgp.segment_problem`);
2. find all tie-shortest skeletons (exact count) and enumerate up to ``max_skeletons``;
3. turn each enumerated skeleton into its trajectory NLP (``outer`` path
   initialisation, furniture and chairs as obstacles) and rank all of them, over
   all segments, with one batched ranking-cost evaluation;
4. solve the best-ranked NLP of every segment in one batched solver call.

This is the robot planning every segment alone (no human in the scene); the
63-segment single / dynamic evaluation with the human builds on the same steps.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgpjax.data.cache import resolve_data_dir
from lgpjax.data.loader import load_dataset
from lgpjax.data.scene_from_data import scene_from_recording
from lgpjax.data.segments import find_dataset_segments
from lgpjax.errors import ConfigError
from lgpjax.lgp.segment_problem import segment_problem
from lgpjax.lgp.skeleton_nlp import skeleton_nlp
from lgpjax.paths import configs_dir
from lgpjax.symbolic import ground, load_domain, search


@dataclass(frozen=True)
class DemoConfig:
    """Settings of :func:`run_demo`.

    Attributes:
      max_skeletons: skeletons enumerated and ranked per segment.
      limit: process only the first ``limit`` segments (None: all).
      seed: seed of the default synthetic dataset.
    """

    max_skeletons: int = 32
    limit: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        from lgpjax.fileio import check_seed

        check_seed(self.seed, flag="seed")
        if self.max_skeletons < 1:
            raise ConfigError(f"max_skeletons must be >= 1, got {self.max_skeletons}")
        if self.limit is not None and self.limit < 1:
            raise ConfigError(f"limit must be >= 1 or null, got {self.limit}")


def _path_length(trajectory: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(trajectory, axis=0), axis=1)))


def run_demo(data_dir: str | Path | None, config: DemoConfig = DemoConfig(), *, log=print) -> dict:
    """Run the pipeline and return a JSON-serialisable report (per segment and totals)."""
    from lgpjax.nlp.ranking import ranking_costs
    from lgpjax.nlp.solver import SolverOptions, solve_problems

    directory = resolve_data_dir(data_dir, seed=config.seed)
    dataset = load_dataset(directory)
    segments = find_dataset_segments(dataset)
    if config.limit is not None:
        segments = segments[: config.limit]
    log(f"data: {directory} ({len(dataset)} recordings, {len(segments)} set-table segments)")
    domain = load_domain(configs_dir() / "domains" / "set_table.pddl")

    rows, nlps, owner = [], [], []
    t_symbolic = time.perf_counter()
    for index, segment in enumerate(segments):
        recording = dataset[segment.recording]
        scene = scene_from_recording(recording, segment.start)
        t0 = time.perf_counter()
        result = search(ground(domain, segment_problem(domain, scene, recording, segment)))
        skeletons = list(result.skeletons(config.max_skeletons))
        symbolic_s = time.perf_counter() - t0
        for k, skeleton in enumerate(skeletons):
            nlps.append(skeleton_nlp(skeleton, scene, scene.robot_start, problem_id=f"{index}/{k}"))
            owner.append(index)
        rows.append({
            "segment": segment.to_json(), "length": result.length, "count": result.count,
            "ranked": len(skeletons), "symbolic_s": symbolic_s, "skeletons": skeletons,
        })
    t_symbolic = time.perf_counter() - t_symbolic
    log(f"symbolic: {sum(r['count'] for r in rows)} tie-shortest skeletons in total, "
        f"{len(nlps)} enumerated for ranking, {t_symbolic:.2f} s")

    t0 = time.perf_counter()
    costs = ranking_costs(nlps)
    t_rank = time.perf_counter() - t0
    owner = np.asarray(owner)
    best = [int(np.flatnonzero(owner == i)[np.argmin(costs[owner == i])]) for i in range(len(rows))]
    log(f"ranking: {len(nlps)} NLPs ranked in one batched call, {t_rank:.2f} s (compile included)")

    problems = [nlps[b] for b in best]
    horizon = max(p.T for p in problems)
    t0 = time.perf_counter()
    solutions = solve_problems(problems, SolverOptions())  # one padded batch, compacted as problems finish
    t_solve = time.perf_counter() - t0
    log(f"geometry: {len(problems)} NLPs (T {min(p.T for p in problems)}..{horizon}) solved in one "
        f"batched call, {t_solve:.2f} s (compile included)")

    for row, b, solution in zip(rows, best, solutions):
        k = int(nlps[b].id.split("/")[1])
        row.update({
            "best_rank_skeleton": [list(a) for a in row.pop("skeletons")[k]],
            "ranking_cost": float(costs[b]), "status": solution.status, "feasible": solution.feasible,
            "cost": solution.cost, "max_violation": solution.max_violation,
            "path_length_m": _path_length(solution.trajectory), "T": nlps[b].T,
        })
    feasible = sum(r["feasible"] for r in rows)
    return {
        "data_dir": str(directory), "n_segments": len(rows), "n_feasible": feasible,
        "timings_s": {"symbolic": t_symbolic, "ranking": t_rank, "solve": t_solve},
        "segments": rows,
    }


def report_inputs(data_dir: str | Path | None, config_path: str | Path | None, seed: int) -> list[Path]:
    """Every file a run reads: the settings file, the domain, and the dataset's files.

    For :func:`lgpjax.fileio.check_output_path` before the run (an output path onto one of
    them is refused). The dataset is resolved without generating it.
    """
    from lgpjax.data.cache import DATA_DIR_ENV, default_dataset_dir
    from lgpjax.data.loader import dataset_files

    if data_dir is not None:
        directory = Path(data_dir)
    elif os.environ.get(DATA_DIR_ENV):
        directory = Path(os.environ[DATA_DIR_ENV])
    else:
        directory = default_dataset_dir(seed)
    return [p for p in (config_path, configs_dir() / "domains" / "set_table.pddl") if p is not None] + \
        dataset_files(directory)


def write_report(report: dict, out: Path) -> None:
    """Write ``report`` as JSON atomically, keeping an existing file's permissions (:mod:`lgpjax.fileio`)."""
    from lgpjax.fileio import atomic_write_json

    atomic_write_json(out, report, indent=1, allow_nan=True)
