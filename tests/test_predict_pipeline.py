"""The predictor on a small generated dataset: windows, demonstrations, `lgpjax predict train|eval|rollout`
end to end with a tiny config, and the long-term rollout's timeline against its own trajectory."""

from __future__ import annotations

import itertools
import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lgpjax.cli import main
from lgpjax.data.loader import load_dataset
from lgpjax.data.scene_from_data import scene_from_recording
from lgpjax.data.segments import find_segments, task_stretches
from predict.config import WindowConfig, load_predict_config
from predict.data import build_window_set, event_frames
from predict.fk import KINDS, GoalFK
from predict.policy import recording_demonstrations

RECORDINGS = ("p4_1", "p6_1")  # two participants, short recordings


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory) -> Path:
    from lgpjax.data.cache import generate_atomically

    target = Path(os.environ["LGPJAX_CACHE"]) / "predict_tests_p4_p6"
    if not target.exists():
        generate_atomically(target, 0, recordings=list(RECORDINGS))
    return target


@pytest.fixture(scope="module")
def dataset(data_dir):
    return load_dataset(data_dir)


@pytest.fixture(scope="module")
def trained(data_dir, tmp_path_factory):
    """A tiny model trained through the CLI (no MJX goal term, so the step compiles quickly); 200 steps (a few
    seconds per network) are enough for the goal input to pay off on the walking windows."""
    work = tmp_path_factory.mktemp("predict_work")
    config = work / "tiny.yaml"
    config.write_text(
        f"name: tiny\ndata_dir: {data_dir}\nworkdir: {work}\n"
        "windows: {observed_steps: 4, predicted_steps: 10, train_chunks: 2, max_train_windows: 64, max_test_windows: 32}\n"
        "model: {hidden: 8}\nloss: {goal: 0.0}\n"
        "train: {steps: 200, batch_size: 8, checkpoint_every: 100, warmup_steps: 0, learning_rate: 0.01}\n"
        "policy: {steps: 50, rollouts_per_demo: 5}\n"
    )
    assert main(["predict", "train", "--config", str(config), "--no-progress"]) == 0
    return config


def test_windows_are_canonical_with_goals_from_the_kinematics(dataset):
    config = WindowConfig(observed_steps=4, predicted_steps=5, train_chunks=2, max_train_windows=200,
                          max_test_windows=50)
    fk = GoalFK.create()
    ws = build_window_set(dataset, config, fk, seed=0)
    assert ws.body_names == RECORDINGS
    for split, chunks in (("train", 2), ("test", 1)):
        for kind in KINDS:
            w = getattr(ws, split)[kind]
            assert w.poses.shape[1:] == (1 + 4 + chunks * 5, 66) and w.goals.shape[1:] == (chunks, 3)
            assert set(w.recording) == ({"p4_1"} if split == "train" else {"p6_1"})
            ref = w.poses[:, 4]
            np.testing.assert_allclose(ref[:, 0:2], 0.0, atol=1e-5)
            # the goal of every call is the goal body at that call's last pose (same frame)
            for c in range(chunks):
                last = w.poses[:, 4 + (c + 1) * 5]
                reached = fk.positions_host(last, ws.body_pos[w.body[0]])[:, KINDS.index(kind)]
                np.testing.assert_allclose(reached, w.goals[:, c], atol=1e-4)
    # hand windows end near grasps / releases, pelvis windows move
    rec = dataset["p4_1"]
    events = event_frames(rec)
    hand = ws.train["hand"]
    assert np.all(np.min(np.abs(hand.end_frame[:, None] - events[None]), axis=1) <= 0.3 * 120)
    pelvis = ws.train["pelvis"]
    moved = np.linalg.norm(rec.human[pelvis.end_frame, :2] - rec.human[pelvis.end_frame - 5 * 12, :2], axis=1)
    assert np.all(moved >= 0.3 - 1e-9)


def test_demonstrations_from_the_segmentation_reach_their_goals(dataset):
    for name in RECORDINGS:
        rec = dataset[name]
        demos = recording_demonstrations(rec, "set_table_1")
        stretches = [s for s in task_stretches(rec) if s.task == "set_table_1" and s.carries]
        assert len(demos) == len(stretches) >= 1
        for demo, stretch in zip(demos, stretches):
            assert demo.participant == name.split("_")[0]
            assert demo.actions.count("place") == stretch.n_carries
            assert set(demo.instance.goal.values()) == {"table"}


def test_train_eval_rollout_from_the_command_line(trained, dataset, tmp_path, capsys):
    config = load_predict_config(trained)
    work = config.resolved_workdir()
    for name in ("hand_goal", "hand_nogoal", "pelvis_goal", "pelvis_nogoal"):
        assert (work / f"{name}.ckpt").is_file()
    report = json.loads((work / "train_report.json").read_text())
    assert report["policy_cross_validation"]["participants"] == ["p4", "p6"]
    capsys.readouterr()
    assert main(["predict", "eval", "--config", str(trained), "--no-progress"]) == 0
    out = capsys.readouterr().out
    ev = json.loads((work / "eval_report.json").read_text())
    assert ev["test_recordings"] == ["p6_1"] and set(ev["overall"]) == {"goal", "nogoal", "zero_velocity"}
    o = ev["overall"]
    # the printed comparison is this run's: goal-conditioned vs unconditioned over all held-out windows
    assert re.search(rf"joint-angle error +{o['goal']['joint_deg']:.2f} vs {o['nogoal']['joint_deg']:.2f} ", out)
    assert re.search(rf"base-position error +{o['goal']['base_cm']:.2f} vs {o['nogoal']['base_cm']:.2f} ", out)
    # the zero-velocity baseline recomputed here from the held-out windows (the last observed pose held)
    joint, base = _zero_velocity_errors(config, dataset)
    assert o["zero_velocity"]["joint_deg"] == pytest.approx(joint, rel=1e-6)
    assert o["zero_velocity"]["base_cm"] == pytest.approx(base, rel=1e-6) and base > 1.0
    # trained, the goal-conditioned pelvis network predicts where the person walks far better than holding
    # the last pose, and better than the same network without the goal
    walking = ev["kinds"]["pelvis"]
    assert walking["goal"]["base_cm"] < 0.75 * walking["zero_velocity"]["base_cm"]
    assert walking["goal"]["base_cm"] < walking["nogoal"]["base_cm"]
    assert o["goal"]["base_cm"] < o["zero_velocity"]["base_cm"]

    segments = find_segments(dataset["p6_1"])
    assert segments
    out_json = tmp_path / "forecast.json"
    assert main(["predict", "rollout", "--config", str(trained), "--recording", "p6_1", "--segment", "0",
                 "--out", str(out_json), "--runs", "2"]) == 0
    doc = json.loads(out_json.read_text())
    assert len(doc["runs"]) == 2
    # the figure draws both predicted pelvis paths (tab10's first two colours, lines at 90 % opacity)
    with Image.open(out_json.with_suffix(".png")) as image:
        rgb = np.asarray(image.convert("RGB"), dtype=int)
    for color in ((31, 119, 180), (255, 127, 14)):
        assert np.all(np.abs(rgb - np.asarray(color)) <= 25, axis=-1).sum() > 50, color
    assert main(["predict", "rollout", "--config", str(trained), "--recording", "p6_1", "--segment", "99",
                 "--out", str(out_json)]) == 2
    assert "out of range" in capsys.readouterr().err


def _zero_velocity_errors(config, dataset) -> tuple[float, float]:
    """Mean joint-angle (deg) and base-position (cm) errors of holding the last observed pose, over the
    held-out windows of every kind and their predicted steps, by a loop over windows and steps."""
    windows = build_window_set(dataset, config.windows, GoalFK.create(), seed=config.train.seed + 1,
                               splits=("test",))
    n_obs = config.windows.observed_steps
    joint, base = [], []
    for kind in KINDS:
        for poses in windows.test[kind].poses.astype(np.float64):
            held = poses[n_obs]
            for target in poses[n_obs + 1:]:
                d = target[6:] - held[6:]
                joint.append(np.degrees(np.mean(np.abs(np.angle(np.exp(1j * d))))))
                base.append(100.0 * math.dist(target[:3], held[:3]))
    return float(np.mean(joint)), float(np.mean(base))


def test_rollout_timeline_is_consistent_with_its_trajectory(trained, dataset):
    from lgpjax.data.timelines import pelvis_xy
    from predict.poses import pelvis_positions
    from predict.rollout import ModelBundle, predict_forecast

    bundle = ModelBundle.load(load_predict_config(trained))
    rec = dataset["p6_1"]
    segment = find_segments(rec)[0]
    scene = scene_from_recording(rec, segment.start)
    forecast, details = predict_forecast(bundle, rec, segment, seed=3)
    n = forecast.n_steps
    assert details.poses.shape == (n, 66) and forecast.dt == pytest.approx(0.1)
    np.testing.assert_allclose(forecast.positions, pelvis_positions(details.poses, rec.fixed_offsets))
    frames = np.arange(segment.start, segment.end, 97)
    np.testing.assert_allclose(pelvis_positions(rec.human[frames], rec.fixed_offsets), pelvis_xy(rec, frames))
    np.testing.assert_allclose(details.poses[0], rec.human[segment.start])  # step 0 = the recorded present
    for loc in scene.locations:
        inside = np.linalg.norm(forecast.positions - np.asarray(loc.center), axis=1) <= loc.area_radius
        np.testing.assert_array_equal(details.human_at[loc.name], inside)
    # carries run from a pick's last step to the following place's last step, objects of the task
    picks = [e for e in details.events if e.action.startswith("pick")]
    places = [e for e in details.events if e.action == "place"]
    assert len(picks) - 1 <= len(places) <= len(picks)
    ends = [p.last_step for p in places] + [n - 1] * (len(picks) - len(places))  # a plan may end holding one
    assert len(forecast.carries) == len(picks)
    for carry, pick, end in zip(sorted(forecast.carries, key=lambda c: c.start), picks, ends):
        assert (carry.obj, carry.start, carry.end) == (pick.obj, pick.last_step, end)
        assert carry.obj in segment.objects
        assert forecast.carrying(carry.start) == {carry.obj} and carry.obj not in forecast.carrying(carry.end + 1)
    steps = sorted((e.first_step, e.last_step) for e in details.events)
    assert steps[0][0] == 1 and steps[-1][1] == n - 1
    assert all(b[0] == a[1] + 1 for a, b in itertools.pairwise(steps))  # the events tile the trajectory
    again, details_again = predict_forecast(bundle, rec, segment, seed=3)
    np.testing.assert_array_equal(again.positions, forecast.positions)
    assert details_again.actions == details.actions


def test_corrupt_checkpoint_gives_one_line_error(trained, tmp_path, capsys):
    config = load_predict_config(trained)
    work = tmp_path / "broken"
    work.mkdir()
    for f in config.resolved_workdir().iterdir():
        (work / f.name).write_bytes(f.read_bytes())
    ckpt = work / "pelvis_nogoal.ckpt"
    ckpt.write_bytes(ckpt.read_bytes()[:-7])
    assert main(["predict", "eval", "--config", str(trained), "--workdir", str(work), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "pelvis_nogoal.ckpt: corrupt checkpoint" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("train: {stepz: 3}\n")
    assert main(["predict", "train", "--config", str(bad)]) == 2
    assert "unknown setting 'train.stepz'" in capsys.readouterr().err
