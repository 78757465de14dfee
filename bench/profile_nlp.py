"""Profile a batched JAX trajectory-NLP solve: a JAX profiler trace plus a per-stage time breakdown.

Usage::

    python bench/profile_nlp.py [--problems mixed|single] [--n 64] [--dtype float64]
        [--linear-solver scan|steps|kernel|cyclic] [--block-size 2] [--out out/profile_nlp] [--no-trace]

Writes a trace of one solve (after compile) to ``--out`` (Perfetto / TensorBoard; under the
git-ignored ``out/``), then prints, for this bucket and batch width:

* the solve's wall time after compile and its Newton steps (max and sum over the batch);
* the stages of one Newton step, each jitted alone on the same batch: the band assembly
  from the carried geometry, the banded solve, one line-search candidate (the geometry
  with derivatives at ``x + dx``: the one disc pass a step costs), the outer update;
  the sum of the stages times the batch's steps estimates where the solve's time goes;
* a floor for one Newton step: the bytes the step must move at least (the iterate, the
  bands written and read once, the disc data read once, the geometry written once) over
  a memory bandwidth (``--bandwidth``, bytes/s), and its flops (about 60 per disc and step
  for the soft-min with derivatives, 80 per step for the banded solve) over ``--flops``.

The stage functions are the solver's own (``lgpjax.nlp.newton``); the trace shows them
under the ``jax.named_scope`` names assembly, linear_solve, line_search and outer_update.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.nlp import hardware  # noqa: E402
from lgpjax.lgp.instances import mixed_batch_problems, single_benchmark_problem  # noqa: E402
from lgpjax.nlp import SolverOptions, newton  # noqa: E402
from lgpjax.nlp.batch import build_batch, to_device  # noqa: E402
from lgpjax.nlp.solver import solve  # noqa: E402


def _time(fn, *args, repeat: int = 10) -> float:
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
    parser.add_argument("--n", type=int, default=64)
    parser.add_argument("--dtype", choices=("float64", "float32"), default="float64")
    parser.add_argument("--linear-solver", default="auto")
    parser.add_argument("--distance-dtype", default=None, choices=(None, "float32", "float64"))
    parser.add_argument("--chunk-lanes", type=int, default=None)
    parser.add_argument("--block-size", type=int, default=2)
    parser.add_argument("--out", default=str(ROOT / "out" / "profile_nlp"))
    parser.add_argument("--no-trace", action="store_true")
    parser.add_argument("--bandwidth", type=float, default=10e9, help="memory bandwidth for the floor (bytes/s)")
    parser.add_argument("--flops", type=float, default=20e9, help="arithmetic rate for the floor (flop/s)")
    parser.add_argument("--json", default=None, help="write the table as JSON here")
    args = parser.parse_args()

    hw = hardware()
    if args.problems == "mixed":
        problems = mixed_batch_problems(args.n, 0, ("static", "window", "moving"))
    else:
        problems = [single_benchmark_problem(k) for k in range(args.n)]
    options = SolverOptions(dtype=args.dtype, linear_solver=args.linear_solver, block_size=args.block_size,
                            distance_dtype=args.distance_dtype, chunk_lanes=args.chunk_lanes)
    host_batch = build_batch(problems)
    N, S = host_batch.init.shape[:2]
    M = host_batch.obs_mask.shape[1] + host_batch.mov_mask.shape[1]
    print(f"hardware: {hw['cpu']}, {hw['cpu_count']} CPUs; {hw['devices']}")
    print(f"profile: {N} NLPs ({args.problems}), padded steps {S}, discs {M}, {args.dtype}, "
          f"{args.linear_solver} (block {args.block_size})")
    with jax.enable_x64(args.dtype == "float64"):
        batch = to_device(host_batch, args.dtype)
        start = time.perf_counter()
        out = jax.block_until_ready(solve(batch, options))
        first = time.perf_counter() - start
        solve_s = _time(lambda b: solve(b, options), batch, repeat=3)
        if not args.no_trace:
            with jax.profiler.trace(args.out):
                jax.block_until_ready(solve(batch, options))
        steps = np.asarray(out.iterations)
        static = options.static
        prm = jax.tree.map(lambda v: jnp.asarray(v, batch.init.dtype), options.params())
        each = newton.per_problem
        state = jax.jit(lambda b: each(static, lambda p: newton.init_state(p, prm, static), b))(batch)
        assemble = jax.jit(lambda st, b: each(static, lambda s, p: newton.damped_system(s, p, static), st, b))
        D, L1, L2, g = assemble(state, batch)
        linear = jax.jit(lambda D, L1, L2, g: newton.solve_bands(D, L1, L2, g, static))
        dx = -linear(D, L1, L2, g)
        candidate = jax.jit(lambda st, b, d: each(static, lambda s, p, dd: newton.geometry_of(s.x + dd, p, static), st, b, d))
        outer = jax.jit(lambda st, b: each(static, lambda s, p: newton.outer_update(s, p, prm), st, b))
        stages = {
            "assembly": _time(assemble, state, batch),
            "linear_solve": _time(linear, D, L1, L2, g),
            "line_search_candidate": _time(candidate, state, batch, dx),
            "outer_update": _time(outer, state, batch),
        }
        step_s = stages["assembly"] + stages["linear_solve"] + stages["line_search_candidate"]
    item = 8 if args.dtype == "float64" else 4
    bytes_step = N * item * (2 * S * 2 + 2 * 10 * S + M * (S + 1) * 2 + 9 * S)
    flops_step = N * (60 * M * (S + 1) + 80 * 2 * S + 100 * S)
    floor = max(bytes_step / args.bandwidth, flops_step / args.flops)
    print(f"  solve: first call {first:.2f} s, after compile {solve_s:.3f} s; Newton steps max {steps.max()}, "
          f"sum {steps.sum()} (mean {steps.mean():.1f})")
    for name, t in stages.items():
        print(f"  {name:>22}: {t * 1e3:8.3f} ms per call ({t / N * 1e6:7.1f} us per problem)")
    print(f"  one Newton step (assembly + solve + one candidate): {step_s * 1e3:.3f} ms; x max steps "
          f"{steps.max()} = {step_s * steps.max():.3f} s (the uncompacted batch), the solve took {solve_s:.3f} s")
    print(f"  floor of one step: {bytes_step / 1e6:.2f} MB at {args.bandwidth / 1e9:.0f} GB/s and "
          f"{flops_step / 1e6:.1f} Mflop at {args.flops / 1e9:.0f} Gflop/s -> {floor * 1e3:.3f} ms; "
          f"measured / floor = {step_s / floor:.1f}x")
    record = {"command": " ".join(["python", *sys.argv]), "hardware": hw, "n": N, "steps_padded": S, "discs": M,
              "dtype": args.dtype, "linear_solver": args.linear_solver, "first_call_s": first, "solve_s": solve_s,
              "newton_steps_max": int(steps.max()), "newton_steps_sum": int(steps.sum()), "stage_s": stages,
              "step_s": step_s, "floor_step_s": floor, "bytes_step": bytes_step, "flops_step": flops_step}
    if args.json:
        Path(args.json).write_text(json.dumps(record, indent=1) + "\n")
        print(f"saved {args.json}")


if __name__ == "__main__":
    main()
