"""``lgpjax skeletons``: the JSON contract, the readable listing and one-line errors."""

from __future__ import annotations

import json
import math

import pytest

from lgpjax.cli import main
from lgpjax.paths import configs_dir

DOMAIN = str(configs_dir() / "domains" / "set_table.pddl")
DURATIVE = str(configs_dir() / "domains" / "set_table_durative.pddl")


def _problem(name):
    return str(configs_dir() / "problems" / f"{name}.pddl")


@pytest.mark.parametrize("k", range(1, 8))
def test_json_contract(capsys, k):
    assert main(["skeletons", DOMAIN, _problem(f"set_table_{k}"), "--json", "--max", "7"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out) == ["length", "count", "skeletons"]
    assert out["length"] == 4 * k and out["count"] == math.factorial(k)
    assert len(out["skeletons"]) == min(7, math.factorial(k))
    for skeleton in out["skeletons"]:
        assert len(skeleton) == 4 * k
        assert all(isinstance(a, list) and a[0] in ("move", "pick", "place") for a in skeleton)
        assert all(part == part.lower() for a in skeleton for part in a)
    if k == 2:
        assert out["skeletons"][0][:2] == [["move", "big_shelf"], ["pick", "plate_red", "big_shelf"]]


def test_default_max_is_100_and_count_stays_exact(capsys):
    assert main(["skeletons", DOMAIN, _problem("set_table_5"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["count"] == 120 and len(out["skeletons"]) == 100


def test_dijkstra_emits_cost(capsys):
    assert main(["skeletons", DURATIVE, _problem("set_table_3"), "--json", "--search", "dijkstra", "--max", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["length"], out["count"], out["cost"]) == (12, 6, 3 * 70)
    assert main(["skeletons", DURATIVE, _problem("set_table_3"), "--search", "dijkstra", "--max", "1"]) == 0
    assert "cost 210" in capsys.readouterr().out


def test_readable_listing(capsys):
    assert main(["skeletons", DOMAIN, _problem("set_table_2"), "--max", "1"]) == 0
    text = capsys.readouterr().out
    assert "length 8" in text and "count 2" in text and "showing 1 of 2" in text
    assert "  1. (move big_shelf) (pick plate_red big_shelf)" in text


def test_bad_pddl_is_one_line_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.pddl"
    bad.write_text("(define (problem p) (:domain set_table)\n  (:init (on cup_red))\n  (:goal (agent-free)))\n")
    assert main(["skeletons", DOMAIN, str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert f"{bad}:2:10:" in err and "takes 2 argument" in err


def test_unreachable_goal_is_one_line_exit_2(capsys, tmp_path):
    problem = tmp_path / "p.pddl"
    problem.write_text("(define (problem p) (:domain set_table) (:init (agent-free)) (:goal (on jug table)))")
    assert main(["skeletons", DOMAIN, str(problem), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.strip()
    assert "\n" not in err and "no action can add" in err and "(on jug table)" in err


def test_missing_file_and_bad_max(capsys):
    assert main(["skeletons", DOMAIN, "/nonexistent.pddl"]) == 2
    assert "no such PDDL file" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["skeletons", DOMAIN, _problem("set_table_1"), "--max", "-3"])


# --- bounded work, streaming, warnings -------------------------------------------------------


def _many_objects_problem(path, n):
    """n extra objects with distinct (start, goal) pairs, so no symmetry merges them."""
    locs = ["table", "small_shelf", "big_shelf"]
    objs = [f"o{i}" for i in range(n)]
    init = " ".join(f"(on {o} {locs[i % 3]})" for i, o in enumerate(objs))
    goal = " ".join(f"(on {o} {locs[(i + 1 + (i // 3) % 2) % 3]})" for i, o in enumerate(objs))
    path.write_text(f"(define (problem many) (:domain set_table) (:objects {' '.join(objs)} - object)\n"
                    f"(:init (agent-free) {init})\n(:goal (and {goal} (agent-at table))))\n")
    return str(path)


def test_time_limit_ends_a_long_search_with_one_line(capsys, tmp_path):
    import time

    problem = _many_objects_problem(tmp_path / "p24.pddl", 24)
    t0 = time.perf_counter()
    assert main(["skeletons", DOMAIN, problem, "--time-limit", "1"]) == 2
    elapsed = time.perf_counter() - t0
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert captured.out == "" and "\n" not in err
    assert "stopped at its time limit (1 s)" in err and "states settled" in err and "--time-limit" in err
    assert elapsed < 10


def test_memory_limit_and_progress_reports(capsys, tmp_path):
    problem = _many_objects_problem(tmp_path / "p24.pddl", 24)
    assert main(["skeletons", DOMAIN, problem, "--memory-limit", "4", "--progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "stopped at its memory limit (4 MB)" in err[-1]
    # --progress on a non-terminal: one line per report (shown after the first second only)
    assert all(line.startswith("lgpjax skeletons: search:") for line in err[:-1])


def test_search_limits_in_the_library():
    from lgpjax.symbolic import ground, load_domain, load_problem, search
    from lgpjax.symbolic.limits import SearchLimitError, SearchLimits

    domain = load_domain(DOMAIN)
    task = ground(domain, load_problem(_problem("set_table_7"), domain))
    reports = []
    limits = SearchLimits(progress=reports.append, progress_every_s=1e-9)
    assert search(task, limits=limits).count == 5040  # a limit that is not reached changes nothing
    assert reports and reports[-1].settled > 0 and reports[-1].memory_mb > 0
    with pytest.raises(SearchLimitError) as info:
        search(task, limits=SearchLimits(memory_mb=0.01))
    assert info.value.limit == "memory" and info.value.progress.settled > 0
    with pytest.raises(Exception, match="positive"):
        SearchLimits(time_s=0)


def test_large_max_streams_the_same_json(capsys):
    """The streamed JSON equals json.dump of the whole list (all 5040 skeletons of seven objects)."""
    from lgpjax.symbolic import ground, load_domain, load_problem, search

    assert main(["skeletons", DOMAIN, _problem("set_table_7"), "--json", "--max", "200000"]) == 0
    text = capsys.readouterr().out
    domain = load_domain(DOMAIN)
    result = search(ground(domain, load_problem(_problem("set_table_7"), domain)))
    expected = {"length": result.length, "count": result.count,
                "skeletons": [[list(a) for a in s] for s in result.skeletons(200000)]}
    assert len(expected["skeletons"]) == 5040
    assert text == json.dumps(expected) + "\n"


def test_streaming_holds_one_skeleton_at_a_time(monkeypatch, capsys):
    """The writer consumes the lazy enumeration as it goes: never a list of all skeletons."""
    import lgpjax.symbolic.cli as cli

    seen = []

    class Probe:
        def write(self, text):
            seen.append(len(text))

        def flush(self):
            pass

    written = []
    original = cli._stream_json

    def spy(out, header, skeletons):
        assert not isinstance(skeletons, (list, tuple))  # a generator, not a built list
        written.append(header)
        return original(Probe(), header, skeletons)

    monkeypatch.setattr(cli, "_stream_json", spy)
    assert main(["skeletons", DOMAIN, _problem("set_table_7"), "--json", "--max", "5040"]) == 0
    assert written and max(seen) < 2000 and len(seen) > 5040  # many small writes


def test_paper_domain_warning_is_one_line_on_stderr(capsys, tmp_path):
    text = (configs_dir() / "domains" / "set_table.pddl").read_text()
    paper = tmp_path / "paper.pddl"
    paper.write_text(text.replace("(not (human-carry ?x)) (agent-free))", "(not (human-carry ?x)) (at start (agent-free)))"))
    assert main(["skeletons", str(paper), _problem("set_table_4"), "--json", "--max", "1"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["count"] == 24
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"lgpjax skeletons: warning: {paper}:") and "'pick'" in lines[0]
