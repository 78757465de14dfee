"""Benchmark of the whole Experiment A evaluation: batched lockstep vs segment by segment.

Runs, in the same process and on the same machine:

1. ``batched``: every mode on every selected segment with all segments of a mode in
   lockstep (one ranking call per planning moment, one solver call per rank round or
   re-solve round over all segments), exactly what ``lgpjax eval`` does;
2. ``unbatched`` (the baseline): the same evaluation one segment at a time (each segment's
   ranking and solves are their own calls);
3. ``ipopt`` (the second baseline): the same evaluation one segment at a time with the
   planner's NLP backend set to IPOPT (``nlp.backend: ipopt``: CasADi / IPOPT, one NLP at a
   time; ranking stays the batched cost evaluation).

The batched run goes first, so the baseline profits from every shape the batched run
already compiled (the comparison is conservative); each run prints how many solver and
ranking variants it compiled that no earlier run had (with the persistent compilation cache
filled by an earlier process, a "compile" is a load from that cache). Run it twice for the
warm-cache numbers: the second process finds every shape in the cache. Each run's wall time is split into
data (loading, tasks), search (deduction, symbolic checks and searches), ranking
(candidate NLPs and ranking calls), NLP (re-solve NLPs and solver calls) and
bookkeeping (execution, clearance checks, records). The device and host are printed and
saved with the command line and both tables in ``bench/results/eval_<device>_<time>.json``.

    .venv/bin/python bench/eval.py                       # 63 segments, both modes, CPU
    .venv/bin/python bench/eval.py --limit 8             # a quick look
    .venv/bin/python bench/eval.py --dtype float32       # on a GPU
    .venv/bin/python bench/eval.py --profile /tmp/trace  # + a JAX profiler trace of the batched run
    .venv/bin/python bench/eval.py --skip-baseline       # the batched run only
    .venv/bin/python bench/eval.py --skip-ipopt          # batched and unbatched JAX only
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import datetime as _dt
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from lgpjax.eval.config import ExperimentConfig, load_experiment_config
from lgpjax.eval.runner import device_description, run_experiment
from lgpjax.lgp.lockstep import STAGES, Timers
from lgpjax.paths import REPO_ROOT

TARGET_CPU_S = 600.0
TARGET_GPU_S = 60.0


def compiled_variants() -> int:
    """Compiled variants of the solver's and the ranking's jitted functions in this process so far."""
    from lgpjax.nlp import ranking, solver

    return solver.compiled_variants() + ranking.ranking_cost._cache_size()


def _run(config: ExperimentConfig, out: Path, batched: bool, limit, profile: str | None) -> dict:
    variants_before = compiled_variants()
    timers = Timers()
    trace = contextlib.nullcontext()
    if profile:
        import jax

        trace = jax.profiler.trace(profile)
    start = time.perf_counter()
    with trace:
        summary = run_experiment(config, out, limit=limit, batched=batched, progress=True, write_report=False,
                                 log=lambda message: print(message, flush=True), timers=timers)
    wall = time.perf_counter() - start
    modes = {m: {k: row[k] for k in ("n_segments", "success_rate", "task_time_reduction", "path_ratio", "replans")}
             for m, row in summary["modes"].items()}
    return {"wall_s": wall, "stages": timers.to_json(), "modes": modes,
            "new_compiled_variants": compiled_variants() - variants_before}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default=str(REPO_ROOT / "configs" / "experiment_gt.yaml"))
    parser.add_argument("--limit", type=int, default=None, help="only the first N segments (default: all)")
    parser.add_argument("--dtype", choices=("float64", "float32"), default=None, help="override planner.nlp.dtype")
    parser.add_argument("--skip-baseline", action="store_true", help="run the batched evaluation only")
    parser.add_argument("--skip-ipopt", action="store_true", help="no IPOPT-backed baseline run")
    parser.add_argument("--profile", default=None, help="write a JAX profiler trace of the batched run to this directory")
    parser.add_argument("--json", default=None, help="output JSON (default bench/results/eval_<device>_<time>.json)")
    args = parser.parse_args(argv)

    config = load_experiment_config(args.config)
    if args.dtype:
        nlp = dataclasses.replace(config.planner.nlp, dtype=args.dtype)
        config = dataclasses.replace(config, planner=dataclasses.replace(config.planner, nlp=nlp))
    device = device_description()
    print(f"device: {device}; python {platform.python_version()}; load average {os.getloadavg()}", flush=True)
    rows = {}
    with tempfile.TemporaryDirectory(prefix="lgpjax_bench_eval_") as tmp:
        rows["batched"] = _run(config, Path(tmp) / "batched", True, args.limit, args.profile)
        if not args.skip_baseline:
            rows["unbatched"] = _run(config, Path(tmp) / "unbatched", False, args.limit, None)
        if not (args.skip_baseline or args.skip_ipopt):
            nlp = dataclasses.replace(config.planner.nlp, backend="ipopt")
            ipopt = dataclasses.replace(config, planner=dataclasses.replace(config.planner, nlp=nlp))
            rows["ipopt"] = _run(ipopt, Path(tmp) / "ipopt", False, args.limit, None)

    print(f"\n{'stage':>12} " + " ".join(f"{name:>12}" for name in rows))
    for stage in STAGES:
        print(f"{stage:>12} " + " ".join(f"{rows[n]['stages']['seconds'][stage]:>11.1f}s" for n in rows))
    print(f"{'wall':>12} " + " ".join(f"{rows[n]['wall_s']:>11.1f}s" for n in rows))
    for name, row in rows.items():
        calls = row["stages"]
        print(f"{name}: {calls['rank_calls']} ranking calls ({calls['ranked']} NLPs), {calls['solve_calls']} solver "
              f"calls ({calls['solved']} NLPs); {row['new_compiled_variants']} compiled variants new in this run")
        for mode, m in row["modes"].items():
            rate = "-" if m["success_rate"] is None else f"{100 * m['success_rate']:.1f} %"
            print(f"  {mode}: {m['n_segments']} segments, success {rate}")
    ratio = ratio_ipopt = None
    if "unbatched" in rows:
        ratio = rows["unbatched"]["wall_s"] / rows["batched"]["wall_s"]
        print(f"batched is {ratio:.2f}x faster than segment by segment (target >= 3x)")
    if "ipopt" in rows:
        ratio_ipopt = rows["ipopt"]["wall_s"] / rows["batched"]["wall_s"]
        nlp_ratio = rows["ipopt"]["stages"]["seconds"]["nlp"] / max(rows["batched"]["stages"]["seconds"]["nlp"], 1e-9)
        print(f"batched is {ratio_ipopt:.2f}x faster than the IPOPT-backed planner (target >= 5x); "
              f"NLP stage {nlp_ratio:.2f}x")
    gpu = not device.startswith("cpu")
    target = TARGET_GPU_S if gpu else TARGET_CPU_S
    met = rows["batched"]["wall_s"] <= target
    print(f"target: all segments, both modes <= {target:.0f} s on {'one GPU' if gpu else 'this CPU'}: "
          f"{'met' if met else 'missed'} ({rows['batched']['wall_s']:.1f} s"
          f"{'' if args.limit is None else f', --limit {args.limit}'})")

    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(args.json) if args.json else REPO_ROOT / "bench" / "results" / f"eval_{'gpu' if gpu else 'cpu'}_{stamp}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "device": device, "host": platform.platform(), "cpu_count": os.cpu_count(), "load_average": os.getloadavg(),
        "config": args.config, "limit": args.limit, "dtype": config.planner.nlp.dtype,
        "runs": rows, "speedup_batched_vs_unbatched": ratio, "speedup_batched_vs_ipopt": ratio_ipopt, "target_s": target, "target_met": met,
    }
    out.write_text(json.dumps(record, indent=1) + "\n")
    print(f"saved {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
