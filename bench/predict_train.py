"""Training throughput of the motion networks (windows / s of the jitted train step).

Measures the train step of ``predict.train.MotionTrainer`` for a predictor config (default
``configs/predict/gpu.yaml``) on random windows of the config's shapes (throughput does not
depend on the values), and, as the baseline in the same run, the same step without the MJX
goal term (``loss.goal = 0``): the ratio is what differentiating through MuJoCo MJX costs.

    python bench/predict_train.py                                   # gpu.yaml on the default JAX device
    python bench/predict_train.py --config configs/predict/default.yaml --steps 30

Prints compile time, step time, windows / s and network calls / s (windows x chained calls),
the ratio, and the hardware; writes a JSON with the command line to ``bench/results/``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _measure(config, fk, table, steps: int, warmup: int, rng) -> dict:
    import jax
    import jax.numpy as jnp

    from predict.data import Windows
    from predict.train import NETWORKS, MotionTrainer

    w = config.windows
    n = min(w.max_train_windows, 20000)
    length = 1 + w.observed_steps + w.train_chunks * w.predicted_steps
    poses = (0.05 * rng.standard_normal((n, length, 66))).astype(np.float32)
    poses[:, :, 2] += 0.85
    windows = Windows("hand", poses, (0.3 * rng.standard_normal((n, w.train_chunks, 3))).astype(np.float32),
                      rng.integers(0, len(table), n).astype(np.int32), np.full(n, "bench", object), np.zeros(n, np.int64))
    trainer = MotionTrainer(config, fk, table)
    data, n_valid = trainer.device_data(windows)
    params, opt_state = trainer.init_state(NETWORKS[0])
    stats = {"pose_mean": jnp.zeros(66), "pose_std": jnp.ones(66), "vel_std": jnp.full(66, 0.05)}
    key = jax.random.key(0)
    goal_body, goal_on = jnp.asarray(0, jnp.int32), jnp.asarray(1.0, jnp.float32)

    def step(i, params, opt_state):
        return trainer._train_step(params, opt_state, data, n_valid, stats, goal_body, goal_on,
                                   jnp.asarray(i, jnp.int32), key, trainer.call_weights(NETWORKS[0]))

    t0 = time.perf_counter()
    params, opt_state, loss, _ = step(0, params, opt_state)
    jax.block_until_ready(loss)
    compile_s = time.perf_counter() - t0
    for i in range(1, 1 + warmup):
        params, opt_state, loss, _ = step(i, params, opt_state)
    jax.block_until_ready(loss)
    t0 = time.perf_counter()
    for i in range(steps):
        params, opt_state, loss, _ = step(1 + warmup + i, params, opt_state)
    jax.block_until_ready(loss)
    seconds = time.perf_counter() - t0
    b = config.train.batch_size
    return {"compile_s": round(compile_s, 2), "step_ms": round(1000 * seconds / steps, 3),
            "steps_per_s": round(steps / seconds, 3), "windows_per_s": round(steps * b / seconds, 1),
            "calls_per_s": round(steps * b * w.train_chunks / seconds, 1), "final_loss": float(loss)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "predict" / "gpu.yaml")
    parser.add_argument("--steps", type=int, default=50, help="timed steps (default 50)")
    parser.add_argument("--warmup", type=int, default=3, help="untimed steps after the compiling one")
    parser.add_argument("--out", type=Path, default=None, help="JSON result (default bench/results/predict_train_<backend>_<time>.json)")
    args = parser.parse_args(argv)

    import jax

    from lgpjax.data.human_model import make_body
    from predict.config import load_predict_config
    from predict.fk import GoalFK

    config = load_predict_config(args.config)
    rng = np.random.default_rng(0)
    fk = GoalFK.create()
    table = fk.body_table([make_body(np.random.default_rng(i), float(h)).offsets
                           for i, h in enumerate(rng.uniform(1.6, 1.9, 7))])
    with_fk = _measure(config, fk, table, args.steps, args.warmup, rng)
    no_goal = dataclasses.replace(config, loss=dataclasses.replace(config.loss, goal=0.0))
    without_fk = _measure(no_goal, fk, table, args.steps, args.warmup, rng)
    ratio = with_fk["step_ms"] / without_fk["step_ms"]
    hardware = {"backend": jax.default_backend(), "devices": [str(d) for d in jax.devices()],
                "device_kind": jax.devices()[0].device_kind, "machine": platform.machine(),
                "cpus": os.cpu_count(), "python": platform.python_version(), "jax": jax.__version__}
    w, t, m = config.windows, config.train, config.model
    print(f"config {args.config}: hidden {m.hidden}, batch {t.batch_size} windows x {w.train_chunks} chained calls "
          f"of {w.observed_steps} observed + {w.predicted_steps} predicted steps")
    print(f"hardware: {hardware['backend']} {hardware['device_kind']} ({hardware['cpus']} CPUs)")
    for name, r in (("with MJX goal loss", with_fk), ("without goal term (baseline)", without_fk)):
        print(f"  {name:<30} compile {r['compile_s']:7.1f} s  step {r['step_ms']:8.2f} ms  "
              f"{r['windows_per_s']:9.1f} windows/s  {r['calls_per_s']:9.1f} calls/s")
    print(f"  ratio (with / without the MJX goal term): {ratio:.2f}x step time")
    doc = {"command": " ".join([Path(sys.executable).name, *sys.argv]), "config": str(args.config),
           "settings": config.to_json(), "with_mjx_goal": with_fk, "without_goal_baseline": without_fk,
           "step_time_ratio": round(ratio, 3), "hardware": hardware,
           "date": datetime.now().isoformat(timespec="seconds")}
    out = args.out or ROOT / "bench" / "results" / (
        f"predict_train_{hardware['backend']}_{datetime.now().strftime('%Y%m%d-%H%M%S')}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    print(f"result: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
