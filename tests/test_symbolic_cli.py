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
