"""``lgpjax nlp solve`` / ``lgpjax nlp example``: round trips with both backends, warnings, exit codes, no partial output."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

import nlp_reference as ref
from lgpjax.cli import main
from lgpjax.lgp import instances
from lgpjax.nlp import NLPProblem, Obstacle, Waypoint
from lgpjax.nlp.io import SOLUTION_KEYS, problem_to_json, read_problems, write_problems


def _solve(args: list[str]) -> int:
    return main(["nlp", "solve", *args])


def _tiny_problems() -> list[NLPProblem]:
    """A skeleton NLP with a walking human (T = 70) and a short one whose start lies inside a disc."""
    walker = ref.skeleton_instances()[2]
    inside = NLPProblem(
        id="start-inside", x0=(0.0, -1.5), T=40, waypoints=(Waypoint(40, (2.0, 1.0), 0.3),),
        obstacles=(Obstacle((0.05, -1.45), 0.3, name="person"), Obstacle((1.0, 0.0), 0.2)),
    )
    return [walker, inside]


@pytest.fixture(scope="module")
def tiny_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "tiny.jsonl"
    write_problems(path, _tiny_problems())
    return path


def _check_solutions(problems, solutions_path, tol=1e-3):
    lines = solutions_path.read_text().splitlines()
    assert len(lines) == len(problems)
    records = [json.loads(line) for line in lines]
    for problem, record in zip(problems, records):
        assert list(record) == list(SOLUTION_KEYS)
        assert record["id"] == problem.id
        assert record["status"] in ("solved", "infeasible", "max_iter")
        trajectory = np.array(record["trajectory"])
        assert trajectory.shape == (problem.T + 1, 2)
        np.testing.assert_array_equal(trajectory[0], problem.x0)
        # what the file claims is what the trajectory gives
        assert record["cost"] == pytest.approx(ref.cost(problem, trajectory), rel=1e-10)
        assert record["max_violation"] == pytest.approx(ref.max_violation(problem, trajectory), rel=1e-8, abs=1e-12)
        assert record["feasible"] == (record["max_violation"] <= tol)
        assert isinstance(record["iterations"], int) and record["iterations"] >= 0 and record["time_s"] >= 0
    return records


def test_example_writes_valid_deterministic_problems(tmp_path):
    paths = {name: tmp_path / f"{name}.jsonl" for name in ("a", "again", "other")}
    for name, seed in (("a", "4"), ("again", "4"), ("other", "5")):
        assert main(["nlp", "example", "--out", str(paths[name]), "--n", "3", "--seed", seed]) == 0
    assert paths["again"].read_text() == paths["a"].read_text()
    assert paths["other"].read_text() != paths["a"].read_text()
    problems = read_problems(paths["a"])
    assert [problem_to_json(p) for p in problems] == [problem_to_json(p) for p in instances.example_problems(3, seed=4)]


@pytest.mark.parametrize("kinds", ["moving", "window", "static,window"])
def test_example_draws_only_the_requested_human_kinds(tmp_path, kinds):
    out = tmp_path / "e.jsonl"
    assert main(["nlp", "example", "--out", str(out), "--n", "4", "--seed", "2", "--humans", kinds]) == 0
    found = set()
    for p in read_problems(out):
        for o in p.obstacles:
            if o.name and o.name.startswith("human"):
                found.add("moving" if o.centers is not None else "window" if o.window is not None else "static")
    assert found and found <= set(kinds.split(","))


def _round_trip(tmp_path, tiny_file, capsys, backend: str):
    """Solve the tiny file with ``backend`` at --tol 2e-3: ``(records, warning lines on stderr, stdout)``."""
    out = tmp_path / f"{backend}.jsonl"
    assert _solve([str(tiny_file), "--out", str(out), "--backend", backend, "--tol", "2e-3"]) == 0
    captured = capsys.readouterr()
    records = _check_solutions(_tiny_problems(), out, tol=2e-3)
    n_feasible = sum(r["feasible"] for r in records)
    assert f"2 problems, {n_feasible} feasible at tol 0.002 ({backend}" in captured.out
    return records, [line for line in captured.err.splitlines() if "warning" in line]


def _check_warnings(records, warnings) -> None:
    assert len(warnings) == 1, warnings
    assert warnings[0].startswith("lgpjax nlp solve: warning: problem 'start-inside': x0 lies inside obstacles[0] (person)")
    assert records[1]["warnings"] == [warnings[0].split(": ", 3)[-1]]
    assert records[0]["warnings"] == []


def test_jax_and_ipopt_round_trips_agree(tmp_path, tiny_file, capsys):
    pytest.importorskip("casadi")
    jax_records, jax_warnings = _round_trip(tmp_path, tiny_file, capsys, "jax")
    ip_records, _ = _round_trip(tmp_path, tiny_file, capsys, "ipopt")
    _check_warnings(jax_records, jax_warnings)
    assert jax_records[0]["multipliers"] is not None and ip_records[0]["multipliers"] is None
    for jax_r, ip_r in zip(jax_records, ip_records):
        assert jax_r["feasible"] == ip_r["feasible"]
        if ip_r["feasible"]:
            assert jax_r["status"] == "solved" and jax_r["cost"] <= 1.01 * ip_r["cost"]
    assert jax_records[0]["feasible"]


def test_the_ipopt_backend_reports_the_same_warnings(tmp_path, tiny_file, capsys):
    pytest.importorskip("casadi")
    _check_warnings(*_round_trip(tmp_path, tiny_file, capsys, "ipopt"))


def _bad_file(tmp_path):
    path = tmp_path / "bad.jsonl"
    write_problems(path, _tiny_problems())
    lines = path.read_text().splitlines()
    record = json.loads(lines[1])
    record["waypoints"][0]["t_end"] = 12  # before its t = 40
    path.write_text(lines[0] + "\n" + json.dumps(record) + "\n")
    return path


@pytest.mark.parametrize("backend", ["jax", "ipopt"])
def test_bad_input_exits_2_naming_line_and_field_and_writes_nothing(tmp_path, backend, capsys):
    bad = _bad_file(tmp_path)
    out = tmp_path / "solutions.jsonl"
    assert _solve([str(bad), "--out", str(out), "--backend", backend]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1
    assert error.startswith("lgpjax nlp: error: ")
    assert "bad.jsonl:2: field 'waypoints[0].t_end': must be in t..T = 40..40 (or null), got 12" in error
    assert sorted(os.listdir(tmp_path)) == ["bad.jsonl"]  # no output, no temporary file


def test_console_script_error_is_one_line_without_traceback(tmp_path):
    bad = tmp_path / "nan.jsonl"
    bad.write_text('{"id": "a", "x0": [NaN, 0], "T": 3, "waypoints": [{"t": 3, "center": [1, 0], "radius": 0.5}], "obstacles": []}\n')
    out = tmp_path / "out.jsonl"
    result = subprocess.run(
        [sys.executable, "-m", "lgpjax", "nlp", "solve", str(bad), "--out", str(out)],
        capture_output=True, text=True,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "nan.jsonl:1: field 'x0[0]': must be a finite number" in lines[0]
    assert not out.exists()


def test_outputs_that_cannot_or_must_not_be_written_are_refused_before_solving(tmp_path, tiny_file, capsys):
    out = tmp_path / "missing_dir" / "solutions.jsonl"
    assert _solve([str(tiny_file), "--out", str(out), "--backend", "ipopt"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not out.parent.exists()
    before = tiny_file.read_bytes()
    assert _solve([str(tiny_file), "--out", str(tiny_file)]) == 2  # would overwrite its own input
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert tiny_file.read_bytes() == before


def test_ipopt_backend_without_casadi_is_a_clear_error(tmp_path, tiny_file, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "casadi", None)  # `import casadi` now raises ImportError
    out = tmp_path / "solutions.jsonl"
    assert _solve([str(tiny_file), "--out", str(out), "--backend", "ipopt"]) == 2
    assert "pip install -e '.[ipopt]'" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--tol", "0"], "--tol must be a finite number > 0"),
        (["--tol", "nan"], "--tol must be a finite number > 0"),
        (["--tol", "abc"], "--tol must be a number"),
        (["--backend", "scipy"], "invalid choice: 'scipy'"),
        (["--starts", "0"], "expected an integer >= 1"),
    ],
)
def test_bad_solve_flags_exit_2(tmp_path, tiny_file, args, message, capsys):
    with pytest.raises(SystemExit) as info:
        _solve([str(tiny_file), "--out", str(tmp_path / "o.jsonl"), *args])
    assert info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o.jsonl").exists()


@pytest.mark.parametrize(
    "args, message",
    [(["--n", "0"], "expected an integer >= 1"), (["--humans", "flying"], "--humans takes a comma-separated subset")],
)
def test_bad_example_flags_exit_2(tmp_path, args, message, capsys):
    with pytest.raises(SystemExit) as info:
        main(["nlp", "example", "--out", str(tmp_path / "e.jsonl"), *args])
    assert info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "e.jsonl").exists()


def test_a_negative_example_seed_is_a_one_line_error(tmp_path, capsys):
    out = tmp_path / "e.jsonl"
    assert main(["nlp", "example", "--out", str(out), "--seed", "-1"]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "--seed must be an integer in 0..2^63-1" in error
    assert not out.exists()


def test_nlp_without_subcommand_prints_help_and_exits_2(capsys):
    assert main(["nlp"]) == 2
    out = capsys.readouterr().out
    assert "solve" in out and "example" in out


def test_the_problems_file_keeps_the_walkers_path(tiny_file):
    """The moving disc's centres and the instance's init survive the file (the solve above used them)."""
    walker = _tiny_problems()[0]
    (read_walker, _) = read_problems(tiny_file)
    moving = [o for o in read_walker.obstacles if o.centers is not None]
    assert len(moving) == 1 and moving[0].centers.shape == (walker.T + 1, 2)
    np.testing.assert_array_equal(moving[0].centers, [o for o in walker.obstacles if o.centers is not None][0].centers)
    np.testing.assert_array_equal(read_walker.init, walker.init)
    assert replace(read_walker) == walker


def test_no_penalty_starts_solves_each_start_once(tiny_file, tmp_path):
    """``--no-penalty-starts``: one solve per start (its Newton steps those of the one-penalty solve in
    Python); the default adds the solve at the soft penalty (more steps, a result at least as good)."""
    from lgpjax.nlp import SolverOptions, solve_problems

    problems = _tiny_problems()
    one, both = tmp_path / "one.jsonl", tmp_path / "both.jsonl"
    assert _solve([str(tiny_file), "--out", str(one), "--no-penalty-starts"]) == 0
    assert _solve([str(tiny_file), "--out", str(both)]) == 0
    single = _check_solutions(problems, one)
    paired = _check_solutions(problems, both)
    alone = solve_problems(problems, SolverOptions(penalty_starts=()))
    for a, b, s in zip(single, paired, alone):
        assert a["iterations"] == s.iterations
        assert b["iterations"] > a["iterations"]
        if a["feasible"]:
            assert b["feasible"] and b["cost"] <= a["cost"] * (1 + 1e-9)
