"""The predictor's pelvis error against lead time, on TRAINING participants: the default forecast margin.

    python bench/forecast_margin.py [--config configs/experiment_pred_repredict.yaml] [--count 8]
        [--seeds 0 1] [--quantiles 0.5 0.75 0.9] [--windows 0 0.3 0.6] [--horizon 1.0] [--out FILE]

Experiment B's robustness test re-predicts the human at every trigger from the recorded human's
observed state. This script makes the same predictions (:func:`lgpjax.eval.prediction.predict_runs`,
``prediction.repredict_every`` of the config) on ``count`` segments of the predictor's *training*
participants (spread evenly over theirs, as ``held_out`` spreads the test participants' segments; the
test participants are never read), and measures, for every re-prediction made at step ``t`` and every
lead ``k`` (steps after ``t``), the error ``e(t, k) = ||p_hat_t(k) - p(t + k)||`` against the recorded
(degraded) human, over the steps where both exist.

It prints and writes per lead second ``s`` the mean and the ``q``-quantiles of ``max_{k <= s / dt}
e(t, k)`` (the worst error of a forecast up to that lead) and a margin schedule
``[[lead_s, extra_m], ...]`` for ``human_obstacles.margin`` per quantile of ``--quantiles``: the window
starting at lead ``s_i`` gets that quantile of the worst error up to the window's end ``s_{i+1}`` (the
last window: up to ``--horizon``, by default the trigger period: with re-prediction and re-solving at
every trigger the robot executes only the first second of each plan, so the margin stops growing there).
A robot that keeps ``r_h + rho + extra`` from the forecast keeps ``r_h + rho`` from the real human while
the error stays below ``extra`` (triangle inequality), so the schedule covers the quantile's share of
forecasts in every window.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def worst_error_by_lead(predicted: np.ndarray, recorded: np.ndarray, start: int, max_steps: int) -> np.ndarray:
    """``[max_steps + 1]``: ``max_{j <= k} ||predicted[j] - recorded[start + j]||`` for ``k = 0 .. max_steps``
    (NaN where the forecast or the recorded human has ended)."""
    n = min(predicted.shape[0], recorded.shape[0] - start, max_steps + 1)
    out = np.full(max_steps + 1, np.nan)
    if n <= 0:
        return out
    gap = np.linalg.norm(predicted[:n] - recorded[start: start + n], axis=1)
    out[:n] = np.maximum.accumulate(gap)
    return out


def schedule_from(worst: np.ndarray, dt: float, windows_s: list[float], horizon_s: float, quantile: float
                  ) -> list[list[float]]:
    """``[[lead_s, extra_m], ...]``: per window ``[s_i, s_{i+1})`` the ``quantile`` of the worst error up to its end."""
    ends = list(windows_s[1:]) + [horizon_s]
    out = []
    for lead, end in zip(windows_s, ends):
        k = min(int(round(end / dt)), worst.shape[1] - 1)
        column = worst[:, k]
        column = column[np.isfinite(column)]
        out.append([float(lead), round(float(np.quantile(column, quantile)), 3) if column.size else 0.0])
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default=str(ROOT / "configs" / "experiment_pred_repredict.yaml"))
    parser.add_argument("--count", type=int, default=8, help="training-participant segments")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--quantiles", type=float, nargs="+", default=[0.5, 0.75, 0.9])
    parser.add_argument("--windows", type=float, nargs="+", default=[0.0, 0.3, 0.6],
                        help="window starts (s) of the schedule")
    parser.add_argument("--horizon", type=float, default=1.0,
                        help="end (s) of the last window's quantile (default: the trigger period, 1 s)")
    parser.add_argument("--max-lead", type=float, default=10.0)
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)

    import dataclasses

    from lgpjax.data.cache import resolve_data_dir
    from lgpjax.data.loader import load_dataset
    from lgpjax.data.segments import find_dataset_segments
    from lgpjax.eval.config import load_experiment_config
    from lgpjax.eval.prediction import held_out_recordings, load_model, predict_runs, run_task, select_segments
    from lgpjax.lgp.ground_truth import ground_truth_task
    from lgpjax.symbolic import load_domain

    config = load_experiment_config(args.config)
    config = dataclasses.replace(config, prediction=dataclasses.replace(config.prediction, seeds=tuple(args.seeds),
                                                                        count=args.count))
    directory = Path(resolve_data_dir(config.data_dir, seed=config.seed))
    dataset = load_dataset(directory)
    test = set(held_out_recordings(config, list(dataset)))
    training = [name for name in dataset if name not in test]
    segments = find_dataset_segments(dataset, tasks=config.tasks, min_carries=config.min_carries,
                                     max_carries=config.max_carries)
    chosen = select_segments(segments, dataclasses.replace(config.prediction, segments="held_out"), training)
    if any(s.recording in test for s in chosen):
        raise AssertionError("a test participant's segment was selected")
    domain = load_domain(config.domain_path())
    tasks, sources = [], {}
    for s in chosen:
        base = ground_truth_task(domain, dataset[s.recording], s, config.human, dt=config.planner.dt,
                                 recording_rate_hz=config.planner.recording_rate_hz)
        for seed in config.prediction.seeds:
            task = run_task(base, seed)
            tasks.append(task)
            sources[task.name] = (dataset[s.recording], s, seed)
    model = load_model(config, log=lambda m: None)
    start = time.perf_counter()
    humans = predict_runs(model, sources, tasks, config.prediction, config.planner.trigger_period)
    seconds = time.perf_counter() - start
    dt = config.planner.dt
    max_steps = int(round(args.max_lead / dt))
    rows = []
    for task in tasks:
        run = humans.runs[task.name]
        recorded = task.human.positions
        made = {0: run.forecast, **run.repredictions}
        for t, forecast in sorted(made.items()):
            rows.append(worst_error_by_lead(forecast.positions, recorded, t, max_steps))
    worst = np.asarray(rows)
    leads = sorted({round(s, 1) for s in np.arange(0.0, min(2.0, args.max_lead) + 1e-9, 0.1)}
                   | {round(s, 1) for s in np.arange(0.0, args.max_lead + 1e-9, 1.0)})
    table = []
    for s in leads:
        column = worst[:, int(round(s / dt))]
        column = column[np.isfinite(column)]
        table.append({"lead_s": s, "n": int(column.size), "mean": float(column.mean()) if column.size else None,
                      **{f"q{int(100 * q)}": float(np.quantile(column, q)) if column.size else None
                         for q in (0.5, 0.75, 0.9, 0.95)}})
    schedules = {str(q): schedule_from(worst, dt, args.windows, args.horizon, q) for q in args.quantiles}
    result = {
        "command": "python bench/forecast_margin.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "config": str(args.config), "recordings": sorted({s.recording for s in chosen}),
        "segments": [[s.recording, int(s.start), int(s.end)] for s in chosen], "seeds": list(args.seeds),
        "test_recordings_excluded": sorted(test), "forecasts": int(worst.shape[0]),
        "worst_error_up_to_lead": table, "windows_s": args.windows,
        "horizon_s": args.horizon, "schedules": schedules, "prediction_seconds": seconds,
        "host": platform.node(), "date": datetime.now().isoformat(timespec="seconds"),
    }
    out = Path(args.out) if args.out else ROOT / "bench" / "results" / (
        f"forecast_margin_{datetime.now().strftime('%Y%m%d-%H%M%S')}.json")
    out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(f"{worst.shape[0]} forecasts on {result['recordings']} ({seconds:.0f} s of prediction)")
    print(f"{'lead s':>7} {'n':>6} {'mean':>7} {'q50':>7} {'q75':>7} {'q90':>7} {'q95':>7}")
    for row in table:
        if row["n"]:
            print(f"{row['lead_s']:>7.1f} {row['n']:>6} {row['mean']:>7.3f} {row['q50']:>7.3f} {row['q75']:>7.3f} "
                  f"{row['q90']:>7.3f} {row['q95']:>7.3f}")
    for q, schedule in schedules.items():
        print(f"schedule (quantile {q}): {schedule}")
    print(f"-> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
