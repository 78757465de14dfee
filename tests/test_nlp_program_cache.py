"""The traced-program cache: a later process (a fresh :class:`CachedJit`) loads the program instead of
tracing it, with the plain ``jax.jit``'s results; every part of the key separates programs; a corrupt
file is traced again; a function that cannot be exported falls back to the plain jit."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lgpjax.nlp import program_cache
from lgpjax.nlp.program_cache import CachedJit, register_types


class Pair(NamedTuple):
    a: jax.Array
    b: jax.Array


register_types((Pair,))
traces: list[int] = []


def poly(pair: Pair, scale, power: int) -> Pair:
    traces.append(power)  # runs only while JAX traces
    return Pair(scale * pair.a ** power + jnp.sum(pair.b), jnp.cumsum(pair.b) * pair.a[0])


@pytest.fixture
def programs(tmp_path, monkeypatch):
    monkeypatch.setattr(program_cache, "programs_dir", lambda: tmp_path)
    traces.clear()
    return tmp_path


def _args(n=5, dtype=np.float32):
    rng = np.random.default_rng(0)
    return Pair(rng.normal(size=n).astype(dtype), rng.normal(size=n).astype(dtype)), 1.5


def test_a_new_process_loads_the_program_and_matches_the_plain_jit(programs):
    pair, scale = _args()
    want = jax.jit(poly, static_argnums=2)(pair, scale, 3)
    traces.clear()
    first = CachedJit(poly, static_argnums=(2,))
    got = first(pair, scale, 3)
    assert traces == [3]  # traced once, for the export
    assert len(list(programs.glob("poly-*.jaxexport"))) == 1
    traces.clear()
    second = CachedJit(poly, static_argnums=(2,))  # a fresh instance: what a new process has
    again = second(pair, scale, 3)
    assert traces == []  # loaded from the file, not traced
    for field in Pair._fields:
        np.testing.assert_array_equal(getattr(again, field), getattr(want, field))
        np.testing.assert_array_equal(getattr(got, field), getattr(want, field))
    assert isinstance(again, Pair)
    assert second._cache_size() == 1
    second(pair, scale * 2, 3)  # a new traced value: the same program
    assert second._cache_size() == 1 and traces == []


def test_every_part_of_the_key_separates_programs(programs):
    pair, scale = _args()
    f = CachedJit(poly, static_argnums=(2,))
    f(pair, scale, 3)
    f(pair, scale, 2)  # another static argument
    f(_args(n=7)[0], scale, 3)  # another shape
    with jax.enable_x64(True):
        f(_args(dtype=np.float64)[0], scale, 3)  # another dtype and the x64 flag
    assert len(list(programs.glob("*.jaxexport"))) == 4 and f._cache_size() == 4
    leaves = [jnp.asarray(x) for x in jax.tree.leaves((pair, scale))]
    tree, specs = jax.tree.structure((pair, scale)), program_cache._specs(leaves)
    assert program_cache.program_key("a", (3,), tree, specs) != program_cache.program_key("b", (3,), tree, specs)


def test_a_corrupt_file_is_traced_again_and_rewritten(programs):
    pair, scale = _args()
    want = jax.jit(poly, static_argnums=2)(pair, scale, 3)
    CachedJit(poly, static_argnums=(2,))(pair, scale, 3)
    (path,) = programs.glob("*.jaxexport")
    good = path.read_bytes()
    path.write_bytes(good[: len(good) // 3])
    traces.clear()
    got = CachedJit(poly, static_argnums=(2,))(pair, scale, 3)
    assert traces  # traced again
    np.testing.assert_array_equal(got.a, want.a)
    assert len(path.read_bytes()) > len(good) // 3  # rewritten whole: a third process loads it
    traces.clear()
    CachedJit(poly, static_argnums=(2,))(pair, scale, 3)
    assert traces == []


def test_a_function_that_cannot_be_exported_runs_as_the_plain_jit(programs, capsys):
    seen = []

    def with_callback(x):
        jax.debug.callback(lambda v: seen.append(float(v)), x[0])
        return x * 2

    f = CachedJit(with_callback)
    out = f(jnp.arange(3.0))
    np.testing.assert_array_equal(out, [0.0, 2.0, 4.0])
    assert seen == [0.0]
    assert "is not kept on disk" in capsys.readouterr().err
    assert not list(programs.glob("*.jaxexport"))


def test_no_programs_kept_when_off(tmp_path, monkeypatch):
    monkeypatch.setattr(program_cache, "programs_dir", lambda: None)
    calls = []

    def double(x):
        calls.append(1)
        return 2 * x

    f = CachedJit(double)
    f(jnp.arange(3.0))
    np.testing.assert_array_equal(f(jnp.arange(3.0)), [0.0, 2.0, 4.0])
    assert calls == [1] and f._cache_size() == 1  # the plain jit, traced once
    assert not list(tmp_path.rglob("*.jaxexport"))


_SOLVE = r"""
import json, logging
traced = []
class Traced(logging.Handler):
    def emit(self, record):
        if record.getMessage().startswith("Finished tracing"):
            traced.append(record.getMessage().split()[2])
log = logging.getLogger("jax._src.dispatch")
log.setLevel(logging.DEBUG)
log.addHandler(Traced())
from lgpjax.lgp.instances import mixed_batch_problems
from lgpjax.nlp import solve_problems, ranking_costs
problems = mixed_batch_problems(8, 3, ("static",))
solutions = solve_problems(problems)
costs = ranking_costs(problems)
print(json.dumps({"cost": [s.cost for s in solutions], "steps": [s.iterations for s in solutions],
                  "ranking": costs.tolist(), "traced": traced}))
"""


def test_a_second_process_traces_no_solver_and_gives_the_same_solutions(tmp_path):
    """Two fresh processes sharing ``LGPJAX_CACHE``: the second traces neither the solver nor the ranking
    (its programs come from the files), and its solutions and ranking costs are the first's."""
    env = {**os.environ, "LGPJAX_CACHE": str(tmp_path / "cache"), "LGPJAX_COMPILE_CACHE": "1"}
    runs = [json.loads(subprocess.run([sys.executable, "-c", _SOLVE], env=env, check=True, capture_output=True,
                                      text=True).stdout.strip().splitlines()[-1]) for _ in range(2)]
    assert {"_solve_sorted_jit", "ranking_cost"} <= set(runs[0]["traced"])
    assert not {"_solve_sorted_jit", "ranking_cost"} & set(runs[1]["traced"]), runs[1]["traced"]
    assert runs[1]["cost"] == runs[0]["cost"] and runs[1]["steps"] == runs[0]["steps"]
    assert runs[1]["ranking"] == runs[0]["ranking"]
    assert list((tmp_path / "cache" / "programs").glob("_solve_sorted_jit-*.jaxexport"))
