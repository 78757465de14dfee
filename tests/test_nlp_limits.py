"""Size and range limits of the NLP solver and of ``lgpjax nlp solve``: many discs, coordinates,
line length, streamed chunks, compact messages, and the package's imports."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import nlp_reference as ref
from lgpjax.cli import main
from lgpjax.nlp import NLPProblem, Obstacle, Waypoint
from lgpjax.nlp.io import iter_problems, problem_to_json, write_problems
from lgpjax.nlp.problem import MAX_COORDINATE, MAX_OBSTACLES, problem_warnings

ROOT = Path(__file__).resolve().parent.parent


def _solve(args, capsys):
    code = main(["nlp", "solve", *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, [line for line in captured.err.splitlines() if line.strip()]


def _line(**changes) -> str:
    record = problem_to_json(NLPProblem("p", (0.0, 0.0), 20, (Waypoint(20, (2.0, 0.0), 0.3),),
                                        (Obstacle((1.0, 0.3), 0.2),)))
    record.update(changes)
    return json.dumps(record)


def _many_discs(n_static: int, n_moving: int, T: int = 40, seed: int = 0) -> NLPProblem:
    rng = np.random.default_rng(seed)
    obstacles = [Obstacle(tuple(rng.uniform(-3, 3, 2)), float(rng.uniform(0.05, 0.3)),
                          window=None if k % 3 else (int(rng.integers(0, T)), T)) for k in range(n_static)]
    for k in range(n_moving):
        a, b = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        obstacles.append(Obstacle.moving(a + np.linspace(0, 1, T + 1)[:, None] * (b - a), 0.2))
    return NLPProblem("many", (-2.5, -2.5), T, (Waypoint(T, (2.5, 2.5), 0.3),), tuple(obstacles))


# -- many discs: folded in chunks, linear in the disc count ---------------------------------------


@pytest.mark.parametrize("unrolled", [False, True], ids=["folded", "unrolled"])
def test_folded_disc_sums_match_the_numpy_reference_and_its_finite_differences(unrolled, monkeypatch):
    """Both groups above the CPU's unroll limit: the ``lax.scan`` path with padding slots; and the same
    discs every one unrolled (the GPU's choice, :data:`lgpjax.nlp.derivatives.DISC_UNROLL_GPU`)."""
    import jax
    import jax.numpy as jnp

    from lgpjax.nlp import derivatives
    from lgpjax.nlp.batch import build_batch, to_device

    problem = _many_discs(37, 19)
    assert 37 > derivatives.DISC_UNROLL and 37 % derivatives.DISC_CHUNK
    if unrolled:
        monkeypatch.setattr(derivatives, "disc_unroll", lambda: 64)
    rng = np.random.default_rng(3)
    x = np.asarray(problem.x0) + np.cumsum(rng.normal(0, 0.15, (problem.T, 2)), axis=0)
    with jax.enable_x64(True):
        p = jax.tree.map(lambda a: a[0], to_device(build_batch([problem])))
        S = p.init.shape[0]
        xs = jnp.asarray(np.vstack([x, np.repeat(x[-1:], S - problem.T, axis=0)]))
        geom = derivatives.geometry(xs, p, derivatives=True, method="online")
        values = derivatives.geometry(xs, p, derivatives=False, method="online")
    full = np.vstack([np.asarray(problem.x0)[None], x])
    h = 1e-6
    for t in range(0, problem.T + 1, 3):
        want = ref.soft_distance(problem, full[t], t)
        if want is None:
            continue
        assert float(geom.dist.d[t]) == pytest.approx(want, abs=1e-9)
        assert float(values.dist.d[t]) == pytest.approx(want, abs=1e-9)
        grad = [(ref.soft_distance(problem, full[t] + h * e, t) - ref.soft_distance(problem, full[t] - h * e, t)) / (2 * h)
                for e in np.eye(2)]
        np.testing.assert_allclose([geom.dist.gx[t], geom.dist.gy[t]], grad, atol=1e-6)
        hx = [(ref.soft_distance(problem, full[t] + h * e, t) - 2 * want + ref.soft_distance(problem, full[t] - h * e, t))
              / h**2 for e in np.eye(2)]
        np.testing.assert_allclose([geom.dist.hxx[t], geom.dist.hyy[t]], hx, rtol=1e-3, atol=1e-2)


def test_the_compiled_solver_step_does_not_grow_with_the_disc_count():
    import jax

    from lgpjax.nlp import Bucket, SolverOptions
    from lgpjax.nlp.batch import build_batch, to_device
    from lgpjax.nlp.solver import _solve_jit

    options = SolverOptions(chunk_iterations=None)
    sizes = {}
    for n in (64, 512):
        batch = build_batch([_many_discs(n, 0)], Bucket(64, n, 0))
        with jax.enable_x64(True):
            lowered = _solve_jit.lower(to_device(batch), options.params(), options.static)
        sizes[n] = len(lowered.as_text())
    assert sizes[512] < 1.1 * sizes[64], sizes  # 8x the discs, the same program (a scan over disc chunks)


def test_a_problem_with_many_discs_solves_like_ipopt():
    from lgpjax.nlp import SolverOptions, solve_problems
    from lgpjax.nlp.ipopt import solve_problems_ipopt

    discs = [Obstacle((1.0, 0.05), 0.2, name="a"), Obstacle((2.2, -0.1), 0.15, name="b")]
    rng = np.random.default_rng(5)
    while len(discs) < 40:  # far discs fill the slots of the scan path; two near ones bind
        c = rng.uniform(-8, 8, 2)
        if np.hypot(c[0] - np.clip(c[0], 0, 3), c[1]) > 1.0:
            discs.append(Obstacle((float(c[0]), float(c[1])), 0.1))
    problem = NLPProblem("forty", (0.0, 0.0), 50, (Waypoint(50, (3.0, 0.0), 0.2),), tuple(discs))
    # one start (the homotopy starts find a cheaper basin here than IPOPT from the straight path)
    (jax_solution,) = solve_problems([problem], SolverOptions(chunk_iterations=None, homotopy=False))
    (ipopt_solution,) = solve_problems_ipopt([problem])
    assert ipopt_solution.feasible and jax_solution.feasible
    assert ref.max_violation(problem, jax_solution.trajectory) <= 1e-3
    assert jax_solution.cost == pytest.approx(ipopt_solution.cost, rel=0.01)


def test_more_discs_than_the_limit_are_refused_with_one_line(tmp_path, capsys):
    discs = [{"center": [10.0 + 0.01 * k, 5.0], "radius": 0.001, "window": None, "name": None}
             for k in range(MAX_OBSTACLES + 1)]
    path = tmp_path / "many.jsonl"
    path.write_text(_line(obstacles=discs) + "\n")
    code, out, err = _solve([path, "--out", tmp_path / "s.jsonl"], capsys)
    assert code == 2 and len(err) == 1
    assert f"more than the limit of {MAX_OBSTACLES}" in err[0] and "many.jsonl:1" in err[0]
    assert not (tmp_path / "s.jsonl").exists()


# -- coordinates, numbers in messages ---------------------------------------------------------


@pytest.mark.parametrize("field, value, where", [
    ("x0", [1e308, 0.0], "x0[0]"),
    ("x0", [0.0, -2e6], "x0[1]"),
    ("waypoints", [{"t": 20, "center": [3.0, 1e300], "radius": 0.3}], "waypoints[0].center[1]"),
    ("obstacles", [{"center": [1.0, 0.0], "radius": 1e12}], "obstacles[0].radius"),
])
def test_coordinates_outside_the_stated_range_are_refused(tmp_path, capsys, field, value, where):
    path = tmp_path / "far.jsonl"
    path.write_text(_line(**{field: value}) + "\n")
    code, out, err = _solve([path, "--out", tmp_path / "s.jsonl"], capsys)
    assert code == 2 and len(err) == 1, err
    assert f"field '{where}'" in err[0] and ("1e+06" in err[0])
    assert len(err[0]) < 250 and not re.search(r"\d{12}", err[0])  # no 300-digit number
    assert not (tmp_path / "s.jsonl").exists()


def test_the_solver_api_refuses_far_coordinates_too():
    from lgpjax.nlp.batch import build_batch
    from lgpjax.nlp.problem import ProblemError

    far = NLPProblem("far", (0.0, 0.0), 10, (Waypoint(10, (2 * MAX_COORDINATE, 0.0), 0.3),), ())
    with pytest.raises(ProblemError, match=r"waypoints\[0\]\.center must lie within \+-1e\+06 m, got "
                                           r"waypoints\[0\]\.center\[0\] = 2e\+06"):
        build_batch([far])


def test_numbers_in_warnings_and_errors_are_compact(tmp_path, capsys):
    big = MAX_COORDINATE
    inside = NLPProblem("inside", (big, big), 10, (Waypoint(10, (big - 1.0, big), 0.3),),
                        (Obstacle((-big, -big), 3e6, name="huge"),))
    notes = problem_warnings(inside)  # x0 and the waypoint circle both inside the disc
    assert any("clearance" in note for note in notes)
    assert notes and not any(re.search(r"\d{7}", note) for note in notes), notes
    path = tmp_path / "int.jsonl"
    path.write_text(_line(dt=int("9" * 400)) + "\n")
    code, out, err = _solve([path, "--out", tmp_path / "s.jsonl"], capsys)
    assert code == 2 and len(err) == 1 and "field 'dt'" in err[0] and len(err[0]) < 200


def _warnings_step_by_step(p: NLPProblem) -> tuple[str, ...]:
    """Reference for :func:`problem_warnings`: every disc and every step checked one at a time."""
    notes = []
    x0 = np.asarray(p.x0, dtype=float)
    for i, ob in enumerate(p.obstacles):
        for t in (0, 1):
            if ob.active_at(t) and np.linalg.norm(x0 - ob.center_at(t)) - ob.radius - p.robot_radius < p.margin:
                notes.append(("x0", i, t))
                break
    for k, wp in enumerate(p.waypoints):
        for i, ob in enumerate(p.obstacles):
            for t in range(wp.t, wp.last + 1):
                if ob.active_at(t) and (np.linalg.norm(np.asarray(wp.center) - ob.center_at(t)) + wp.radius
                                        < ob.radius + p.robot_radius + p.margin):
                    notes.append((k, i, t))
                    break
    return tuple(notes)


def test_warnings_equal_a_step_by_step_check_of_every_disc():
    """Random problems with static, windowed and moving discs near the start and the waypoint circles: the
    same notes (which circle or start, which disc, the first step) as checking every step alone."""
    rng = np.random.default_rng(11)
    found = 0
    for n in range(60):
        T = int(rng.integers(8, 40))
        x0 = tuple(rng.uniform(-1, 1, 2))
        wps, t = [], 1
        while t < T - 2:
            end = min(T, t + int(rng.integers(0, 4)))
            wps.append(Waypoint(t, tuple(rng.uniform(-1, 1, 2)), float(rng.uniform(0, 0.3)), end if end > t else None))
            t = end + int(rng.integers(2, 8))
        obstacles = []
        for _ in range(int(rng.integers(1, 6))):
            radius = float(rng.uniform(0.1, 0.9))
            kind = rng.integers(3)
            if kind == 2:
                path = np.cumsum(rng.normal(0, 0.1, (T + 1, 2)), axis=0) + rng.uniform(-1, 1, 2)
                obstacles.append(Obstacle.moving(path, radius))
            else:
                lo = int(rng.integers(0, T))
                window = (lo, int(rng.integers(lo, T + 1))) if kind == 1 else None
                obstacles.append(Obstacle(tuple(rng.uniform(-1, 1, 2)), radius, window=window))
        p = NLPProblem(f"w{n}", x0, T, tuple(wps), tuple(obstacles))
        want = _warnings_step_by_step(p)
        notes = problem_warnings(p)
        got = []
        for note in notes:
            if note.startswith("x0"):
                m = re.match(r"x0 lies inside obstacles\[(\d+)\].* at step (\d)", note)
                got.append(("x0", int(m[1]), int(m[2])))
            else:
                m = re.match(r"waypoints\[(\d+)\]'s circle lies inside obstacles\[(\d+)\] at step (\d+)", note)
                got.append((int(m[1]), int(m[2]), int(m[3])))
        assert sorted(got, key=str) == sorted(want, key=str), (p.id, notes, want)
        found += len(want)
    assert found > 20  # the random problems do hit both kinds of note


# -- input size, streamed chunks ----------------------------------------------------------------


def test_an_endless_input_without_line_breaks_is_refused_with_one_line(tmp_path):
    out = tmp_path / "s.jsonl"
    result = subprocess.run([sys.executable, "-m", "lgpjax", "nlp", "solve", "/dev/zero", "--out", str(out)],
                            capture_output=True, text=True, timeout=120)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(lines) == 1, result.stderr[-2000:]
    assert "/dev/zero:1: line longer than the limit of 32 MiB" in lines[0]
    assert not out.exists()


def test_problems_are_read_one_at_a_time(tmp_path):
    path = tmp_path / "p.jsonl"
    good = [_line(id=f"p{k}") for k in range(3)]
    path.write_text("\n".join(good + ["{not json"]) + "\n")
    it = iter_problems(path)
    assert [next(it).id for _ in range(3)] == ["p0", "p1", "p2"]  # the bad line is not read yet
    with pytest.raises(Exception, match=r"p\.jsonl:4: malformed JSON"):
        next(it)
    big = tmp_path / "big.jsonl"
    big.write_text("\n".join(_line(id=f"q{k}") for k in range(3000)) + "\n")

    def peak(fn):
        tracemalloc.start()
        out = fn()
        top = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return out, top

    count, streamed = peak(lambda: sum(1 for _ in iter_problems(big)))
    problems, listed = peak(lambda: list(iter_problems(big)))
    assert count == len(problems) == 3000
    assert streamed < listed / 5, (streamed, listed)  # only the ids seen so far are kept


def test_solve_streams_chunks_in_input_order_with_progress(tmp_path, capsys):
    problems = list(ref.skeleton_instances()[:5])
    path = tmp_path / "p.jsonl"
    write_problems(path, problems)
    out = tmp_path / "s.jsonl"
    code, stdout, err = _solve([path, "--out", out, "--backend", "ipopt", "--chunk", "2"], capsys)
    assert code == 0
    progress = [line for line in err if "problems solved" in line]
    assert [line.split(": ")[1].split(" (")[0] for line in progress] == [
        "2 / 5 problems solved", "4 / 5 problems solved", "5 / 5 problems solved"]
    records = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["id"] for r in records] == [p.id for p in problems]
    for problem, record in zip(problems, records):
        assert record["cost"] == pytest.approx(ref.cost(problem, np.array(record["trajectory"])), rel=1e-10)
    assert "5 problems" in stdout and sorted(p.name for p in tmp_path.iterdir()) == ["p.jsonl", "s.jsonl"]


@pytest.mark.parametrize("value", ["0", "-3", "100000", "x"])
def test_a_bad_chunk_size_is_refused(tmp_path, capsys, value):
    path = tmp_path / "p.jsonl"
    path.write_text(_line() + "\n")
    with pytest.raises(SystemExit) as stop:
        main(["nlp", "solve", str(path), "--out", str(tmp_path / "s.jsonl"), "--chunk", value])
    assert stop.value.code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(err) == 1 and "--chunk" in err[0]


# -- the package imports nothing from the planner ------------------------------------------------


def test_the_nlp_package_imports_nothing_above_it():
    upward = ("lgpjax.lgp", "lgpjax.eval", "lgpjax.data", "predict")
    found = []
    for path in sorted((ROOT / "lgpjax" / "nlp").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            found += [f"{path.name}: {n}" for n in names if n.startswith(upward)]
    assert found == []


def test_nlp_example_still_works_from_the_planner_package(tmp_path, capsys):
    from lgpjax.lgp.instances import example_problems

    out = tmp_path / "e.jsonl"
    assert main(["nlp", "example", "--out", str(out), "--n", "2", "--seed", "1"]) == 0
    assert [problem_to_json(p) for p in iter_problems(out)] == [problem_to_json(p) for p in example_problems(2, seed=1)]


# -- the planner's IPOPT backend (the third baseline of bench/eval.py) -----------------------------


def test_the_planner_ipopt_backend_solves_one_by_one_like_ipopt():
    from lgpjax.errors import ConfigError
    from lgpjax.lgp.nlp_calls import NLPSettings, solve_batch
    from lgpjax.nlp.ipopt import solve_problems_ipopt

    problems = list(ref.skeleton_instances()[:2])
    got = solve_batch(problems, NLPSettings(backend="ipopt"), starts=4)
    want = solve_problems_ipopt(problems)
    assert [s.id for s in got] == [p.id for p in problems]
    for g, w, p in zip(got, want, problems):
        assert g.feasible == w.feasible and g.cost == pytest.approx(w.cost, rel=1e-9)
        assert g.cost == pytest.approx(ref.cost(p, g.trajectory), rel=1e-9)
    with pytest.raises(ConfigError, match="nlp.backend must be jax or ipopt"):
        NLPSettings(backend="gurobi")
