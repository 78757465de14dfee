"""``lgpjax eval``: single planning and Dynamic LGP on every selected segment, the paper's table."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "eval",
        help="Experiment A: single planning and Dynamic LGP on all set-table segments, table, figures, animation",
        description=(
            "Run every planning mode of the config (single planning and Dynamic LGP by default) on every "
            "selected set-table segment (63 with the default synthetic data, generated on first use), all "
            "segments of a mode in lockstep with batched NLP ranking and solving. One JSON line per segment and "
            "mode is appended to DIR/segments.jsonl as each run finishes; DIR/summary.json holds the paper's "
            "table, DIR/report.md puts it beside the paper's numbers with figures and an animation."
        ),
    )
    parser.add_argument("--config", type=Path, default=None,
                        help="experiment settings (YAML; e.g. configs/experiment_gt.yaml; default: built-in defaults)")
    parser.add_argument("--out", type=Path, required=True, help="output directory DIR")
    parser.add_argument("--resume", action="store_true", help="skip the runs already in DIR/segments.jsonl")
    parser.add_argument("--limit", type=int, default=None, help="only the first N segments")
    parser.add_argument("--data-dir", default=None,
                        help="MoGaze-format directory (default: the config's, $LGPJAX_DATA_DIR or the synthetic data)")
    parser.add_argument("--devices", type=int, default=None,
                        help="split every NLP batch over the first K devices (GPUs; host CPUs with "
                             "XLA_FLAGS=--xla_force_host_platform_device_count=K); default: the config's planner.nlp.devices")
    parser.add_argument("--unbatched", action="store_true", help="run one segment at a time (the batching baseline)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)
    from lgpjax.eval import viewer_cli

    viewer_cli.register(subparsers)


def run(args: argparse.Namespace) -> int:
    from lgpjax.eval.config import ExperimentConfig, load_experiment_config
    from lgpjax.eval.runner import run_experiment

    config = load_experiment_config(args.config) if args.config else ExperimentConfig()
    if args.devices is not None:
        from dataclasses import replace

        from lgpjax.lgp.nlp_calls import device_mesh

        nlp = replace(config.planner.nlp, devices=args.devices)
        device_mesh(nlp)  # more devices than the process sees: a clear error before any work
        config = replace(config, planner=replace(config.planner, nlp=nlp))
    summary = run_experiment(
        config, args.out, resume=args.resume, limit=args.limit, data_dir=args.data_dir, config_path=args.config,
        batched=not args.unbatched, progress=not args.no_progress,
    )
    print(f"{'mode':>10} {'runs':>5} {'success':>8} {'time red.':>14} {'path ratio':>14} {'replans':>12}")
    for mode, row in summary["modes"].items():
        def stat(s):
            return "-" if s["mean"] is None else f"{s['mean']:.3f}±{s['std']:.3f}"
        rate = "-" if row["success_rate"] is None else f"{100 * row['success_rate']:.1f}%"
        print(f"{mode:>10} {row['n_segments']:>5} {rate:>8} {stat(row['task_time_reduction']):>14} "
              f"{stat(row['path_ratio']):>14} {stat(row['replans']):>12}")
    print(f"wall {summary['wall_s']:.1f} s on {summary['device']}; results in {args.out}")
    if (args.out / "index.html").exists():
        print(f"every run, interactive: {args.out / 'index.html'} (open it in a browser)")
    return 0
