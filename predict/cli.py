"""``lgpjax predict train|eval|rollout``: the human-motion predictor from the command line.

Every subcommand checks, before any work, the files it will write with
:func:`lgpjax.fileio.check_output_path` against every file it reads (the config, the dataset's
files, the model in the working directory), and reads checkpoints and ``policy.json`` with the
one checked reader of each (:func:`predict.checkpoint.load_checkpoint`,
:func:`predict.policy.read_policy_file`): bad input is one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, default=None,
                        help="YAML settings (predict.config.PredictConfig, e.g. configs/predict/default.yaml); "
                             "default: the built-in defaults (= configs/predict/default.yaml)")
    parser.add_argument("--data-dir", default=None,
                        help="MoGaze-format directory (default: the config's, $LGPJAX_DATA_DIR or the synthetic dataset)")
    parser.add_argument("--workdir", default=None,
                        help="checkpoints and reports (default: the config's, else <cache>/predict/<name>)")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``predict train|eval|rollout``."""
    parser = subparsers.add_parser(
        "predict", help="human-motion prediction: MaxEnt IRL task policy and goal-conditioned motion GRUs",
        description="Train and evaluate the human-motion predictor (task policy by MaxEnt IRL, goal-conditioned "
                    "GRU encoder-decoders for hand and pelvis goals) and predict whole tasks.",
    )
    sub = parser.add_subparsers(dest="predict_command", metavar="SUBCOMMAND")

    train = sub.add_parser("train", help="train the policy and the four networks (resumes checkpoints)",
                           description="Read the dataset once; evaluate the MaxEnt IRL policy leave-one-participant-out "
                                       "and fit it on all demonstrations; train the hand-goal, pelvis-goal and the two "
                                       "unconditioned networks (progress bars, seeded, checkpoints resumed).")
    _common(train)
    train.add_argument("--restart", action="store_true", help="ignore existing checkpoints and train from scratch")
    train.add_argument("--steps", type=int, default=None, help="override train.steps")
    train.add_argument("--seed", type=int, default=None, help="override train.seed")
    train.add_argument("--network", action="append", default=None,
                       help="train only this network (repeatable): hand_goal, hand_nogoal, pelvis_goal, pelvis_nogoal")
    train.add_argument("--no-progress", action="store_true", help="no progress bars")
    train.set_defaults(func=_train)

    ev = sub.add_parser("eval", help="joint-angle and base-position errors beside the paper's numbers",
                        description="Errors of the goal-conditioned, unconditioned and zero-velocity predictions on "
                                    "the held-out participants' windows, at 0.1 / 0.5 / 1 s and averaged, beside the "
                                    "paper's 7.99 vs 10.14 (joint angle) and 3.84 vs 12.56 (base position).")
    _common(ev)
    ev.add_argument("--json", action="store_true", help="print the JSON report instead of the table")
    ev.add_argument("--no-progress", action="store_true", help="no progress bars")
    ev.set_defaults(func=_eval)

    ro = sub.add_parser("rollout", help="predict a whole task segment (forecast JSON and a plot)",
                        description="Long-term prediction of one selected segment: policy plan, goals, chained "
                                    "network predictions; writes the forecasts (one per seed) as JSON and a PNG of "
                                    "predicted against recorded pelvis paths.")
    _common(ro)
    ro.add_argument("--recording", required=True, help="recording name (p1_1)")
    ro.add_argument("--segment", type=int, required=True,
                    help="index of the recording's selected segment (as listed by `lgpjax data segments`)")
    ro.add_argument("--out", type=Path, required=True, help="JSON output file")
    ro.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    ro.add_argument("--runs", type=int, default=1, help="stochastic runs with seeds seed .. seed + runs - 1")
    ro.add_argument("--plot", type=Path, default=None, help="PNG of the pelvis paths (default: OUT with .png)")
    ro.set_defaults(func=_rollout)
    bl = sub.add_parser("baselines", help="the long-term predictor against baselines on the held-out participants",
                        description="Constant velocity, straight walks to the nearest remaining object, the "
                                    "unconditioned pelvis network and the goal-conditioned hierarchy, predicting from "
                                    "moments every --every seconds of the held-out participants' task segments: pelvis "
                                    "error, objects right and order accuracy at 1 s, 3 s, 10 s and the whole task "
                                    "(predict.baselines).")
    _common(bl)
    bl.add_argument("--out", type=Path, required=True,
                    help="output directory: predict_baselines.json, predict_baselines.md, predict_baselines.png")
    bl.add_argument("--every", type=float, default=5.0, help="seconds between prediction moments (default 5)")
    bl.add_argument("--seeds", type=int, default=2, help="seeds of the hierarchy per moment (default 2)")
    bl.add_argument("--max-segments", type=int, default=None, help="at most this many held-out segments")
    bl.add_argument("--participants", default=None,
                    help="comma-separated participants whose segments to predict instead of the held-out ones "
                         "(a training participant, p6, validates settings without looking at the held-out one)")
    bl.add_argument("--methods", default=None,
                    help="comma-separated subset of constant_velocity, nearest_object, unconditioned, "
                         "goal_conditioned_one_plan, goal_conditioned (default: all)")
    bl.set_defaults(func=_baselines)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


def enable_compilation_cache() -> None:
    """Keep JAX's compiled programs in ``<cache>/jax_compilation_cache`` (``LGPJAX_CACHE`` decides <cache>).

    The train step differentiates through MuJoCo MJX, whose compilation takes about a minute on two
    CPU cores; with the persistent cache a second ``predict`` command reuses it.
    """
    import jax

    from lgpjax.paths import cache_dir

    jax.config.update("jax_compilation_cache_dir", str(cache_dir() / "jax_compilation_cache"))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 2.0)


def _config(args):
    from lgpjax.errors import ConfigError
    from predict.config import load_predict_config

    config = load_predict_config(args.config)
    changes = {}
    if args.data_dir is not None:
        changes["data_dir"] = args.data_dir
    if args.workdir is not None:
        changes["workdir"] = args.workdir
    train = {}
    for flag, key in (("steps", "steps"), ("seed", "seed")):
        value = getattr(args, flag, None)
        if value is not None:
            train[key] = value
    try:
        if train:
            changes["train"] = dataclasses.replace(config.train, **train)
        return dataclasses.replace(config, **changes) if changes else config
    except ConfigError as error:
        raise ConfigError(f"command line: {error}") from None


def _train(args) -> int:
    from predict.pipeline import train_all

    config = _config(args)
    enable_compilation_cache()
    report = train_all(config, restart=args.restart, progress=not args.no_progress,
                       networks=tuple(args.network) if args.network else None, inputs=[args.config])
    print(f"trained in {report['seconds']['total']:.1f} s; checkpoints and reports in {report['workdir']}")
    return 0


def _eval(args) -> int:
    from predict.evaluate import format_report
    from predict.pipeline import evaluate_all

    config = _config(args)
    enable_compilation_cache()
    report = evaluate_all(config, progress=not args.no_progress, log=lambda s: None, inputs=[args.config])
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        print(format_report(report))
        print(f"test recordings: {', '.join(report['test_recordings'])}; report: "
              f"{config.resolved_workdir() / 'eval_report.json'}")
    return 0


def _model_files(config) -> list[Path]:
    """The files of the model in ``config``'s working directory (inputs of rollout and baselines)."""
    from predict.identity import IDENTITY_FILE, MODEL_FILES

    workdir = config.resolved_workdir()
    return [workdir / name for name in (*MODEL_FILES, IDENTITY_FILE, "train_report.json", "eval_report.json")]


def _rollout_outputs(args, config, inputs: list) -> tuple[Path, Path]:
    """``(out, plot)`` checked against ``inputs`` and the model's files (and against each other)."""
    from lgpjax.errors import ConfigError
    from lgpjax.fileio import check_output_path

    inputs = [*inputs, *_model_files(config)]
    out = check_output_path(args.out, inputs=inputs, flag="--out")
    plot = args.plot if args.plot is not None else args.out.with_suffix(".png")
    check_output_path(plot, inputs=inputs, flag="--plot")
    if out.resolve() == plot.resolve() or (out.exists() and plot.exists() and out.samefile(plot)):
        raise ConfigError(f"--plot {plot}: is the --out file too; give --out a .json name or another --plot")
    return out, plot


def _rollout(args) -> int:
    from lgpjax.data.cache import resolve_data_dir
    from lgpjax.data.loader import dataset_files, load_dataset
    from lgpjax.data.scene_from_data import scene_from_recording
    from lgpjax.data.segments import find_segments
    from lgpjax.errors import ConfigError
    from lgpjax.fileio import MAX_SEED, atomic_write_json, check_seed
    from predict.errors import PredictError
    from predict.plot import plot_prediction
    from predict.rollout import ModelBundle, predict_forecast

    if args.runs < 1:
        raise ConfigError(f"--runs must be >= 1, got {args.runs}")
    check_seed(args.seed)
    if args.seed + args.runs - 1 > MAX_SEED:
        raise ConfigError(f"--seed {args.seed} with --runs {args.runs} passes the largest seed 2^63-1")
    config = _config(args)
    _rollout_outputs(args, config, [args.config])  # before the default dataset may be generated
    directory = resolve_data_dir(config.data_dir)
    out, plot = _rollout_outputs(args, config, [args.config, *dataset_files(directory)])
    enable_compilation_cache()
    bundle = ModelBundle.load(config)
    dataset = load_dataset(directory)
    if args.recording not in dataset:
        raise PredictError(f"{directory}: no recording {args.recording!r} (recordings: {', '.join(dataset)})")
    recording = dataset[args.recording]
    segments = find_segments(recording)
    if not 0 <= args.segment < len(segments):
        raise PredictError(f"{directory}: recording {args.recording} has {len(segments)} selected segments, "
                           f"--segment {args.segment} is out of range")
    segment = segments[args.segment]
    scene = scene_from_recording(recording, segment.start)
    runs = []
    details = []
    for seed in range(args.seed, args.seed + args.runs):
        forecast, detail = predict_forecast(bundle, recording, segment, seed, scene=scene)
        runs.append({"forecast": forecast.to_json(), "prediction": detail.to_json()})
        details.append(detail)
        print(f"seed {seed}: {forecast.n_steps} steps ({forecast.n_steps * forecast.dt:.1f} s, recorded "
              f"{segment.duration_s:.1f} s); plan {len(detail.actions)} actions "
              f"{'solves' if detail.solved else 'does not solve'} the task; carries "
              + ", ".join(f"{c.obj} {c.start}-{c.end}" for c in forecast.carries))
    atomic_write_json(out, {"segment": segment.to_json(), "runs": runs})
    plot_prediction(recording, segment, scene, details, plot)
    print(f"forecasts: {out}; plot: {plot}")
    return 0


def _baselines(args) -> int:
    import shlex
    import sys

    from lgpjax.data.cache import resolve_data_dir
    from lgpjax.data.loader import dataset_files, load_dataset
    from lgpjax.errors import ConfigError
    from lgpjax.fileio import atomic_write_text, check_output_path, make_output_dir
    from predict.pipeline import check_outputs
    from predict.baselines import METHODS, BaselineSettings, compare, figure, format_table
    from predict.data import split_participants
    from predict.rollout import ModelBundle

    if (args.seeds < 1 or not 0 < args.every < float("inf")
            or (args.max_segments is not None and args.max_segments < 1)):
        raise ConfigError("--seeds and --max-segments must be >= 1 and --every a finite number > 0")
    config = _config(args)
    check_output_path(args.out, kind="dir", flag="--out")
    outputs = [args.out / f"predict_baselines.{ext}" for ext in ("json", "md", "png")]
    check_outputs(outputs, [args.config, *_model_files(config)], flag="--out")  # before data may be generated
    enable_compilation_cache()
    directory = resolve_data_dir(config.data_dir)
    check_outputs(outputs, [args.config, *_model_files(config), *dataset_files(directory)], flag="--out")
    dataset = load_dataset(directory)
    train, test = split_participants(tuple(dataset), config.windows)
    if args.participants is not None:
        wanted = [p for p in args.participants.split(",") if p]
        known = sorted({n.split("_")[0] for n in dataset}, key=lambda p: (len(p), p))
        unknown = [p for p in wanted if p not in known]
        if not wanted or unknown:
            raise ConfigError(f"--participants: {', '.join(unknown) or 'none given'} not in the dataset "
                              f"(participants: {', '.join(known)})")
        test = [n for n in dataset if n.split("_")[0] in wanted]
    role = "held-out" if set(test).isdisjoint(train) else "validation (training participants)"
    bundle = ModelBundle.load(config)
    methods = tuple(args.methods.split(",")) if args.methods else METHODS
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ConfigError(f"--methods: unknown {', '.join(unknown)}; known: {', '.join(METHODS)}")
    settings = BaselineSettings(every_s=args.every, seeds=tuple(range(args.seeds)), max_segments=args.max_segments)
    report = compare(bundle, dataset, test, settings, log=lambda s: print(s, file=sys.stderr), methods=methods)
    report["command"] = "lgpjax predict " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    report["data_dir"] = str(directory)
    report["role"] = role
    make_output_dir(args.out)
    atomic_write_text(args.out / "predict_baselines.json", json.dumps(report, indent=1) + "\n")
    table = format_table(report)
    atomic_write_text(args.out / "predict_baselines.md",
                      f"# Long-term prediction against baselines\n\n`{report['command']}`; {role} recordings "
                      f"{', '.join(report['test_recordings'])}; {report['moments']} prediction moments "
                      f"(every {args.every:g} s of {len(report['segments'])} segments), {args.seeds} seeds of the "
                      f"hierarchy each.\n\n{table}\n")
    figure(report, args.out / "predict_baselines.png")
    print(table)
    print(f"report: {args.out / 'predict_baselines.json'}; figure: {args.out / 'predict_baselines.png'}")
    return 0
