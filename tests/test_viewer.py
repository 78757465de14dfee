"""The evaluation viewer (``lgpjax view``): page data, embedding, CLI errors, and the page in a real browser.

The browser tests drive headless Chromium (Debian's ``chromium``, or ``$LGPJAX_CHROMIUM``)
with Playwright. Without a browser they skip with a message, unless
``LGPJAX_REQUIRE_BROWSER=1`` (set by ``.ci/run``), where a missing browser fails them.
``LGPJAX_VIEWER_SCREENSHOT=F.png`` keeps the screenshot; ``LGPJAX_VIEWER_EVAL=DIR`` shows
that evaluation's runs in the browser tests instead of a tiny evaluation run here.
"""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from lgpjax.cli import main
from lgpjax.eval import viewer, viewer_data
from lgpjax.eval.report import planning_moments

# ---------------------------------------------------------------------------------------------- synthetic runs


def synthetic_record(task: str = "p1_1#0", mode: str = "dynamic", *, success: bool = True, n: int = 61,
                     human_n: int = 40, offset: float = 0.0) -> dict:
    """A run record with the fields ``lgpjax eval`` writes: a robot crossing the room, a human walking towards it."""
    t = np.arange(n) / (n - 1)
    robot = np.stack([-2.0 + 4.0 * t, 0.5 * np.sin(3 * t) + offset], axis=1)
    th = np.arange(human_n) / max(human_n - 1, 1)
    human = np.stack([2.0 - 3.0 * th, -1.0 + 1.2 * th], axis=1)
    collisions = [] if success else [{"step": 30, "name": "human", "clearance": -0.05, "robot_speed": 0.3,
                                      "human_speed": 1.1},
                                     {"step": 50, "name": "human", "clearance": -0.02, "robot_speed": 0.0,
                                      "human_speed": 0.9}]
    start = int(task.split("#")[-1]) * 1000
    return {
        "segment": {"recording": task.split("#")[0], "start": start, "end": start + 900},
        "task": task, "mode": mode, "success": success,
        "failure_reason": None if success else "collision with human at step 30 (clearance -0.050 m, robot 0.30 m/s)",
        "goal_reached": True, "n_collisions": len(collisions), "collisions": collisions,
        "min_clearance": {"table": 0.4},
        "robot_path": np.round(robot, 4).tolist(), "human_path": np.round(human, 4).tolist(),
        "completion_steps": n - 1, "robot_done_step": 40, "human_end_step": human_n,
        "task_time_reduction": 0.55, "path_length": float(np.sum(np.linalg.norm(np.diff(robot, axis=0), axis=1))),
        "n_replans": 2, "iou": 0.6, "symbolic_plan_times": [0.01, 0.02],
        "nlp": [{"kind": "search", "step": 0, "skeleton_length": 4, "T": 40, "ranked": 2, "nlps_solved": 1,
                 "seconds": 0.25, "feasible": True, "rank_taken": 0},
                {"kind": "reopt", "step": 10, "skeleton_length": 3, "T": 30, "nlps_solved": 1, "seconds": 0.1,
                 "feasible": False, "status": "max_iterations"},
                {"kind": "search", "step": 10, "skeleton_length": 3, "T": 30, "ranked": 1, "nlps_solved": 2,
                 "seconds": 0.5, "feasible": True, "rank_taken": 0}],
        "plans": [{"step": 0, "skeleton": [["move", "shelf"], ["pick", "cup_red", "shelf"], ["move", "table"],
                                           ["place", "cup_red", "table"]], "cost": 12.5, "ranking_cost": 10.0,
                   "rank": 0, "x": np.round(robot[:41], 3).tolist()},
                  {"step": 10, "skeleton": [["pick", "cup_red", "shelf"], ["move", "table"],
                                            ["place", "cup_red", "table"]], "cost": 9.0, "ranking_cost": 8.0,
                   "rank": 0, "x": np.round(robot[10:41] + [0.0, 0.1], 3).tolist()}],
        "object_paths": {"cup_red": [[0, -2.3, 0.0], [12, -1.5, 0.2], [20, -1.1, 0.3], [40, 1.8, 0.1]],
                         "plate_blue": [[0, 2.2, 0.7]]},
        "events": [{"step": 12, "action": ["pick", "cup_red", "shelf"], "done": True, "why": None},
                   {"step": 40, "action": ["place", "cup_red", "table"], "done": True, "why": None}],
        "scene": {
            "obstacles": [{"name": "table", "center": [0.0, 1.5], "radius": 0.6},
                          {"name": "shelf", "center": [-2.6, 0.0], "radius": 0.3},
                          {"name": "chair_1", "center": [1.0, 1.9], "radius": 0.2}],
            "locations": [{"name": "table", "center": [0.0, 1.5], "obstacle_radius": 0.6, "area_radius": 0.9,
                           "limit_radius": 1.0},
                          {"name": "shelf", "center": [-2.6, 0.0], "obstacle_radius": 0.3, "area_radius": 0.5,
                           "limit_radius": 0.6}],
            "robot_radius": 0.1, "human_radius": 0.2, "robot_start": [-2.0, 0.0], "human_discs_first_plan": [],
        },
    }


def synthetic_results(directory: Path) -> list[dict]:
    """Three segments x two modes (one failed dynamic run) in ``directory/segments.jsonl``."""
    records = []
    for k, task in enumerate(["p1_1#0", "p2_1#1", "p3_2#2"]):
        records.append(synthetic_record(task, "single", offset=0.1 * k))
        records.append(synthetic_record(task, "dynamic", success=k != 1, n=51 + 5 * k, offset=-0.1 * k))
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "segments.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    return records


# ---------------------------------------------------------------------------------------------- page data


def test_metrics_are_computed_from_the_paths_when_the_record_lacks_them():
    r = synthetic_record(success=False)
    robot, human = np.asarray(r["robot_path"]), np.asarray(r["human_path"])
    # brute force: every step with both positions, disc surfaces 0.1 + 0.2 m apart
    gaps = [float(np.hypot(*(robot[t] - human[t]))) - 0.3 for t in range(len(human))]
    m = viewer_data.run_metrics(r)
    assert m["min_clearance_human"] == pytest.approx(min(gaps), abs=1e-3)
    assert m["steps_near_human"] == sum(g < 0.5 for g in gaps) and 0 < m["steps_near_human"] < len(human)
    assert m["failure_kind"] == "collision: human" and m["collisions"] == 2
    # robot_done_step 40: the collision at step 30 happens during the robot's task, the one at 50 after it
    assert (m["human_collision_steps_during"], m["human_collision_steps_after"]) == (1, 1)
    r["robot_done_step"] = None  # the robot never finished: every collision is during its task
    m = viewer_data.run_metrics(r)
    assert (m["human_collision_steps_during"], m["human_collision_steps_after"]) == (2, 0)
    # recorded interference values win over the computed ones
    r["interference"] = {"min_human_clearance": 0.123, "steps_near_human": 7, "human_collisions_during_task": 0,
                         "human_collisions_after_task": 5}
    m = viewer_data.run_metrics(r)
    assert (m["min_clearance_human"], m["steps_near_human"]) == (0.123, 7)
    assert (m["human_collision_steps_during"], m["human_collision_steps_after"]) == (0, 5)
    assert viewer_data.run_metrics(synthetic_record())["failure_kind"] == "none"


def test_page_data_has_every_run_pools_shared_values_and_is_strict_json():
    records = [synthetic_record("a#0", "single"), synthetic_record("a#0", "dynamic"), synthetic_record("b#1", "single")]
    records[1]["robot_path"][3] = [float("nan"), 1.0]
    records[2]["predicted_human_path"] = [[0.0, 1.0], [0.5, 1.5]]  # Experiment B: drawn beside the actual human
    data = viewer_data.page_data(records, "t")
    assert [r["mode"] for r in data["runs"]] == ["single", "dynamic", "single"]
    assert len(data["scenes"]) == 1 and len(data["human_paths"]) == 1  # identical scene and human stored once
    assert data["runs"][0]["segment_id"] == data["runs"][1]["segment_id"] != data["runs"][2]["segment_id"]
    assert data["runs"][1]["robot"][3] is None  # NaN is no JSON: null
    assert data["runs"][2]["predicted"] == [[0.0, 1.0], [0.5, 1.5]] and data["runs"][0]["predicted"] is None
    assert data["runs"][0]["robot"][5] == pytest.approx(records[0]["robot_path"][5], abs=5e-4)
    assert data["runs"][0]["plans"][1]["x"][0] == records[0]["plans"][1]["x"][0]
    json.loads(json.dumps(data, allow_nan=False))


def test_embedded_json_cannot_end_its_script_element():
    record = synthetic_record()
    record["task"] = "</script><script>alert(1)</script><!-- & \u2028"
    record["failure_reason"] = "</SCRIPT>"
    page = viewer.render_page([record], "x </script> y")
    data_part = page[page.index('id="lgpjax-data">'):]
    data_part = data_part[: data_part.index("</script>")]
    assert "<" not in data_part[len('id="lgpjax-data">'):] and "\u2028" not in data_part
    assert page.count("</script>") == 2  # the data element's and the viewer script's own
    data = viewer.embedded_data(page)
    assert data["runs"][0]["task"] == record["task"] and data["runs"][0]["failure_reason"] == "</SCRIPT>"
    assert "<title>x &lt;/script&gt; y</title>" in page


def test_the_page_is_self_contained():
    page = viewer.render_page([synthetic_record()], "t").replace('"http://www.w3.org/2000/svg"', "SVG")  # a name only
    for reference in ("http://", "https://", "src=", "<link", "@import", "fetch("):
        assert reference not in page, reference
    assert "default-src 'none'" in page  # the page's policy forbids any request


# ---------------------------------------------------------------------------------------------- command line


def test_view_writes_the_page_and_prints_its_path(tmp_path, capsys):
    records = synthetic_results(tmp_path / "ev")
    assert main(["view", str(tmp_path / "ev")]) == 0
    out = capsys.readouterr().out.strip()
    assert out == str(tmp_path / "ev" / "index.html")
    assert len(viewer.embedded_data(Path(out).read_text())["runs"]) == len(records)


def test_view_refuses_an_index_html_that_is_a_directory(tmp_path, capsys):
    synthetic_results(tmp_path / "ev")
    (tmp_path / "ev" / "index.html").mkdir()
    assert main(["view", str(tmp_path / "ev")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "index.html" in err and "directory" in err, err


def test_a_field_of_an_unexpected_form_is_one_error_line_naming_the_run(tmp_path, capsys):
    d = tmp_path / "ev"
    d.mkdir()
    record = synthetic_record("p9_9#0", "dynamic")
    record["scene"]["obstacles"][0]["center"] = 5
    (d / "segments.jsonl").write_text(json.dumps(synthetic_record()) + "\n" + json.dumps(record) + "\n")
    assert main(["view", str(d)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "run 2 (p9_9#0 dynamic): a field of an unexpected form" in err, err


@pytest.mark.parametrize("case", ["missing", "file", "no_results", "damaged", "not_a_record", "bad_path", "empty",
                                  "mistyped"])
def test_view_errors_are_one_line_and_exit_2(tmp_path, capsys, case):
    d = tmp_path / "ev"
    if case == "file":
        d.write_text("x")
    elif case != "missing":
        d.mkdir()
    good = json.dumps(synthetic_record()) + "\n"
    lines = {"damaged": good + "{not json\n" + good, "not_a_record": good + "[1, 2]\n",
             "bad_path": json.dumps({**synthetic_record(), "robot_path": [[0, "x"]]}) + "\n", "empty": "\n\n",
             "mistyped": good + json.dumps({**synthetic_record(), "success": "yes"}) + "\n"}
    if case in lines:
        (d / "segments.jsonl").write_text(lines[case])
    assert main(["view", str(d)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("lgpjax view: error: "), err
    expected = {"missing": "no such directory", "file": "not a directory", "no_results": "no segments.jsonl",
                "damaged": "segments.jsonl:2: not a JSON record", "not_a_record": "segments.jsonl:2: not a segment record",
                "bad_path": "'robot_path' must be a list", "empty": "no finished run",
                "mistyped": "segments.jsonl:2: field 'success' must be true/false"}[case]
    assert expected in err
    assert not (d / "index.html").exists() if d.is_dir() else True


def test_an_unfinished_last_line_is_left_out_and_the_file_is_not_changed(tmp_path, capsys):
    d = tmp_path / "ev"
    synthetic_results(d)
    path = d / "segments.jsonl"
    text = path.read_text() + '{"segment": {"name": "c"}, "mode": "sing'
    path.write_text(text)
    assert main(["view", str(d)]) == 0
    assert "unfinished last line is left out" in capsys.readouterr().err
    assert path.read_text() == text
    assert len(viewer.embedded_data((d / "index.html").read_text())["runs"]) == 6


def test_serve_answers_the_page_on_localhost_only(tmp_path, capsys):
    import threading
    import urllib.error
    import urllib.request

    synthetic_results(tmp_path / "ev")
    page = viewer.write_view(tmp_path / "ev")
    server = viewer.page_server(page, 0)
    host, port = server.server_address
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        assert host == "127.0.0.1"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/") as answer:
            assert answer.read() == page.read_bytes()
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/segments.jsonl")
    finally:
        server.shutdown()
        server.server_close()
    assert main(["view", str(tmp_path / "ev"), "--serve", "--port", "70000"]) == 2
    assert "--port 70000: must be 0 .. 65535" in capsys.readouterr().err


def test_ci_runs_the_readme_test_command():
    from lgpjax.paths import REPO_ROOT

    readme = (REPO_ROOT / "README.md").read_text()
    block = readme[readme.index("## Set-up"):]
    block = block[block.index("```bash"): block.index("```", block.index("```bash") + 3)]
    command = next(line for line in block.splitlines() if "pytest" in line)
    assert "apt-get install -y chromium" in command  # the browser tests' browser is part of the set-up
    ci = (REPO_ROOT / ".ci" / "run").read_text()
    assert command in ci.splitlines() and "LGPJAX_REQUIRE_BROWSER=1" in ci


# ---------------------------------------------------------------------------------------------- the figure


def test_planning_moments_sum_the_runs_of_a_step_in_lockstep():
    a, b = synthetic_record("a#0"), synthetic_record("b#1")
    b["nlp"] = [{"kind": "search", "step": 0, "skeleton_length": 4, "nlps_solved": 3, "seconds": 0.75,
                 "feasible": True}]
    m = planning_moments([a, b, synthetic_record("c#2", "single")], "dynamic", batched=True)
    # step 0: a's 1 NLP (0.25 s) + b's 3 (0.75 s); step 10: a's re-solve (1, 0.1 s) + search (2, 0.5 s)
    np.testing.assert_allclose(m, [[0, 4, 1.0], [10, 3, 0.6]])
    alone = planning_moments([a, b], "dynamic", batched=False)
    assert sorted(alone[:, 1].tolist()) == [1, 3, 3]  # one moment per run and step


# ---------------------------------------------------------------------------------------------- in a browser


def _chromium() -> str | None:
    for candidate in (os.environ.get("LGPJAX_CHROMIUM"), shutil.which("chromium"), shutil.which("chromium-browser"),
                      "/usr/bin/chromium"):
        if candidate and Path(candidate).exists():
            return candidate
    return None


def _no_browser(reason: str):
    if os.environ.get("LGPJAX_REQUIRE_BROWSER") == "1":
        pytest.fail(f"LGPJAX_REQUIRE_BROWSER=1 but {reason}")
    pytest.skip(f"browser tests skipped: {reason} (apt-get install chromium; pip install -e '.[test]')")


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import Error, sync_playwright
    except ImportError:
        _no_browser("the playwright package is not installed")
    path = _chromium()
    if path is None:
        _no_browser("no chromium executable found")
    manager = sync_playwright().start()
    try:
        instance = manager.chromium.launch(executable_path=path, args=["--no-sandbox"])
    except Error as error:
        manager.stop()
        _no_browser(f"{path} does not start: {str(error).splitlines()[0]}")
    yield instance
    instance.close()
    manager.stop()


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory) -> Path:
    """An evaluation directory written by the main job (``run_experiment``): its ``index.html`` and records."""
    out = tmp_path_factory.mktemp("viewer") / "eval"
    given = os.environ.get("LGPJAX_VIEWER_EVAL")
    if given:
        out.mkdir()
        shutil.copy(Path(given) / "segments.jsonl", out / "segments.jsonl")
        viewer.write_view(out)
        return out
    from lgpjax.eval import runner
    from lgpjax.eval.config import ExperimentConfig, ReportConfig
    from lgpjax.geometry.forecast import HumanForecast
    from lgpjax.lgp import NLPSettings, PlannerConfig, make_task
    from lgpjax.paths import configs_dir
    from lgpjax.geometry.scene import reference_scene
    from lgpjax.symbolic import load_domain

    domain, scene = load_domain(configs_dir() / "domains" / "set_table.pddl"), reference_scene()

    def task(name, obj, source, human_from, human_to):
        path = np.linspace(human_from, human_to, 60)
        init = {("agent-free",), ("agent-avoid-human",), ("on", obj, scene.location_at(np.asarray(source)))}
        return make_task(name, domain, scene, {obj: source}, init, {("on", obj, "table"), ("agent-at", "table")},
                         HumanForecast(path), human_duration_frames=1200)

    tasks = [task("a", "cup_red", (-2.2, 0.45, 0.9), (2.5, -2.5), (1.5, -1.0)),
             task("b", "jug", (2.2, 0.7, 0.9), (-2.5, -2.5), (-1.0, -2.0))]
    config = ExperimentConfig(planner=PlannerConfig(timeout_steps=200, nlp=NLPSettings(retry_starts=1)),
                              report=ReportConfig(figures=False, animation=False))
    runner.run_experiment(config, out, tasks=tasks, progress=False, log=lambda *_: None)
    return out


def _records(directory: Path) -> list[dict]:
    return [json.loads(line) for line in (directory / "segments.jsonl").read_text().splitlines() if line.strip()]


def test_recorded_plan_trajectories_are_what_the_robot_executed(evaluation):
    """Each taken plan's and re-solve's ``x`` (drawn as the running plan) starts at the robot's position of its
    step, and the robot follows it until the next planning moment."""
    checked = 0
    for r in _records(evaluation):
        robot = np.asarray(r["robot_path"])
        trajectories = [(p["step"], p["x"]) for p in r["plans"] if "x" in p]
        trajectories += [(e["step"], e["x"]) for e in r["nlp"] if "x" in e]
        assert trajectories, (r["task"], r["mode"])
        moments = sorted({e["step"] for e in r["nlp"]} | {p["step"] for p in r["plans"]})
        for step, x in trajectories:
            until = next((m for m in moments if m > step), len(robot) - 1)  # a later moment may change the plan
            n = min(len(x), until - step + 1, len(robot) - step)
            np.testing.assert_allclose(robot[step: step + n], np.asarray(x)[:n], atol=6e-4)
            checked += n
    assert checked > 50


def _wait(tab, expression: str, seconds: float = 20.0) -> None:
    """Poll ``expression`` in the page until it is true (the page's policy forbids Playwright's in-page polling)."""
    import time

    end = time.monotonic() + seconds
    while not tab.evaluate(expression):
        if time.monotonic() > end:
            raise AssertionError(f"{expression} not true after {seconds} s")
        tab.wait_for_timeout(50)


@pytest.fixture()
def page(browser, evaluation):
    """The evaluation's page opened from file://, with its console errors and requests collected."""
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    tab = context.new_page()
    tab.errors, tab.requests = [], []
    tab.on("console", lambda m: tab.errors.append(m.text) if m.type == "error" else None)
    tab.on("pageerror", lambda e: tab.errors.append(str(e)))
    tab.on("request", lambda r: tab.requests.append(r.url))
    tab.goto((evaluation / "index.html").as_uri())
    _wait(tab, "!!(window.lgpjaxViewer && window.lgpjaxViewer.ready)")
    yield tab
    context.close()


def test_the_page_loads_from_file_with_one_row_per_run_and_no_error(page, evaluation):
    records = _records(evaluation)
    assert page.locator("#runs-body tr").count() == len(records)
    assert page.locator("#row-count").inner_text() == f"{len(records)} of {len(records)} runs"
    modes = [page.locator(f"#runs-body tr:nth-child({i + 1}) td:nth-child(2)").inner_text() for i in range(len(records))]
    assert modes == [r["mode"] for r in records]
    assert page.errors == []
    assert all(url.startswith("file://") for url in page.requests), page.requests  # nothing fetched


def test_filters_and_sorting(page, evaluation):
    records = _records(evaluation)
    if any(r["mode"] == "dynamic" for r in records):
        page.click("#quick-failed-dynamic")
        failed = sum(1 for r in records if r["mode"] == "dynamic" and not r["success"])
        assert page.locator("#runs-body tr").count() == failed
        assert page.locator("#filter-mode").input_value() == "dynamic"
    page.click("#quick-all")
    page.select_option("#filter-mode", "single")
    assert page.locator("#runs-body tr").count() == sum(r["mode"] == "single" for r in records)
    page.click("#quick-all")
    page.click("th[data-key=path]")
    shown = [float(page.locator(f"#runs-body tr:nth-child({i + 1}) td:nth-child(10)").inner_text())
             for i in range(len(records))]
    assert shown == sorted(round(r["path_length"], 2) for r in records)
    page.click("th[data-key=path]")  # again: descending
    first = float(page.locator("#runs-body tr:nth-child(1) td:nth-child(10)").inner_text())
    assert first == round(max(r["path_length"] for r in records), 2)
    assert page.errors == []


def _disc_count(record: dict) -> int:
    return len(record["scene"]["obstacles"]) + 1 + (1 if record["human_path"] else 0)


def test_a_click_draws_the_segment_and_the_slider_moves_the_robot(page, evaluation):
    records = _records(evaluation)
    chosen = max(range(len(records)), key=lambda i: (records[i]["mode"] == "dynamic", len(records[i]["robot_path"])))
    record = records[chosen]
    page.click(f"#runs-body tr[data-run='{chosen}']")
    room = page.locator(f"svg.room[data-run='{chosen}']")
    assert room.locator("circle.disc").count() == _disc_count(record)
    # the segment's other runs side by side, each with its own discs
    mates = [i for i, r in enumerate(records) if r["segment"] == record["segment"]]
    assert sorted(page.evaluate("window.lgpjaxViewer.shown()")) == mates
    for i in mates:
        assert page.locator(f"svg.room[data-run='{i}'] circle.disc").count() == _disc_count(records[i])
    n = len(record["robot_path"])
    for step in (0, n // 3, n - 1):
        page.eval_on_selector("#slider", "(e, v) => { e.value = v; e.dispatchEvent(new Event('input')); }", step)
        for i in mates:
            robot = page.locator(f"svg.room[data-run='{i}'] circle.robot")
            xy = [float(robot.get_attribute("cx")), float(robot.get_attribute("cy"))]
            expected = records[i]["robot_path"][min(step, len(records[i]["robot_path"]) - 1)]
            assert xy == pytest.approx(expected, abs=6e-4), (i, step)
        human = room.locator("circle.human")
        if step < len(record["human_path"]):
            assert [float(human.get_attribute("cx")), float(human.get_attribute("cy"))] == pytest.approx(
                record["human_path"][step], abs=6e-4)
        else:
            assert human.get_attribute("visibility") == "hidden"
    assert page.locator("#clock").inner_text().startswith(f"t = {(n - 1) / 10:.1f} s")
    # a click on the timeline jumps there: its middle is the middle of the longest run of the segment
    longest = max(len(records[i]["robot_path"]) for i in mates) - 1
    timeline = page.locator(f"svg.timeline[data-run='{chosen}']")
    timeline.scroll_into_view_if_needed()
    box = timeline.bounding_box()
    page.mouse.click(box["x"] + box["width"] * (8 + 500) / 1016, box["y"] + 5)
    assert abs(page.evaluate("window.lgpjaxViewer.step()") - longest / 2) <= max(1, longest / 100)
    # play advances the time; pause stops it
    page.eval_on_selector("#slider", "(e) => { e.value = 0; e.dispatchEvent(new Event('input')); }")
    page.click("#play")
    _wait(page, "window.lgpjaxViewer.step() > 3")
    page.click("#play")
    held = page.evaluate("window.lgpjaxViewer.step()")
    page.wait_for_timeout(300)
    assert page.evaluate("window.lgpjaxViewer.step()") == held
    assert page.errors == []


def test_a_screenshot_of_a_run_is_not_blank(page, evaluation):
    from PIL import Image

    records = _records(evaluation)
    chosen = next((i for i, r in enumerate(records) if r["mode"] == "dynamic"), 0)
    page.click(f"#runs-body tr[data-run='{chosen}']")
    done = records[chosen].get("robot_done_step") or len(records[chosen]["robot_path"])
    page.eval_on_selector("#slider", "(e, v) => { e.value = v; e.dispatchEvent(new Event('input')); }", done // 2)
    if records[chosen].get("plans"):  # mid-plan: the running plan's trajectory is drawn
        assert len(page.locator(f"svg.room[data-run='{chosen}'] polyline.plan").get_attribute("points")) > 0
    png = page.screenshot(full_page=True)
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    assert image.shape[0] > 500 and image.shape[1] > 1000
    assert image.std() > 10  # not one flat colour
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50  # text, discs, paths in many colours
    # the room itself is drawn: its pixels vary too
    room = page.locator(f"svg.room[data-run='{chosen}']").screenshot()
    room_pixels = np.asarray(Image.open(io.BytesIO(room)).convert("RGB"), dtype=float)
    assert room_pixels.std() > 10
    target = os.environ.get("LGPJAX_VIEWER_SCREENSHOT")
    if target:
        Path(target).write_bytes(png)
    assert page.errors == []
