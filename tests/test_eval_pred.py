"""Experiment B: the planner plans on a predicted human; the world is the recorded human or the prediction.

A tiny predictor (untrained GRUs of 8 units and a hand-set task reward, written to disk in the
format the loader reads) on two short generated segments, two prediction seeds each.
"""

from __future__ import annotations

import dataclasses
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
from lgpjax.lgp.planner import DYNAMIC, SINGLE, ModeConfig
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


def _config(model_config: Path, data_dir: Path, world: str = "recorded", carries_kept: int | None = 3,
            repredict_every: int | None = None, **report) -> ExperimentConfig:
    # the 4-carry segments of the two recordings (3), 2 of them spread: two short segments; the actual and the
    # predicted human keep 3 carries each, so the robot does what the prediction leaves (one object or more)
    return ExperimentConfig(
        name="tiny_b", data_dir=str(data_dir), min_carries=4, max_carries=4,
        human=GroundTruthHuman(carries_kept=3),
        prediction=PredictionConfig(enabled=True, world=world, model_config=str(model_config), train_if_missing=False,
                                    seeds=(0, 1), segments="spread", count=2, carries_kept=carries_kept,
                                    repredict_every=repredict_every),
        planner=PlannerConfig(timeout_steps=450, nlp=NLPSettings(retry_starts=1)),
        modes=(SINGLE, DYNAMIC),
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
    assert shipped.prediction.world == "prediction" and shipped.prediction.carries_kept is None
    assert shipped.prediction.segments == "held_out"
    cut = load_experiment_config(configs_dir() / "experiment_pred_cut.yaml")
    assert cut.prediction.world == "prediction" and cut.prediction.carries_kept == 3
    recorded = load_experiment_config(configs_dir() / "experiment_pred_recorded.yaml")
    assert recorded.prediction.world == "recorded"
    assert [m.human_obstacles.kind for m in recorded.modes] == ["placements", "current", "moving"]
    assert recorded.modes[-1].park and len(recorded.modes[-1].waits) > 1  # planning in time
    assert load_experiment_config(configs_dir() / "experiment_pred_repredict.yaml").prediction.repredict_every == 1
    assert load_experiment_config(configs_dir() / "experiment_pred_all.yaml").prediction.segments == "all"
    assert load_experiment_config(configs_dir() / "experiment_pred_observed.yaml").prediction.observe_current
    from lgpjax.errors import ConfigError

    with pytest.raises(ConfigError, match="prediction.seeds"):
        PredictionConfig(seeds=(1, 1))
    with pytest.raises(ConfigError, match="repredict_every needs prediction.world: recorded"):
        PredictionConfig(world="prediction", repredict_every=1)
    with pytest.raises(ConfigError, match="prediction.world"):
        PredictionConfig(world="dream")


def test_world_prediction_makes_the_predicted_human_the_world(tiny_model_config, data_dir, tmp_path):
    config = _config(tiny_model_config, data_dir, world="prediction", carries_kept=None)
    config = dataclasses.replace(config, modes=config.modes[1:], reference_mode="dynamic")  # Dynamic LGP only
    out = tmp_path / "evalBw"
    summary = runner.run_experiment(config, out, progress=False, log=lambda *_: None)
    records = _lines(out / "segments.jsonl")
    assert len(records) == 4 and summary["prediction_split"]["segments"] == "spread"
    for r in records:
        assert r["world"] == "prediction"
        # the executed human is the uncut prediction: same path, its objects are the task objects it carries
        assert r["human_path"] == r["predicted_human_path"]
        assert r["prediction"]["n_steps"] == r["prediction"]["full_steps"]
        carried = [c["obj"] for c in r["prediction"]["carries"] if c["obj"] in r["segment"]["objects"]]
        assert r["human_objects"] == list(dict.fromkeys(carried))
        # the objects the predicted human carries end where the prediction put them down
        for c in r["prediction"]["carries"]:
            if c["obj"] in r["robot_objects"]:
                continue
            track = r["object_paths"][c["obj"]]
            moved = [p for p in track if p[0] >= c["end"] + 1]
            assert moved or track[-1][0] <= c["end"] + 1
    assert "World: the prediction (the paper's Experiment B)" in (out / "report.md").read_text()
    assert "Ignoring collisions" in (out / "report.md").read_text()


def test_object_tracks_follow_the_predicted_carries():
    from lgpjax.eval.prediction import object_tracks

    positions = np.column_stack([np.linspace(0, 1, 20), np.zeros(20)])
    forecast = HumanForecast(positions, carries=(CarryInterval("cup_red", 5, 9),))
    tracks = object_tracks(forecast, {("cup_red", 9): np.array([2.0, 3.0, 0.75])},
                           {"cup_red": np.array([-1.0, -1.0, 0.9])})
    t = tracks["cup_red"]
    assert t.shape == (20, 3)
    np.testing.assert_allclose(t[:5], np.tile([-1.0, -1.0, 0.9], (5, 1)))  # resting until the grasp
    np.testing.assert_allclose(t[5:10, :2], positions[5:10])  # with the human while carried
    np.testing.assert_allclose(t[10:], np.tile([2.0, 3.0, 0.75], (10, 1)))  # where it was put down


def test_the_forecaster_reads_the_newest_reprediction():
    first = HumanForecast(np.zeros((60, 2)))
    again = HumanForecast(np.ones((30, 2)), carries=(CarryInterval("jug", 0, 4),))
    task = _walk_task(HumanForecast(np.zeros((60, 2))))
    humans = PredictedHumans()
    humans.add(task, PredictedRun(first, 60, (), True, 0.0, repredictions={20: again}))
    assert humans.forecaster(task, 10).n_steps == 50 and np.all(humans.forecaster(task, 10).positions == 0)
    seen = humans.forecaster(task, 23)  # made at step 20, seen 3 steps later
    assert seen.n_steps == 27 and np.all(seen.positions == 1) and seen.carrying(0) == {"jug"}
    assert seen.carrying(2) == set()


def test_batched_predictions_equal_single_ones_and_a_mid_carry_start(tiny_model_config, data_dir):
    from lgpjax.data.loader import load_dataset
    from lgpjax.data.scene_from_data import scene_from_recording
    from lgpjax.data.segments import find_segments
    from predict.config import load_predict_config
    from predict.rollout import ModelBundle, predict_many, segment_job

    bundle = ModelBundle.load(load_predict_config(tiny_model_config))
    dataset = load_dataset(data_dir)
    recording = dataset["p4_1"]
    segment = find_segments(recording)[0]
    scene = scene_from_recording(recording, segment.start)
    carry = segment.carries[1]
    mid = (carry.start + carry.end) // 2
    jobs = [segment_job(bundle, recording, segment, f, seed, scene)
            for f, seed in ((segment.start, 0), (mid, 1), (mid, 2))]
    assert jobs[1].instance.held == carry.obj and jobs[1].observed.held == carry.obj
    batched = predict_many(bundle, jobs)
    for job, (forecast, _) in zip(jobs, batched):
        alone, _ = predict_many(bundle, [job])[0]
        np.testing.assert_allclose(forecast.positions, alone.positions, atol=1e-4)
        assert forecast.carries == alone.carries
    held_forecast = batched[1][0]
    # a prediction made during a carry starts carrying that object; the carried object's carry starts at 0
    assert held_forecast.carries[0].obj == carry.obj and held_forecast.carries[0].start == 0
    assert carry.obj not in [c.obj for c in held_forecast.carries[1:]]
    # objects already at their goal (the first carry is done) are not carried again
    done = segment.carries[0].obj
    if done not in [c.obj for c in segment.carries[1:]]:
        assert done not in [c.obj for c in held_forecast.carries]


def test_experiment_b_repredicts_at_the_triggers(tiny_model_config, data_dir, tmp_path):
    config = _config(tiny_model_config, data_dir, repredict_every=3)
    config = dataclasses.replace(config, modes=config.modes[1:], reference_mode="dynamic")
    out = tmp_path / "evalBr"
    runner.run_experiment(config, out, progress=False, log=lambda *_: None, limit=1)
    records = _lines(out / "segments.jsonl")
    assert len(records) == 2
    for r in records:
        steps = r["prediction"]["repredictions"]
        assert steps and all(t % 30 == 0 for t in steps) and max(steps) < r["human_end_step"]
    assert "re-predicted from the recorded human's observed state" in (out / "report.md").read_text()
