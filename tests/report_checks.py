"""Checks of an evaluation's outputs against its records: the report's table recomputed from the
records, and figures whose pixels must show the paths that were drawn (shared by the eval tests)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from lgpjax.eval.metrics import segment_key

# matplotlib's tab10 colours the report draws with (report.MODE_COLORS, HUMAN_COLOR, PREDICTED_COLOR)
RGB = {"tab:green": (44, 160, 44), "tab:blue": (31, 119, 180), "tab:red": (214, 39, 40), "magenta": (255, 0, 255)}


def table_rows(report: str) -> tuple[list[str], dict[str, list[str]]]:
    """The first markdown table of ``report``: its header cells and ``label -> cells`` of its rows."""
    lines = report.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| metric |"))
    header = [c.strip() for c in lines[start].strip("|").split("|")]
    rows = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return header[1:], rows


def _stat_cell(values, digits: int) -> str:
    v = np.asarray([x for x in values if x is not None], float)
    if v.size == 0:
        return "–"
    return f"{v.mean():.{digits}f} ± {v.std():.{digits}f} (n={v.size})"


def _paper_cell(value, digits: int, percent: bool) -> str:
    if value is None:
        return "–"
    if isinstance(value, tuple):
        return f"{value[0]:.{digits}f} ± {value[1]:.{digits}f}"
    return f"{100 * value:.1f} %" if percent else f"{value:.{digits}f}"


def expected_cells(records: list[dict], mode: str, reference: str) -> dict[str, str]:
    """The table's cells of ``mode``, computed here from the records (one record per run of a mode)."""
    runs = [r for r in records if r["mode"] == mode]
    ok = [r for r in runs if r["success"]]
    base = {segment_key(r): r for r in records if r["mode"] == reference}
    ratios = [r["path_length"] / base[segment_key(r)]["path_length"] for r in ok
              if base[segment_key(r)]["success"] and base[segment_key(r)]["path_length"] > 0]
    return {
        "success rate": f"{100 * len(ok) / len(runs):.1f} %",
        "task time reduction": _stat_cell([r["task_time_reduction"] for r in ok], 3),
        "path ratio": _stat_cell(ratios, 3),
        "replans (symbolic searches per run)": _stat_cell([r["n_replans"] for r in ok], 2),
        "symbolic plan time (s)": _stat_cell([t for r in runs for t in r["symbolic_plan_times"]], 4),
        "set IoU": _stat_cell([r["iou"] for r in runs], 2),
    }


def check_report_table(report: str, records: list[dict], summary: dict, modes: list[str], paper: dict,
                       reference: str = "single") -> None:
    """The report's table holds, per mode, the paper's value (where the paper has the mode) and the value
    recomputed from the records, which is also the summary's."""
    header, rows = table_rows(report)
    expected_header = [h for m in modes for h in ((f"paper {m}", m) if m in paper else (m,))]
    assert header == expected_header, header
    keys = {"success rate": ("success_rate", 3, True), "task time reduction": ("task_time_reduction", 3, False),
            "path ratio": ("path_ratio", 3, False), "replans (symbolic searches per run)": ("replans", 2, False),
            "symbolic plan time (s)": ("symbolic_plan_time", 4, False), "set IoU": ("iou_set", 2, False)}
    # the set IoU row is labelled "set IoU" or "set IoU (what it compares)"
    rows["set IoU"] = next(cells for label, cells in rows.items() if label.startswith("set IoU"))
    for mode in modes:
        ours = expected_cells(records, mode, reference)
        column = header.index(mode)
        for label, cell in ours.items():
            assert rows[label][column] == cell, (mode, label, rows[label][column], cell)
            key, digits, percent = keys[label]
            stat = summary["modes"][mode][key]
            if isinstance(stat, dict):
                assert (f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f} (n={stat['n']})"
                        if stat["mean"] is not None else "–") == cell
            else:
                assert f"{100 * stat:.1f} %" == cell
            if mode in paper:
                assert rows[label][header.index(f"paper {mode}")] == _paper_cell(paper[mode].get(key), digits, percent)


def color_mask(png: Path, color: str, alpha: float = 1.0, tol: int = 12) -> np.ndarray:
    """``bool [H, W]``: the pixels of ``png`` within ``tol`` (per channel) of the named colour drawn with
    opacity ``alpha`` on white."""
    with Image.open(png) as image:
        rgb = np.asarray(image.convert("RGB"), dtype=float)
    target = alpha * np.asarray(RGB[color], float) + (1.0 - alpha) * 255.0
    return np.all(np.abs(rgb - target) <= tol, axis=-1)


def check_paths_figure_shows_the_robot(of_segment: dict[str, dict], modes: list[str], colors: dict[str, str],
                                       tmp: Path) -> None:
    """``figure_paths`` of the segment, and again with every robot path mirrored (``x -> -x``): each mode's
    colour is on the image, and the pixels that change move to the side the mirrored path went to."""
    from lgpjax.eval.report import figure_paths

    mirrored = {m: {**r, "robot_path": [[-x, y] for x, y in r["robot_path"]]} for m, r in of_segment.items()}
    figure_paths(of_segment, modes, tmp / "paths.png")
    figure_paths(mirrored, modes, tmp / "mirrored.png")
    for mode in of_segment:
        a, b = color_mask(tmp / "paths.png", colors[mode]), color_mask(tmp / "mirrored.png", colors[mode])
        assert a.shape == b.shape
        only_a, only_b = a & ~b, b & ~a
        assert only_a.sum() > 50 and only_b.sum() > 50, (mode, int(only_a.sum()), int(only_b.sum()))
        mean_x = float(np.mean(np.asarray(of_segment[mode]["robot_path"], float)[:, 0]))
        cols_a = np.nonzero(only_a)[1].mean()
        cols_b = np.nonzero(only_b)[1].mean()
        assert (cols_a > cols_b) == (mean_x > 0), (mode, mean_x, cols_a, cols_b)
