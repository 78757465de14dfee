"""Bad configs, records and sizes as a new user meets them: one line, exit code 2, before any work, nothing lost.

Each case of :data:`CASES` runs ``python -m lgpjax ...`` in a subprocess and checks the exit
code, that stderr is one line holding a fragment of the expected message (no traceback),
that every watched file kept its bytes, and that no dataset was generated (the cache of the
run is an empty directory that must stay empty: a config error comes before the data).
The resume cases start from a copy of one real (tiny) evaluation made once for the module.
Separate tests cover the lock, the file-size limit on appends, the animation's temporary
file and the loader's ``yaml.safe_load`` semantics.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pytest
import yaml

from lgpjax.errors import ConfigError
from lgpjax.paths import configs_dir

sys.path.insert(0, str(Path(__file__).parent))
from test_hardening import run_cli as _run_cli, write_tiny_dataset  # noqa: E402

TINY = """\
tasks: [set_table_1]
min_carries: 1
max_carries: 1
planner:
  timeout_steps: 200
report:
  figures: false
  animation: false
"""


@dataclass
class World:
    root: Path
    data: Path
    config: Path
    run: Path  # a finished evaluation of the tiny dataset


def run_cli(argv, *, timeout=300, **kw):
    """:func:`test_hardening.run_cli` with the longer timeout a full evaluation needs."""
    return _run_cli(argv, timeout=timeout, **kw)


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> World:
    root = tmp_path_factory.mktemp("hardening_config")
    data = write_tiny_dataset(root / "data")
    config = root / "tiny.yaml"
    config.write_text(TINY)
    run = root / "run"
    r = run_cli(["eval", "--config", config, "--data-dir", data, "--out", run, "--no-progress"])
    assert r.returncode == 0, r.stderr[-3000:]
    assert len((run / "segments.jsonl").read_text().splitlines()) == 2
    return World(root, data, config, run)


def _digest(paths) -> dict:
    out = {}
    for p in map(Path, paths):
        if p.is_dir():
            out[str(p)] = sorted((q.relative_to(p).as_posix(), hashlib.sha256(q.read_bytes()).hexdigest())
                                 for q in p.rglob("*") if q.is_file() and q.name != ".lock")
        else:
            out[str(p)] = hashlib.sha256(p.read_bytes()).hexdigest() if p.exists() else None
    return out


def _copy_run(w: World, name: str) -> Path:
    target = w.root / name
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(w.run, target)
    return target


def _config(w: World, name: str, text: str | bytes) -> Path:
    path = w.root / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def _alias_bomb() -> str:
    text, previous = 'a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n', "a"
    for name in "bcdefghi":  # nine levels: 9^9 = 387 million strings when expanded
        text += f"{name}: &{name} [" + ", ".join([f"*{previous}"] * 9) + "]\n"
        previous = name
    return text


def _eval_with(name: str, text: str | bytes, *, data: bool = False):
    """``lgpjax eval --config NAME`` with ``text`` in it (the default data unless ``data``)."""
    def setup(w):
        cfg = _config(w, name, text)
        argv = ["eval", "--config", cfg, "--out", w.root / f"out_{name}"]
        if data:
            argv += ["--data-dir", w.data]
        return argv, [cfg]
    return setup


def _record_edit(name: str, line: int, edit: Callable[[dict], None]):
    def setup(w):
        run = _copy_run(w, name)
        path = run / "segments.jsonl"
        lines = path.read_text().splitlines()
        record = json.loads(lines[line])
        edit(record)
        lines[line] = json.dumps(record)
        path.write_text("\n".join(lines) + "\n")
        return ["eval", "--config", w.config, "--data-dir", w.data, "--out", run, "--resume"], [run]
    return setup


def _drop_success(record):
    del record["success"]


def _string_segment(record):
    record["segment"] = "p1_1 0 240"


def _resume_other_data(w):
    run = _copy_run(w, "other_data")
    other = w.root / "other_dataset"
    if other.exists():
        shutil.rmtree(other)
    shutil.copytree(w.data, other)
    with open(other / "p1_1_instructions.json", "a") as f:
        f.write(" ")  # the same dataset but one byte
    return ["eval", "--config", w.config, "--data-dir", other, "--out", run, "--resume"], [run, other]


def _resume_without_config_json(w):
    run = _copy_run(w, "no_config_json")
    (run / "config.json").unlink()
    other = _config(w, "other.yaml", TINY.replace("timeout_steps: 200", "timeout_steps: 300"))
    return ["eval", "--config", other, "--data-dir", w.data, "--out", run, "--resume"], [run]


def _domain_inside_out(w):
    run = _copy_run(w, "domain_inside")
    domain = run / "report.md"
    shutil.copyfile(configs_dir() / "domains" / "set_table.pddl", domain)
    cfg = _config(w, "domain_inside.yaml", TINY + f"domain: {domain}\n")
    return ["eval", "--config", cfg, "--data-dir", w.data, "--out", run, "--resume"], [run, cfg]


def _segments_tail_ff_fe(w):
    run = _copy_run(w, "tail_ff_fe")
    with open(run / "segments.jsonl", "ab") as f:
        f.write(b"\xff\xfe")
    return ["eval", "--config", w.config, "--data-dir", w.data, "--out", run, "--resume"], [run]


def _segments_is_a_directory(w):
    run = _copy_run(w, "segments_dir")
    (run / "segments.jsonl").unlink()
    (run / "segments.jsonl").mkdir()
    return ["eval", "--config", w.config, "--data-dir", w.data, "--out", run, "--resume"], [run]


def _config_json_list(w):
    run = _copy_run(w, "config_json_list")
    (run / "config.json").write_text("[1, 2]\n")
    return ["eval", "--config", w.config, "--data-dir", w.data, "--out", run, "--resume"], [run]


def _device_config(device: str, command: str):
    def setup(w):
        if not Path(device).exists():
            pytest.skip(f"no {device} here")
        if command == "eval":
            return ["eval", "--config", device, "--out", w.root / "out_device"], []
        return ["predict", "train", "--config", device, "--workdir", w.root / "predict_work"], []
    return setup


def _predict_with(name: str, text: str):
    def setup(w):
        cfg = _config(w, name, text)
        return ["predict", "train", "--config", cfg, "--workdir", w.root / f"work_{name}"], [cfg]
    return setup


def _resume_other_code(w):
    run = _copy_run(w, "other_code")
    path = run / "identity.json"
    identity = json.loads(path.read_text())
    identity["code"]["files"]["lgpjax/lgp/planner.py"] = "0" * 16  # as if the planner had changed since
    identity["code"]["sha256"] = "0" * 64
    path.write_text(json.dumps(identity))
    return ["eval", "--config", w.config, "--data-dir", w.data, "--out", run, "--resume"], [run]


def _resume_other_version(w):
    run = _copy_run(w, "other_version")
    path = run / "identity.json"
    identity = json.loads(path.read_text())
    identity["code"]["version"] = "0.0.1"
    path.write_text(json.dumps(identity))
    return ["eval", "--config", w.config, "--data-dir", w.data, "--out", run, "--resume"], [run]


@dataclass(frozen=True)
class Case:
    """``setup(world) -> (argv, watched paths)``; the expected exit code, message fragment and
    strings that must not appear in the message."""

    id: str
    setup: Callable
    fragment: str
    absent: tuple[str, ...] = ()
    rc: int = 2


CASES = [
    # the YAML loader
    Case("config-alias-bomb", _eval_with("bomb.yaml", _alias_bomb()), "expands to more than 20000 nodes"),
    Case("config-nested-5000-deep", _eval_with("deep.yaml", "seed: " + "[" * 5000 + "]" * 5000 + "\n"),
         "deep.yaml:1:"),
    Case("config-not-utf8", _eval_with("latin1.yaml", b"name: caf\xe9\n"),
         "latin1.yaml: config is not UTF-8 text (invalid byte 0xe9 at byte offset 9)"),
    Case("config-duplicate-key", _eval_with("dup.yaml", "seed: 1\nname: x\nseed: 2\n"),
         "dup.yaml:3:1: refused YAML: duplicate key 'seed' (first at line 1)"),
    Case("config-dev-zero", _device_config("/dev/zero", "eval"), "larger than 1 MiB, the limit for a config"),
    Case("config-dev-urandom", _device_config("/dev/urandom", "eval"), "larger than 1 MiB"),
    Case("predict-config-dev-zero", _device_config("/dev/zero", "predict"), "larger than 1 MiB"),
    # every value checked before the data
    Case("tasks-empty", _eval_with("no_tasks.yaml", "tasks: []\n"), "tasks is empty: no segment can be selected"),
    Case("tasks-unknown", _eval_with("bad_task.yaml", "tasks: [set_the_table]\n"), "unknown task 'set_the_table'"),
    Case("nlp-devices-1000", _eval_with("devices.yaml", "planner:\n  nlp:\n    devices: 1000\n"),
         "planner.nlp.devices: devices=1000"),
    Case("human-radius-inf", _eval_with("radius.yaml", "human:\n  radius: .inf\n"),
         "setting 'human.radius' must be a finite number, got inf"),
    Case("weights-alpha-nan", _eval_with("alpha.yaml", "planner:\n  weights:\n    alpha: .nan\n"),
         "setting 'planner.weights.alpha' must be a finite number, got nan"),
    Case("no-stretch-of-the-tasks", _eval_with("default_tasks.yaml", "seed: 0\n", data=True),
         "no segment selected: "),
    Case("no-segment-with-the-carries", _eval_with("carries.yaml", "tasks: [set_table_1]\nmin_carries: 2\n", data=True),
         "none of the 1 stretches of set_table_1 in"),
    Case("domain-etc-passwd", _eval_with("passwd.yaml", "domain: /etc/passwd\n"), "/etc/passwd: not a PDDL file",
         absent=("root:",)),
    Case("domain-dev-zero", _eval_with("zero_domain.yaml", "domain: /dev/zero\n"), "larger than 4 MiB"),
    Case("predict-learning-rate-inf", _predict_with("lr.yaml", "train:\n  learning_rate: .inf\n"),
         "setting 'train.learning_rate' must be a finite number, got inf"),
    Case("predict-loss-goal-nan", _predict_with("goal.yaml", "loss:\n  goal: .nan\n"),
         "setting 'loss.goal' must be a finite number, got nan"),
    Case("config-huge-integer", _eval_with("huge.yaml", "seed: " + "9" * 300 + "\n"), "an integer of 300 digits",
         absent=("9" * 30,)),
    # resume: records, identity, files of the output directory
    Case("resume-record-without-success", _record_edit("no_success", 1, _drop_success),
         "segments.jsonl:2: field 'success' is missing"),
    Case("resume-record-string-for-object", _record_edit("string_segment", 0, _string_segment),
         "segments.jsonl:1: field 'segment' must be an object, got str"),
    Case("resume-other-data-dir", _resume_other_data, "the data differs from the run's"),
    Case("resume-other-code", _resume_other_code, "the code differs from the run's (changed: lgpjax/lgp/planner.py)"),
    Case("resume-other-version", _resume_other_version, "the run was made by lgpjax 0.0.1"),
    Case("resume-without-config-json", _resume_without_config_json, "config.json is missing"),
    Case("domain-inside-out", _domain_inside_out, "overlaps the input"),
    Case("segments-ends-in-ff-fe", _segments_tail_ff_fe, "segments.jsonl:3: not UTF-8 (invalid byte 0xff"),
    Case("segments-is-a-directory", _segments_is_a_directory, "segments.jsonl is a directory"),
    Case("config-json-is-a-list", _config_json_list, "config.json: settings file must be a JSON object, got list"),
]


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id) for c in CASES])
def test_bad_config_or_record_gives_one_line_before_any_work(world, case, tmp_path):
    argv, watch = case.setup(world)
    before = _digest(watch)
    cache = tmp_path / "cache"
    cache.mkdir()
    result = run_cli(argv, env={"LGPJAX_CACHE": str(cache), "LGPJAX_DATA_DIR": ""}, cwd=world.root)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == case.rc, result.stderr[-2000:]
    assert "Traceback" not in result.stderr
    assert len(lines) == 1, result.stderr[-2000:]
    assert case.fragment in lines[0], lines[0]
    assert all(s not in lines[0] for s in case.absent), lines[0]
    assert len(lines[0]) < 600, lines[0]  # compact, even with two long temporary paths
    assert _digest(watch) == before  # nothing lost or changed
    # nothing generated; recordings read before the error may be in the parsed-data cache
    assert [q.name for q in cache.iterdir() if q.name != "parsed"] == [], "data was generated before the error"


def test_resume_with_the_same_data_and_code_reuses_every_run(world):
    run = _copy_run(world, "same_again")
    before = (run / "segments.jsonl").read_bytes()
    r = run_cli(["eval", "--config", world.config, "--data-dir", world.data, "--out", run, "--resume", "--no-progress"])
    assert r.returncode == 0, r.stderr[-2000:]
    assert (run / "segments.jsonl").read_bytes() == before  # nothing re-run, nothing appended
    identity = json.loads((run / "identity.json").read_text())
    assert identity["data"]["dir"] == str(world.data.resolve()) and identity["data"]["files"] == 6
    assert identity["code"]["version"] and len(identity["code"]["sha256"]) == 64


def test_a_second_eval_on_a_locked_directory_is_refused_at_once(world):
    from lgpjax.eval.lock import output_lock

    run = _copy_run(world, "locked")
    before = _digest([run])
    with output_lock(run):  # another evaluation holds DIR
        r = run_cli(["eval", "--config", world.config, "--data-dir", world.data, "--out", run, "--resume"])
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr[-2000:]
    assert f"in use by another lgpjax eval (pid {os.getpid()})" in lines[0]
    assert _digest([run]) == before
    # the lock goes with its holder, also one killed with SIGKILL: the same command now gets past it
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom lgpjax.eval.lock import output_lock\n"
                               f"with output_lock({str(run)!r}):\n    print('locked', flush=True)\n    time.sleep(300)"],
                              stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    r = run_cli(["eval", "--config", world.config, "--data-dir", world.data, "--out", run, "--resume"])
    assert r.returncode == 2 and f"(pid {holder.pid})" in r.stderr
    holder.kill()
    holder.wait()
    (run / "config.json").write_text("[1, 2]\n")
    r = run_cli(["eval", "--config", world.config, "--data-dir", world.data, "--out", run, "--resume"])
    assert r.returncode == 2 and "must be a JSON object" in r.stderr  # past the lock, at the next check


def test_a_write_over_the_file_size_limit_is_one_line_naming_the_file(world):
    run = _copy_run(world, "ulimit")
    before = _digest([run])

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (1024, resource.RLIM_INFINITY))

    r = run_cli(["eval", "--config", world.config, "--data-dir", world.data, "--out", run, "--resume"],
                preexec_fn=limit)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr[-2000:]
    assert "cannot be written (File too large: the file-size limit" in lines[0] and str(run) in lines[0]
    assert _digest([run]) == before  # the atomic write left every file as it was


def test_an_append_over_the_file_size_limit_names_the_file(tmp_path):
    from lgpjax.eval.records import append_record
    from lgpjax.fileio import OutputPathError

    path = tmp_path / "segments.jsonl"
    path.write_bytes(b"x" * 2048)
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (1024, hard))  # Python ignores SIGXFSZ: the write fails with EFBIG
    try:
        with pytest.raises(OutputPathError, match=r"segments.jsonl: cannot be written \(File too large"):
            append_record(path, {"mode": "single"})
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    assert path.read_bytes() == b"x" * 2048


def test_the_animation_uses_a_unique_temporary_file(world, tmp_path):
    from lgpjax.eval.report import animation_gif

    record = json.loads((world.run / "segments.jsonl").read_text().splitlines()[0])
    (tmp_path / ".animation.gif.partial.gif").mkdir()  # the old fixed name, taken
    animation_gif(record, tmp_path / "animation.gif", stride=20, fps=5)
    assert (tmp_path / "animation.gif").read_bytes()[:3] == b"GIF"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".animation.gif.partial.gif", "animation.gif"]


def test_a_whole_last_record_without_its_newline_is_kept_and_ended(world, tmp_path):
    from lgpjax.eval.records import append_record, read_records

    path = tmp_path / "segments.jsonl"
    lines = (world.run / "segments.jsonl").read_text().splitlines()
    path.write_text(lines[0] + "\n" + lines[1])  # the kill came between the record and its newline
    assert len(read_records(path)) == 2
    append_record(path, json.loads(lines[1]))
    assert len(read_records(path)) == 3
    path.write_text(lines[0] + "\n" + lines[1][:40])  # cut inside the record: dropped
    assert len(read_records(path)) == 1 and path.read_text() == lines[0] + "\n"


# --------------------------------------------------------------------------- the loader


def _all_shipped_yaml() -> list[Path]:
    return sorted(configs_dir().rglob("*.yaml"))


@pytest.mark.parametrize("path", _all_shipped_yaml(), ids=lambda p: p.name)
def test_the_bounded_loader_reads_what_safe_load_reads(path):
    from lgpjax.safe_yaml import load_yaml_file

    assert load_yaml_file(path) == yaml.safe_load(path.read_text())


@pytest.mark.parametrize(
    "text, expected",
    [
        ("base: &b {x: 1, y: 2}\nz:\n  <<: *b\n  x: 3\n", {"base": {"x": 1, "y": 2}, "z": {"x": 3, "y": 2}}),
        ("a: [1, 2.5, .inf, ~, yes, '3']\n", {"a": [1, 2.5, float("inf"), None, True, "3"]}),
        ("a: &x [1, 2]\nb: *x\n", {"a": [1, 2], "b": [1, 2]}),
        ("", None),
        ("- " * 40 + "1\n", None),  # 40 levels: within the bound
    ],
)
def test_the_bounded_loader_keeps_safe_load_semantics(text, expected):
    from lgpjax.safe_yaml import parse_yaml

    result = parse_yaml(text, "t.yaml")
    assert result == (yaml.safe_load(text) if expected is None else expected)


@pytest.mark.parametrize(
    "text, message",
    [
        ("a: &a [*a]\n", "recursive alias"),
        ("a:\n  b: 1\n  b: 2\n", r"t.yaml:3:3: refused YAML: duplicate key 'b'"),
        ("[" * 100_000, "nested deeper than 64 levels"),
        ("- " * 100_000 + "1\n", "nested deeper than 64 levels"),
        ("".join(f"k{i}: {i}\n" for i in range(30_000)), "more than 20000 nodes"),
        ("a: " + "1" * 5000 + "\n", "malformed YAML"),
        ("!!python/object/apply:os.system ['echo hi']\n", "malformed YAML"),
    ],
)
def test_the_bounded_loader_refuses(text, message):
    from lgpjax.safe_yaml import parse_yaml

    with pytest.raises(ConfigError, match=message):
        parse_yaml(text, "t.yaml")


def test_a_config_built_in_code_is_checked_for_finite_values_before_data():
    from dataclasses import replace

    from lgpjax.eval.checks import check_experiment
    from lgpjax.eval.config import ExperimentConfig

    config = ExperimentConfig()
    with pytest.raises(ConfigError, match="'human.radius' must be a finite number"):
        check_experiment(replace(config, human=replace(config.human, radius=float("inf"))))
    with pytest.raises(ConfigError, match="tasks names a task twice"):
        check_experiment(replace(config, tasks=("set_table_2", "set_table_2")))
    check_experiment(config)
