"""``lgpjax nlp solve`` / ``lgpjax nlp example``: round trips with both backends, exit codes, no partial output."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from lgpjax.cli import main
from lgpjax.nlp.instances import example_problems
from lgpjax.nlp.io import SOLUTION_KEYS, read_problems, write_problems


def _solve(args: list[str]) -> int:
    return main(["nlp", "solve", *args])


@pytest.fixture(scope="module")
def problems_file(tmp_path_factory):
    """Three example problems (T <= 120), written by the ``example`` command."""
    path = tmp_path_factory.mktemp("cli") / "problems.jsonl"
    assert main(["nlp", "example", "--out", str(path), "--n", "3", "--seed", "4"]) == 0
    return path


def _check_solutions(problems_path, solutions_path, tol=1e-3):
    problems = read_problems(problems_path)
    lines = solutions_path.read_text().splitlines()
    assert len(lines) == len(problems)
    for problem, line in zip(problems, lines):
        record = json.loads(line)
        assert list(record) == list(SOLUTION_KEYS)
        assert record["id"] == problem.id
        assert record["status"] in ("solved", "infeasible", "max_iter")
        assert record["feasible"] == (record["max_violation"] <= tol)
        trajectory = np.array(record["trajectory"])
        assert trajectory.shape == (problem.T + 1, 2)
        np.testing.assert_allclose(trajectory[0], problem.x0, atol=1e-12)
        assert isinstance(record["iterations"], int) and record["iterations"] >= 0
        assert record["time_s"] >= 0
    return [json.loads(line) for line in lines]


def test_example_writes_valid_deterministic_problems(tmp_path, problems_file):
    again = tmp_path / "again.jsonl"
    other = tmp_path / "other.jsonl"
    assert main(["nlp", "example", "--out", str(again), "--n", "3", "--seed", "4"]) == 0
    assert main(["nlp", "example", "--out", str(other), "--n", "3", "--seed", "5"]) == 0
    assert again.read_text() == problems_file.read_text()
    assert other.read_text() != problems_file.read_text()
    problems = read_problems(problems_file)
    assert problems == example_problems(3, seed=4)
    for problem in problems:
        assert problem.waypoints[-1].t == problem.T
        assert len(problem.obstacles) >= 6  # table, 2 shelves, 2 chairs, >= 1 human


def test_ipopt_backend_round_trip(tmp_path, problems_file, capsys):
    pytest.importorskip("casadi")
    out = tmp_path / "solutions.jsonl"
    assert _solve([str(problems_file), "--out", str(out), "--backend", "ipopt", "--tol", "1e-3"]) == 0
    records = _check_solutions(problems_file, out)
    assert all(r["status"] == "solved" and r["feasible"] for r in records)
    assert "3 problems, 3 feasible" in capsys.readouterr().out


def test_jax_backend_round_trip_solves_the_whole_file_in_one_call(tmp_path, problems_file, monkeypatch):
    solver = pytest.importorskip("lgpjax.nlp.solver")
    calls = []
    real = solver.solve_problems

    def spy(problems, options=solver.SolverOptions()):
        calls.append((len(problems), options.tol))
        return real(problems, options)

    monkeypatch.setattr(solver, "solve_problems", spy)
    out = tmp_path / "solutions.jsonl"
    assert _solve([str(problems_file), "--out", str(out), "--tol", "2e-3"]) == 0
    assert calls == [(3, 2e-3)]  # batched: one call with the whole file
    records = _check_solutions(problems_file, out, tol=2e-3)
    assert all(r["status"] == "solved" and r["feasible"] for r in records)


def test_jax_and_ipopt_agree_on_the_example_file(tmp_path, problems_file):
    pytest.importorskip("casadi")
    pytest.importorskip("lgpjax.nlp.solver")
    costs = {}
    for backend in ("jax", "ipopt"):
        out = tmp_path / f"{backend}.jsonl"
        # --tol 2e-3 as in the round trip above: the same static options, no second compile.
        assert _solve([str(problems_file), "--out", str(out), "--backend", backend, "--tol", "2e-3"]) == 0
        costs[backend] = np.array([r["cost"] for r in _check_solutions(problems_file, out, tol=2e-3)])
    assert np.all(costs["jax"] <= 1.01 * costs["ipopt"]), costs


def _bad_file(tmp_path):
    problems = example_problems(2, seed=1)
    path = tmp_path / "bad.jsonl"
    write_problems(path, problems)
    lines = path.read_text().splitlines()
    record = json.loads(lines[1])
    record["waypoints"][0]["radius"] = -1.0
    path.write_text(lines[0] + "\n" + json.dumps(record) + "\n")
    return path


@pytest.mark.parametrize("backend", ["jax", "ipopt"])
def test_bad_input_exits_2_naming_line_and_field_and_writes_nothing(tmp_path, backend, capsys):
    bad = _bad_file(tmp_path)
    out = tmp_path / "solutions.jsonl"
    assert _solve([str(bad), "--out", str(out), "--backend", backend]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1
    assert "bad.jsonl:2: field 'waypoints[0].radius': must be >= 0" in error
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


def test_an_unwritable_output_is_refused_before_solving(tmp_path, problems_file, capsys):
    out = tmp_path / "missing_dir" / "solutions.jsonl"
    assert _solve([str(problems_file), "--out", str(out), "--backend", "ipopt"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not out.parent.exists()


def test_ipopt_backend_without_casadi_is_a_clear_error(tmp_path, problems_file, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "casadi", None)  # `import casadi` now raises ImportError
    out = tmp_path / "solutions.jsonl"
    assert _solve([str(problems_file), "--out", str(out), "--backend", "ipopt"]) == 2
    assert "pip install -e '.[ipopt]'" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--tol", "0"], "--tol must be a finite number > 0"),
        (["--tol", "nan"], "--tol must be a finite number > 0"),
        (["--tol", "abc"], "--tol must be a number"),
        (["--backend", "scipy"], "invalid choice: 'scipy'"),
    ],
)
def test_bad_flags_exit_2(tmp_path, problems_file, args, message, capsys):
    with pytest.raises(SystemExit) as info:
        _solve([str(problems_file), "--out", str(tmp_path / "o.jsonl"), *args])
    assert info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o.jsonl").exists()


def test_example_rejects_a_non_positive_count(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["nlp", "example", "--out", str(tmp_path / "e.jsonl"), "--n", "0"])
    assert info.value.code == 2
    assert "expected an integer >= 1" in capsys.readouterr().err


def test_nlp_without_subcommand_prints_help_and_exits_2(capsys):
    assert main(["nlp"]) == 2
    assert "solve" in capsys.readouterr().out
