"""Experiment B: the planner plans on a predicted human, the executor checks the recorded one.

A tiny predictor (untrained GRUs of 8 units and a hand-set task reward, written to disk in the
format the loader reads) on two short generated segments, two prediction seeds each.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lgpjax.eval import runner
from lgpjax.eval.config import (
    ExperimentConfig,
    PredictionConfig,
    ReportConfig,
    load_experiment_config,
)
from lgpjax.eval.metrics import PAPER_EXPERIMENT_B, segment_key
from lgpjax.eval.report import HUMAN_COLOR, MODE_COLORS, PREDICTED_COLOR
from lgpjax.eval.prediction import PredictedHumans, PredictedRun, cut_after_carries
from lgpjax.geometry.forecast import CarryInterval, HumanForecast
from lgpjax.lgp import NLPSettings, PlannerConfig, make_task
from lgpjax.lgp.ground_truth import GroundTruthHuman
from lgpjax.lgp.human_obstacles import HumanObstacles
from lgpjax.lgp.lockstep import run_lockstep
from lgpjax.lgp.planner import ModeConfig
from lgpjax.paths import configs_dir
from lgpjax.geometry.scene import reference_scene
from lgpjax.symbolic import load_domain
from report_checks import check_animation_shows_the_robot_moving, check_report_table, color_mask

DOMAIN = load_domain(configs_dir() / "domains" / "set_table.pddl")


@pytest.fixture(scope="module")
def data_dir() -> Path:
    import os

    from lgpjax.data.cache import generate_atomically

    target = Path(os.environ["LGPJAX_CACHE"]) / "predict_tests_p4_p6"
    if not target.exists():
        generate_atomically(target, 0, recordings=["p4_1", "p6_1"])
    return target


@pytest.fixture(scope="module")
def tiny_model_config(data_dir, tmp_path_factory) -> Path:
    """A predictor config and its checkpoints: GRUs at their initialisation, a hand-set task reward."""
    import jax
    import jax.numpy as jnp

    from predict.checkpoint import save_checkpoint
    from predict.config import load_predict_config
    from predict.features import FEATURES
    from predict.policy import TaskPolicy
    from predict.train import NETWORK_BY_NAME, make_model, network_meta, stats_arrays

    work = tmp_path_factory.mktemp("tiny_predictor")
    path = work / "tiny.yaml"
    path.write_text(f"name: tiny\ndata_dir: {data_dir}\nworkdir: {work}\nmodel: {{hidden: 8}}\n"
                    "windows: {observed_steps: 4, predicted_steps: 10}\n")
    config = load_predict_config(path)
    stats = {"pose_mean": np.zeros(66), "pose_std": np.ones(66), "vel_std": np.ones(66)}
    model = make_model(config)
    for name in ("hand_goal", "pelvis_goal"):
        params = model.init(jax.random.key(0), jnp.zeros((1, 5, 66)), jnp.zeros((1, 3)), jnp.ones((1,)),
                            stats_arrays(stats))
        save_checkpoint(work / f"{name}.ckpt", params=params, opt_state={}, step=0, stats=stats,
                        meta=network_meta(NETWORK_BY_NAME[name], config))
    reward = {"cups_at_goal": 1.0, "plates_at_goal": 1.0, "jugbowl_at_goal": 1.0, "carry_where_needed": 0.5,
              "goal_reached": 2.0}
    theta = np.array([reward.get(f, 0.0) for f in FEATURES])
    (work / "policy.json").write_text(json.dumps({"policy": TaskPolicy(theta, 2).to_json()}))
    return path


def _config(model_config: Path, data_dir: Path, **report) -> ExperimentConfig:
    # the 4-carry segments of the two recordings (3), 2 of them spread: two short segments; the actual and the
    # predicted human keep 3 carries each, so the robot does what the prediction leaves (one object or more)
    return ExperimentConfig(
        name="tiny_b", data_dir=str(data_dir), min_carries=4, max_carries=4,
        human=GroundTruthHuman(carries_kept=3),
        prediction=PredictionConfig(enabled=True, model_config=str(model_config), train_if_missing=False,
                                    seeds=(0, 1), segments="spread", count=2, carries_kept=3),
        planner=PlannerConfig(timeout_steps=450, nlp=NLPSettings(retry_starts=1)),
        report=ReportConfig(**({"figures": False, "animation": False} | report)),
    )


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _picked(skeleton) -> set[str]:
    return {a[1] for a in skeleton if a[0] == "pick"}


def test_experiment_b_records_resume_and_the_plan_reads_the_prediction(tiny_model_config, data_dir, tmp_path,
                                                                      monkeypatch):
    config = _config(tiny_model_config, data_dir, figures=True, animation=True, animation_stride=40)
    out = tmp_path / "evalB"
    summary = runner.run_experiment(config, out, progress=False, log=lambda *_: None)
    records = _lines(out / "segments.jsonl")
    assert summary["n_segments"] == 2 and summary["n_runs"] == 4 and len(records) == 8
    keys = {(segment_key(r), r["mode"]) for r in records}
    assert len(keys) == 8 and {k[0][-1] for k in keys} == {0, 1}  # the key holds the run's seed
    for r in records:
        task_objects = set(r["segment"]["objects"])
        predicted = set(r["predicted_human_objects"])
        # the set IoU of the predicted human's objects, recomputed here
        assert r["iou"] == pytest.approx(len(predicted & task_objects) / len(predicted | task_objects))
        assert len(r["prediction"]["carries"]) <= 3 and r["prediction"]["n_steps"] <= r["prediction"]["full_steps"]
        assert len(r["predicted_human_path"]) == r["prediction"]["n_steps"]
        # the actual human is the recorded one cut after its 3rd carry, whatever was predicted
        assert r["human_objects"] == r["segment"]["objects"][:3]
        # the planner plans the objects the *prediction* leaves: task objects - predicted carries
        first = r["plans"][0]["skeleton"] if r["plans"] else None
        if first is not None:
            assert _picked(first) == task_objects - predicted
    # the two seeds of a segment are two different predictions, each shared by both modes of its run
    by_run = {}
    for r in records:
        by_run.setdefault(segment_key(r), []).append(r["predicted_human_path"])
    assert all(a == b for a, b in by_run.values())
    for seg in {k[:-1] for k in by_run}:
        assert by_run[(*seg, 0)][0] != by_run[(*seg, 1)][0]
    # the report's table: the records' numbers (and the summary's) beside the paper's Experiment B
    check_report_table((out / "report.md").read_text(), records, summary, ["single", "dynamic"], PAPER_EXPERIMENT_B)
    # the figures draw the actual human (red), the predictions (magenta) and the robots (the modes' colours)
    figures = out / "figures"
    for name in ("paths.png", "prediction_paths.png"):
        assert color_mask(figures / name, HUMAN_COLOR).sum() > 20, name
    assert color_mask(figures / "paths.png", PREDICTED_COLOR).sum() > 20
    assert color_mask(figures / "prediction_paths.png", PREDICTED_COLOR, 0.7).sum() > 20
    assert color_mask(figures / "paths.png", MODE_COLORS["single"]).sum() > 20
    assert color_mask(figures / "paths.png", MODE_COLORS["dynamic"]).sum() > 20
    assert color_mask(figures / "time_vs_progress.png", MODE_COLORS["dynamic"], 0.5).sum() > 10
    check_animation_shows_the_robot_moving(out / "animation.gif", 3)

    # resume: drop the last two records as a kill would have lost them; only those runs are redone
    lines = (out / "segments.jsonl").read_text().splitlines()
    (out / "segments.jsonl").write_text("\n".join(lines[:-2]) + "\n")
    lost = [(r["task"], r["mode"]) for r in records[-2:]]
    started, predicted = [], []
    real_lockstep = runner.run_lockstep

    def counting(tasks, mode, *args, **kwargs):
        started.extend((t.name, mode.name) for t in tasks)
        return real_lockstep(tasks, mode, *args, **kwargs)

    from lgpjax.eval import prediction

    real_predict = prediction.predict_runs

    def counting_predict(model, sources, tasks, *args):
        predicted.extend(t.name for t in tasks)
        return real_predict(model, sources, tasks, *args)

    monkeypatch.setattr(runner, "run_lockstep", counting)
    monkeypatch.setattr(prediction, "predict_runs", counting_predict)
    runner.run_experiment(config, out, resume=True, progress=False, write_report=False, log=lambda *_: None)
    assert sorted(started) == sorted(lost)
    assert set(predicted) == {name for name, _ in lost}  # predictions only for the runs still to do
    again = {(r["task"], r["mode"]): r for r in _lines(out / "segments.jsonl")}
    assert len(again) == 8
    for r in records[-2:]:
        redone = again[(r["task"], r["mode"])]
        assert redone["predicted_human_path"] == r["predicted_human_path"]  # equal seeds, equal predictions
        assert redone["success"] == r["success"]


def _walk_task(human: HumanForecast):
    scene = reference_scene()
    source = (-2.2, 0.45, 0.9)
    loc = scene.location_at(np.asarray(source))
    init = {("agent-free",), ("agent-avoid-human",), ("on", "cup_red", loc)}
    goal = {("on", "cup_red", "table"), ("agent-at", "table")}
    return make_task("walk", DOMAIN, scene, {"cup_red": source}, init, goal, human, human_duration_frames=1200)


def test_the_executor_catches_the_real_human_the_prediction_did_not_foresee():
    steps = 120
    far = HumanForecast(np.tile([3.0, -3.0], (steps, 1)))  # the prediction: the human stays in a corner
    mode = ModeConfig("dynamic_moving", replan=True, init_mode="nearest", human_obstacles=HumanObstacles("moving"))
    planner = PlannerConfig(timeout_steps=300, nlp=NLPSettings(retry_starts=1))

    def predicted_run(task):
        humans = PredictedHumans()
        humans.add(task, PredictedRun(far, steps, (), True, 0.0))
        return run_lockstep([task], mode, planner, forecaster=humans.forecaster)[0]

    alone = predicted_run(_walk_task(far))
    assert alone["success"], alone["failure_reason"]
    # the real human stands where the robot passes at step 15 (on its way, 1.5 s in)
    robot = np.asarray(alone["robot_path"])
    blocker = robot[15]
    real = HumanForecast(np.tile(blocker, (steps, 1)))
    fooled = predicted_run(_walk_task(real))
    # the plan follows the prediction, so the robot walks into the real human; the executor fails the run
    np.testing.assert_allclose(np.asarray(fooled["robot_path"])[:16], robot[:16], atol=1e-6)
    assert not fooled["success"] and fooled["failure_reason"].startswith("collision with human")
    gaps = np.linalg.norm(np.asarray(fooled["robot_path"]) - blocker, axis=1) - 0.3
    assert fooled["collisions"][0]["name"] == "human" and gaps.min() < -0.002
    # told the truth (the recorded human as the forecast), the same mode goes around it
    told = run_lockstep([_walk_task(real)], mode, planner)[0]
    assert told["success"], told["failure_reason"]
    assert np.min(np.linalg.norm(np.asarray(told["robot_path"]) - blocker, axis=1)) - 0.3 >= -0.002


def test_prediction_cut_and_configs():
    carries = (CarryInterval("cup_red", 5, 9), CarryInterval("jug", 20, 30), CarryInterval("bowl", 40, 44))
    forecast = HumanForecast(np.zeros((60, 2)), carries=carries)
    assert cut_after_carries(forecast, 2).n_steps == 31  # up to the end step 30 of the 2nd carry
    assert [c.obj for c in cut_after_carries(forecast, 2).carries] == ["cup_red", "jug"]
    assert cut_after_carries(forecast, 3).n_steps == 60 and cut_after_carries(forecast, None).n_steps == 60
    assert cut_after_carries(forecast, 0).n_steps == 0
    # seeing the actual human now: step 0 is the actual human (position, carried object), the rest predicted
    actual = HumanForecast(np.column_stack([np.arange(60.0), np.zeros(60)]), carries=(CarryInterval("jug", 8, 12),))
    task = _walk_task(actual)
    for observe in (False, True):
        humans = PredictedHumans(observe_current=observe)
        humans.add(task, PredictedRun(forecast, 60, (), True, 0.0))
        seen = humans.forecaster(task, 10)
        assert seen.n_steps == 50 and np.all(seen.positions[1:] == 0.0)
        assert seen.positions[0].tolist() == ([10.0, 0.0] if observe else [0.0, 0.0])
        assert seen.carrying(0) == (frozenset({"jug"}) if observe else frozenset())
        assert seen.carried_within(1, 49) == {"jug", "bowl"}  # the predicted carries of steps 10 .. 59
    shipped = load_experiment_config(configs_dir() / "experiment_pred.yaml")
    assert shipped.prediction.enabled and shipped.prediction.seeds == (0, 1, 2, 3, 4)
    assert shipped.prediction.count == 8 and [m.name for m in shipped.modes] == ["single", "dynamic"]
    moving = load_experiment_config(configs_dir() / "experiment_pred_moving.yaml")
    assert [m.human_obstacles.kind for m in moving.modes] == ["placements", "current", "moving"]
    assert load_experiment_config(configs_dir() / "experiment_pred_all.yaml").prediction.segments == "all"
    assert load_experiment_config(configs_dir() / "experiment_pred_observed.yaml").prediction.observe_current
    from lgpjax.errors import ConfigError

    with pytest.raises(ConfigError, match="prediction.seeds"):
        PredictionConfig(seeds=(1, 1))
