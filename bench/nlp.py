"""Benchmarks of the batched JAX trajectory-NLP solver against the IPOPT baseline (issue 3, item 6).

Subcommands::

    python bench/nlp.py single   [--seed S] [--repeats R] [--ipopt-repeats R]
    python bench/nlp.py batch64  [--n 64] [--seed S] [--repeats R]
    python bench/nlp.py gpu      [--n 4096] [--repeats R] [--ipopt-seconds-per-nlp S] [--dtype float32|float64]
                                 [--block-size B] [--linear-solver scan|cyclic|lapack]
    python bench/nlp.py all      (single, batch64, then gpu with its --n)

* ``single``: one NLP of T = 450 (16-action skeleton, 8 obstacles incl. 3 humans,
  :func:`lgpjax.nlp.instances.single_benchmark_problem`); JAX end-to-end
  ``solve_problems`` time (first call = compile + run, then the median of
  ``--repeats`` calls) against IPOPT's solve time (median of ``--ipopt-repeats``,
  the CasADi build timed separately). Target: >= 20x.
* ``batch64``: 64 NLPs of mixed T in 60..450 (:func:`mixed_batch_problems`): one
  ``solve_problems`` call (one padded batch, compacted) against IPOPT solving them one after the
  other. Target: >= 100x IPOPT's sequential throughput.
* ``gpu``: ``--n`` NLPs of T = 450 in one call of ``solver.solve_device`` on a prebuilt
  device batch: compile time, median time after compile, NLPs/s, and a
  memory-traffic model (bytes per solve, below) against the device's bandwidth.
  Runs without CasADi; the IPOPT reference is ``--ipopt-seconds-per-nlp`` or the
  IPOPT median of the latest ``bench/results/nlp_single*.json``.

Every run prints JAX times, IPOPT times of the same run (when CasADi is present),
the ratio, accuracy (cost gap %, violations), the hardware, and saves
``bench/results/nlp_<subcommand>_<date>.json`` with the exact command line.

Memory-traffic model (``gpu``): per Newton iteration and problem, the solver streams
the banded Newton matrix (``S/b`` diagonal and off-diagonal blocks of ``(2b)^2``
entries: written by the assembly, read and written by the Cholesky, read by the two
substitutions: 5 passes), about 12 vectors of ``S x 2`` (iterate, gradient, step,
candidates, multipliers, penalties) and, per line-search candidate, the ``S x M``
obstacle distances (computed, read once). ``bytes/solve = iterations x itemsize x
(5 * 2 (S/b)(2b)^2 + 12 * 2S + L (S M + 2S))``; the bandwidth bound of a batch is
``N bytes/solve / bandwidth``. It is a lower-bound model (fused kernels could do
better only by recomputation), good to a small factor.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import glob
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from lgpjax.nlp.instances import mixed_batch_problems, single_benchmark_problem, skeleton_problem  # noqa: E402

RESULTS = ROOT / "bench" / "results"

# Peak memory bandwidth by device name (bytes/s).
BANDWIDTH = {"H200": 4.8e12, "H100": 3.35e12, "A100": 2.0e12}


def hardware() -> dict:
    import jax

    devices = jax.devices()
    return {
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jax_devices": [str(d) for d in devices],
        "device_kind": devices[0].device_kind if devices else None,
    }


def ipopt_available() -> bool:
    try:
        import casadi  # noqa: F401
    except ImportError:
        return False
    return True


def _median(xs):
    return float(statistics.median(xs))


def time_jax_solve_problems(problems, options, repeats: int):
    """First call (compile + run) and the median of ``repeats`` further calls of ``solve_problems``."""
    from lgpjax.nlp.solver import solve_problems

    start = time.perf_counter()
    solutions = solve_problems(problems, options)
    first = time.perf_counter() - start
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        solutions = solve_problems(problems, options)
        times.append(time.perf_counter() - start)
    return solutions, first, times


def accuracy(jax_solutions, ipopt_solutions) -> dict:
    gaps = [100.0 * (j.cost - i.cost) / abs(i.cost) for j, i in zip(jax_solutions, ipopt_solutions)]
    return {
        "cost_gap_percent": {"median": _median(gaps), "min": min(gaps), "max": max(gaps)},
        "n_jax_worse_than_1_percent": sum(g > 1.0 for g in gaps),
        "feasibility_agrees": sum(j.feasible == i.feasible for j, i in zip(jax_solutions, ipopt_solutions)),
        "jax_max_violation": max(j.max_violation for j in jax_solutions),
        "ipopt_max_violation": max(i.max_violation for i in ipopt_solutions),
        "per_problem_gap_percent": gaps,
    }


def _statuses(solutions) -> dict:
    out: dict[str, int] = {}
    for s in solutions:
        out[s.status] = out.get(s.status, 0) + 1
    return out


def save(name: str, record: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    path = RESULTS / f"nlp_{name}_{stamp}.json"
    record = {"command": " ".join([sys.executable, *sys.argv]), "date": stamp, **record}
    path.write_text(json.dumps(record, indent=2) + "\n")
    print(f"saved {path.relative_to(ROOT)}")
    return path


def _print_hardware(hw: dict) -> None:
    print(f"hardware: {hw['processor']}, {hw['cpu_count']} CPUs, jax {hw['jax']} devices {hw['jax_devices']}")


# -- single ---------------------------------------------------------------------------------


def run_single(args) -> dict:
    from lgpjax.nlp.solver import SolverOptions

    problem = single_benchmark_problem(args.seed)
    options = SolverOptions()
    hw = hardware()
    _print_hardware(hw)
    print(f"single: T={problem.T}, {len(problem.waypoints)} waypoints, {len(problem.obstacles)} obstacles")
    (jax_solution,), first, times = time_jax_solve_problems([problem], options, args.repeats)
    jax_median = _median(times)
    print(f"  jax   : first call {first:.3f} s (compile ~{first - jax_median:.3f} s), "
          f"median {jax_median * 1e3:.2f} ms over {len(times)}; {jax_solution.status}, cost {jax_solution.cost:.4f}, "
          f"viol {jax_solution.max_violation:.1e}, {jax_solution.iterations} iterations")
    record = {
        "problem": {"id": problem.id, "T": problem.T, "waypoints": len(problem.waypoints), "obstacles": len(problem.obstacles)},
        "hardware": hw,
        "jax": {"first_call_s": first, "compile_s_estimate": first - jax_median, "median_s": jax_median, "times_s": times,
                "status": jax_solution.status, "cost": jax_solution.cost, "max_violation": jax_solution.max_violation,
                "iterations": jax_solution.iterations},
    }
    if ipopt_available():
        from lgpjax.nlp.ipopt import IpoptNLP, IpoptOptions

        nlp = IpoptNLP(problem, IpoptOptions())
        runs = [nlp.solve() for _ in range(args.ipopt_repeats)]
        ipopt_times = [r.time_s for r in runs]
        ip = runs[-1]
        ipopt_median = _median(ipopt_times)
        ratio = ipopt_median / jax_median
        acc = accuracy([jax_solution], [ip])
        print(f"  ipopt : build {nlp.build_time_s:.3f} s, solve median {ipopt_median:.3f} s over {len(runs)}; "
              f"{ip.status}, cost {ip.cost:.4f}, viol {ip.max_violation:.1e}, {ip.iterations} iterations")
        print(f"  ratio : IPOPT / JAX = {ratio:.1f}x (target >= 20x); cost gap {acc['cost_gap_percent']['median']:+.3f}%")
        record["ipopt"] = {"options": IpoptOptions().__dict__, "build_s": nlp.build_time_s, "median_s": ipopt_median,
                           "times_s": ipopt_times, "status": ip.status, "cost": ip.cost,
                           "max_violation": ip.max_violation, "iterations": ip.iterations}
        record["ratio_ipopt_over_jax"] = ratio
        record["accuracy"] = acc
    else:
        print("  ipopt : CasADi not installed, no IPOPT run")
    save("single", record)
    return record


# -- batch64 --------------------------------------------------------------------------------


def run_batch64(args) -> dict:
    from lgpjax.nlp.solver import SolverOptions

    problems = mixed_batch_problems(args.n, seed=args.seed)
    options = SolverOptions()
    hw = hardware()
    _print_hardware(hw)
    Ts = [p.T for p in problems]
    print(f"batch64: {len(problems)} NLPs, T {min(Ts)}..{max(Ts)} (sum {sum(Ts)})")
    jax_solutions, first, times = time_jax_solve_problems(problems, options, args.repeats)
    jax_median = _median(times)
    print(f"  jax   : first call {first:.2f} s (compile ~{first - jax_median:.2f} s, one bucket, compacted sizes), "
          f"median {jax_median:.3f} s over {len(times)} -> {len(problems) / jax_median:.1f} NLPs/s; "
          f"statuses {_statuses(jax_solutions)}")
    record = {
        "problems": {"n": len(problems), "T": Ts},
        "hardware": hw,
        "jax": {"first_call_s": first, "compile_s_estimate": first - jax_median, "median_s": jax_median, "times_s": times,
                "statuses": _statuses(jax_solutions), "max_violation": max(s.max_violation for s in jax_solutions)},
    }
    if ipopt_available():
        from lgpjax.nlp.ipopt import IpoptNLP, IpoptOptions

        build = 0.0
        ipopt_solutions = []
        for p in problems:
            nlp = IpoptNLP(p, IpoptOptions())
            build += nlp.build_time_s
            ipopt_solutions.append(nlp.solve())
        solve_total = sum(s.time_s for s in ipopt_solutions)
        ratio = solve_total / jax_median
        acc = accuracy(jax_solutions, ipopt_solutions)
        print(f"  ipopt : sequential solve {solve_total:.2f} s (+ build {build:.2f} s) -> "
              f"{len(problems) / solve_total:.1f} NLPs/s; statuses {_statuses(ipopt_solutions)}")
        print(f"  ratio : IPOPT sequential / JAX batched = {ratio:.1f}x (target >= 100x)")
        g = acc["cost_gap_percent"]
        print(f"  accuracy: cost gap median {g['median']:+.3f}% (min {g['min']:+.2f}%, max {g['max']:+.2f}%), "
              f"{acc['n_jax_worse_than_1_percent']} worse than +1%; feasibility agrees {acc['feasibility_agrees']}/{len(problems)}; "
              f"max violation jax {acc['jax_max_violation']:.1e} ipopt {acc['ipopt_max_violation']:.1e}")
        record["ipopt"] = {"options": IpoptOptions().__dict__, "solve_total_s": solve_total, "build_total_s": build,
                           "statuses": _statuses(ipopt_solutions)}
        record["ratio_ipopt_over_jax"] = ratio
        record["accuracy"] = acc
    else:
        print("  ipopt : CasADi not installed, no IPOPT run")
    save("batch64", record)
    return record


# -- gpu ------------------------------------------------------------------------------------


def bytes_per_iteration(S: int, M: int, block: int, itemsize: int, line_search: int) -> float:
    """The memory-traffic model of the module docstring, per Newton iteration and problem."""
    matrix = 5 * 2 * (S / block) * (2 * block) ** 2
    vectors = 12 * 2 * S
    search = line_search * (S * M + 2 * S)
    return itemsize * (matrix + vectors + search)


def _ipopt_reference(args) -> tuple[float | None, str]:
    if args.ipopt_seconds_per_nlp is not None:
        return args.ipopt_seconds_per_nlp, "--ipopt-seconds-per-nlp"
    files = sorted(glob.glob(str(RESULTS / "nlp_single*.json")), key=os.path.getmtime)
    for path in reversed(files):
        record = json.loads(Path(path).read_text())
        if "ipopt" in record:
            return float(record["ipopt"]["median_s"]), os.path.relpath(path, ROOT)
    return None, "none"


def run_gpu(args) -> dict:
    import jax

    from lgpjax.nlp import solver
    from lgpjax.nlp.batch import build_batch

    hw = hardware()
    _print_hardware(hw)
    options = solver.SolverOptions(dtype=args.dtype, block_size=args.block_size, linear_solver=args.linear_solver)
    start = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    problems = [
        skeleton_problem(rng, n_actions=16, T=450, n_humans=3, humans_on_route=1, problem_id=f"gpu-{k}")
        for k in range(args.n)
    ]
    batch = build_batch(problems, step_multiple=options.step_multiple)
    host_s = time.perf_counter() - start
    S, K, M = batch.init.shape[-2], len(problems[0].waypoints), max(len(p.obstacles) for p in problems)
    print(f"gpu: {args.n} NLPs of T=450 (padded steps {S}), dtype {args.dtype}, block {args.block_size}, "
          f"{args.linear_solver}; "
          f"host instance + batch build {host_s:.2f} s")
    with jax.enable_x64(args.dtype == "float64"):
        device_batch = solver.to_device(batch, args.dtype)
        jax.block_until_ready(device_batch)

        def call():
            out = solver.solve_device(device_batch, options)
            return jax.block_until_ready(out)

        start = time.perf_counter()
        out = call()
        first = time.perf_counter() - start
        times = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            out = call()
            times.append(time.perf_counter() - start)
    median = _median(times)
    out = jax.device_get(out)
    iterations = int(np.max(out.iterations))  # the batch runs until its slowest member
    itemsize = 8 if args.dtype == "float64" else 4
    per_solve = iterations * bytes_per_iteration(S, M, args.block_size, itemsize, options.line_search_steps)
    kind = hw["device_kind"] or ""
    bandwidth = next((bw for name, bw in BANDWIDTH.items() if name in kind.upper()), None)
    bound = args.n * per_solve / bandwidth if bandwidth else None
    statuses = {name: int(np.sum(out.status == i)) for i, name in enumerate(solver.STATUS_NAMES)}
    print(f"  jax   : compile + first run {first:.2f} s (compile ~{first - median:.2f} s); "
          f"median {median:.4f} s over {len(times)} -> {args.n / median:.0f} NLPs/s (target: 4096 in <= 0.25 s)")
    print(f"  solver: {iterations} Newton iterations (max over batch, median {int(np.median(out.iterations))}); "
          f"statuses {statuses}; feasible {int(np.sum(out.feasible))}/{args.n}; max violation {float(np.max(out.max_violation)):.1e}")
    print(f"  memory: model {per_solve / 1e6:.2f} MB/solve, {args.n * per_solve / 1e9:.2f} GB per batch; "
          + (f"bandwidth {bandwidth / 1e12:.2f} TB/s -> bound {bound * 1e3:.2f} ms, measured / bound = {median / bound:.1f}x"
             if bandwidth else f"device {kind!r} has no known bandwidth"))
    ipopt_s, source = _ipopt_reference(args)
    record = {
        "n": args.n, "T": 450, "padded_steps": S, "waypoints": K, "obstacles": M, "dtype": args.dtype,
        "block_size": args.block_size, "linear_solver": args.linear_solver, "hardware": hw, "host_build_s": host_s,
        "jax": {"first_call_s": first, "compile_s_estimate": first - median, "median_s": median, "times_s": times,
                "nlps_per_s": args.n / median, "iterations_max": iterations, "statuses": statuses,
                "feasible": int(np.sum(out.feasible)), "max_violation": float(np.max(out.max_violation))},
        "memory_model": {"bytes_per_solve": per_solve, "bandwidth_bytes_per_s": bandwidth, "bound_s": bound,
                         "measured_over_bound": (median / bound) if bound else None},
        "ipopt_reference": {"seconds_per_nlp": ipopt_s, "source": source},
    }
    if ipopt_s:
        ratio = args.n * ipopt_s / median
        print(f"  ratio : IPOPT {ipopt_s:.3f} s/NLP ({source}) x {args.n} sequential / JAX = {ratio:.0f}x")
        record["ratio_ipopt_sequential_over_jax"] = ratio
    save("gpu", record)
    return record


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    single = sub.add_parser("single", help="one NLP of T=450 vs IPOPT")
    batch = sub.add_parser("batch64", help="64 NLPs of mixed T vs IPOPT sequential")
    gpu = sub.add_parser("gpu", help="N NLPs of T=450 in one call (GPU)")
    every = sub.add_parser("all", help="single, batch64, gpu")
    for p in (single, batch, gpu, every):
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--repeats", type=int, default=None, help="timed JAX repeats after the first call")
    for p in (single, every):
        p.add_argument("--ipopt-repeats", type=int, default=5)
    for p in (batch, every):
        p.add_argument("--batch-n", dest="batch_n", type=int, default=64, help="batch64: number of NLPs")
    for p in (gpu, every):
        p.add_argument("--n", type=int, default=4096, help="gpu: number of NLPs")
        p.add_argument("--dtype", choices=("float32", "float64"), default="float32")
        p.add_argument("--block-size", type=int, default=8)
        p.add_argument("--linear-solver", choices=("scan", "cyclic", "lapack"), default="scan",
                       help="banded solve: sequential block Cholesky or cyclic reduction")
        p.add_argument("--ipopt-seconds-per-nlp", type=float, default=None)
    batch.add_argument("--n", dest="batch_n", type=int, default=64, help="number of NLPs")
    args = parser.parse_args(argv)

    def with_repeats(default):
        ns = argparse.Namespace(**vars(args))
        ns.repeats = args.repeats if args.repeats is not None else default
        return ns

    if args.command in ("single", "all"):
        run_single(with_repeats(10))
    if args.command in ("batch64", "all"):
        ns = with_repeats(5)
        ns.n = args.batch_n
        run_batch64(ns)
    if args.command in ("gpu", "all"):
        run_gpu(with_repeats(5))
    return 0


if __name__ == "__main__":
    sys.exit(main())
