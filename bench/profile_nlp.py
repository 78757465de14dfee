"""Profile a batched JAX trajectory-NLP solve: a JAX profiler trace plus a per-stage time breakdown.

Usage::

    python bench/profile_nlp.py [--problems mixed|single] [--n 64] [--dtype float64]
        [--block-size 2] [--linear-solver scan|cyclic|lapack] [--out out/profile_nlp] [--no-trace] [--json PATH]

Writes a trace of one solve (after compile) to ``--out`` (viewable in Perfetto /
TensorBoard; the default lies under the git-ignored ``out/``), then prints:

* compile time of the solver for this bucket;
* total solve time (after compile), and the host transfers (host->device batch,
  device->host result) separately;
* the stages of one Newton step, each jitted alone on the same batch and timed with
  ``block_until_ready``: residuals + Jacobians + band assembly (``newton_system``),
  factorisation + substitution (``solve_banded_batch``), the line search (merit at the
  full step, which is all a step evaluates unless a problem rejects it; and at every
  candidate, the worst case) and the outer (multiplier) update; multiplied by the iteration counts
  the solve actually used, they estimate where the solve's time goes.

The stage functions are the solver's own (``lgpjax.nlp.solver`` / ``banded``); the
trace shows the same stages under ``jax.named_scope`` names (residuals, jacobians,
factorisation, back_substitution, line_search).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

from lgpjax.nlp import banded, solver
from lgpjax.nlp.batch import build_batch
from lgpjax.nlp.instances import mixed_batch_problems, single_benchmark_problem


def _time(fn, *args, repeat: int = 5) -> float:
    """Median wall time (s) of ``fn(*args)`` after one warm-up call."""
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--problems", choices=("mixed", "single"), default="mixed")
    parser.add_argument("--n", type=int, default=64, help="number of problems (mixed) or copies (single)")
    parser.add_argument("--dtype", choices=("float64", "float32"), default="float64")
    parser.add_argument("--block-size", type=int, default=2)
    parser.add_argument("--linear-solver", choices=("scan", "cyclic", "lapack"), default="scan")
    parser.add_argument("--step-multiple", type=int, default=64)
    parser.add_argument("--out", default="out/profile_nlp", help="trace directory (git-ignored by default)")
    parser.add_argument("--no-trace", action="store_true")
    parser.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = parser.parse_args()

    if args.problems == "single":
        problems = [single_benchmark_problem()] * args.n
    else:
        problems = mixed_batch_problems(args.n)
    opts = solver.SolverOptions(
        dtype=args.dtype, block_size=args.block_size, step_multiple=args.step_multiple, linear_solver=args.linear_solver
    )
    host_batch = build_batch(problems, step_multiple=args.step_multiple)
    S, K, M = host_batch.bucket
    report: dict = {
        "device": str(jax.devices()[0]),
        "platform": platform.processor() or platform.machine(),
        "problems": args.problems,
        "n": len(problems),
        "bucket": [S, K, M],
        "dtype": args.dtype,
        "block_size": args.block_size,
        "mean_T": float(np.mean([p.T for p in problems])),
    }

    with jax.enable_x64(args.dtype == "float64"):
        start = time.perf_counter()
        batch = jax.block_until_ready(solver.to_device(host_batch, args.dtype))
        report["host_to_device_s"] = time.perf_counter() - start

        start = time.perf_counter()
        compiled = solver._solve_jit.lower(batch, opts).compile()
        report["compile_s"] = time.perf_counter() - start

        report["solve_s"] = _time(compiled, batch)
        out = jax.block_until_ready(compiled(batch))
        start = time.perf_counter()
        host_out = jax.device_get(out)
        report["device_to_host_s"] = time.perf_counter() - start
        iterations = np.asarray(host_out.iterations)
        outer = np.asarray(host_out.outer_iterations)
        report["newton_steps_max"] = int(iterations.max())
        report["newton_steps_mean"] = float(iterations.mean())
        report["outer_max"] = int(outer.max())
        report["statuses"] = {name: int(np.sum(host_out.status == i)) for i, name in enumerate(solver.STATUS_NAMES)}

        if not args.no_trace:
            os.makedirs(args.out, exist_ok=True)
            with jax.profiler.trace(args.out):
                jax.block_until_ready(compiled(batch))
            report["trace_dir"] = os.path.abspath(args.out)

        # --- stages of one Newton step, jitted alone on the same batch -------------------
        state = jax.vmap(lambda p: solver._init_state(p, opts))(batch)
        state = state._replace(exact=jnp.ones_like(state.exact))
        system = jax.jit(jax.vmap(lambda s, p: solver.newton_system(s.x, s, p, opts.hessian)))
        D, L1, L2, grad, _ = system(state, batch)
        linear = jax.jit(lambda d, l1, l2, g: banded.solve_banded_batch(d + 1e-6 * jnp.eye(2), l1, l2, g, opts.block_size, opts.linear_solver))
        dx = linear(D, L1, L2, grad)
        alphas = 0.5 ** jnp.arange(opts.line_search_steps, dtype=D.dtype)
        search = jax.jit(jax.vmap(lambda s, p, d: solver.line_merits(s, p, d, alphas[:1])))
        search_all = jax.jit(jax.vmap(lambda s, p, d: solver.line_merits(s, p, d, alphas)))
        update = jax.jit(jax.vmap(lambda s, p: solver._outer_update(s, p, opts)))
        step = jax.jit(lambda s, b: solver._newton_step_batch(s, b, opts))
        stages = {
            "residuals_jacobians_assembly": _time(system, state, batch),
            "factorisation_and_substitution": _time(linear, D, L1, L2, grad),
            "line_search": _time(search, state, batch, dx),
            "line_search_all_candidates": _time(search_all, state, batch, dx),
            "whole_newton_step": _time(step, state, batch),
            "outer_update": _time(update, state, batch),
        }
    report["stage_s_per_call"] = stages
    steps, n_outer = report["newton_steps_max"], report["outer_max"]
    estimate = {
        name: t * (n_outer if name == "outer_update" else steps)
        for name, t in stages.items()
        if name not in ("whole_newton_step", "line_search_all_candidates")
    }
    report["stage_s_estimated_in_solve"] = estimate

    print(f"device {report['device']}  {report['n']} {args.problems} problems  bucket (S, K, M) = {S, K, M}  "
          f"dtype {args.dtype}  block {args.block_size}")
    print(f"compile                      {report['compile_s']:9.3f} s")
    print(f"solve (after compile)        {report['solve_s'] * 1e3:9.2f} ms  "
          f"({report['solve_s'] / len(problems) * 1e3:.3f} ms per problem; "
          f"{steps} Newton steps, {n_outer} outer iterations for the slowest problem)")
    print(f"host -> device               {report['host_to_device_s'] * 1e3:9.2f} ms")
    print(f"device -> host               {report['device_to_host_s'] * 1e3:9.2f} ms")
    print("per call (stage jitted alone)       per call    x count = est. in solve")
    for name, t in stages.items():
        est = estimate.get(name)
        tail = f"  {est * 1e3:9.2f} ms" if est is not None else ""
        print(f"  {name:32s} {t * 1e3:8.3f} ms{tail}")
    print(f"statuses {report['statuses']}")
    if not args.no_trace:
        print(f"trace written to {report['trace_dir']}")
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=2)


if __name__ == "__main__":
    main()
