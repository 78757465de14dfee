"""The command line: every subcommand documents itself and bad input never gives a traceback."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from lgpjax.cli import build_parser, main


def _leaf_commands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """All command paths (``("nlp", "solve")``, ...) reachable from ``parser``."""
    paths = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                paths.append(prefix + (name,))
                paths.extend(_leaf_commands(sub, prefix + (name,)))
    return paths


def test_top_level_help_lists_the_subsystems(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for command in ("skeletons", "nlp", "data"):
        assert command in text


@pytest.mark.parametrize("path", _leaf_commands(build_parser()))
def test_every_subcommand_has_help(path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*path, "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert "usage: lgpjax " + " ".join(path) in text
    # A description beyond the usage line: help text names what the command does.
    assert len(text.strip().splitlines()) > 2


def test_console_script_reports_errors_in_one_line(tmp_path):
    bad = tmp_path / "broken.pddl"
    bad.write_text("(define (domain d) (:predicates (p ?x)")
    result = subprocess.run(
        [sys.executable, "-m", "lgpjax", "skeletons", str(bad), str(bad)],
        capture_output=True, text=True,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "broken.pddl" in lines[0]


def test_a_bug_in_a_handler_is_one_line_with_exit_1(monkeypatch, capsys):
    import lgpjax.symbolic.cli as symbolic_cli

    def broken(args):
        raise RuntimeError("something\nwent wrong")

    monkeypatch.setattr(symbolic_cli, "run", broken)
    monkeypatch.delenv("LGPJAX_TRACEBACK", raising=False)
    assert main(["skeletons", "d.pddl", "p.pddl"]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "internal error: RuntimeError: something went wrong" in err
    assert "LGPJAX_TRACEBACK=1" in err
    monkeypatch.setenv("LGPJAX_TRACEBACK", "1")
    with pytest.raises(RuntimeError):
        main(["skeletons", "d.pddl", "p.pddl"])


def test_ctrl_c_in_process_returns_130_without_exiting(monkeypatch, capsys):
    """Called with argv (a library or test caller) the dispatcher returns 130; only the console
    script itself ends the process with os._exit."""
    import lgpjax.symbolic.cli as symbolic_cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(symbolic_cli, "run", interrupted)
    assert main(["skeletons", "d.pddl", "p.pddl"]) == 130
    assert capsys.readouterr().err.strip() == "lgpjax: interrupted"
