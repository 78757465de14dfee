"""``lgpjax data``: generate, list segments of, inspect and plot MoGaze-format datasets.

Every command taking a dataset accepts it as the positional ``DIR`` or ``--data-dir DIR``;
without either, ``$LGPJAX_DATA_DIR``, else the default synthetic dataset (generated into the
cache on first use, see ``lgpjax.data.cache``). Heavy imports happen inside the handlers.
"""

from __future__ import annotations

import argparse
import json
import sys


def _add_dir(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", nargs="?", metavar="DIR",
                        help="MoGaze directory (default: $LGPJAX_DATA_DIR, else the cached synthetic dataset)")
    parser.add_argument("--data-dir", dest="data_dir", metavar="DIR", help="same as the positional DIR")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the default synthetic dataset when no directory is given (default 0)")


def _data_dir(args) -> "Path":  # noqa: F821
    from lgpjax.data.cache import resolve_data_dir
    from lgpjax.errors import ConfigError
    from lgpjax.fileio import check_seed

    if args.directory and args.data_dir and args.directory != args.data_dir:
        raise ConfigError(f"two data directories given: {args.directory} and --data-dir {args.data_dir}")
    check_seed(args.seed)
    return resolve_data_dir(args.directory or args.data_dir, seed=args.seed)


def register(subparsers) -> None:
    """Add ``data generate|segments|inspect|plot`` to the top-level parser."""
    data = subparsers.add_parser(
        "data", help="MoGaze-format data: generate, segments, inspect, plot",
        description="MoGaze-format data: generate the seeded synthetic dataset, list the set-table "
        "segments, inspect recordings, plot a recording.",
    )
    data.set_defaults(func=lambda args: (data.print_help(), 2)[1])
    sub = data.add_subparsers(dest="data_command", metavar="SUBCOMMAND")

    gen = sub.add_parser(
        "generate", help="write the seeded synthetic MoGaze-format dataset",
        description="Write a complete MoGaze-format dataset (human, object, segmentation, gaze and "
        "instruction files plus scene.xml) generated from a seed; deterministic for a seed. The files "
        "are written into a temporary directory renamed to --out when complete.",
    )
    gen.add_argument("--out", required=True, metavar="DIR", help="output directory (new or empty)")
    gen.add_argument("--seed", type=int, default=0, help="dataset seed, 0..2^63-1 (default 0)")
    gen.add_argument("--recordings", metavar="p1_1,...", help="comma-separated subset of recordings (default all 11)")
    gen.add_argument("--workers", type=int, default=None, help="parallel processes (default: CPU count, at most 4)")
    gen.add_argument("--force", action="store_true",
                     help="replace --out if it is a dataset this generator wrote (never any other directory)")
    gen.add_argument("--json", action="store_true", help="print the summary as JSON")
    gen.set_defaults(func=_generate)

    seg = sub.add_parser(
        "segments", help="list the segments passing the paper's selection rules",
        description="List the task segments that pass the paper's rules (set_table_2 or set_table_3 "
        "with 4 to 7 carried objects), as 120 Hz frames with an inclusive end.",
    )
    _add_dir(seg)
    seg.add_argument("--json", action="store_true",
                     help='JSON list of {"recording", "start", "end", "task", "objects", "n_carries"}')
    seg.add_argument("--prediction", action="store_true", help="only the fixed 8 of the prediction experiment")
    seg.add_argument("--all", action="store_true", help="every task stretch, not only the selected ones")
    seg.set_defaults(func=_segments)

    ins = sub.add_parser(
        "inspect", help="per-recording summary of a MoGaze directory",
        description="Per recording: frames, human columns, body names found, number of segments, and "
        "the sequence of carried objects.",
    )
    _add_dir(ins)
    ins.add_argument("--json", action="store_true", help="print JSON")
    ins.set_defaults(func=_inspect)

    plot = sub.add_parser(
        "plot", help="plot a recording (room from above, human path, objects)",
        description="Plot the room from above, the human path and where each object went, for a whole "
        "recording or one of its selected segments.",
    )
    _add_dir(plot)
    plot.add_argument("--recording", required=True, help="recording name, e.g. p1_1")
    plot.add_argument("--segment", type=int, default=None,
                      help="index of the recording's selected segment (as listed by `data segments`)")
    plot.add_argument("--out", required=True,
                      help="output image (.png; written atomically, never onto a file of the dataset)")
    plot.set_defaults(func=_plot)


def _generate(args) -> int:
    from lgpjax.data import format as fmt
    from lgpjax.data.cache import generate_atomically
    from lgpjax.data.synth.generator import default_workers
    from lgpjax.errors import ConfigError
    from lgpjax.fileio import check_output_path, check_seed

    check_seed(args.seed)
    check_output_path(args.out, kind="dir")
    recordings = None
    if args.recordings:
        recordings = [r.strip() for r in args.recordings.split(",") if r.strip()]
        unknown = [r for r in recordings if r not in fmt.RECORDINGS]
        if unknown:
            raise ConfigError(f"--recordings: unknown {unknown}; known: {','.join(fmt.RECORDINGS)}")
    workers = default_workers() if args.workers is None else args.workers
    if workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")
    summary = generate_atomically(args.out, args.seed, recordings=recordings, progress=True,
                                  workers=workers, replace=args.force)
    if summary is None:  # another process completed the same directory first
        print(f"{args.out}: completed by another process meanwhile; kept its files", file=sys.stderr)
        return 0
    if args.json:
        print(json.dumps(summary.to_json(), indent=1))
    else:
        print(f"wrote {len(summary.recordings)} recordings, {summary.minutes:.1f} min, "
              f"{summary.n_carries} pick-and-place actions, {summary.n_selected} selected segments, "
              f"{summary.bytes / 1e6:.1f} MB to {summary.directory} in {summary.seconds:.1f} s")
    return 0


def _segments(args) -> int:
    from lgpjax.data.loader import load_dataset
    from lgpjax.data.segments import find_dataset_segments, is_selected, prediction_segments, task_stretches

    directory = _data_dir(args)
    dataset = load_dataset(directory, keep=False)
    if args.all:
        segments = [s for name in dataset for s in task_stretches(dataset[name])]
        selected = [s for s in segments if is_selected(s)]
    else:
        segments = selected = find_dataset_segments(dataset)
    if args.prediction:
        segments = prediction_segments(selected)
    if args.json:
        print(json.dumps([s.to_json() for s in segments], indent=1))
        return 0
    # i = index among the recording's selected segments (what `data plot --segment` takes)
    index: dict[tuple[str, int], int] = {}
    for s in selected:
        index[(s.recording, s.start)] = sum(1 for key in index if key[0] == s.recording)
    print(f"{len(segments)} segments in {directory}")
    print(f"{'#':>3} {'rec':<6} {'i':>2} {'start':>7} {'end':>7} {'dur s':>6}  {'task':<13} n  objects")
    for k, s in enumerate(segments):
        i = index.get((s.recording, s.start), "-")
        print(f"{k:>3} {s.recording:<6} {i:>2} {s.start:>7} {s.end:>7} {s.duration_s:>6.1f}  "
              f"{s.task:<13} {s.n_carries}  {' '.join(s.objects)}")
        for note in s.notes:
            print(f"      ({s.source}: {note})")
    heuristic = sorted({s.recording for s in segments if s.source == "heuristic"})
    if heuristic:
        print(f"stretches of {', '.join(heuristic)} inferred from object moves (no task labels in the files); "
              "see lgpjax.data.segments.infer_stretches_noted for what that cannot decide")
    return 0


def _inspect(args) -> int:
    from lgpjax.data import format as fmt
    from lgpjax.data.loader import load_dataset
    from lgpjax.data.segments import carries, find_segments

    directory = _data_dir(args)
    dataset = load_dataset(directory, keep=False)
    rows = []
    for name in dataset:
        rec = dataset[name]
        carried = [c.obj for c in carries(rec)]
        rows.append({
            "name": name, "frames": rec.n_frames, "minutes": round(rec.n_frames / rec.frame_rate / 60, 3),
            "human_columns": len(rec.human_columns), "bodies": sorted(rec.objects),
            "segmentation_rows": int(len(rec.segments)), "n_carries": len(carried),
            "n_segments": len(find_segments(rec)), "gaze": rec.gaze is not None,
            "instructions": rec.tasks is not None, "tasks_source": rec.extra.get("tasks_source") or "heuristic",
            "fixed_offsets_from_template": rec.extra.get("template_fixed_keys", []),
            "fixed_offsets_ignored": rec.extra.get("ignored_fixed_keys", []), "carried": carried,
        })
    if args.json:
        print(json.dumps({"directory": str(directory), "recordings": rows}, indent=1))
        return 0
    print(f"{directory}: {len(rows)} recordings")
    for r in rows:
        print(f"{r['name']}: {r['frames']} frames ({r['minutes']:.1f} min), {r['human_columns']} human columns, "
              f"{len(r['bodies'])} bodies, {r['segmentation_rows']} segmentation rows, {r['n_carries']} carries, "
              f"{r['n_segments']} selected segments, gaze {'yes' if r['gaze'] else 'no'}, "
              f"tasks from {r['tasks_source']}")
        if r["fixed_offsets_from_template"] or r["fixed_offsets_ignored"]:
            n_keys = len(fmt.FIXED_KEYS)
            print(f"  keys_fixed: {n_keys - len(r['fixed_offsets_from_template'])} of {n_keys} joints from the file, "
                  f"{len(r['fixed_offsets_from_template'])} from the template body, "
                  f"{len(r['fixed_offsets_ignored'])} names ignored")
        print(f"  bodies: {' '.join(r['bodies'])}")
        print(f"  carried: {' '.join(r['carried'])}")
    return 0


def _plot(args) -> int:
    from pathlib import Path

    from lgpjax.data.errors import DataError
    from lgpjax.data.loader import dataset_files, list_recordings, load_recording
    from lgpjax.data.plot import plot_recording
    from lgpjax.data.segments import find_segments
    from lgpjax.fileio import check_output_path

    check_output_path(args.out)  # before the default dataset may be generated
    directory = _data_dir(args)
    check_output_path(args.out, inputs=dataset_files(directory))
    if args.recording not in list_recordings(directory):
        raise DataError(f"{directory}: no recording {args.recording!r} (have {', '.join(list_recordings(directory))})")
    rec = load_recording(directory, args.recording)
    frames = None
    if args.segment is not None:
        segments = find_segments(rec)
        if not 0 <= args.segment < len(segments):
            raise DataError(f"{directory}: recording {args.recording} has {len(segments)} selected segments, "
                            f"--segment {args.segment} is out of range")
        s = segments[args.segment]
        frames = (s.start, s.end + 1)
    plot_recording(rec, Path(args.out), frames=frames)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
