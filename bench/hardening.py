"""The hostile-input table of configs, records, sizes and locks, measured: exit code, first stderr line, peak RSS, seconds.

Runs every case of ``tests/test_hardening_config.py`` (the same setups) through the real
command line under ``/usr/bin/time -v``, plus two that a table row cannot set up alone:
two ``lgpjax eval`` on one ``--out`` started 2 s apart, and a resume under a 1 KiB
file-size limit. Writes a Markdown table (with the load average, as the machine may be
shared) to ``--out``.

    python bench/hardening.py --out bench/results/hardening_config.md
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import test_hardening_config as cases  # noqa: E402


def timed(argv, *, env=None, cwd=None, preexec_fn=None) -> dict:
    """``lgpjax ARGV`` under ``/usr/bin/time -v``: rc, first stderr line, peak RSS (MB), seconds."""
    full_env = dict(os.environ, **(env or {}))
    start = time.perf_counter()
    r = subprocess.run(["/usr/bin/time", "-v", sys.executable, "-m", "lgpjax", *map(str, argv)], capture_output=True,
                       text=True, env=full_env, cwd=cwd, preexec_fn=preexec_fn)
    seconds = time.perf_counter() - start
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", r.stderr)
    lines = [line for line in r.stderr.splitlines() if line.strip() and not line.startswith("\t")
             and not line.startswith("Command exited")]
    return {"rc": r.returncode, "line": lines[0] if lines else "", "lines": len(lines),
            "rss_mb": int(rss.group(1)) / 1024 if rss else float("nan"), "seconds": seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="lgpjax_hardening_"))
    data = cases.write_tiny_dataset(root / "data")
    config = root / "tiny.yaml"
    config.write_text(cases.TINY)
    run = root / "run"
    first = timed(["eval", "--config", config, "--data-dir", data, "--out", run, "--no-progress"])
    assert first["rc"] == 0, first
    world = cases.World(root, data, config, run)
    rows = []
    for case in cases.CASES:
        try:
            argv, _ = case.setup(world)
        except BaseException as skip:  # pytest.skip: a device missing here
            rows.append((case.id, None, str(skip)))
            continue
        cache = Path(tempfile.mkdtemp(prefix="cache_", dir=root))
        result = timed(argv, env={"LGPJAX_CACHE": str(cache), "LGPJAX_DATA_DIR": ""}, cwd=root)
        result["generated"] = any(cache.iterdir())
        rows.append((case.id, result, " ".join(map(str, argv)).replace(str(root), "$TMP")))

    # two evaluations of one directory, the second started 2 s after the first
    both = root / "both"
    holder = subprocess.Popen([sys.executable, "-m", "lgpjax", "eval", "--config", str(config), "--data-dir",
                               str(data), "--out", str(both), "--no-progress"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(2.0)
    second = timed(["eval", "--config", config, "--data-dir", data, "--out", both, "--no-progress"])
    _, err = holder.communicate()
    n_lines = len((both / "segments.jsonl").read_text().splitlines())
    second["note"] = f"first: exit {holder.returncode}, {n_lines} lines for 2 runs"
    rows.append(("two-evals-one-out-2s-apart", second, "eval ... --out $TMP/both (twice)"))

    import shutil

    limited = root / "ulimit"
    shutil.copytree(run, limited)
    result = timed(["eval", "--config", config, "--data-dir", data, "--out", limited, "--resume"],
                   preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (1024, resource.RLIM_INFINITY)))
    rows.append(("write-over-ulimit-f-1KiB", result, "ulimit -f 1; eval ... --resume"))

    load = os.getloadavg()
    out = [f"# Hostile configs, records, sizes, locks: measured after the fixes\n",
           f"`python bench/hardening.py --out {args.out}`; {platform.node()}, {os.cpu_count()} cores, "
           f"load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} at the end (a shared machine: seconds are "
           "wall-clock under that load). Each case is one `python -m lgpjax` process; a dataset generated before the "
           f"error would show in the 'data generated' column. The first tiny evaluation took {first['seconds']:.1f} s, "
           f"{first['rss_mb']:.0f} MB.\n",
           "| case | exit | stderr lines | first stderr line | peak RSS (MB) | seconds | data generated |",
           "|---|---|---|---|---|---|---|"]
    for name, r, note in rows:
        if r is None:
            out.append(f"| {name} | skipped | | {note} | | | |")
            continue
        line = r["line"].replace(str(root), "$TMP").replace("|", "\\|")
        extra = f" ({r['note']})" if "note" in r else ""
        out.append(f"| {name} | {r['rc']} | {r['lines']} | `{line}`{extra} | {r['rss_mb']:.0f} | {r['seconds']:.1f} | "
                   f"{'yes' if r.get('generated') else 'no'} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(out) + "\n")
    print("\n".join(out))
    shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
