"""Lockstep planning with every NLP batch split over 4 host CPU devices equals planning on one.

Runs in a subprocess because the device count of a process is fixed when JAX starts.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from lgpjax.errors import ConfigError
from lgpjax.lgp.nlp_calls import NLPSettings

SNIPPET = r"""
import json, numpy as np, jax
from lgpjax.geometry.forecast import HumanForecast
from lgpjax.lgp import DYNAMIC, SINGLE, PlannerConfig, make_task, run_lockstep
from lgpjax.lgp.nlp_calls import NLPSettings
from lgpjax.paths import configs_dir
from lgpjax.geometry.scene import reference_scene
from lgpjax.symbolic import load_domain

domain, scene = load_domain(configs_dir() / "domains" / "set_table.pddl"), reference_scene()
shelf = np.asarray(scene.location("big_shelf").center, float)
towards = np.asarray(scene.robot_start, float) - shelf
tasks = []
for name, human in (("blocked", shelf + 0.83 * towards / np.linalg.norm(towards)), ("free", (3.0, -3.0))):
    forecast = HumanForecast(np.tile(np.asarray(human, float), (80, 1)))
    tasks.append(make_task(name, domain, scene, {"cup_red": (-2.2, 0.45, 0.9)},
                           {("agent-free",), ("agent-avoid-human",), ("on", "cup_red", "big_shelf")},
                           {("on", "cup_red", "table"), ("agent-at", "table")}, forecast))
out = {"devices": len(jax.devices()), "runs": []}
for mode in (SINGLE, DYNAMIC):
    plain = run_lockstep(tasks, mode, PlannerConfig(nlp=NLPSettings(retry_starts=1)))
    sharded = run_lockstep(tasks, mode, PlannerConfig(nlp=NLPSettings(retry_starts=1, devices=4)))
    for a, b in zip(plain, sharded):
        out["runs"].append({
            "same": [a[k] == b[k] for k in ("success", "failure_reason", "completion_steps", "n_replans")]
                    + [[p["skeleton"] for p in a["plans"]] == [p["skeleton"] for p in b["plans"]]],
            "path": float(np.max(np.abs(np.asarray(a["robot_path"]) - np.asarray(b["robot_path"])))),
            "success": a["success"]})
print(json.dumps(out))
"""


def test_lockstep_sharded_over_four_cpu_devices_equals_one_device(tmp_path):
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=4", "LGPJAX_CACHE": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", SNIPPET], env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["devices"] == 4 and len(result["runs"]) == 4
    assert all(all(r["same"]) for r in result["runs"])
    assert all(r["success"] for r in result["runs"])
    assert max(r["path"] for r in result["runs"]) < 1e-6


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "4"])
def test_device_count_is_checked(bad):
    with pytest.raises(ConfigError, match="nlp.devices"):
        NLPSettings(devices=bad)


def test_more_devices_than_the_process_has_is_a_clear_error():
    from lgpjax.lgp.nlp_calls import device_mesh

    with pytest.raises(ConfigError, match="devices=4096"):
        device_mesh(NLPSettings(devices=4096))


def test_eval_refuses_more_devices_than_the_process_has_before_any_work(tmp_path, capsys):
    from lgpjax.cli import main
    from lgpjax.paths import configs_dir

    out = tmp_path / "out"
    assert main(["eval", "--config", str(configs_dir() / "experiment_gt.yaml"), "--out", str(out),
                 "--devices", "4096"]) == 2
    assert "devices=4096" in capsys.readouterr().err and not out.exists()
