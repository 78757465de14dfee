"""The NLP batch split over several (host CPU) devices gives the unsharded results."""

from __future__ import annotations

import json
import os
import subprocess
import sys

SNIPPET = r"""
import json, numpy as np, jax
from lgpjax.lgp.instances import mixed_batch_problems
from lgpjax.nlp import SolverOptions, solve_problems
from lgpjax.nlp.sharding import batch_mesh
problems = mixed_batch_problems(5, 2, ("static", "window", "moving"))
plain = solve_problems(problems, SolverOptions())
sharded = solve_problems(problems, SolverOptions(), mesh=batch_mesh(4))
print(json.dumps({
    "devices": len(jax.devices()),
    "cost": max(abs(a.cost - b.cost) / max(1.0, abs(a.cost)) for a, b in zip(plain, sharded)),
    "trajectory": max(float(np.max(np.abs(a.trajectory - b.trajectory))) for a, b in zip(plain, sharded)),
    "verdicts": [a.feasible == b.feasible and a.status == b.status for a, b in zip(plain, sharded)],
}))
"""


def test_sharded_over_four_cpu_devices_equals_unsharded(tmp_path):
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=4", "LGPJAX_CACHE": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", SNIPPET], env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["devices"] == 4
    assert result["cost"] < 1e-9 and result["trajectory"] < 1e-7
    assert all(result["verdicts"])
