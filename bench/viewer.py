"""How long the viewer page (``lgpjax view``) takes to load, and its size, for an evaluation of N runs.

From the records of a real evaluation (``--eval DIR``, its ``segments.jsonl``), writes an
evaluation of ``--runs`` runs (default 126: 63 segments x 2 modes): the real runs, and as
many copies of them as needed, each copy a segment of its own (its segment's start moved,
its human and robot paths shifted by a few mm, so that no copy shares the pooled human
path of another: every run weighs what a real one does). Then, in headless Chromium
(the system ``chromium``, driven by Playwright, as the tests do):

* ``write_s``: ``lgpjax.eval.viewer.write_view`` (Python: records -> ``index.html``);
* ``ready_s``: from the start of navigation to ``file://.../index.html`` until the page's
  script has parsed the data and built the table (``window.lgpjaxViewer.ready``);
* ``select_s``: one click on a run until its segment is drawn;

each the median of ``--repeat`` fresh tabs, beside the same for the page of the real runs
alone and for an empty page (the browser's own overhead: the baseline). Saved with the
command line, the host and the load average in ``bench/results/viewer_load_<time>.json``.

    .venv/bin/python bench/viewer.py --eval out/evalA --runs 126
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from lgpjax.eval import viewer, viewer_data
from lgpjax.paths import REPO_ROOT


def grow(records: list[dict], n: int) -> list[dict]:
    """``n`` runs: ``records`` and shifted copies of them, each copy a segment of its own (module docstring)."""
    out = []
    copy = 0
    while len(out) < n:
        for r in records:
            if len(out) >= n:
                break
            if copy == 0:
                out.append(r)
                continue
            r = json.loads(json.dumps(r))
            shift = 0.001 * copy
            seg = r.get("segment") or {}
            if "start" in seg:
                seg["start"] = int(seg["start"]) + 1_000_000 * copy
                seg["end"] = int(seg["end"]) + 1_000_000 * copy
            else:
                r["segment"] = {"name": f"{r['task']}~{copy}"}
            r["task"] = f"{r['task']}~{copy}"
            for key in ("robot_path", "human_path"):
                r[key] = [[x + shift, y] for x, y in r.get(key) or []]
            out.append(r)
        copy += 1
    return out


def _chromium() -> str:
    for candidate in (os.environ.get("LGPJAX_CHROMIUM"), shutil.which("chromium"), "/usr/bin/chromium"):
        if candidate and Path(candidate).exists():
            return candidate
    sys.exit("bench/viewer.py: no chromium (apt-get install chromium)")


def _time_page(browser, url: str, repeat: int, select: bool) -> dict:
    ready, chosen = [], []
    for _ in range(repeat):
        context = browser.new_context(viewport={"width": 1400, "height": 1000})
        tab = context.new_page()
        errors = []
        tab.on("pageerror", lambda e: errors.append(str(e)))
        start = time.perf_counter()
        tab.goto(url)
        while not tab.evaluate("!!(window.lgpjaxViewer && window.lgpjaxViewer.ready) || !window.lgpjaxViewer && "
                               "document.readyState === 'complete' && !document.getElementById('lgpjax-data')"):
            tab.wait_for_timeout(5)
        ready.append(time.perf_counter() - start)
        if select:
            start = time.perf_counter()
            tab.click("#runs-body tr:nth-child(2)")
            tab.locator("svg.room circle.robot").first.wait_for()
            chosen.append(time.perf_counter() - start)
        if errors:
            sys.exit(f"bench/viewer.py: page error in {url}: {errors[0]}")
        context.close()
    out = {"ready_s": statistics.median(ready), "ready_all_s": ready}
    if chosen:
        out["select_s"] = statistics.median(chosen)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--eval", type=Path, required=True, help="a real evaluation directory (segments.jsonl)")
    parser.add_argument("--runs", type=int, default=126)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    real = viewer_data.read_results(args.eval)
    work = Path(tempfile.mkdtemp(prefix="lgpjax_viewer_bench_"))
    try:
        dirs = {"real": work / "real", "grown": work / "grown"}
        for name, records in (("real", real), ("grown", grow(real, args.runs))):
            dirs[name].mkdir()
            (dirs[name] / "segments.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
        sizes, writes = {}, {}
        for name, d in dirs.items():
            start = time.perf_counter()
            page = viewer.write_view(d)
            writes[name] = time.perf_counter() - start
            sizes[name] = {"runs": len(viewer_data.read_results(d)), "segments_jsonl_bytes": (d / "segments.jsonl").stat().st_size,
                           "index_html_bytes": page.stat().st_size}
        (work / "empty.html").write_text("<!DOCTYPE html><html><body></body></html>")
        load = os.getloadavg()
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=_chromium(), args=["--no-sandbox"])
            version = browser.version
            times = {"empty": _time_page(browser, (work / "empty.html").as_uri(), args.repeat, False)}
            for name, d in dirs.items():
                times[name] = _time_page(browser, (d / "index.html").as_uri(), args.repeat, True)
            browser.close()
        result = {
            "command": " ".join(["python", *sys.argv]),
            "eval": str(args.eval),
            "date": _dt.datetime.now().isoformat(timespec="seconds"),
            "host": f"{platform.machine()}, {os.cpu_count()} cores, {platform.platform()}",
            "chromium": version,
            "load_average_before": [round(x, 2) for x in load],
            "load_average_after": [round(x, 2) for x in os.getloadavg()],
            "sizes": sizes,
            "write_s": writes,
            "page": times,
            "ready_over_empty_page": times["grown"]["ready_s"] / times["empty"]["ready_s"],
            "note": ("grown: the real runs and shifted copies of them (each its own segment) up to the run count; "
                     "the machine is shared, see the load averages"),
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)
    out = args.out or REPO_ROOT / "bench" / "results" / f"viewer_load_{_dt.datetime.now():%Y%m%d-%H%M%S}.json"
    out.write_text(json.dumps(result, indent=1) + "\n")
    g, r, e = result["page"]["grown"], result["page"]["real"], result["page"]["empty"]
    print(f"{sizes['grown']['runs']} runs: index.html {sizes['grown']['index_html_bytes'] / 1e6:.2f} MB "
          f"(segments.jsonl {sizes['grown']['segments_jsonl_bytes'] / 1e6:.2f} MB), written in {writes['grown']:.2f} s; "
          f"ready {g['ready_s']:.3f} s, a run drawn {g['select_s']:.3f} s after the click")
    print(f"{sizes['real']['runs']} real runs: ready {r['ready_s']:.3f} s; empty page {e['ready_s']:.3f} s "
          f"(126-run page {result['ready_over_empty_page']:.1f}x the empty page); load average {result['load_average_before']}")
    print(f"saved {out}")


if __name__ == "__main__":
    main()
