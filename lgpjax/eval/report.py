"""``report.md``, the PNG figures and the GIF animation of an evaluation.

Figures (matplotlib, Agg backend), in ``DIR/figures/``:

* ``planning_moments.png``: per planning moment (a step at which runs ranked, solved or
  re-solved NLPs; in lockstep one moment holds every run of the step), the NLPs solved
  and the wall time of its NLP calls; per search, the NLPs solved until the first
  feasible one against the skeleton length (:func:`figure_planning_moments`);
* ``time_vs_progress.png``: per planning moment of the re-planning modes (searches and
  re-solves), the time and the remaining skeleton length against task progress
  (step / completion step of its run);
* ``paths.png``: one segment from above: furniture and chairs, the human's path (red)
  and every mode's executed robot path (single planning green, dynamic blue); with a
  predicted human (Experiment B) also the run's prediction (magenta, dashed);
* ``prediction_paths.png`` (Experiment B): per evaluated segment, the actual human's path,
  the predicted paths of every seed and the robot's path of one run;

``DIR/animation.gif``: the same segment over time, robot, human and objects moving
(and the predicted human beside the real one, a dashed magenta circle); and
``DIR/index.html``, the interactive page of every run (:mod:`lgpjax.eval.viewer`).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lgpjax.data.plot import draw_room, room_from_record
from lgpjax.eval.config import ExperimentConfig
from lgpjax.eval.metrics import PAPER_EXPERIMENT_A, PAPER_EXPERIMENT_B, segment_key
from lgpjax.fileio import atomic_write_bytes, atomic_write_text, make_output_dir

MODE_COLORS = {"single": "tab:green", "dynamic": "tab:blue"}
OTHER_COLORS = ("tab:orange", "tab:purple", "tab:brown", "tab:olive", "tab:cyan")
HUMAN_COLOR = "tab:red"
PREDICTED_COLOR = "magenta"
OBJECT_COLORS = {"red": "red", "green": "green", "blue": "blue", "pink": "hotpink"}


def mode_color(mode: str, modes: Sequence[str]) -> str:
    if mode in MODE_COLORS:
        return MODE_COLORS[mode]
    others = [m for m in modes if m not in MODE_COLORS]
    return OTHER_COLORS[others.index(mode) % len(OTHER_COLORS)] if mode in others else "black"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    atomic_write_bytes(path, buffer.getvalue())


def _fmt(stat, digits: int = 3, percent: bool = False) -> str:
    if stat is None:
        return "–"
    if isinstance(stat, (int, float)):
        return f"{100 * stat:.1f} %" if percent else f"{stat:.{digits}f}"
    if isinstance(stat, tuple):
        mean, std = stat
        return f"{mean:.{digits}f} ± {std:.{digits}f}"
    if stat.get("mean") is None:
        return "–"
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f} (n={stat['n']})"


def example_index(records: Sequence[dict], keys: list[tuple], modes: Sequence[str], chosen: int | None) -> int:
    """The segment drawn: ``chosen``, else the first where every mode succeeded, else 0."""
    if chosen is not None:
        return min(chosen, len(keys) - 1)
    ok = {(segment_key(r), r["mode"]) for r in records if r["success"]}
    for i, key in enumerate(keys):
        if all((key, m) in ok for m in modes):
            return i
    return 0


def _draw_scene(ax, scene: dict) -> None:
    draw_room(ax, room_from_record(scene), footprints=False)
    ax.set_aspect("equal")
    ax.set_xlim(-3.5, 3.5)
    ax.set_ylim(-3.5, 3.5)
    ax.grid(alpha=0.3)


def figure_paths(records_of_segment: dict[str, dict], modes: Sequence[str], path: Path) -> None:
    """Single (green), dynamic (blue) and human (red) paths of one segment."""
    plt = _pyplot()
    first = next(iter(records_of_segment.values()))
    fig, ax = plt.subplots(figsize=(6, 6))
    _draw_scene(ax, first["scene"])
    human = np.asarray(first["human_path"], float)
    predicted = np.asarray(first.get("predicted_human_path", []), float)
    if human.size:
        ax.plot(human[:, 0], human[:, 1], color=HUMAN_COLOR, lw=1.2,
                label="actual human (recorded, degraded)" if predicted.size else "human (degraded)")
    if predicted.size:
        ax.plot(predicted[:, 0], predicted[:, 1], color=PREDICTED_COLOR, lw=1.2, ls="--",
                label=f"predicted human (seed {first.get('run_seed')})")
        ax.plot(*predicted[-1], "x", color=PREDICTED_COLOR, ms=6)
    for mode in modes:
        r = records_of_segment.get(mode)
        if r is None:
            continue
        robot = np.asarray(r["robot_path"], float)
        ax.plot(robot[:, 0], robot[:, 1], color=mode_color(mode, modes), lw=1.6,
                label=f"{mode} ({'ok' if r['success'] else 'failed'}, {r['path_length']:.1f} m)")
        ax.plot(*robot[0], "o", color=mode_color(mode, modes), ms=4)
    if human.size:
        ax.plot(*human[0], "o", color=HUMAN_COLOR, ms=4)
        ax.plot(*human[-1], "x", color=HUMAN_COLOR, ms=6)
    ax.set_title(f"{first['task']} (o start, x human removed)")
    ax.legend(loc="lower left", fontsize=7)
    _save(fig, path)
    plt.close(fig)


def figure_prediction_paths(records: Sequence[dict], mode: str, path: Path) -> None:
    """Per segment: actual human (red), every seed's predicted human (magenta, dashed), one run's robot path."""
    plt = _pyplot()
    segments: dict[tuple, list[dict]] = {}
    for r in records:
        segments.setdefault(segment_key(r)[:-1], []).append(r)
    keys = list(segments)[:8]
    cols = min(4, len(keys))
    rows = -(-len(keys) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.6 * rows), squeeze=False)
    for ax in axes.flat[len(keys):]:
        ax.axis("off")
    for ax, key in zip(axes.flat, keys):
        runs = sorted(segments[key], key=lambda r: r.get("run_seed", 0))
        shown = next((r for r in runs if r["mode"] == mode), runs[0])
        _draw_scene(ax, shown["scene"])
        for i, r in enumerate({r.get("run_seed"): r for r in runs}.values()):
            p = np.asarray(r.get("predicted_human_path", []), float)
            if p.size:
                ax.plot(p[:, 0], p[:, 1], color=PREDICTED_COLOR, lw=0.8, ls="--", alpha=0.7,
                        label="predicted human (each seed)" if i == 0 else None)
        human = np.asarray(shown["human_path"], float)
        if human.size:
            ax.plot(human[:, 0], human[:, 1], color=HUMAN_COLOR, lw=1.2, label="actual human")
        robot = np.asarray(shown["robot_path"], float)
        ax.plot(robot[:, 0], robot[:, 1], color=mode_color(shown["mode"], [shown["mode"]]), lw=1.2,
                label=f"robot, {shown['mode']} seed {shown.get('run_seed')} ({'ok' if shown['success'] else 'failed'})")
        ax.set_title(shown["task"].split("#")[0], fontsize=8)
        ax.tick_params(labelsize=6)
    axes.flat[0].legend(loc="lower left", fontsize=6)
    _save(fig, path)
    plt.close(fig)


def planning_moments(records: Sequence[dict], mode: str, batched: bool) -> np.ndarray:
    """``[m, 3]``: per planning moment of ``mode``, its step, the NLPs solved and the wall time of its NLP work.

    A planning moment is a step at which runs ranked, solved or re-solved NLPs: with
    ``batched`` (lockstep) the runs of one step share the moment, otherwise every run has
    its own. A run's event time is its share of each batched call (batch wall time / batch
    size, times its problems), so the shares of a moment sum to the wall time of its
    ranking and solver calls; the NLPs solved sum likewise (ranked candidates not counted).
    """
    moments: dict[tuple, list[float]] = {}
    for r in records:
        if r["mode"] != mode:
            continue
        for e in r.get("nlp") or []:
            key = (e["step"],) if batched else (segment_key(r), e["step"])
            m = moments.setdefault(key, [float(e["step"]), 0.0, 0.0])
            m[1] += e.get("nlps_solved", 0)
            m[2] += e.get("seconds", 0.0)
    return np.asarray(sorted(moments.values()), float).reshape(-1, 3)


def figure_planning_moments(records: Sequence[dict], modes: Sequence[str], path: Path, batched: bool = True) -> None:
    """NLPs and wall time per planning moment, and NLPs solved per search against the skeleton length.

    Left: NLPs solved at each planning moment against its step; middle: the moment's NLP
    wall time against the NLPs it solved (:func:`planning_moments`); right: per search
    of a run, the NLPs solved until the first feasible one against the skeleton length.
    """
    plt = _pyplot()
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(14, 4))
    for mode in modes:
        color = mode_color(mode, modes)
        moments = planning_moments(records, mode, batched)
        if len(moments):
            a.scatter(moments[:, 0] / 10.0, moments[:, 1], s=10, color=color, alpha=0.6, label=mode)
            b.scatter(moments[:, 1], moments[:, 2], s=10, color=color, alpha=0.6, label=mode)
        events = [e for r in records if r["mode"] == mode for e in r["nlp"] if e["kind"] == "search"]
        if events:
            x = np.array([e["skeleton_length"] for e in events], float)
            jitter = (np.random.default_rng(0).random(len(x)) - 0.5) * 0.4
            c.scatter(x + jitter, [e["nlps_solved"] for e in events], s=9, color=color, alpha=0.6, label=mode)
    who = "a moment: all runs of a mode at one step, in lockstep" if batched else "a moment: one run's step"
    fig.suptitle(f"planning moments ({who}) and searches", fontsize=10)
    a.set_xlabel("planning moment (s into the runs)")
    a.set_ylabel("NLPs solved at the moment")
    b.set_xlabel("NLPs solved at the moment")
    b.set_ylabel("NLP wall time of the moment (s, compiles incl.)")
    b.set_yscale("log")
    c.set_xlabel("skeleton length (actions)")
    c.set_ylabel("NLPs solved per search until feasible")
    for ax in (a, b, c):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    _save(fig, path)
    plt.close(fig)


def figure_time_vs_progress(records: Sequence[dict], modes: Sequence[str], path: Path) -> None:
    """Time and remaining skeleton length per planning moment against task progress."""
    plt = _pyplot()
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for mode in modes:
        runs = [r for r in records if r["mode"] == mode]
        for kind, marker in (("reopt", "."), ("search", "o")):
            pts = [(e["step"] / max(r["completion_steps"], 1), e["seconds"], e["skeleton_length"])
                   for r in runs for e in r["nlp"] if e["kind"] == kind]
            if not pts:
                continue
            p = np.asarray(pts, float)
            c = mode_color(mode, modes)
            a.scatter(p[:, 0], p[:, 1], s=8 if kind == "reopt" else 14, marker=marker, color=c, alpha=0.5,
                      label=f"{mode} {kind}")
            b.scatter(p[:, 0], p[:, 2], s=8 if kind == "reopt" else 14, marker=marker, color=c, alpha=0.5)
    a.set_ylabel("total time (s, batch share)")
    a.set_yscale("log")
    b.set_ylabel("skeleton length (actions)")
    b.set_xlabel("task progress (step / completion step)")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    a.legend(fontsize=7)
    _save(fig, path)
    plt.close(fig)


def _object_track(points: list, n_steps: int) -> np.ndarray:
    """``[n_steps, 2]`` positions from change points ``[step, x, y]`` (held between them)."""
    out = np.full((n_steps, 2), np.nan)
    pts = sorted(points, key=lambda p: p[0])
    for i, (step, x, y) in enumerate(pts):
        end = pts[i + 1][0] if i + 1 < len(pts) else n_steps
        out[int(step): int(end)] = (x, y)
    return out


def _object_style(name: str) -> tuple[str, str]:
    color = next((c for k, c in OBJECT_COLORS.items() if k in name), "0.3")
    marker = "o" if name.startswith("cup") else "s" if name.startswith("plate") else "^" if name == "jug" else "v"
    return color, marker


def animation_gif(record: dict, path: Path, stride: int, fps: int) -> None:
    """A GIF of one run: robot (mode colour), human (red), objects, every ``stride`` steps."""
    plt = _pyplot()
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.patches import Circle

    robot = np.asarray(record["robot_path"], float)
    human = np.asarray(record["human_path"], float)
    n = robot.shape[0]
    objects = {o: _object_track(pts, n) for o, pts in record["object_paths"].items()}
    fig, ax = plt.subplots(figsize=(5, 5))
    _draw_scene(ax, record["scene"])
    color = mode_color(record["mode"], [record["mode"]])
    trail, = ax.plot([], [], color=color, lw=1)
    robot_disc = Circle(robot[0], record["scene"]["robot_radius"], color=color, zorder=4)
    human_disc = Circle((np.nan, np.nan), record["scene"]["human_radius"], color=HUMAN_COLOR, alpha=0.8, zorder=4)
    predicted = np.asarray(record.get("predicted_human_path", []), float).reshape(-1, 2)
    predicted_disc = Circle((np.nan, np.nan), record["scene"]["human_radius"], fill=False, ls="--", lw=1.5,
                            color=PREDICTED_COLOR, zorder=4)
    ax.add_patch(robot_disc)
    ax.add_patch(human_disc)
    ax.add_patch(predicted_disc)
    markers = {}
    for o in objects:
        c, m = _object_style(o)
        markers[o], = ax.plot([], [], marker=m, color=c, ms=5, ls="", zorder=5)
    title = ax.set_title("")
    frames = list(range(0, n, stride)) + ([n - 1] if (n - 1) % stride else [])

    def draw(k: int):
        trail.set_data(robot[: k + 1, 0], robot[: k + 1, 1])
        robot_disc.center = robot[k]
        human_disc.center = human[k] if k < len(human) else (np.nan, np.nan)
        predicted_disc.center = predicted[k] if k < len(predicted) else (np.nan, np.nan)
        for o, track in objects.items():
            markers[o].set_data([track[k, 0]], [track[k, 1]])
        title.set_text(f"{record['task']} {record['mode']}  t = {k * record.get('dt', 0.1):.1f} s"
                       + ("\n(red: actual human, dashed magenta: predicted)" if predicted.size else ""))
        return [trail, robot_disc, human_disc, predicted_disc, title, *markers.values()]

    animation = FuncAnimation(fig, draw, frames=frames, blit=False)
    import os
    import tempfile

    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial.gif", dir=path.parent)  # a unique name
    os.close(fd)
    tmp = Path(name)
    try:
        try:
            animation.save(tmp, writer=PillowWriter(fps=fps), dpi=70)
        except OSError as error:
            from lgpjax.fileio import OutputPathError

            raise OutputPathError(f"{tmp}: cannot be written ({error.strerror or error})") from None
        atomic_write_bytes(path, tmp.read_bytes())
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)


def report_markdown(summary: dict, config: ExperimentConfig, figures: Sequence[str]) -> str:
    """``report.md``: the measured table beside the paper's, failures, stage times, figures."""
    modes = list(summary["modes"])
    predicted = config.prediction.enabled
    paper = PAPER_EXPERIMENT_B if predicted else PAPER_EXPERIMENT_A
    head = "| metric | " + " | ".join(
        (f"paper {m} | {m}" if m in paper else m) for m in modes) + " |"
    sep = "|---|" + "|".join(("---|---" if m in paper else "---") for m in modes) + "|"
    rows = [
        ("success rate", "success_rate", 3, True),
        ("success rate ignoring collisions", "success_rate_ignoring_collisions", 3, True),
        ("symbolic plan time (s)", "symbolic_plan_time", 4, False),
        ("task time reduction", "task_time_reduction", 3, False),
        ("path ratio", "path_ratio", 3, False),
        ("replans (symbolic searches per run)", "replans", 2, False),
        ("IoU (the reference's formula)", "iou_reference", 2, False),
        ("set IoU", "iou_set", 2, False),
    ]
    if predicted:
        rows = [r for r in rows if r[1] != "iou_reference"]
        rows[-1] = ("set IoU (predicted human's objects vs the task's)", "iou_set", 2, False)
    how = "all segments of a mode in lockstep" if summary["batched"] else "one segment at a time"
    invocations = summary.get("invocations", 1)
    if invocations > 1:
        how += f", summed over {invocations} resumed invocations"
    runs = (f" x {len(config.prediction.seeds)} prediction seeds = {summary.get('n_runs')} runs per mode"
            if predicted else "")
    lines = [f"# {config.name}", "",
             (f"{summary['n_segments']} segments{runs}; device: {summary['device']}; wall time "
              f"{summary['wall_s']:.1f} s ({how})."), ""]
    if predicted:
        lines += [world_label(config), ""]
        split = summary.get("prediction_split") or {}
        if split:
            trained = "held out from" if split["segments"] == "held_out" else "not necessarily held out from"
            lines += [f"Segments of {', '.join(split['recordings'])} (participants {', '.join(split['participants'])}; "
                      f"`prediction.segments: {split['segments']}`), {trained} the predictor's training: its networks "
                      f"and its task policy were fitted without the test participants "
                      f"({', '.join(split['predictor_test_participants'])}).", ""]
    lines += [head, sep]
    for label, key, digits, percent in rows:
        cells = []
        for m in modes:
            ours = summary["modes"][m].get(key)
            if m in paper:
                cells.append(_fmt(paper[m].get(key), digits, percent))
            cells.append(_fmt(ours, digits, percent))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    loose = [("success rate", "success_rate", 3, True), ("task time reduction", "task_time_reduction", 3, False),
             ("path ratio", "path_ratio", 3, False), ("replans", "replans", 2, False)]
    loose_title = ("Ignoring collisions (a run whose only fault was a collision counts as a success):" if predicted
                   else "Counted as the reference implementation does, without the clearance check against the true "
                        "human (a run whose only fault was a collision counts as a success):")
    lines += ["", loose_title, "", head, sep]
    for label, key, digits, percent in loose:
        cells = []
        for m in modes:
            if m in paper:
                cells.append(_fmt(paper[m].get(key), digits, percent))
            cells.append(_fmt(summary["modes"][m]["ignoring_collisions"][key], digits, percent))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "Interference with the true human per mode (min clearance and steps within 0.5 m: mean ± std over "
              "the runs; collisions split at the end of the robot's last action):", "",
              "| mode | min clearance to the human (m) | lowest (m) | steps within 0.5 m | runs with a collision "
              "during the robot's task | after it | collisions during / after | with the human during / after |",
              "|---|---|---|---|---|---|---|---|"]
    for m in modes:
        x = summary["modes"][m].get("interference")
        if not x:
            continue
        lines.append(f"| {m} | {_fmt(x['min_human_clearance'])} | {_fmt(x['min_human_clearance_lowest'])} | "
                     f"{_fmt(x['steps_near_human'], 1)} | {x['runs_with_collisions_during_task']} | "
                     f"{x['runs_with_collisions_after_task']} | {x['collisions_during_task']} / "
                     f"{x['collisions_after_task']} | {x['runs_with_human_collisions_during_task']} / "
                     f"{x['runs_with_human_collisions_after_task']} runs |")
    lines += ["", "Modes: " + "; ".join(_mode_text(m, config) for m in config.modes) + "."]
    lines += ["", "Failures by kind:", ""]
    for m in modes:
        reasons = summary["modes"][m]["failure_reasons"]
        text = ", ".join(f"{k}: {v}" for k, v in sorted(reasons.items())) or "none"
        col = summary["modes"][m]["collisions"]
        after = col.get("first_human_collision_after_the_robot_finished")
        lines.append(f"- {m}: {text}; runs with a collision: {col['runs']} (with the human: {col['with_human']}, "
                     f"the robot standing still when the human reached it: {col['robot_still_at_first_human_collision']}"
                     + ("" if after is None else f", after the robot had finished its part: {after}")
                     + f"; with furniture or chairs: {col['with_furniture_or_chairs']})")
    for m in modes:
        x = summary["modes"][m]["searches"]
        lines.append(f"- {m}: {x['total']} symbolic searches, the largest with {x['largest_count']} tie-shortest "
                     f"skeletons; {x['capped']} capped at planner.max_skeletons = {config.planner.max_skeletons}")
    if predicted:
        lines += ["", "The predictions (the same for every mode of a run):", ""]
        for m in modes[:1]:
            p = summary["modes"][m].get("prediction") or {}
            if p:
                lines.append(
                    f"- predicted task plans that reach the goal: {_fmt(p['plan_solved_rate'], 3, True)}; pelvis error "
                    f"predicted vs actual (mean over the steps where both exist): {_fmt(p['position_error_mean_m'])} m; "
                    f"objects the predicted human carries: {_fmt(p['objects_predicted'], 2)}, of them carried by the "
                    f"actual human too: {_fmt(p['objects_right'], 2)}; actual human's objects the prediction missed: "
                    f"{_fmt(p['objects_missed'], 2)}; predicted human present {_fmt(p['steps_predicted'], 1)} steps vs "
                    f"actual {_fmt(p['steps_actual'], 1)}; rollout time {_fmt(p['seconds'], 2)} s per run")
    stages = summary["stages"]["seconds"]
    lines += ["", "Wall time by stage (s): " + ", ".join(f"{k} {v:.1f}" for k, v in stages.items()), "",
              "Definitions: success = the deduced final state is a goal state, no collision with furniture, chairs "
              "or the true human, no timeout; task time reduction = completion / the human's original segment "
              "duration in 120 Hz frames (successful runs); path ratio = path length / the "
              f"{config.reference_mode} path on segments where both succeed; replans = symbolic searches per "
              "successful run, the first included; " + (
                  "set IoU = |objects the predicted human carries ∩ task objects| / |union| per run (the prediction "
                  f"as first made, {_kept(config.prediction.carries_kept)})." if predicted else
                  "IoU (the reference's formula) = mean of k / n "
                  f"(k = {config.human.carries_kept} carries kept by the human, n carries of the segment) over every "
                  f"segment of {', '.join(config.tasks)} before the {config.min_carries}-{config.max_carries} carry "
                  "filter (" + _capped_note(summary) + "); set IoU = |human objects ∩ task objects| / |union| per "
                  "evaluated segment."), ""]
    for name in figures:
        lines += [f"![{name}]({name})", ""]
    return "\n".join(lines)


def _kept(carries_kept: int | None) -> str:
    return "uncut" if carries_kept is None else f"cut after its {carries_kept} predicted carries"


def world_label(config: ExperimentConfig) -> str:
    """One paragraph saying what the executed world of an Experiment-B run is."""
    p = config.prediction
    if p.world == "prediction":
        return ("**World: the prediction (the paper's Experiment B).** The predicted human "
                f"({_kept(p.carries_kept)}) moves the objects it carries and is what the executor checks "
                "clearance against; the planner is told the same prediction.")
    how = ("predicted once, at the segment start" if p.repredict_every is None else
           f"re-predicted from the recorded human's observed state at every {p.repredict_every}. trigger "
           f"(every {p.repredict_every * config.planner.trigger_period} steps)")
    seen = "; the robot also sees the recorded human now at each planning moment" if p.observe_current else ""
    return ("**World: the recorded human (a robustness test beyond the paper).** The executor follows the "
            f"segment's recorded human (cut after its {config.human.carries_kept} recorded carries), moves its "
            f"objects and checks clearance against it; the planner is told the prediction ({_kept(p.carries_kept)}, "
            f"{how}{seen}).")


def _mode_text(mode, config: ExperimentConfig) -> str:
    """One line saying what a mode does."""
    how = "Dynamic LGP, re-planning every trigger" if mode.replan else "single planning at step 0, open loop"
    parts = [f"{mode.name}: {how}", f"{mode.init_mode} initial paths", f"human discs {mode.human_obstacles.kind}"]
    if mode.human_obstacles.margin:
        parts.append("forecast margin " + ", ".join(f"+{extra:g} m from {lead:g} s"
                                                    for lead, extra in mode.human_obstacles.margin))
    if mode.park:
        parts.append("a final park phase until the human's forecast ends")
    if len(mode.waits) > 1:
        parts.append("timing variants waiting " + "/".join(str(w) for w in mode.waits) + " steps")
    if mode.evade:
        parts.append("a park phase alone when a trigger finds no plan (evade)")
    if mode.replan:
        parts.append(f"feasibility check {config.planner.feasibility_check}")
    return ", ".join(parts)


def _capped_note(summary: dict) -> str:
    """The uncapped formula's value beside the capped one (they agree when every segment has n >= k)."""
    rows = list(summary["modes"].values())
    if not rows or "iou_reference_capped" not in rows[0]:
        return "uncapped"
    return f"uncapped; min(k, n) / n gives {_fmt(rows[0]['iou_reference_capped'], 4)}"


def write_report(out: Path, records: Sequence[dict], summary: dict, config: ExperimentConfig) -> list[str]:
    """Write ``report.md``, the figures and the animation into ``out``; returns the files written."""
    modes = [m.name for m in config.modes]
    written: list[str] = []
    figures: list[str] = []
    keys = list(dict.fromkeys(segment_key(r) for r in records))
    if config.report.figures and records:
        make_output_dir(out / "figures")
        figure_planning_moments(records, modes, out / "figures" / "planning_moments.png", summary.get("batched", True))
        figure_time_vs_progress(records, modes, out / "figures" / "time_vs_progress.png")
        figures += ["figures/planning_moments.png", "figures/time_vs_progress.png"]
        index = example_index(records, keys, modes, config.report.example_segment)
        of_segment = {r["mode"]: r for r in records if segment_key(r) == keys[index]}
        figure_paths(of_segment, modes, out / "figures" / "paths.png")
        figures.append("figures/paths.png")
        if config.prediction.enabled:
            shown = config.report.animation_mode or modes[-1]
            figure_prediction_paths(records, shown, out / "figures" / "prediction_paths.png")
            figures.append("figures/prediction_paths.png")
        if config.report.animation:
            mode = config.report.animation_mode or modes[-1]
            if mode in of_segment:
                animation_gif(of_segment[mode], out / "animation.gif", config.report.animation_stride,
                              config.report.animation_fps)
                figures.append("animation.gif")
    atomic_write_text(out / "report.md", report_markdown(summary, config, figures) + "\n")
    written += ["report.md", *figures]
    if records:
        from lgpjax.eval.viewer import write_view

        write_view(out, records)
        written.append("index.html")
    return written
