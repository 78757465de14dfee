"""`lgpjax predict` under hostile input: outputs that would destroy an input, unwritable outputs, damaged
checkpoints and policy files, non-finite settings and losses, a working directory trained on other data,
and clean JSON on stdout. Every case runs the command line and checks its exit code, its one stderr line
and that nothing was lost.

One tiny model is trained once for the module (four GRUs of 8 units, 2 steps, no MJX goal term)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from flax import serialization
from flax.traverse_util import flatten_dict, unflatten_dict

from lgpjax.cli import build_parser, main
from predict.checkpoint import MAGIC

RECORDINGS = ("p4_1", "p6_1")
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def data_dir() -> Path:
    from lgpjax.data.cache import generate_atomically

    target = Path(os.environ["LGPJAX_CACHE"]) / "predict_tests_p4_p6"
    if not target.exists():
        generate_atomically(target, 0, recordings=list(RECORDINGS))
    return target


def _tiny_yaml(data_dir: Path, work: Path, **sections: str) -> str:
    base = {
        "windows": "{observed_steps: 4, predicted_steps: 5, train_chunks: 1, max_train_windows: 32, max_test_windows: 16}",
        "model": "{hidden: 8}",
        "loss": "{goal: 0.0}",
        "train": "{steps: 2, batch_size: 4, checkpoint_every: 1, warmup_steps: 0}",
        "policy": "{steps: 20, rollouts_per_demo: 2}",
    }
    base.update(sections)
    return f"name: tiny\ndata_dir: {data_dir}\nworkdir: {work}\n" + "".join(f"{k}: {v}\n" for k, v in base.items())


@pytest.fixture(scope="module")
def model(data_dir, tmp_path_factory) -> Path:
    """The config file of a tiny model trained through the command line (its workdir holds the config too)."""
    work = tmp_path_factory.mktemp("hardening_model")
    config = work / "tiny.yaml"
    config.write_text(_tiny_yaml(data_dir, work))
    assert main(["predict", "train", "--config", str(config), "--no-progress"]) == 0
    return config


def _work(config: Path) -> Path:
    return config.parent


def _copy_model(config: Path, target: Path) -> Path:
    """A copy of the model's working directory (to damage); returns it."""
    shutil.copytree(_work(config), target)
    return target


def _digest(directory: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.iterdir()) if p.is_file()}


def _run(capsys, *argv: str) -> tuple[int, str, list[str]]:
    capsys.readouterr()
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, [line for line in captured.err.splitlines() if line.strip()]


def _refused(capsys, *argv: str, match: str | tuple[str, ...]) -> str:
    """Run ``argv``: exit code 2, one stderr line containing every ``match``; returns the line."""
    code, _, err = _run(capsys, *argv)
    assert code == 2 and len(err) == 1, (code, err)
    for m in (match,) if isinstance(match, str) else match:
        assert m in err[0], (m, err[0])
    assert "internal error" not in err[0] and "Traceback" not in err[0]
    return err[0]


def _rollout(config: Path, out: Path | str, *extra: str) -> list[str]:
    return ["predict", "rollout", "--config", str(config), "--recording", "p6_1", "--segment", "0",
            "--out", str(out), *extra]


# ---------------------------------------------------------------- output paths (rollout)

def test_rollout_out_a_dataset_file_is_refused_also_through_links(model, data_dir, tmp_path, capsys):
    recording = data_dir / "p6_1_human_data.hdf5"
    before = _digest(data_dir)
    (tmp_path / "link.hdf5").symlink_to(recording)
    (tmp_path / "linked_dir").symlink_to(data_dir, target_is_directory=True)
    os.link(recording, tmp_path / "hard.hdf5")
    for out in (recording, tmp_path / "link.hdf5", tmp_path / "linked_dir" / recording.name, tmp_path / "hard.hdf5"):
        _refused(capsys, *_rollout(model, out), match=("--out", "is the input", recording.name))
    # the plot is an output too (its default is OUT with .png)
    _refused(capsys, *_rollout(model, tmp_path / "f.json", "--plot", str(data_dir / "scene.xml")),
             match=("--plot", "is the input"))
    assert _digest(data_dir) == before


def test_rollout_out_the_config_or_the_model_is_refused(model, tmp_path, capsys):
    before = _digest(_work(model))
    for out in (model, _work(model) / "policy.json", _work(model) / "pelvis_goal.ckpt",
                _work(model) / "train_identity.json"):
        _refused(capsys, *_rollout(model, out), match=("--out", "is the input", out.name))
    _refused(capsys, *_rollout(model, tmp_path / "f.png"), match=("--plot", "is the --out file"))
    assert _digest(_work(model)) == before


def test_rollout_out_a_directory_or_an_unwritable_place_is_refused_before_the_work(model, tmp_path, capsys):
    _refused(capsys, *_rollout(model, tmp_path), match=("--out", "is a directory"))
    (tmp_path / "file").write_text("x")
    _refused(capsys, *_rollout(model, tmp_path / "file" / "f.json"), match=("--out", "is a file, not a directory"))
    _refused(capsys, *_rollout(model, "/sys/lgpjax_forecast.json"), match=("--out", "/sys"))
    if os.geteuid() != 0:  # root writes into a read-only directory; /sys above is a read-only file system
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        try:
            _refused(capsys, *_rollout(model, ro / "f.json"), match=("--out", "not writable"))
        finally:
            ro.chmod(0o755)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"] + (["ro"] if os.geteuid() != 0 else [])


def test_rollout_negative_or_too_large_seed_is_refused(model, tmp_path, capsys):
    _refused(capsys, *_rollout(model, tmp_path / "f.json", "--seed", "-1"), match="--seed must be an integer in 0..2^63-1")
    _refused(capsys, *_rollout(model, tmp_path / "f.json", "--seed", str(2**63 - 1), "--runs", "2"),
             match="largest seed")
    assert not list(tmp_path.iterdir())


def test_baselines_outputs_are_checked_against_the_inputs_too(model, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "predict_baselines.json").symlink_to(model)
    before = model.read_bytes()
    checkpoint = _digest(_work(model))["hand_goal.ckpt"]
    base = ["predict", "baselines", "--config", str(model), "--out", str(out)]
    _refused(capsys, *base, match=("--out", "predict_baselines.json", "is the input", str(model)))
    out2 = tmp_path / "out2"
    out2.mkdir()
    (out2 / "predict_baselines.png").symlink_to(_work(model) / "hand_goal.ckpt")  # a file of the model
    _refused(capsys, *base[:-1], str(out2), match=("--out", "is the input", "hand_goal.ckpt"))
    _refused(capsys, *base[:-1], str(model), match=("--out", "is a file, expected a directory"))
    _refused(capsys, *base, "--every", "inf", match="--every a finite number > 0")
    assert model.read_bytes() == before and _digest(_work(model))["hand_goal.ckpt"] == checkpoint


# ---------------------------------------------------------------- damaged checkpoints

def _rewrite_checkpoint(path: Path, *, header=None, body=None) -> None:
    """Apply ``header(dict)`` / ``body(dict)`` to the checkpoint and write it back with a valid length and hash
    (so only the field checks can catch it)."""
    data = path.read_bytes()
    end = data.index(b"\n", len(MAGIC))
    head = json.loads(data[len(MAGIC):end])
    content = serialization.msgpack_restore(data[end + 1:])
    if body is not None:
        body(content)
    if header is not None:
        header(head)
    payload = serialization.msgpack_serialize(content)
    head["payload_bytes"] = len(payload)
    head["sha256"] = hashlib.sha256(payload).hexdigest()
    path.write_bytes(MAGIC + json.dumps(head).encode() + b"\n" + payload)


def _set_param(content: dict, change) -> str:
    flat = flatten_dict(content["params"], sep="/")
    key = sorted(k for k, v in flat.items() if np.ndim(v) == 2)[0]
    flat[key] = change(np.asarray(flat[key]))
    content["params"] = unflatten_dict(flat, sep="/")
    return key


def _meta_list(h):
    h["meta"] = [1, 2]


def _step_abc(b):
    b["step"] = "abc"


def _no_pose_mean(b):
    del b["stats"]["pose_mean"]


def _nan_param(b):
    _set_param(b, lambda a: np.where(np.arange(a.size).reshape(a.shape) == 3, np.nan, a).astype(a.dtype))


def _int_param(b):
    _set_param(b, lambda a: np.round(a).astype(np.int32))


def _wide_param(b):
    _set_param(b, lambda a: np.zeros((a.shape[0], a.shape[1] + 1), a.dtype))


def _float64_param(b):
    _set_param(b, lambda a: a.astype(np.float64))


DAMAGE = [
    ("meta-list", dict(header=_meta_list), "header field 'meta' is a list"),
    ("step-abc", dict(body=_step_abc), "field 'step' is 'abc'"),
    ("stats-no-pose_mean", dict(body=_no_pose_mean), "field 'stats' lacks 'pose_mean'"),
    ("nan-parameter", dict(body=_nan_param), "non-finite values"),
    ("integer-parameter", dict(body=_int_param), "dtype int32, the model expects float32"),
    ("wrong-shape", dict(body=_wide_param), "the model expects"),
    ("float64-parameter", dict(body=_float64_param), "dtype float64, the model expects float32"),
]


@pytest.mark.parametrize("name,change,message", DAMAGE, ids=[d[0] for d in DAMAGE])
def test_damaged_checkpoint_is_refused_on_load_by_rollout_and_eval(model, tmp_path, capsys, name, change, message):
    work = _copy_model(model, tmp_path / "work")
    _rewrite_checkpoint(work / "hand_goal.ckpt", **change)
    before = _digest(work)
    where = f"{work / 'hand_goal.ckpt'}: corrupt checkpoint: "
    _refused(capsys, *_rollout(model, tmp_path / "f.json", "--workdir", str(work)), match=(where, message))
    _refused(capsys, "predict", "eval", "--config", str(model), "--workdir", str(work), "--no-progress",
             match=(where, message))
    assert _digest(work) == before and not (tmp_path / "f.json").exists()


# ---------------------------------------------------------------- damaged policy files

POLICY_DAMAGE = [
    ("not-json", lambda doc: "{policy: nope", "not JSON"),
    ("a-list", lambda doc: "[1, 2]", "holds a list, expected a mapping"),
    ("policy-a-list", lambda doc: json.dumps({**doc, "policy": []}), "'policy' is a list"),
    ("theta-a-string", lambda doc: json.dumps({**doc, "policy": {**doc["policy"], "theta": "abc"}}), "'policy.theta'"),
    ("theta-short", lambda doc: json.dumps({**doc, "policy": {**doc["policy"], "theta": [1.0]}}), "'policy.theta'"),
    ("slack-negative", lambda doc: json.dumps({**doc, "policy": {**doc["policy"], "horizon_slack": -1}}),
     "'policy.horizon_slack'"),
    ("cv-a-list", lambda doc: json.dumps({**doc, "cross_validation": [1]}), "'cross_validation' is a list"),
]


@pytest.mark.parametrize("name,change,message", POLICY_DAMAGE, ids=[d[0] for d in POLICY_DAMAGE])
def test_damaged_policy_file_is_the_same_error_in_every_command(model, tmp_path, capsys, name, change, message):
    work = _copy_model(model, tmp_path / "work")
    policy = work / "policy.json"
    policy.write_text(change(json.loads(policy.read_text())))
    before = _digest(work)
    lines = []
    for argv in (_rollout(model, tmp_path / "f.json", "--workdir", str(work)),
                 ["predict", "eval", "--config", str(model), "--workdir", str(work), "--json", "--no-progress"]):
        lines.append(_refused(capsys, *argv, match=(f"{policy}: unreadable policy file", message)))
    assert lines[0] == lines[1]
    assert _digest(work) == before


# ---------------------------------------------------------------- clean JSON on stdout

def _json_commands(parser=None, prefix=()) -> list[tuple[str, ...]]:
    """Every (sub)command of the CLI that has a --json flag."""
    import argparse

    parser = build_parser() if parser is None else parser
    found = []
    if any("--json" in a.option_strings for a in parser._actions):
        found.append(prefix)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found.extend(_json_commands(sub, (*prefix, name)))
    return found


def test_every_json_output_parses_with_the_mjx_chatter_kept_off_stdout(model, data_dir, tmp_path, capsys):
    from lgpjax.paths import configs_dir

    runs = {
        ("predict", "eval"): ["--config", str(model), "--no-progress"],
        ("data", "generate"): ["--out", str(tmp_path / "gen"), "--recordings", "p4_1", "--workers", "1"],
        ("data", "segments"): [str(data_dir)],
        ("data", "inspect"): [str(data_dir)],
        ("skeletons",): [str(configs_dir() / "domains" / "set_table.pddl"),
                         str(configs_dir() / "problems" / "set_table_4.pddl"), "--max", "2"],
    }
    assert sorted(_json_commands()) == sorted(runs), "a --json command without a case here"
    # predict eval imports mujoco.mjx itself: a fresh interpreter, stdout as a pipe
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-m", "lgpjax", "predict", "eval", "--json", *runs[("predict", "eval")]],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout)
    assert set(report["test_recordings"]) == {"p6_1"}
    for command, argv in runs.items():
        if command == ("predict", "eval"):
            continue
        code, out, _ = _run(capsys, *command, "--json", *argv)
        assert code == 0
        json.loads(out)
    # every import of mujoco.mjx goes through the helper that keeps its output off stdout
    offenders = [str(p.relative_to(ROOT)) for d in ("lgpjax", "predict", "bench") for p in (ROOT / d).rglob("*.py")
                 if p.name != "mjx_fk.py" and any(s in p.read_text(encoding="utf-8")
                                                   for s in ("from mujoco import mjx", "import mujoco.mjx"))]
    assert offenders == []


# ---------------------------------------------------------------- one working directory, one model

def test_train_on_other_data_or_settings_in_a_finished_workdir_is_refused(model, data_dir, tmp_path, capsys):
    work = _work(model)
    other = tmp_path / "other"
    shutil.copytree(data_dir, other, ignore=shutil.ignore_patterns("p4_1*"))
    before = _digest(work)
    _refused(capsys, "predict", "train", "--config", str(model), "--data-dir", str(other), "--no-progress",
             match=(f"--workdir {work}", "trained on other data", str(other), "would mix two models"))
    _refused(capsys, "predict", "train", "--config", str(model), "--steps", "3", "--no-progress",
             match=("train.steps: 2 -> 3",))
    _refused(capsys, "predict", "train", "--config", str(model), "--data-dir", str(other), "--restart",
             "--network", "hand_goal", "--no-progress", match=("--restart without --network",))
    assert _digest(work) == before
    # the same data in another place is the same data: resuming there trains nothing
    same = tmp_path / "same"
    shutil.copytree(data_dir, same)
    code, out, _ = _run(capsys, "predict", "train", "--config", str(model), "--data-dir", str(same), "--no-progress")
    assert code == 0 and "trained in" in out
    report = json.loads((work / "train_report.json").read_text())
    identity = json.loads((work / "train_identity.json").read_text())
    assert report["identity"] == identity["id"] and report["networks"]["hand_goal"]["steps"] == 2
    assert all(_digest(work)[f"{n}.ckpt"] == before[f"{n}.ckpt"]
               for n in ("hand_goal", "hand_nogoal", "pelvis_goal", "pelvis_nogoal"))


def test_a_mixed_model_is_refused_by_eval_and_rollout(model, tmp_path, capsys):
    work = _copy_model(model, tmp_path / "work")
    identity = json.loads((work / "train_identity.json").read_text())
    (work / "train_identity.json").write_text(json.dumps({**identity, "id": "0123456789abcdef"}))
    for argv in (_rollout(model, tmp_path / "f.json", "--workdir", str(work)),
                 ["predict", "eval", "--config", str(model), "--workdir", str(work), "--no-progress"]):
        _refused(capsys, *argv, match=("belongs to another training run", "0123456789abcdef"))


def test_non_finite_settings_are_refused_at_the_config_check(data_dir, tmp_path, capsys):
    for section, value, field in (("train", "{learning_rate: .inf}", "train.learning_rate"),
                                  ("loss", "{goal: .nan}", "loss.goal"),
                                  ("rollout", "{ramp_s: .inf}", "rollout.ramp_s"),
                                  ("policy", "{seed: -1}", "policy.seed")):
        work = tmp_path / section
        config = tmp_path / f"{section}.yaml"
        config.write_text(_tiny_yaml(data_dir, work, **{section: value}))
        for command in ("train", "eval"):
            _refused(capsys, "predict", command, "--config", str(config), "--no-progress",
                     match=(str(config), field))
        assert not work.exists()
    config = tmp_path / "valid.yaml"
    config.write_text(_tiny_yaml(data_dir, tmp_path / "valid"))
    _refused(capsys, "predict", "train", "--config", str(config), "--seed", "-1", "--no-progress",
             match=("command line", "train.seed"))
    assert not (tmp_path / "valid").exists()


def test_diverging_training_stops_and_keeps_the_last_good_checkpoint(data_dir, tmp_path, capsys):
    from predict.config import load_predict_config
    from predict.train import NETWORK_BY_NAME, load_network

    work = tmp_path / "work"
    config = tmp_path / "diverge.yaml"
    config.write_text(_tiny_yaml(data_dir, work, train="{steps: 4, batch_size: 4, checkpoint_every: 1, "
                                                       "warmup_steps: 0, learning_rate: 1.0e+38}"))
    line = _refused(capsys, "predict", "train", "--config", str(config), "--network", "hand_nogoal", "--no-progress",
                    match=("hand_nogoal: training diverged", "stopped", "is kept"))
    kept = load_network(load_predict_config(config), NETWORK_BY_NAME["hand_nogoal"], work)  # refuses NaN parameters
    assert f"(step {kept.step})" in line and 1 <= kept.step < 4
    assert all(np.isfinite(r["loss"]) for r in kept.history)


def test_checkpoints_are_written_atomically_keeping_permissions(model, tmp_path, monkeypatch):
    import lgpjax.fileio
    from lgpjax.fileio import OutputPathError, default_file_mode
    from predict.checkpoint import load_checkpoint, save_checkpoint
    from predict.config import load_predict_config
    from predict.train import NETWORK_BY_NAME, load_network

    work = _work(model)
    for name in ("hand_goal", "pelvis_nogoal"):
        assert (work / f"{name}.ckpt").stat().st_mode & 0o777 == default_file_mode()
    net = load_network(load_predict_config(model), NETWORK_BY_NAME["hand_goal"], work)
    target = tmp_path / "n.ckpt"
    save_checkpoint(target, params=net.params, opt_state={}, step=1, stats=net.stats, meta={})
    target.chmod(0o640)
    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(lgpjax.fileio.os, "fsync", lambda fd: (synced.append(fd), real_fsync(fd)))
    save_checkpoint(target, params=net.params, opt_state={}, step=2, stats=net.stats, meta={})
    assert synced and target.stat().st_mode & 0o777 == 0o640
    assert load_checkpoint(target, params_template=net.params).step == 2
    before = target.read_bytes()

    def fail(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(lgpjax.fileio.os, "fsync", fail)
    with pytest.raises(OutputPathError, match="n.ckpt: cannot be written"):
        save_checkpoint(target, params=net.params, opt_state={}, step=3, stats=net.stats, meta={})
    assert target.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["n.ckpt"]
