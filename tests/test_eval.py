"""The evaluation: resume after an interruption, the results file, metrics by hand, report files, CLI errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from lgpjax.cli import main
from lgpjax.errors import ConfigError
from lgpjax.eval import runner
from lgpjax.eval.config import ExperimentConfig, ReportConfig
from lgpjax.eval.metrics import PAPER_EXPERIMENT_A, reference_iou, summarize
from lgpjax.eval.report import HUMAN_COLOR, MODE_COLORS
from lgpjax.fileio import OutputPathError
from lgpjax.geometry.forecast import HumanForecast
from lgpjax.lgp import NLPSettings, PlannerConfig, make_task
from lgpjax.paths import configs_dir
from lgpjax.geometry.scene import reference_scene
from lgpjax.symbolic import load_domain
from report_checks import check_paths_figure_shows_the_robot, check_report_table, color_mask

DOMAIN = load_domain(configs_dir() / "domains" / "set_table.pddl")
SCENE = reference_scene()


def tiny_task(name: str, obj: str, source: tuple, human_xy=(3.0, -3.0)):
    human = HumanForecast(np.tile(np.asarray(human_xy, float), (75, 1)))
    loc = SCENE.location_at(np.asarray(source))
    init = {("agent-free",), ("agent-avoid-human",), ("on", obj, loc)}
    goal = {("on", obj, "table"), ("agent-at", "table")}
    return make_task(name, DOMAIN, SCENE, {obj: source}, init, goal, human, human_duration_frames=1200)


TASKS = [tiny_task("a", "cup_red", (-2.2, 0.45, 0.9)), tiny_task("b", "jug", (2.2, 0.7, 0.9)),
         tiny_task("c", "bowl", (-2.1, 0.2, 0.9))]
CONFIG = ExperimentConfig(planner=PlannerConfig(timeout_steps=200, nlp=NLPSettings(retry_starts=1)),
                          report=ReportConfig(animation_stride=8))


def _lines(path):
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


class Interrupt(Exception):
    pass


def test_resume_after_an_interruption_loses_nothing_finished(tmp_path, monkeypatch):
    out = tmp_path / "eval"
    real_append = runner.append_record
    written = []

    def append_then_die(path, record):
        real_append(path, record)
        written.append((record["task"], record["mode"]))
        if len(written) == 2:
            raise Interrupt("killed")

    monkeypatch.setattr(runner, "append_record", append_then_die)
    with pytest.raises(Interrupt):
        runner.run_experiment(CONFIG, out, tasks=TASKS, progress=False, write_report=False, log=lambda *_: None)
    first = _lines(out / "segments.jsonl")
    assert [(r["task"], r["mode"]) for r in first] == written  # both finished runs are on disk
    # a kill in the middle of the next append leaves a cut-off line: dropped on resume
    with open(out / "segments.jsonl", "a") as f:
        f.write('{"segment": {"name": "c"}, "mode": "sing')
    monkeypatch.setattr(runner, "append_record", real_append)
    started = []
    real_lockstep = runner.run_lockstep

    def counting(tasks, mode, *args, **kwargs):
        started.extend((t.name, mode.name) for t in tasks)
        return real_lockstep(tasks, mode, *args, **kwargs)

    monkeypatch.setattr(runner, "run_lockstep", counting)
    summary = runner.run_experiment(CONFIG, out, tasks=TASKS, resume=True, progress=False, log=lambda *_: None)
    assert not set(written) & set(started)  # nothing finished was run again
    records = _lines(out / "segments.jsonl")
    pairs = [(r["task"], r["mode"]) for r in records]
    assert sorted(pairs) == sorted((t.name, m) for t in TASKS for m in ("single", "dynamic"))  # each once
    assert records[:2] == first
    assert summary["modes"]["single"]["n_segments"] == 3 and summary["modes"]["dynamic"]["n_segments"] == 3
    assert json.loads((out / "summary.json").read_text())["modes"] == summary["modes"]
    assert summary["invocations"] == 2 and summary["wall_s"] > summary["this_invocation"]["wall_s"]
    for r in records:
        for key in ("segment", "mode", "success", "failure_reason", "robot_path", "human_path", "completion_steps",
                    "human_duration_steps", "task_time_reduction", "path_length", "symbolic_plan_times",
                    "n_replans", "nlp", "robot_objects", "human_objects", "iou", "scene"):
            assert key in r, key
        assert r["success"], r["failure_reason"]
        assert r["task_time_reduction"] == pytest.approx(r["completion_steps"] * 12 / 1200)
    # the report: its table is the records' numbers (and the summary's) beside the paper's
    check_report_table((out / "report.md").read_text(), records, summary, ["single", "dynamic"], PAPER_EXPERIMENT_A)
    # the figures draw both modes (their colours are on them); the paths figure draws the robot paths where
    # they are: mirrored paths move the modes' pixels to the other side
    for name, alpha in (("planning_moments", 0.6), ("time_vs_progress", 0.5), ("paths", 1.0)):
        for color in MODE_COLORS.values():
            assert color_mask(out / "figures" / f"{name}.png", color, alpha).sum() > 10, (name, color)
    assert color_mask(out / "figures" / "paths.png", HUMAN_COLOR).sum() > 5
    of_segment = {r["mode"]: r for r in records if r["task"] == "a"}
    check_paths_figure_shows_the_robot(of_segment, ["single", "dynamic"], MODE_COLORS, tmp_path)
    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames >= 9
    from lgpjax.eval.viewer import embedded_data  # the viewer page: every run (tests/test_viewer.py)

    assert len(embedded_data((out / "index.html").read_text())["runs"]) == len(records)


def test_existing_results_are_never_overwritten_and_resume_needs_the_same_settings(tmp_path):
    out = tmp_path / "eval"
    runner.run_experiment(CONFIG, out, tasks=TASKS[:1], progress=False, write_report=False, log=lambda *_: None)
    before = (out / "segments.jsonl").read_text()
    with pytest.raises(OutputPathError, match="already holds results; pass --resume"):
        runner.run_experiment(CONFIG, out, tasks=TASKS[:1], progress=False, write_report=False, log=lambda *_: None)
    other = ExperimentConfig(planner=PlannerConfig(timeout_steps=300, nlp=NLPSettings(retry_starts=1)))
    with pytest.raises(ConfigError, match="settings differ .*planner"):
        runner.run_experiment(other, out, tasks=TASKS[:1], resume=True, progress=False, log=lambda *_: None)
    assert (out / "segments.jsonl").read_text() == before
    (out / "segments.jsonl").write_text(before + "not json\n" + before)
    with pytest.raises(runner.ResultsFileError, match=r"segments.jsonl:3: not a JSON record"):
        runner.run_experiment(CONFIG, out, tasks=TASKS[:1], resume=True, progress=False, log=lambda *_: None)


def _record(task, mode, success, path_length, replans, reduction, iou, reason=None, goal=True, collisions=0):
    hits = [{"step": 9, "name": "human", "clearance": -0.1, "robot_speed": 0.0, "human_speed": 1.2}] * collisions
    return {"collisions": hits, "min_clearance": {"human": -0.1 if collisions else 0.5},"segment": {"recording": "p1_1", "start": task, "end": task + 100}, "task": str(task), "mode": mode,
            "success": success, "failure_reason": reason, "goal_reached": goal, "n_collisions": collisions,
            "path_length": path_length, "n_replans": replans, "task_time_reduction": reduction, "iou": iou,
            "symbolic_plan_times": [0.01] * replans, "nlp": [{"nlps_solved": 2, "seconds": 0.5}]}


def test_summary_against_hand_computed_values():
    records = [
        _record(1, "single", True, 10.0, 1, 0.5, 3 / 4),
        _record(2, "single", True, 8.0, 1, 0.6, 3 / 5),
        _record(3, "single", False, 0.0, 1, 0.0, 3 / 7, reason="no feasible skeleton among the 24 ranked"),
        _record(1, "dynamic", True, 5.0, 3, 0.7, 3 / 4),
        _record(2, "dynamic", False, 4.0, 5, 0.8, 3 / 5, reason="collision with human at step 9 (clearance -0.1 m)",
                collisions=2),
        _record(3, "dynamic", True, 6.0, 6, 0.9, 3 / 7),
    ]
    s = summarize(records, ["single", "dynamic"], "single", reference_carry_counts=[4, 5, 7, 8, 2], carries_kept=3)
    single, dynamic = s["single"], s["dynamic"]
    assert single["success_rate"] == pytest.approx(2 / 3) and dynamic["success_rate"] == pytest.approx(2 / 3)
    assert dynamic["success_rate_ignoring_collisions"] == pytest.approx(1.0)
    assert single["path_ratio"]["mean"] == pytest.approx(1.0) and single["path_ratio"]["n"] == 2
    # only segment 1 has both successful: 5 / 10
    assert dynamic["path_ratio"] == {"mean": pytest.approx(0.5), "std": pytest.approx(0.0), "n": 1}
    assert dynamic["task_time_reduction"]["mean"] == pytest.approx((0.7 + 0.9) / 2)
    assert dynamic["task_time_reduction"]["std"] == pytest.approx(0.1)
    assert dynamic["replans"]["mean"] == pytest.approx(4.5)
    assert dynamic["symbolic_plan_time"]["n"] == 14
    expected = [3 / 4, 3 / 5, 3 / 7, 3 / 8, 3 / 2]  # 3 / n uncapped, as the reference computes it
    assert s["dynamic"]["iou_reference"]["mean"] == pytest.approx(np.mean(expected))
    assert s["dynamic"]["iou_reference"]["std"] == pytest.approx(np.std(expected))
    assert s["dynamic"]["iou_reference_capped"]["mean"] == pytest.approx(np.mean(expected[:4] + [1.0]))
    # with every segment carrying at least 3 objects the capped and uncapped formulas agree
    assert reference_iou([4, 5, 7], 3) == reference_iou([4, 5, 7], 3, capped=True)
    assert reference_iou([0, 3], 3)["n"] == 1
    assert single["failure_reasons"] == {"no feasible skeleton": 1} and dynamic["failure_reasons"] == {"collision": 1}
    assert dynamic["nlp"]["nlps_solved"] == 6
    # counted without the clearance check: segment 2's dynamic run (only fault: a collision) succeeds
    loose = dynamic["ignoring_collisions"]
    assert loose["success_rate"] == pytest.approx(1.0)
    assert loose["path_ratio"]["n"] == 2 and loose["path_ratio"]["mean"] == pytest.approx((5 / 10 + 4 / 8) / 2)
    assert loose["replans"]["mean"] == pytest.approx((3 + 5 + 6) / 3)
    assert single["ignoring_collisions"]["success_rate"] == pytest.approx(2 / 3)
    assert dynamic["collisions"]["runs"] == 1
    assert dynamic["interference"]["runs_with_collisions_during_task"] == 1  # never finished: during
    assert dynamic["interference"]["collisions_after_task"] == 0
    from lgpjax.eval.metrics import human_clearance

    path = {"robot_path": [[0, 0], [1, 0], [2, 0]], "human_path": [[0.5, 0.0], [1.0, 0.25]],
            "scene": {"human_radius": 0.2, "robot_radius": 0.1}}
    assert human_clearance(path) == pytest.approx(min(0.5, 0.25) - 0.3)


def test_cli_reports_config_errors_on_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("planner:\n  trigger_perod: 10\n")
    assert main(["eval", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "planner.trigger_perod" in err
    bad.write_text("modes:\n  - name: single\n    init_mode: sideways\n")
    assert main(["eval", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "init_mode" in capsys.readouterr().err


def test_shipped_config_is_the_default_experiment():
    from lgpjax.eval.config import load_experiment_config

    assert load_experiment_config(configs_dir() / "experiment_gt.yaml") == ExperimentConfig()
