"""``lgpjax eval``'s engine: every selected segment in every mode, in lockstep, with resume.

Outputs in ``DIR``:

* ``config.json``: the resolved experiment settings;
* ``segments.jsonl``: one JSON line per (segment, mode) run, appended and ``fsync``-ed
  as each run finishes (so a killed evaluation loses nothing finished; a line cut off by
  the kill is dropped on resume);
* ``summary.json``: the paper's table for every mode (:func:`lgpjax.eval.metrics.summarize`),
  the wall times per stage (summed over resumed invocations, kept in ``stages.json`` as
  each run finishes) and the device;
* ``report.md`` with ``figures/*.png`` and ``animation.gif`` (:mod:`lgpjax.eval.report`).

With ``resume`` the runs already in ``segments.jsonl`` are skipped; the settings must be
those of ``config.json`` and the data and code those of ``identity.json``
(:mod:`lgpjax.eval.identity`); without it an existing ``segments.jsonl`` with results is an
error, never overwritten. Before anything is read or generated the settings are checked
(:func:`lgpjax.eval.checks.check_experiment`) and ``DIR`` is locked
(:mod:`lgpjax.eval.lock`): a second evaluation of the same ``DIR`` is refused at once.

With ``prediction.enabled`` (Experiment B, :mod:`lgpjax.eval.prediction`) every selected
segment runs once per prediction seed (a run is identified by its segment and its seed):
the planner is told the predictor's rollout; the executor simulates ``prediction.world`` (the
prediction itself, or the recorded human). The predictions of the runs still to do are made
before the first mode runs (stage ``prediction``).
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

from lgpjax.errors import ConfigError
from lgpjax.eval.checks import check_experiment, experiment_inputs
from lgpjax.eval.config import ExperimentConfig
from lgpjax.eval.identity import IDENTITY_FILE, check_resume, data_fingerprint, require_identity, run_identity
from lgpjax.eval.lock import output_lock
from lgpjax.eval.metrics import segment_key, summarize
from lgpjax.eval.records import SEGMENTS_FILE, ResultsFileError, append_record, read_records
from lgpjax.fileio import OutputPathError, atomic_write_text, check_output_path, make_output_dir, read_json_input
from lgpjax.lgp.dynamic import ground_truth_forecaster
from lgpjax.lgp.lockstep import ShapeBucket, Timers, run_lockstep
from lgpjax.lgp.task import SegmentTask

CONFIG_FILE = "config.json"
SUMMARY_FILE = "summary.json"
TIMES_FILE = "stages.json"


def _comparable(settings: dict) -> dict:
    return {k: v for k, v in settings.items() if k != "report"}


def load_tasks(config: ExperimentConfig, data_dir: str | Path | None = None, limit: int | None = None,
               ) -> tuple[list[SegmentTask], list[int], Path]:
    """``(tasks, reference carry counts, data directory)`` of the experiment.

    The carry counts are those of every stretch of the selected tasks before the carry
    filter (the reference's IoU population). With ``prediction.enabled``: one task per
    selected segment and seed (:func:`load_runs` also gives what the predictor needs).
    """
    tasks, counts, directory, _ = load_runs(config, data_dir, limit)
    return tasks, counts, directory


def load_runs(config: ExperimentConfig, data_dir: str | Path | None = None, limit: int | None = None,
              ) -> tuple[list[SegmentTask], list[int], Path, dict[str, tuple]]:
    """:func:`load_tasks` plus, for Experiment B, ``task name -> (recording, segment, seed)``.

    ``limit`` keeps the first ``limit`` segments (each with all its seeds).
    """
    from lgpjax.data.cache import resolve_data_dir
    from lgpjax.data.loader import load_dataset
    from lgpjax.data.segments import find_dataset_segments, task_stretches
    from lgpjax.lgp.ground_truth import ground_truth_task
    from lgpjax.symbolic import load_domain

    directory = Path(resolve_data_dir(data_dir if data_dir is not None else config.data_dir, seed=config.seed))
    dataset = load_dataset(directory)
    segments = find_dataset_segments(dataset, tasks=config.tasks, min_carries=config.min_carries,
                                     max_carries=config.max_carries)
    prediction = config.prediction
    if prediction.enabled:
        from lgpjax.eval.prediction import held_out_recordings, select_segments

        segments = select_segments(segments, prediction, held_out_recordings(config, list(dataset)))
    if limit is not None:
        segments = segments[:limit]
    counts = [s.n_carries for name in dataset for s in task_stretches(dataset[name]) if s.task in config.tasks]
    if not segments:
        raise ConfigError(_nothing_selected(config, directory, counts))
    domain = load_domain(config.domain_path())
    tasks = [ground_truth_task(domain, dataset[s.recording], s, config.human, dt=config.planner.dt,
                               recording_rate_hz=config.planner.recording_rate_hz) for s in segments]
    if not prediction.enabled:
        return tasks, counts, directory, {}
    from lgpjax.eval.prediction import run_task

    runs, sources = [], {}
    for task, segment in zip(tasks, segments):
        for seed in prediction.seeds:
            run = run_task(task, seed)
            runs.append(run)
            sources[run.name] = (dataset[segment.recording], segment, seed)
    return runs, [], directory, sources


def device_description() -> str:
    """JAX's default device and the host CPU."""
    import jax

    devices = jax.devices()
    return f"{devices[0].platform}: {devices[0].device_kind} x{len(devices)} (host {platform.machine()}, {os.cpu_count()} cores)"


def run_experiment(config: ExperimentConfig, out_dir: str | Path, **options) -> dict:
    """Check ``config``, lock ``out_dir`` and run the experiment into it; returns the summary.

    The settings are checked (:func:`lgpjax.eval.checks.check_experiment`) and the output
    path against every input (config file, data directory, domain, predictor files) before
    anything is read or generated; then ``out_dir`` is locked for the whole run
    (:func:`lgpjax.eval.lock.output_lock`). ``options`` are those of :func:`_run_experiment`.
    """
    limit = options.get("limit")
    if limit is not None and limit < 1:
        raise ConfigError(f"--limit must be >= 1, got {limit}")
    config_path = options.get("config_path")
    check_experiment(config, source=str(config_path) if config_path else "config")
    out = Path(out_dir)
    data = _data_input(config, options.get("data_dir")) if options.get("tasks") is None else None
    check_output_path(out, inputs=[config_path, data, *experiment_inputs(config)], kind="dir", flag="--out")
    with output_lock(out):
        return _run_experiment(config, out, **options)


def _run_experiment(
    config: ExperimentConfig,
    out_dir: str | Path,
    *,
    resume: bool = False,
    limit: int | None = None,
    data_dir: str | Path | None = None,
    config_path: str | Path | None = None,
    batched: bool = True,
    progress: bool = True,
    write_report: bool = True,
    log: Callable[[str], None] = print,
    timers: Timers | None = None,
    tasks: list[SegmentTask] | None = None,
    sources: dict[str, tuple] | None = None,
    model=None,
) -> dict:
    """Run the experiment into ``out_dir`` (module docstring); returns the summary.

    Args:
      config: the settings.
      out_dir: the output directory.
      resume: skip the runs already in ``segments.jsonl``.
      limit: only the first ``limit`` selected segments.
      data_dir: overrides ``config.data_dir``.
      config_path: the YAML file the settings came from (never overwritten).
      batched: all segments of a mode in lockstep (True) or one segment at a time.
      progress: show a progress bar.
      write_report: write ``report.md``, figures and the animation.
      log: one-line messages.
      timers: stage timers to add to (a fresh one otherwise).
      tasks: the tasks to run instead of the config's segments (scripted scenarios); the
        IoU population is then their object counts.
      sources: with ``tasks`` and ``prediction.enabled``: task name -> ``(recording,
        segment, seed)`` of the predictor's rollout (:func:`load_runs`).
      model: the trained predictor (default: :func:`lgpjax.eval.prediction.load_model`).
    """
    out = Path(out_dir)
    results = out / SEGMENTS_FILE
    settings = json.loads(json.dumps(config.to_json()))  # tuples as lists, as config.json holds them
    if results.is_dir():
        raise ResultsFileError(f"--out {out}: {results} is a directory, not a results file; move it away "
                               "or choose another directory")
    has_results = results.exists() and results.stat().st_size > 0
    if has_results and not resume:
        raise OutputPathError(f"--out {out}: {results} already holds results; pass --resume to continue them "
                              "or choose another directory")
    previous = out / CONFIG_FILE
    if resume and has_results:  # results without settings or identity: nothing to check them against
        require_identity(out, previous, out / IDENTITY_FILE)
    if resume and previous.exists():
        old = read_json_input(previous, what="settings file")
        if _comparable(old) != _comparable(settings):
            changed = sorted(k for k in set(old) | set(settings) if k != "report" and old.get(k) != settings.get(k))
            raise ConfigError(f"--resume {out}: the settings differ from {previous} (changed: {', '.join(changed)}); "
                              "use the same config or another --out")
    timers = timers or Timers()
    previous_times = _previous_times(out / TIMES_FILE, resume)
    kept = read_records(results) if resume else []  # checked before the data is read: a bad line costs nothing
    wall_start = time.perf_counter()
    with timers.stage("data"):
        if tasks is None:
            from lgpjax.data.cache import resolve_data_dir

            directory = Path(resolve_data_dir(data_dir if data_dir is not None else config.data_dir, seed=config.seed))
            identity = run_identity(data_fingerprint(directory), _predictor_settings(config))
        else:
            identity = run_identity(_given_tasks_fingerprint(tasks), _predictor_settings(config))
        if resume and (out / IDENTITY_FILE).exists():
            check_resume(out, out / IDENTITY_FILE, identity)
        if tasks is None:
            tasks, counts, directory, sources = load_runs(config, directory, limit)
        else:
            tasks = list(tasks)[:limit] if limit is not None else list(tasks)
            counts, directory = [len(t.objects) for t in tasks], Path("<given tasks>")
            if config.prediction.enabled:
                counts = []
                missing = [t.name for t in tasks if t.name not in (sources or {})]
                if missing:
                    raise ConfigError(f"prediction.enabled: no predictor input (recording, segment, seed) for "
                                      f"the tasks {missing[:3]}")
    make_output_dir(out)
    atomic_write_text(previous, json.dumps(settings, indent=1) + "\n")
    atomic_write_text(out / IDENTITY_FILE, json.dumps(identity, indent=1) + "\n")
    done = {(segment_key(r), r["mode"]) for r in kept}
    log(f"data: {directory} ({len(tasks)} {'runs' if config.prediction.enabled else 'segments'}); modes: "
        f"{', '.join(m.name for m in config.modes)}; {len(done)} runs already in {results}")
    total = sum(1 for m in config.modes for t in tasks if (_task_key(t), m.name) not in done)
    forecaster, extend = ground_truth_forecaster, None
    if config.prediction.enabled and total:
        tasks, forecaster, extend = _predicted_humans(config, tasks, done, sources, model, timers, log)
    bar = _progress(total, progress)
    shared = ShapeBucket()  # one padded NLP shape for every mode and group: the solver compiles once for all
    try:
        for mode in config.modes:
            pending = [t for t in tasks if (_task_key(t), mode.name) not in done]
            if not pending:
                continue

            def finished(record: dict) -> None:
                if extend is not None:
                    record.update(extend(record))
                append_record(results, record)
                _write_times(out / TIMES_FILE, previous_times, time.perf_counter() - wall_start, timers)
                bar.update(1)
                bar.set_postfix_str(f"{mode.name} {record['task']} {'ok' if record['success'] else 'failed'}")

            groups = [pending] if batched else [[t] for t in pending]
            for group in groups:
                run_lockstep(group, mode, config.planner, config.executor, forecaster=forecaster, on_finish=finished,
                             timers=timers, bucket=shared)
    finally:
        bar.close()
    keys = {_task_key(t) for t in tasks}
    records = [r for r in read_records(results) if segment_key(r) in keys]
    wall = time.perf_counter() - wall_start
    totals = _write_times(out / TIMES_FILE, previous_times, wall, timers)
    summary = {
        "name": config.name,
        "n_segments": len({k[:-1] if "run_seed" in t.segment else k for t in tasks for k in [_task_key(t)]}),
        "n_runs": len(keys),
        "prediction": config.prediction.enabled,
        "prediction_split": _split(config, tasks),
        "modes": summarize(records, [m.name for m in config.modes], config.reference_mode,
                           reference_carry_counts=counts, carries_kept=config.human.carries_kept),
        "wall_s": totals["wall_s"],
        "stages": totals["stages"],
        "invocations": totals["invocations"],
        "this_invocation": {"wall_s": wall, "stages": timers.to_json()},
        "device": device_description(),
        "batched": batched,
        "data_dir": str(directory),
        "limit": limit,
    }
    atomic_write_text(out / SUMMARY_FILE, json.dumps(summary, indent=1) + "\n")
    if write_report:
        from lgpjax.eval.report import write_report as write

        with timers.stage("bookkeeping"):
            write(out, records, summary, config)
    return summary


def _previous_times(path: Path, resume: bool) -> dict | None:
    """The stage times of earlier invocations (``stages.json``) when resuming."""
    if not (resume and path.exists()):
        return None
    old = read_json_input(path, what="stage-times record")
    stages = old.get("stages")
    if (not isinstance(stages, dict) or not isinstance(stages.get("seconds"), dict)
            or not isinstance(old.get("wall_s"), (int, float)) or isinstance(old.get("wall_s"), bool)
            or not all(isinstance(v, (int, float)) for v in stages["seconds"].values())
            or not all(isinstance(v, (int, float)) for k, v in stages.items() if k != "seconds")
            or not isinstance(old.get("invocations", 1), int)):
        raise ResultsFileError(f"{path}: not a stage-times record; remove it to start the sums anew")
    return old


def _write_times(path: Path, previous: dict | None, wall: float, timers: Timers) -> dict:
    """Write and return the wall and stage times of this invocation plus ``previous`` ones."""
    now = {"wall_s": wall, "stages": timers.to_json(), "invocations": 1}
    if previous is not None:
        seconds = {k: previous["stages"]["seconds"].get(k, 0.0) + v for k, v in now["stages"]["seconds"].items()}
        calls = {k: previous["stages"].get(k, 0) + v for k, v in now["stages"].items() if k != "seconds"}
        now = {"wall_s": previous["wall_s"] + wall, "stages": {"seconds": seconds, **calls},
               "invocations": previous.get("invocations", 1) + 1}
    atomic_write_text(path, json.dumps(now, indent=1) + "\n")
    return now


def _data_input(config: ExperimentConfig, data_dir: str | Path | None) -> Path:
    """The data directory the run will read (without generating it)."""
    from lgpjax.data.cache import DATA_DIR_ENV, default_dataset_dir

    chosen = data_dir if data_dir is not None else config.data_dir
    if chosen is None:
        chosen = os.environ.get(DATA_DIR_ENV) or default_dataset_dir(config.seed)
    return Path(chosen)


def _nothing_selected(config: ExperimentConfig, directory: Path, counts: list[int]) -> str:
    """Why no segment of ``directory`` was selected (for the error)."""
    tasks = ", ".join(config.tasks)
    if not counts:
        return f"no segment selected: {directory} has no stretch of the tasks {tasks}"
    if config.prediction.enabled:
        return (f"no segment selected: prediction.segments {config.prediction.segments!r} chose none of the "
                f"segments of {directory}")
    return (f"no segment selected: none of the {len(counts)} stretches of {tasks} in {directory} has "
            f"{config.min_carries} to {config.max_carries} carries (they have {min(counts)} to {max(counts)})")


def _predictor_settings(config: ExperimentConfig) -> dict | None:
    """The predictor's resolved settings with ``prediction.enabled`` (else None)."""
    if not config.prediction.enabled:
        return None
    from predict.config import load_predict_config

    path = config.prediction.model_config
    return load_predict_config(Path(path) if path else None).to_json()


def _given_tasks_fingerprint(tasks) -> dict:
    """The data fingerprint of tasks given in code: their names (there is no data directory)."""
    import hashlib

    names = sorted(t.name for t in tasks)
    return {"dir": "<given tasks>", "files": len(names), "bytes": 0,
            "sha256": hashlib.sha256("\n".join(names).encode()).hexdigest()}


def _task_key(task: SegmentTask) -> tuple:
    """The key of ``task``'s records (:func:`lgpjax.eval.metrics.segment_key`)."""
    return segment_key({"segment": task.segment or {"name": task.name}, "task": task.name})


def _predicted_humans(config: ExperimentConfig, tasks: list[SegmentTask], done: set, sources: dict[str, tuple] | None,
                      model, timers: Timers, log: Callable[[str], None]):
    """``(tasks, forecaster, record extension)`` of Experiment B: the prediction of every run still to do
    (:func:`lgpjax.eval.prediction.prepare_runs`; with ``world: prediction`` the tasks' humans become it)."""
    from lgpjax.eval.prediction import PREDICTION_STAGE, prepare_runs

    pending = [t for t in tasks if any((_task_key(t), m.name) not in done for m in config.modes)]
    timers.seconds.setdefault(PREDICTION_STAGE, 0.0)
    with timers.stage(PREDICTION_STAGE):
        tasks, forecaster, extend = prepare_runs(config, tasks, pending, sources, model, log)
    log(f"predicted the human of {len(pending)} runs in {timers.seconds[PREDICTION_STAGE]:.1f} s "
        f"(world: {config.prediction.world})")
    return tasks, forecaster, extend


def _split(config: ExperimentConfig, tasks: list[SegmentTask]) -> dict | None:
    if not config.prediction.enabled:
        return None
    from lgpjax.eval.prediction import split_summary

    return split_summary(config, tasks)


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, show: bool):
    if not show:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit="run", dynamic_ncols=True)
