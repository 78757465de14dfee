"""``lgpjax demo``: the end-to-end run on the default data."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="end-to-end run on the default data: segments, skeletons, ranking, batched NLP solves",
        description=(
            "For every set-table segment of the dataset (63 with the default synthetic data, generated "
            "on first use): build the symbolic problem, count all tie-shortest skeletons, rank the first "
            "--max-skeletons of each by the cost of their straight initial path in one batched call, "
            "and solve the best-ranked trajectory NLP of every segment in one batched JAX call."
        ),
    )
    parser.add_argument("data_dir", nargs="?", default=None,
                        help="MoGaze-format directory (default: $LGPJAX_DATA_DIR or the cached synthetic dataset)")
    parser.add_argument("--config", type=Path, default=None,
                        help="YAML settings (keys of DemoConfig, e.g. configs/demo.yaml); flags override them")
    parser.add_argument("--max-skeletons", type=int, default=None, help="skeletons ranked per segment (default 32)")
    parser.add_argument("--limit", type=int, default=None, help="only the first N segments")
    parser.add_argument("--seed", type=int, default=None, help="seed of the default synthetic dataset (default 0)")
    parser.add_argument("--out", type=Path, default=Path("out/demo.json"),
                        help="JSON report (default out/demo.json; checked before the run, written atomically)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from lgpjax.config import load_config
    from lgpjax.lgp.demo import DemoConfig, run_demo, write_report

    from lgpjax.fileio import check_output_path
    from lgpjax.lgp.demo import report_inputs

    config = load_config(args.config, DemoConfig) if args.config else DemoConfig()
    overrides = {k: getattr(args, k) for k in ("max_skeletons", "limit", "seed") if getattr(args, k) is not None}
    config = replace(config, **overrides)
    # before any work: --out must be writable and none of the files the run reads
    check_output_path(args.out, inputs=report_inputs(args.data_dir, args.config, config.seed))
    report = run_demo(args.data_dir, config)
    print(f"{'segment':>16} {'objs':>4} {'len':>4} {'count':>6} {'status':>10} {'cost':>9} {'viol':>8} {'path m':>7}")
    for row in report["segments"]:
        seg = row["segment"]
        print(f"{seg['recording'] + ':' + str(seg['start']):>16} {len(seg['objects']):>4} {row['length']:>4} "
              f"{row['count']:>6} {row['status']:>10} {row['cost']:>9.1f} {row['max_violation']:>8.1e} "
              f"{row['path_length_m']:>7.2f}")
    t = report["timings_s"]
    print(f"{report['n_feasible']}/{report['n_segments']} segments feasible; symbolic {t['symbolic']:.2f} s, "
          f"ranking {t['ranking']:.2f} s, solve {t['solve']:.2f} s")
    write_report(report, args.out)
    print(f"report: {args.out}")
    return 0
