"""Bad input from the command line, as a new user types it: one line, the right exit code, nothing clobbered.

Each case of :data:`CASES` runs ``python -m lgpjax ...`` in a subprocess (the real console
path: dispatcher, handler, interpreter exit) and checks the exit code, that stderr is one
line holding a fragment of the expected message and no traceback, and that every input
file kept its bytes and permission bits. Separate tests cover what a table cannot: Ctrl-C
during a solve, the permission bits of written files, and the data commands' successful
runs on files the loader used to refuse.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import stat
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import h5py
import numpy as np
import pytest

from lgpjax.data import format as fmt
from lgpjax.data.records import RecordingArrays
from lgpjax.data.synth.writer import write_recording, write_scene_xml
from lgpjax.paths import configs_dir
from lgpjax.geometry.scene import LOCATION_SPECS, REFERENCE_CENTERS, REFERENCE_CHAIRS

DOMAIN = configs_dir() / "domains" / "set_table.pddl"
PROBLEM_4 = configs_dir() / "problems" / "set_table_4.pddl"
T = 240


# --------------------------------------------------------------------------- fixtures


def tiny_recording(n: int = T) -> RecordingArrays:
    """2 s at 120 Hz in the reference room: the human walks, cup_red goes from the small shelf to the table."""
    rng = np.random.default_rng(0)
    human = rng.normal(0.0, 0.05, size=(n, 66))
    human[:, 0] = np.linspace(0.5, 1.5, n)
    human[:, 1] = -1.2
    human[:, 2] = 0.85
    objects = {}
    furniture = {LOCATION_SPECS[loc].body: c for loc, c in REFERENCE_CENTERS.items()} | dict(REFERENCE_CHAIRS)
    for body in fmt.BODIES:
        traj = np.zeros((n, 7))
        traj[:, 6] = 1.0
        if body in furniture:
            traj[:, :2] = furniture[body]
        elif body in fmt.MOVABLE_OBJECTS:
            traj[:, :2] = REFERENCE_CENTERS["big_shelf"]
            traj[:, 2] = 0.85
        objects[body] = traj
    small = np.array([*REFERENCE_CENTERS["small_shelf"], 0.74])
    table = np.array([*REFERENCE_CENTERS["table"], 0.77])
    cup = objects["cup_red"]
    cup[:60, :3] = small
    cup[60:120, :3] = small + np.linspace(0.0, 1.0, 60)[:, None] * (table - small)
    cup[120:, :3] = table
    gaze = np.column_stack([np.zeros((n, 2)), rng.normal(size=(n, 3)), np.ones(n)])
    segments = [(0, 60, "null"), (60, 120, "cup_red"), (120, n, "null")]
    return RecordingArrays(human=human, objects=objects, segments=segments, gaze=gaze,
                           tasks=[{"task": "set_table_1", "start": 0, "end": n}])


def write_tiny_dataset(directory: Path) -> Path:
    from lgpjax.data.human_model import TEMPLATE_OFFSETS

    directory.mkdir(parents=True, exist_ok=True)
    write_scene_xml(directory)
    write_recording(directory, "p1_1", tiny_recording(), dict(TEMPLATE_OFFSETS))
    return directory


def _h5py_error_flip(path: Path, dataset: str) -> tuple[int, int] | None:
    """A (byte, bit) in the first 4 KB whose flip makes plain h5py raise something other than OSError
    when the dataset is looked up: the damaged metadata that used to escape as a traceback."""
    original = path.read_bytes()
    try:
        for k in range(min(len(original), 4096)):
            for bit in (0, 7):
                data = bytearray(original)
                data[k] ^= 1 << bit
                path.write_bytes(bytes(data))
                try:
                    with h5py.File(path, "r") as h5:
                        _ = dataset in h5 and h5[dataset].attrs.keys()
                except OSError:
                    continue
                except (KeyError, RuntimeError, ValueError):
                    return k, bit
                except Exception:
                    continue
    finally:
        path.write_bytes(original)
    return None


@dataclass
class World:
    root: Path
    data: Path
    problems: Path
    big_problems: Path
    flips: dict = field(default_factory=dict)


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> World:
    root = tmp_path_factory.mktemp("hardening")
    data = write_tiny_dataset(root / "data")
    problems, big = root / "problems.jsonl", root / "big.jsonl"
    for path, n in ((problems, 2), (big, 96)):
        r = subprocess.run([sys.executable, "-m", "lgpjax", "nlp", "example", "--out", str(path), "--n", str(n)],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    w = World(root, data, problems, big)
    flip = _h5py_error_flip(data / "p1_1_human_data.hdf5", "data")
    assert flip is not None, "no byte flip found that makes h5py raise KeyError / RuntimeError / ValueError"
    w.flips["human"] = flip
    return w


def _copy_dataset(w: World, name: str) -> Path:
    import shutil

    target = w.root / name
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(w.data, target)
    return target


def _fingerprint(paths) -> dict:
    out = {}
    for p in paths:
        p = Path(p)
        if p.is_dir():
            out[str(p)] = ("dir", sorted((q.name, hashlib.sha256(q.read_bytes()).hexdigest(),
                                          stat.S_IMODE(q.stat().st_mode)) for q in p.iterdir() if q.is_file()))
        elif p.exists():
            out[str(p)] = (hashlib.sha256(p.read_bytes()).hexdigest(), stat.S_IMODE(p.stat().st_mode))
        else:
            out[str(p)] = None
    return out


def run_cli(argv, *, env=None, cwd=None, timeout=180, preexec_fn=None):
    full_env = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "lgpjax", *map(str, argv)], capture_output=True, text=True,
                          env=full_env, cwd=cwd, timeout=timeout, preexec_fn=preexec_fn)


# --------------------------------------------------------------------------- the table


@dataclass(frozen=True)
class Case:
    """One bad input: ``setup(world) -> (argv, env, watched paths)``; expected exit code and message fragment."""

    id: str
    setup: Callable
    rc: int
    fragment: str
    marks: tuple = ()


def _solve_onto_input(w):
    x = w.root / "x.jsonl"
    x.write_bytes(w.problems.read_bytes())
    return ["nlp", "solve", x, "--out", x], {}, [x]


def _solve_onto_symlink(w):
    y, link = w.root / "y.jsonl", w.root / "y_link.jsonl"
    y.write_bytes(w.problems.read_bytes())
    link.unlink(missing_ok=True)
    link.symlink_to(y)
    return ["nlp", "solve", y, "--out", link], {}, [y, link]


def _solve_onto_hardlink(w):
    z, hard = w.root / "z.jsonl", w.root / "z_hard.jsonl"
    z.write_bytes(w.problems.read_bytes())
    hard.unlink(missing_ok=True)
    os.link(z, hard)
    return ["nlp", "solve", z, "--out", hard], {}, [z]


def _solve_through_linked_dir(w):
    d = w.root / "real_dir"
    d.mkdir(exist_ok=True)
    x = d / "x.jsonl"
    x.write_bytes(w.problems.read_bytes())
    alias = w.root / "alias_dir"
    if not alias.exists():
        alias.symlink_to(d)
    return ["nlp", "solve", x, "--out", alias / "x.jsonl"], {}, [x]


def _plot_onto_dataset_file(w):
    d = _copy_dataset(w, "plot_onto")
    return ["data", "plot", d, "--recording", "p1_1", "--out", d / "p1_1_human_data.hdf5"], {}, [d]


def _eval_onto_config(w):
    cfg = w.root / "eval.yaml"
    cfg.write_text("seed: 0\n")
    return ["eval", "--data-dir", w.data, "--config", cfg, "--out", cfg], {}, [cfg, w.data]


def _eval_onto_dataset_dir(w):
    d = _copy_dataset(w, "eval_onto")
    return ["eval", "--data-dir", d, "--out", d], {}, [d]


def _eval_seed_negative(w):
    cfg = w.root / "neg_seed.yaml"
    cfg.write_text("seed: -1\n")
    return ["eval", "--config", cfg, "--out", w.root / "neg_out"], {"LGPJAX_DATA_DIR": ""}, [cfg]


def _generate_force_onto_download(w):
    d = _copy_dataset(w, "a_download")  # has no generator manifest: a user's files
    return ["data", "generate", "--out", d, "--force", "--recordings", "p1_1"], {}, [d]


def _inspect_flipped(command):
    def setup(w):
        d = _copy_dataset(w, f"flipped_{command}")
        path = d / "p1_1_human_data.hdf5"
        data = bytearray(path.read_bytes())
        k, bit = w.flips["human"]
        data[k] ^= 1 << bit
        path.write_bytes(bytes(data))
        return ["data", command, d], {}, [d]
    return setup


def _bad_utf8_label(command):
    def setup(w):
        d = _copy_dataset(w, f"utf8_{command}")
        with h5py.File(d / "p1_1_segmentations.hdf5", "r+") as h5:
            rows = h5["segments"][()]
            rows["label"][0] = b"nu\xffll"
            h5["segments"][...] = rows
        return ["data", command, d], {}, [d]
    return setup


def _cache_at(where):
    def setup(w):
        if where == "file":
            f = w.root / "cache_is_a_file"
            f.write_text("x\n")
            return ["data", "segments"], {"LGPJAX_CACHE": str(f), "LGPJAX_DATA_DIR": ""}, [f]
        if where == "readonly":
            if os.geteuid() == 0:
                pytest.skip("root writes into read-only directories (covered by /sys below)")
            d = w.root / "readonly_cache"
            d.mkdir(exist_ok=True)
            d.chmod(0o555)
            return ["data", "segments"], {"LGPJAX_CACHE": str(d), "LGPJAX_DATA_DIR": ""}, [d]
        if where == "sys":
            if not Path("/sys/kernel").is_dir():
                pytest.skip("no /sys/kernel here")
            return ["data", "segments"], {"LGPJAX_CACHE": "/sys/kernel", "LGPJAX_DATA_DIR": ""}, []
        return ["data", "segments"], {"LGPJAX_CACHE": "/proc/lgpjax", "LGPJAX_DATA_DIR": ""}, []
    return setup


def _simple(argv_fn, watch_fn=lambda w: [], env=None):
    def setup(w):
        return argv_fn(w), dict(env or {}), watch_fn(w)
    return setup


def _many_objects(w):
    locs = ["table", "small_shelf", "big_shelf"]
    objs = [f"o{i}" for i in range(24)]
    init = " ".join(f"(on {o} {locs[i % 3]})" for i, o in enumerate(objs))
    goal = " ".join(f"(on {o} {locs[(i + 1 + (i // 3) % 2) % 3]})" for i, o in enumerate(objs))
    p = w.root / "p24.pddl"
    p.write_text(f"(define (problem p24) (:domain set_table) (:objects {' '.join(objs)} - object)\n"
                 f"(:init (agent-free) {init})\n(:goal (and {goal} (agent-at table))))\n")
    return ["skeletons", DOMAIN, p, "--max", "1", "--time-limit", "2"], {}, [p]


def _nested(w):
    p = w.root / "nested.pddl"
    p.write_text("(" * 200_000 + ")" * 200_000)
    return ["skeletons", p, p], {}, [p]


def _adl(w):
    p = w.root / "adl.pddl"
    p.write_text(DOMAIN.read_text().replace(":negative-preconditions)", ":negative-preconditions :conditional-effects)"))
    return ["skeletons", p, PROBLEM_4], {}, [p]


def _x0_inside(w):
    # the smallest problem that shows it: the start at the centre of the only disc
    doc = {"id": "inside", "x0": [0.0, 0.0], "T": 8, "waypoints": [{"t": 8, "center": [1.5, 0.0], "radius": 0.5}],
           "obstacles": [{"center": [0.0, 0.0], "radius": 0.3}]}
    p = w.root / "inside.jsonl"
    p.write_text(json.dumps(doc) + "\n")
    return ["nlp", "solve", p, "--out", w.root / "inside_solutions.jsonl"], {}, [p]


def _huge_t(w):
    doc = json.loads(w.problems.read_text().splitlines()[0])
    doc["T"] = 10**12
    doc["waypoints"][-1]["t"] = 10**12
    p = w.root / "huge.jsonl"
    p.write_text(json.dumps(doc) + "\n")
    return ["nlp", "solve", p, "--out", w.root / "huge_solutions.jsonl"], {}, [p]


CASES = [
    # never destroy input
    Case("solve-out-is-input", _solve_onto_input, 2, "is the input"),
    Case("solve-out-symlink-to-input", _solve_onto_symlink, 2, "is the input"),
    Case("solve-out-hardlink-to-input", _solve_onto_hardlink, 2, "is the input"),
    Case("solve-out-through-linked-dir", _solve_through_linked_dir, 2, "is the input"),
    Case("plot-out-is-a-dataset-file", _plot_onto_dataset_file, 2, "is the input"),
    Case("eval-out-is-its-config", _eval_onto_config, 2, "is the input"),
    Case("eval-out-is-the-dataset", _eval_onto_dataset_dir, 2, "is the input"),
    Case("generate-force-onto-a-download", _generate_force_onto_download, 2, "not a dataset this generator wrote"),
    # no traceback: corrupt files
    Case("inspect-flipped-header", _inspect_flipped("inspect"), 2, "corrupt or unreadable HDF5"),
    Case("segments-flipped-header", _inspect_flipped("segments"), 2, "corrupt or unreadable HDF5"),
    Case("inspect-label-not-utf8", _bad_utf8_label("inspect"), 2, "not UTF-8"),
    Case("segments-label-not-utf8", _bad_utf8_label("segments"), 2, "not UTF-8"),
    # no traceback: unusable cache location
    Case("cache-under-proc", _cache_at("proc"), 2, "lies under /proc"),
    Case("cache-is-a-file", _cache_at("file"), 2, "is a file"),
    Case("cache-read-only", _cache_at("readonly"), 2, "not writable"),
    Case("cache-under-sys", _cache_at("sys"), 2, "lies under /sys"),
    # no traceback: seeds
    Case("generate-seed-negative", _simple(lambda w: ["data", "generate", "--out", w.root / "neg", "--seed", "-1"]),
         2, "--seed must be an integer in 0..2^63-1"),
    Case("segments-seed-negative", _simple(lambda w: ["data", "segments", "--seed", "-1"],
                                           env={"LGPJAX_DATA_DIR": ""}), 2, "--seed must be"),
    Case("eval-seed-negative", _eval_seed_negative, 2, "seed must be"),
    Case("example-seed-negative", _simple(lambda w: ["nlp", "example", "--out", w.root / "e.jsonl", "--seed", "-5"]),
         2, "--seed must be"),
    Case("generate-seed-too-large", _simple(lambda w: ["data", "generate", "--out", w.root / "big", "--seed", str(2**64)]),
         2, "--seed must be"),
    # no traceback: output paths that are directories, checked before the work
    Case("plot-out-is-a-directory", _simple(lambda w: ["data", "plot", w.data, "--recording", "p1_1", "--out", w.root],
                                            lambda w: [w.data]), 2, "is a directory"),
    Case("eval-out-is-a-file", _simple(lambda w: ["eval", "--data-dir", w.data, "--out", w.problems],
                                       lambda w: [w.data, w.problems]), 2, "is a file"),
    Case("example-out-is-a-directory", _simple(lambda w: ["nlp", "example", "--out", w.root]), 2, "is a directory"),
    Case("generate-out-is-a-file", _simple(lambda w: ["data", "generate", "--out", w.problems], lambda w: [w.problems]),
         2, "is a file"),
    Case("plot-out-under-proc", _simple(lambda w: ["data", "plot", w.data, "--recording", "p1_1", "--out", "/proc/x.png"]),
         2, "/proc"),
    # bounded work
    Case("skeletons-24-objects-time-limit", _many_objects, 2, "stopped at its time limit (2 s)"),
    Case("skeletons-deep-nesting", _nested, 2, "nested deeper than 64 levels"),
    # declared requirements that are not implemented
    Case("skeletons-unimplemented-requirement", _adl, 2, "requirement :conditional-effects is not implemented"),
    # never a silent wrong answer (the NLP checks)
    Case("solve-x0-inside-a-disc", _x0_inside, 0, "inside"),
    Case("solve-T-too-large", _huge_t, 2, "'T'"),
]


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id, marks=c.marks) for c in CASES])
def test_bad_input_gives_one_line_and_touches_nothing(world, case):
    argv, env, watch = case.setup(world)
    before = _fingerprint(watch)
    result = run_cli(argv, env=env, cwd=world.root)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == case.rc, result.stderr[-2000:]
    assert "Traceback" not in result.stderr and "HDF5-DIAG" not in result.stderr
    assert len(lines) == 1, result.stderr[-2000:]
    assert case.fragment in lines[0], lines[0]
    assert _fingerprint(watch) == before


# --------------------------------------------------------------------------- what works now


def test_paper_domain_parses_with_one_warning_line(world):
    p = world.root / "paper.pddl"
    p.write_text(DOMAIN.read_text().replace("(not (human-carry ?x)) (agent-free))",
                                            "(not (human-carry ?x)) (at start (agent-free)))"))
    result = run_cli(["skeletons", p, PROBLEM_4, "--json", "--max", "1"])
    assert result.returncode == 0 and json.loads(result.stdout)["count"] == 24
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "warning" in lines[0] and "(at start ...)" in lines[0]


def test_a_few_keys_fixed_are_enough(world):
    d = _copy_dataset(world, "few_keys")
    with h5py.File(d / "p1_1_human_data.hdf5", "r+") as h5:
        h5["data"].attrs["keys_fixed"] = np.array([b"pelvisTransZ", b"lKneeTransZ", b"rKneeTransZ", b"pelvisTransX"])
        h5["data"].attrs["values_fixed"] = np.array([0.07, -0.38, -0.38, 1e-10])
    result = run_cli(["data", "inspect", d])
    assert result.returncode == 0, result.stderr
    assert "3 of 37 joints from the file, 34 from the template body, 1 names ignored" in result.stdout


def test_ctrl_c_during_a_solve_exits_130_without_a_crash(world):
    """SIGINT while XLA computes: one line, exit 130 (it used to end in SIGSEGV, exit 139)."""
    out = world.root / "interrupted.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "lgpjax", "nlp", "solve", str(world.big_problems), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(6.0)  # past the imports, inside the solve
    assert proc.poll() is None, "the solve finished before the signal; give it more problems"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, err[-2000:])
    assert [line for line in err.splitlines() if line.strip()] == ["lgpjax: interrupted"]
    assert not out.exists() and not list(world.root.glob(".interrupted.jsonl.*"))  # no partial output


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def _run_with_umask(argv, umask):
    def preexec():
        os.umask(umask)
    return subprocess.run([sys.executable, "-m", "lgpjax", *map(str, argv)], capture_output=True, text=True,
                          preexec_fn=preexec)


def test_plot_keeps_the_users_permissions(world):
    new = world.root / "new.png"
    new.unlink(missing_ok=True)
    r = _run_with_umask(["data", "plot", world.data, "--recording", "p1_1", "--out", new], 0o022)
    assert r.returncode == 0, r.stderr
    assert _mode(new) == 0o644
    old = world.root / "old.png"
    old.write_bytes(b"old")
    old.chmod(0o640)
    r = _run_with_umask(["data", "plot", world.data, "--recording", "p1_1", "--out", old], 0o077)
    assert r.returncode == 0, r.stderr
    assert _mode(old) == 0o640 and old.read_bytes()[:4] == b"\x89PNG"


def test_generated_dataset_directory_gets_the_umask_mode(world):
    out = world.root / "generated"
    r = _run_with_umask(["data", "generate", "--out", out, "--recordings", "p6_1", "--workers", "1"], 0o022)
    assert r.returncode == 0, r.stderr
    assert _mode(out) == 0o755
    assert all(_mode(p) == 0o644 for p in out.iterdir())
    # --force replaces what the generator wrote (it has the manifest), never anything else
    r = run_cli(["data", "generate", "--out", out, "--recordings", "p6_1", "--workers", "1", "--force"])
    assert r.returncode == 0, r.stderr


def test_nlp_files_keep_the_users_permissions(world):
    new = world.root / "new.jsonl"
    new.unlink(missing_ok=True)
    assert _run_with_umask(["nlp", "example", "--out", new], 0o022).returncode == 0
    old = world.root / "old.jsonl"
    old.write_text("old\n")
    old.chmod(0o644)
    assert _run_with_umask(["nlp", "example", "--out", old], 0o022).returncode == 0
    assert (_mode(new), _mode(old)) == (0o644, 0o644)
