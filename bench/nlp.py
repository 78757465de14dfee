"""Benchmarks of the batched JAX trajectory-NLP solver against IPOPT (CasADi) measured in the same run.

Subcommands (every one prints the hardware, its ratio against the baseline of the same run,
and saves ``bench/results/nlp_<subcommand>_<date>.json`` with the exact command line)::

    python bench/nlp.py single  [--humans static] [--repeats R]
    python bench/nlp.py batch   [--n 64] [--humans static,window,moving] [--starts K] [--repeats R]
    python bench/nlp.py cli     [--n 64] [--humans ...]
    python bench/nlp.py compile [--n 64]
    python bench/nlp.py warm    [--n 16] [--shift 10]
    python bench/nlp.py ipopt-sample [--n 32]
    python bench/nlp.py unseen  [--n 64] [--seed 101]
    python bench/nlp.py discs   [--counts 64,512,4096]
    python bench/nlp.py gpu     [--n 4096] [--configs float32:8:cyclic,float64:8:cyclic] [--repeats R]

* ``single``: one NLP of T = 450 (a 25-action skeleton: 6 pick-and-place pairs and a final
  move, three human discs; :func:`lgpjax.lgp.instances.single_benchmark_problem`), JAX
  ``solve_problems`` warm median against IPOPT's solve time (median over repeats).
* ``batch``: ``--n`` mixed NLPs (1-6 objects, T 70..450, 2-4 human discs of the given
  kinds; :func:`~lgpjax.lgp.instances.mixed_batch_problems`), one ``solve_problems`` call
  warm (median) against IPOPT solving them one by one (sum of solve times); accuracy:
  cost gap to IPOPT over the pairs both solve (median / p95 / max), feasibility agreement.
* ``cli``: the same problems through ``lgpjax nlp solve`` in two fresh processes (the
  first fills the persistent compilation cache); the wall time of the second process
  against IPOPT's summed solve time.
* ``compile``: cold compile time of one bucket in a fresh process with the cache off,
  and the number of compiled variants a solve of ``--n`` problems needs; then, in another fresh
  process, the default ``solve_problems`` call of the ``--n`` problems cold (its own buckets).
* ``warm``: Newton steps of a cold solve against a re-solve from the elapsed time
  (``--shift`` steps later, warm-started from the shifted solution).
* ``ipopt-sample``: IPOPT verdicts on the first ``--n`` problems of the ``gpu`` instance
  set, saved for the ``gpu`` run (which has no CasADi) to compare against.
* ``dtype``: float32 against float64 (the baseline) on ``--n`` NLPs of T = 450 per human-disc
  kind: feasibility verdicts, cost gaps, Newton steps.
* ``linesearch``: warm solve time and cost gap to IPOPT for ``--steps`` values of
  ``SolverOptions.line_search_steps`` on ``--n`` mixed NLPs and 24 of T = 450.
* ``unseen``: ``--n`` problems of ``lgpjax nlp example --seed S`` (not the benchmark set), JAX
  with and without homotopy starts against IPOPT: cost gaps, the worst cost ratios, time.
* ``discs``: ``lgpjax nlp solve`` of one NLP of T = 70 with 64 / 512 / 4096 static discs, each
  in a fresh process with the compilation cache off: wall time, peak RSS, verdict.
* ``gpu``: ``--n`` NLPs of T = 450 per configuration ``dtype:block_size:linear_solver[:compact]``
  (one :func:`lgpjax.nlp.solver.solve_device` call, or with ``compact`` :func:`~lgpjax.nlp.solver.solve`,
  which compacts finished problems on the device); compile time, median time, NLPs/s,
  verdicts against the IPOPT sample, and a memory-traffic floor.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

RESULTS = ROOT / "bench" / "results"
BANDWIDTH = {"H200": 4.8e12, "H100": 3.35e12, "A100": 2.0e12}  # bytes/s, datasheet


def hardware() -> dict:
    import jax

    devices = jax.devices()
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "jax": jax.__version__, "devices": [str(d) for d in devices],
            "device_kind": devices[0].device_kind if devices else None}


def _print_hardware(hw: dict) -> None:
    print(f"hardware: {hw['cpu']}, {hw['cpu_count']} CPUs; jax {hw['jax']} on {hw['devices']}")


def save(name: str, record: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    path = RESULTS / f"nlp_{name}_{stamp}.json"
    record = {"command": " ".join(["python", *sys.argv]), "date": stamp, "load_average_at_save": os.getloadavg(), **record}
    path.write_text(json.dumps(record, indent=1, default=float) + "\n")
    print(f"saved {path.relative_to(ROOT)}")
    return path


def _kinds(text: str) -> tuple[str, ...]:
    return tuple(k for k in text.split(",") if k)


def _median(xs) -> float:
    return float(statistics.median(xs))


def _timed(fn, repeats: int):
    start = time.perf_counter()
    out = fn()
    first = time.perf_counter() - start
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return out, first, times


def _statuses(solutions) -> dict:
    out: dict[str, int] = {}
    for s in solutions:
        out[s.status] = out.get(s.status, 0) + 1
    return out


def accuracy(jax_solutions, ipopt_solutions) -> dict:
    """Cost gap (%) over the pairs both solve feasibly, feasibility agreement, false infeasibility."""
    gaps = [100.0 * (j.cost - i.cost) / abs(i.cost) for j, i in zip(jax_solutions, ipopt_solutions)
            if j.feasible and i.feasible]
    return {
        "pairs": len(gaps),
        "gap_median_percent": float(np.median(gaps)) if gaps else None,
        "gap_p95_percent": float(np.percentile(gaps, 95)) if gaps else None,
        "gap_max_percent": float(np.max(gaps)) if gaps else None,
        "feasible_jax": sum(j.feasible for j in jax_solutions),
        "feasible_ipopt": sum(i.feasible for i in ipopt_solutions),
        "infeasible_where_ipopt_feasible": sum(i.feasible and not j.feasible for j, i in zip(jax_solutions, ipopt_solutions)),
        "max_violation_jax": max(j.max_violation for j in jax_solutions),
    }


def _print_accuracy(acc: dict, ours: str = "jax", reference: str = "IPOPT") -> None:
    if acc["pairs"]:
        print(f"  accuracy: cost gap to {reference} median {acc['gap_median_percent']:+.3f}%, p95 {acc['gap_p95_percent']:+.3f}%, "
              f"max {acc['gap_max_percent']:+.2f}% over {acc['pairs']} pairs; feasible {ours} {acc['feasible_jax']} / "
              f"{reference} {acc['feasible_ipopt']}; {ours} infeasible where {reference} is feasible: "
              f"{acc['infeasible_where_ipopt_feasible']}; max violation {acc['max_violation_jax']:.1e} m")


def _ipopt(problems):
    from lgpjax.nlp.ipopt import solve_problems_ipopt

    start = time.perf_counter()
    solutions = solve_problems_ipopt(problems)
    return solutions, sum(s.time_s for s in solutions), time.perf_counter() - start


# -- single / batch ----------------------------------------------------------------------------


def run_single(args) -> dict:
    from lgpjax.lgp.instances import single_benchmark_problem
    from lgpjax.nlp import SolverOptions, solve_problems
    from lgpjax.nlp.ipopt import IpoptNLP

    hw = hardware()
    _print_hardware(hw)
    problem = single_benchmark_problem(args.seed, _kinds(args.humans))
    options = SolverOptions(starts=args.starts)
    print(f"single: T={problem.T}, {len(problem.waypoints)} waypoints, {len(problem.obstacles)} discs ({args.humans})")
    (sol,), first, times = _timed(lambda: solve_problems([problem], options), args.repeats)
    jax_s = _median(times)
    nlp = IpoptNLP(problem)
    runs = [nlp.solve() for _ in range(args.ipopt_repeats)]
    ipopt_s = _median([r.time_s for r in runs])
    ratio = ipopt_s / jax_s
    acc = accuracy([sol], [runs[-1]])
    print(f"  jax   : first call {first:.2f} s, median {jax_s * 1e3:.1f} ms; {sol.status}, cost {sol.cost:.2f}, "
          f"{sol.iterations} Newton steps")
    print(f"  ipopt : median {ipopt_s * 1e3:.1f} ms; {runs[-1].status}, cost {runs[-1].cost:.2f}, {runs[-1].iterations} iterations")
    print(f"  ratio : IPOPT / JAX = {ratio:.1f}x (target >= 10x)")
    _print_accuracy(acc)
    return save("single", {"hardware": hw, "humans": args.humans, "T": problem.T, "jax_first_s": first,
                           "jax_median_s": jax_s, "jax_times_s": times, "jax_iterations": sol.iterations,
                           "ipopt_median_s": ipopt_s, "ipopt_iterations": runs[-1].iterations, "ratio": ratio,
                           "accuracy": acc})


def run_batch(args) -> dict:
    from lgpjax.lgp.instances import mixed_batch_problems
    from lgpjax.nlp import SolverOptions, solve_problems

    hw = hardware()
    _print_hardware(hw)
    problems = mixed_batch_problems(args.n, args.seed, _kinds(args.humans))
    Ts = [p.T for p in problems]
    print(f"batch: {len(problems)} NLPs, T {min(Ts)}..{max(Ts)}, {args.humans} human discs, starts {args.starts}")
    options = SolverOptions(starts=args.starts)
    sols, first, times = _timed(lambda: solve_problems(problems, options), args.repeats)
    jax_s = _median(times)
    ipopt_sols, ipopt_sum, _ = _ipopt(problems)
    ratio = ipopt_sum / jax_s
    acc = accuracy(sols, ipopt_sols)
    steps = [s.iterations for s in sols]
    print(f"  jax   : first call {first:.1f} s, warm median {jax_s:.3f} s ({len(problems) / jax_s:.1f} NLPs/s); "
          f"Newton steps median {np.median(steps):.0f}, max {max(steps)}; {_statuses(sols)}")
    print(f"  ipopt : one by one, summed solve time {ipopt_sum:.2f} s; iterations median "
          f"{np.median([s.iterations for s in ipopt_sols]):.0f}; {_statuses(ipopt_sols)}")
    print(f"  ratio : IPOPT summed / JAX warm = {ratio:.1f}x (target >= 10x)")
    _print_accuracy(acc)
    return save("batch", {"hardware": hw, "n": args.n, "humans": args.humans, "starts": args.starts, "T": Ts,
                          "jax_first_s": first, "jax_median_s": jax_s, "jax_times_s": times, "jax_newton_steps": steps,
                          "ipopt_sum_s": ipopt_sum, "ipopt_iterations": [s.iterations for s in ipopt_sols],
                          "ratio": ratio, "accuracy": acc, "jax_statuses": _statuses(sols)})


# -- cli / compile -------------------------------------------------------------------------------


def _lgpjax(*argv, env=None) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "lgpjax", *argv], check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def run_cli(args) -> dict:
    from lgpjax.lgp.instances import mixed_batch_problems
    from lgpjax.nlp.io import write_problems

    hw = hardware()
    _print_hardware(hw)
    problems = mixed_batch_problems(args.n, args.seed, _kinds(args.humans))
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "LGPJAX_CACHE": str(Path(tmp) / "cache")}
        path = Path(tmp) / "p.jsonl"
        write_problems(path, problems)
        first = _lgpjax("nlp", "solve", str(path), "--out", str(Path(tmp) / "s1.jsonl"), env=env)
        second = _lgpjax("nlp", "solve", str(path), "--out", str(Path(tmp) / "s2.jsonl"), env=env)
        import_only = min(_timed(lambda: subprocess.run([sys.executable, "-c", "import jax; jax.numpy.zeros(1)"],
                                                        check=True), 2)[2])
    _, ipopt_sum, _ = _ipopt(problems)
    ratio = ipopt_sum / second
    print(f"cli: {args.n} NLPs ({args.humans}); first process {first:.1f} s (fills the compilation cache), "
          f"second {second:.2f} s (of it: python + jax import {import_only:.2f} s)")
    print(f"  ipopt summed solve time {ipopt_sum:.2f} s; ratio IPOPT / second process = {ratio:.1f}x (target >= 5x)")
    return save("cli", {"hardware": hw, "n": args.n, "humans": args.humans, "first_process_s": first,
                        "second_process_s": second, "jax_import_s": import_only, "ipopt_sum_s": ipopt_sum, "ratio": ratio})


_COMPILE_SNIPPET = r"""
import json, sys, time
from lgpjax.lgp.instances import mixed_batch_problems
from lgpjax.nlp import SolverOptions, solve_problems, bucket_for
from lgpjax.nlp.solver import compiled_variants
n = int(sys.argv[1])
problems = mixed_batch_problems(n, 0, ("static", "window", "moving"))
one = [problems[0]]
bucket = bucket_for(problems)
t = time.perf_counter(); solve_problems(one, SolverOptions(), bucket=bucket, batch_size=1); single = time.perf_counter() - t
t = time.perf_counter(); solve_problems(problems, SolverOptions(), bucket=bucket); batch = time.perf_counter() - t
print(json.dumps({"single_bucket_first_call_s": single, "batch_first_call_s": batch, "compiled_variants": compiled_variants(),
                  "bucket": list(bucket)}))
"""


_DEFAULT_CALL_SNIPPET = r"""
import json, sys, time
from lgpjax.lgp.instances import mixed_batch_problems
from lgpjax.nlp import solve_problems
from lgpjax.nlp.solver import compiled_variants
problems = mixed_batch_problems(int(sys.argv[1]), 0, ("static", "window", "moving"))
t = time.perf_counter(); solve_problems(problems); first = time.perf_counter() - t
t = time.perf_counter(); solve_problems(problems); second = time.perf_counter() - t
print(json.dumps({"default_first_call_s": first, "default_second_call_s": second,
                  "default_compiled_variants": compiled_variants()}))
"""


def run_compile(args) -> dict:
    hw = hardware()
    _print_hardware(hw)
    env = {**os.environ, "LGPJAX_COMPILE_CACHE": "0"}

    def fresh(snippet: str) -> dict:
        out = subprocess.run([sys.executable, "-c", snippet, str(args.n)], check=True, env=env,
                             capture_output=True, text=True).stdout.strip().splitlines()[-1]
        return json.loads(out)

    record = fresh(_COMPILE_SNIPPET)
    print(f"compile (cache off, fresh process): one problem of bucket {record['bucket']}: first call "
          f"{record['single_bucket_first_call_s']:.1f} s (compile + solve); then {args.n} problems "
          f"(cold, target <= 10 s): {record['batch_first_call_s']:.1f} s; {record['compiled_variants']} compiled variants")
    record.update(fresh(_DEFAULT_CALL_SNIPPET))
    print(f"  the default call alone (no bucket: horizon buckets) in another fresh process: first "
          f"{record['default_first_call_s']:.1f} s (target <= 10 s), second {record['default_second_call_s']:.2f} s; "
          f"{record['default_compiled_variants']} compiled variants")
    return save("compile", {"hardware": hw, "n": args.n, **record})


# -- unseen problems, homotopy starts -----------------------------------------------------------


def run_unseen(args) -> dict:
    """Problems of ``lgpjax nlp example --seed S`` (not the benchmark's): JAX with and without homotopy
    starts (warm, same process) against IPOPT one by one: cost gaps, worst problems, time."""
    from dataclasses import replace as _replace

    from lgpjax.lgp.instances import example_problems
    from lgpjax.nlp import SolverOptions, solve_problems

    hw = hardware()
    _print_hardware(hw)
    problems = example_problems(args.n, seed=args.seed, disc_kinds=_kinds(args.humans))
    ipopt_sols, ipopt_sum, _ = _ipopt(problems)
    rows = {}
    for name, homotopy in (("homotopy_off", False), ("homotopy_on", True)):
        options = SolverOptions(homotopy=homotopy)
        sols, first, times = _timed(lambda: solve_problems(problems, options), args.repeats)
        acc = accuracy(sols, ipopt_sols)
        ratios = sorted(((j.cost / i.cost, p.id) for j, i, p in zip(sols, ipopt_sols, problems)
                         if j.feasible and i.feasible), reverse=True)[:5]
        rows[name] = {"first_call_s": first, "warm_median_s": _median(times), "accuracy": acc,
                      "worst_cost_ratios": ratios, "steps_median": float(np.median([s.iterations for s in sols])),
                      "false_claims": sum(s.feasible and s.max_violation > 1e-3 for s in sols)}
        print(f"  {name:>13}: warm {_median(times):.2f} s (first {first:.1f} s); ratio IPOPT / JAX {ipopt_sum / _median(times):.2f}x; "
              f"worst cost ratios {[(round(r, 2), i) for r, i in ratios[:3]]}")
        _print_accuracy(acc)
    cost = rows["homotopy_on"]["warm_median_s"] / rows["homotopy_off"]["warm_median_s"]
    print(f"  ipopt summed solve time {ipopt_sum:.2f} s; homotopy starts cost {cost:.2f}x the time; load {os.getloadavg()}")
    return save("unseen", {"hardware": hw, "n": args.n, "seed": args.seed, "humans": args.humans,
                           "ipopt_sum_s": ipopt_sum, "ipopt_iterations_median": float(np.median([s.iterations for s in ipopt_sols])),
                           "rows": rows, "homotopy_time_factor": cost, "load_average": os.getloadavg()})


# -- disc scaling -------------------------------------------------------------------------------


def many_disc_problem(n_discs: int, seed: int = 0, T: int = 70):
    """One NLP of ``T`` steps from (0, 0) to the circle around (4, 0) with ``n_discs`` static discs:
    two beside the straight path (they bind) and the rest scattered over a 60 m square, none
    within 0.4 m of the straight segment (so the problem stays feasible whatever their number)."""
    from lgpjax.nlp import NLPProblem, Obstacle, Waypoint

    rng = np.random.default_rng(seed)
    discs = [Obstacle((2.0, 0.25), 0.2, name="near-a"), Obstacle((3.0, -0.3), 0.15, name="near-b")]
    while len(discs) < n_discs:
        c = rng.uniform(-30.0, 30.0, 2)
        along = min(max(c[0], 0.0), 4.0)
        if np.hypot(c[0] - along, c[1]) > 0.4 + 0.1:
            discs.append(Obstacle((float(c[0]), float(c[1])), 0.1))
    return NLPProblem(f"discs-{n_discs}", (0.0, 0.0), T, (Waypoint(T, (4.0, 0.0), 0.3),), tuple(discs[:n_discs]))


def run_discs(args) -> dict:
    """``lgpjax nlp solve`` of one problem (T = 70) per disc count, each in a fresh process: wall time and peak RSS."""
    import resource

    from lgpjax.nlp.io import write_problems

    hw = hardware()
    _print_hardware(hw)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(v) for v in args.counts.split(",")):
            path = Path(tmp) / f"d{n}.jsonl"
            out = Path(tmp) / f"s{n}.jsonl"
            write_problems(path, [many_disc_problem(n, args.seed)])
            env = {**os.environ, "LGPJAX_COMPILE_CACHE": "0"}
            code = ("import resource, runpy, sys; sys.argv = ['lgpjax'] + sys.argv[1:]\n"
                    "from lgpjax.cli import main\nrc = main(sys.argv[1:])\n"
                    "print('RSS', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr); sys.exit(rc)")
            start = time.perf_counter()
            proc = subprocess.run([sys.executable, "-c", code, "nlp", "solve", str(path), "--out", str(out)],
                                  env=env, capture_output=True, text=True, timeout=args.timeout)
            wall = time.perf_counter() - start
            rss = [int(line.split()[1]) for line in proc.stderr.splitlines() if line.startswith("RSS")]
            record = json.loads(out.read_text()) if proc.returncode == 0 else {}
            row = {"discs": n, "exit_code": proc.returncode, "wall_s": wall, "peak_rss_mb": rss[0] / 1024 if rss else None,
                   "status": record.get("status"), "feasible": record.get("feasible"),
                   "iterations": record.get("iterations"), "load_average": os.getloadavg()}
            rows.append(row)
            print(f"  {n:5d} discs: exit {proc.returncode}, {wall:.1f} s, peak RSS {row['peak_rss_mb'] or 0:.0f} MB, "
                  f"{row['status']} ({row['iterations']} Newton steps); load {os.getloadavg()[0]:.1f}")
    return save("discs", {"hardware": hw, "T": 70, "compile_cache": "off", "rows": rows})


# -- warm starts --------------------------------------------------------------------------------


def shifted_problem(problem, solution, shift: int):
    """``problem`` re-posed ``shift`` steps later from its solution (x0 = x_shift, x_prev = x_{shift-1}), warm-started."""
    from dataclasses import replace

    from lgpjax.nlp.problem import Obstacle, Waypoint
    from lgpjax.nlp.warm import shifted_warm_start

    T = problem.T - shift
    waypoints = []
    for w in problem.waypoints:
        if w.last - shift < 1:
            continue
        waypoints.append(Waypoint(max(1, w.t - shift), w.center, w.radius, None if w.t_end is None else w.t_end - shift))
    obstacles = []
    for o in problem.obstacles:
        window = None if o.window is None else (max(0, o.window[0] - shift), o.window[1] - shift)
        if window is not None and window[1] < 0:
            continue
        centers = None if o.centers is None else np.asarray(o.centers)[shift:]
        obstacles.append(Obstacle(o.center, o.radius, window, centers, o.name))
    init, mult = shifted_warm_start(solution, shift, T)
    traj = solution.trajectory
    return replace(problem, id=problem.id + f"+{shift}", x0=tuple(traj[shift]), x_prev=tuple(traj[shift - 1]), T=T,
                   waypoints=tuple(waypoints), obstacles=tuple(obstacles), init=init, init_multipliers=mult)


def run_warm(args) -> dict:
    from lgpjax.lgp.instances import mixed_batch_problems
    from lgpjax.nlp import SolverOptions, solve_problems

    hw = hardware()
    _print_hardware(hw)
    problems = mixed_batch_problems(args.n, args.seed, _kinds(args.humans))
    cold = solve_problems(problems, SolverOptions())
    shifted = [shifted_problem(p, s, args.shift) for p, s in zip(problems, cold) if s.feasible and p.T > args.shift + 5]
    resolved = solve_problems(shifted, SolverOptions())
    recold = solve_problems([replace_init(p) for p in shifted], SolverOptions())
    ratios = [w.iterations / max(c.iterations, 1) for w, c in zip(resolved, recold)]
    steps_cold = [s.iterations for s in recold]
    steps_warm = [s.iterations for s in resolved]
    print(f"warm: {len(shifted)} problems re-solved {args.shift} steps later; Newton steps cold (same shifted problem, "
          f"default start) median {np.median(steps_cold):.0f}, warm median {np.median(steps_warm):.0f}; "
          f"warm / cold median {np.median(ratios):.2f}, max {max(ratios):.2f} (target <= 1/3); "
          f"warm feasible {sum(s.feasible for s in resolved)}/{len(resolved)}")
    return save("warm", {"hardware": hw, "n": len(shifted), "shift": args.shift, "cold_steps": steps_cold,
                         "warm_steps": steps_warm, "ratio_median": float(np.median(ratios)), "ratio_max": max(ratios)})


def replace_init(problem):
    from dataclasses import replace

    return replace(problem, init=None, init_multipliers=None)


# -- dtype ---------------------------------------------------------------------------------------


def run_dtype(args) -> dict:
    """float32 against float64 (the baseline, same run) on ``--n`` NLPs of T = 450 per human-disc kind."""
    from lgpjax.lgp.instances import single_benchmark_problem
    from lgpjax.nlp import SolverOptions
    from lgpjax.nlp.solver import solve_problems

    hw = hardware()
    _print_hardware(hw)
    rows = {}
    for kind in _kinds(args.humans):
        problems = [single_benchmark_problem(args.seed + k, (kind,)) for k in range(args.n)]
        out = {}
        for dtype in ("float64", "float32"):
            start = time.perf_counter()
            out[dtype] = solve_problems(problems, SolverOptions(dtype=dtype))
            out[dtype + "_s"] = time.perf_counter() - start
        a, b = out["float64"], out["float32"]
        row = {"n": args.n, "float64_as_reference": accuracy(b, a),
               "steps_median_float64": float(np.median([x.iterations for x in a])),
               "steps_median_float32": float(np.median([y.iterations for y in b])),
               "wall_s_float64_first_call": out["float64_s"], "wall_s_float32_first_call": out["float32_s"]}
        rows[kind] = row
        print(f"  {kind:>7}: float32 against float64, Newton steps median {row['steps_median_float64']:.0f} vs "
              f"{row['steps_median_float32']:.0f}")
        _print_accuracy(row["float64_as_reference"], "float32", "float64")
    return save("dtype", {"hardware": hw, "seed": args.seed, "rows": rows})


# -- line search ---------------------------------------------------------------------------------


def run_linesearch(args) -> dict:
    """Warm solve time and IPOPT agreement for several ``line_search_steps`` (IPOPT one by one, same run)."""
    from lgpjax.lgp.instances import mixed_batch_problems, single_benchmark_problem
    from lgpjax.nlp import SolverOptions, solve_problems

    hw = hardware()
    _print_hardware(hw)
    kinds = _kinds(args.humans)
    sets = {f"mixed{args.n}": mixed_batch_problems(args.n, args.seed, kinds),
            "T450": [single_benchmark_problem(args.seed + k, (kind,)) for k in range(8) for kind in kinds]}
    rows = {}
    for name, problems in sets.items():
        ipopt, ipopt_s, _ = _ipopt(problems)
        print(f"{name}: {len(problems)} NLPs; IPOPT feasible {sum(s.feasible for s in ipopt)}, summed {ipopt_s:.2f} s")
        rows[name] = {"n": len(problems), "ipopt_sum_s": ipopt_s, "by_steps": {}}
        for steps in (int(v) for v in args.steps.split(",")):
            options = SolverOptions(line_search_steps=steps)
            sols, _, times = _timed(lambda: solve_problems(problems, options), 1)
            row = {"warm_s": times[0], "ratio": ipopt_s / times[0],
                   "newton_steps_median": float(np.median([s.iterations for s in sols])),
                   "newton_steps_max": int(max(s.iterations for s in sols)), "statuses": _statuses(sols),
                   **accuracy(sols, ipopt)}
            rows[name]["by_steps"][steps] = row
            print(f"  line_search_steps={steps}: warm {row['warm_s']:.2f} s ({row['ratio']:.2f}x IPOPT), Newton steps "
                  f"median {row['newton_steps_median']:.0f} max {row['newton_steps_max']}")
            _print_accuracy(row)
    return save("linesearch", {"hardware": hw, "seed": args.seed, "humans": args.humans, "rows": rows})


# -- gpu -----------------------------------------------------------------------------------------


def gpu_instances(n: int, seed: int, kinds):
    """``n`` NLPs of T = 450 (seeds ``seed .. seed + n - 1`` of the single benchmark problem)."""
    from lgpjax.lgp.instances import single_benchmark_problem

    return [single_benchmark_problem(seed + k, kinds) for k in range(n)]


def run_ipopt_sample(args) -> dict:
    problems = gpu_instances(args.n, args.seed, _kinds(args.humans))
    sols, total, _ = _ipopt(problems)
    print(f"ipopt-sample: {args.n} NLPs of T=450, feasible {sum(s.feasible for s in sols)}, summed solve {total:.1f} s")
    return save("ipopt_sample", {"hardware": hardware(), "n": args.n, "seed": args.seed, "humans": args.humans,
                                 "verdicts": {s.id: bool(s.feasible) for s in sols},
                                 "costs": {s.id: s.cost for s in sols}, "ipopt_sum_s": total})


def _latest(prefix: str) -> dict | None:
    files = sorted(RESULTS.glob(f"{prefix}_*.json"))
    return json.loads(files[-1].read_text()) if files else None


def run_gpu(args) -> dict:
    import jax

    from lgpjax.nlp import SolverOptions
    from lgpjax.nlp.batch import build_batch, to_device
    from lgpjax.nlp.solver import STATUS_NAMES, solve, solve_device

    hw = hardware()
    _print_hardware(hw)
    start = time.perf_counter()
    base = gpu_instances(min(args.n, args.distinct), args.seed, _kinds(args.humans))
    host_batch = build_batch(base)
    reps = -(-args.n // len(base))
    host_batch = type(host_batch)(*(np.concatenate([a] * reps)[: args.n] for a in host_batch))
    print(f"gpu: {args.n} NLPs of T=450 ({len(base)} distinct), bucket {tuple(host_batch.bucket)}; "
          f"host build {time.perf_counter() - start:.1f} s")
    sample = _latest("nlp_ipopt_sample")
    rows = []
    for config in args.configs.split(","):
        dtype, block, solver_name, *mode = config.split(":")
        compact = mode == ["compact"]
        options = SolverOptions(dtype=dtype, block_size=int(block), linear_solver=solver_name)
        try:
            with jax.enable_x64(dtype == "float64"):
                batch = jax.block_until_ready(to_device(host_batch, dtype))
                call = (lambda: solve(batch, options)) if compact else (lambda: solve_device(batch, options))
                out, first, times = _timed(lambda: jax.block_until_ready(call()), args.repeats)
                out = jax.device_get(out)
        except Exception as exc:  # one configuration failing (e.g. a kernel the backend rejects) is a result too
            message = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"[:500]
            print(f"  {config:>22}: FAILED {message}")
            rows.append({"config": config, "error": message})
            continue
        median = _median(times)
        statuses = {name: int(np.sum(out.status == i)) for i, name in enumerate(STATUS_NAMES)}
        agree = None
        if sample and sample.get("seed") == args.seed:
            ids = [p.id for p in base]
            jax_v = {ids[k]: bool(out.feasible[k]) for k in range(len(base))}
            common = [i for i in sample["verdicts"] if i in jax_v]
            agree = {"n": len(common), "ipopt_feasible": sum(sample["verdicts"][i] for i in common),
                     "jax_feasible": sum(jax_v[i] for i in common),
                     "jax_infeasible_where_ipopt_feasible": sum(sample["verdicts"][i] and not jax_v[i] for i in common)}
        steps = int(np.max(out.iterations))
        itemsize = 8 if dtype == "float64" else 4
        S, M = host_batch.init.shape[1], host_batch.obs_mask.shape[1] + host_batch.mov_mask.shape[1]
        bytes_solve = steps * itemsize * (2 * 2 * S * (1 + 2 + 3) + 2 * S * M * 2)  # model: iterate + bands read twice + disc data
        kind = (hw["device_kind"] or "").upper()
        bandwidth = next((bw for name, bw in BANDWIDTH.items() if name in kind), None)
        floor = args.n * bytes_solve / bandwidth if bandwidth else None
        row = {"config": config, "first_call_s": first, "median_s": median, "times_s": times,
               "nlps_per_s": args.n / median, "newton_steps_max": steps,
               "newton_steps_median": float(np.median(out.iterations)), "statuses": statuses,
               "feasible": int(np.sum(out.feasible)), "ipopt_sample": agree, "memory_floor_s": floor}
        rows.append(row)
        print(f"  {config:>22}: first {first:6.2f} s, median {median:7.4f} s, {args.n / median:8.0f} NLPs/s, "
              f"steps max {steps} median {row['newton_steps_median']:.0f}, feasible {row['feasible']}/{args.n}, "
              f"{statuses}" + (f"; vs IPOPT sample {agree}" if agree else ""))
    return save("gpu", {"hardware": hw, "n": args.n, "distinct": len(base), "humans": args.humans, "rows": rows})


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    commands = {name: sub.add_parser(name) for name in ("single", "batch", "cli", "compile", "warm", "ipopt-sample", "dtype", "linesearch", "gpu", "discs", "unseen")}
    defaults_n = {"single": 1, "batch": 64, "cli": 64, "compile": 64, "warm": 16, "ipopt-sample": 32, "dtype": 12, "linesearch": 64, "gpu": 4096, "discs": 1, "unseen": 64}
    for name, p in commands.items():
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--n", type=int, default=defaults_n[name])
        p.add_argument("--humans", default="static" if name in ("single", "gpu", "ipopt-sample") else "static,window,moving")
        p.add_argument("--repeats", type=int, default=5)
        p.add_argument("--starts", type=int, default=1)
    commands["single"].add_argument("--ipopt-repeats", type=int, default=5)
    commands["warm"].add_argument("--shift", type=int, default=10)
    commands["linesearch"].add_argument("--steps", default="6,3,2", help="comma-separated line_search_steps values")
    commands["gpu"].add_argument("--configs", default="float32:2:kernel:compact,float64:2:kernel:compact",
                                 help="comma-separated dtype:block_size:linear_solver[:compact] (compact: "
                                      "solve with compaction of finished problems; else one solve_device call)")
    commands["discs"].add_argument("--counts", default="64,512,4096", help="comma-separated disc counts")
    commands["discs"].add_argument("--timeout", type=float, default=900.0, help="seconds per process")
    commands["gpu"].add_argument("--distinct", type=int, default=1024, help="distinct instances (tiled to --n)")
    args = parser.parse_args(argv)
    run = {"single": run_single, "batch": run_batch, "cli": run_cli, "compile": run_compile, "warm": run_warm,
           "ipopt-sample": run_ipopt_sample, "dtype": run_dtype, "linesearch": run_linesearch,
           "gpu": run_gpu, "discs": run_discs, "unseen": run_unseen}[args.command]
    run(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
