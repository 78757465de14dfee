"""Experiment B's humans: the predictor's rollout for the planner, and the world it runs in.

Every selected segment runs once per prediction seed. The **predicted human** is
:func:`predict.rollout.predict_forecast` of the whole task from the segment start (the
recorded second before it as history, stochastic by the run's seed), cut after the end of
its ``prediction.carries_kept``-th predicted carry (null: uncut). The planner sees it shifted
to each planning moment (positions, radius and the ``human-carry`` intervals: objects it
carries in the look-ahead window count as done). ``prediction.world`` decides the world:

* ``prediction`` (the paper's Experiment B): the predicted human *is* the world: it moves
  the objects it carries (each rests where it is until the predicted grasp, follows the
  predicted pelvis while carried and rests at the predicted placement point after the
  release) and the executor checks clearance against it; the planner is told the same
  prediction. The set IoU is that of the predicted human's objects and the task's;
* ``recorded`` (a robustness test beyond the paper): the world follows the segment's
  recorded human degraded as in Experiment A (kept up to the end of its
  ``human.carries_kept``-th carry); nothing of its future reaches the planner. With
  ``prediction.observe_current`` the robot also sees the recorded human at each planning
  moment (step 0 of the forecast); with ``prediction.repredict_every = N`` the prediction is
  made again from the recorded human's observed state (:func:`predict.rollout.segment_job`:
  its last second of poses, the object it carries, the objects where they are) at every
  ``N``-th trigger, all runs' re-predictions batched in one :func:`predict.rollout.predict_many`.

The record of a run gets the prediction's fields (:meth:`PredictedHumans.record_fields`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgpjax.eval.config import ExperimentConfig, PredictionConfig
from lgpjax.geometry.forecast import CarryInterval, HumanForecast
from lgpjax.lgp.task import SegmentTask

PREDICTION_STAGE = "prediction"
"""The stage timer of the predictor's rollouts (beside lockstep's stages)."""

CARRIED_HEIGHT = 1.0
"""z (m) of an object the predicted human carries (drawing only; the symbolic state reads xy)."""


def cut_after_carries(forecast: HumanForecast, carries_kept: int | None) -> HumanForecast:
    """``forecast`` up to the end step of its ``carries_kept``-th carry (all of it when it has no more, or None).

    The carries are taken in order of their start step; 0 keeps no human at all.
    """
    if carries_kept is None or len(forecast.carries) <= carries_kept:
        return forecast
    if carries_kept == 0:
        return forecast.truncated(0)
    return forecast.truncated(forecast.carries[carries_kept - 1].end + 1)


def run_task(task: SegmentTask, seed: int) -> SegmentTask:
    """The run of ``task`` with prediction seed ``seed`` (its name and ``segment`` record carry the seed)."""
    return dataclasses.replace(task, name=f"{task.name}#seed{seed}", segment={**task.segment, "run_seed": int(seed)})


def select_segments(segments: list, config: PredictionConfig, test_recordings: Sequence[str]) -> list:
    """The segments of Experiment B from the ordered selected ``segments`` (:class:`PredictionConfig`)."""
    from lgpjax.data.segments import prediction_segments

    if config.segments == "all":
        return list(segments)
    if config.segments == "held_out":
        held = [s for s in segments if s.recording in set(test_recordings)]
        return prediction_segments(held, config.count) if len(held) > config.count else held
    return prediction_segments(segments, config.count)


def object_tracks(forecast: HumanForecast, places: dict[tuple[str, int], np.ndarray],
                  start: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``[n, 3]`` per object the predicted human carries: ``start`` until the grasp, the human's ``(x, y,
    CARRIED_HEIGHT)`` during the carry, ``places[(obj, release step)]`` after it (carries in order)."""
    n = forecast.n_steps
    tracks: dict[str, np.ndarray] = {}
    for c in forecast.carries:
        track = tracks.get(c.obj)
        if track is None:
            track = np.tile(np.asarray(start[c.obj], float), (max(n, 1), 1))
        end = min(c.end, n - 1)
        track[c.start: end + 1, :2] = forecast.positions[c.start: end + 1]
        track[c.start: end + 1, 2] = CARRIED_HEIGHT
        rest = places.get((c.obj, c.end), track[end])
        track[end + 1:] = np.asarray(rest, float)
        tracks[c.obj] = track
    return tracks


def prediction_world_task(task: SegmentTask, forecast: HumanForecast, places: dict[tuple[str, int], np.ndarray]
                          ) -> SegmentTask:
    """``task`` whose true human is ``forecast`` (``world: prediction``): it moves the task objects it carries.

    The task-time denominator stays the recorded segment's duration.
    """
    carried = [c for c in forecast.carries if c.obj in task.objects]
    forecast = dataclasses.replace(forecast, carries=tuple(carried))
    tracks = object_tracks(forecast, places, task.object_start)
    human_objects = tuple(dict.fromkeys(c.obj for c in carried))
    return dataclasses.replace(task, human=forecast, object_tracks=tracks, human_objects=human_objects)


@dataclass(frozen=True)
class PredictedRun:
    """One run's prediction.

    Attributes:
      forecast: what the planner sees from step 0 (cut after the kept carries).
      full_steps: steps of the whole predicted rollout before the cut.
      actions: the predicted symbolic plan; solved: whether it reaches the task's goal.
      seconds: wall time of the rollout (its share of the batch).
      recorded: the segment's recorded (degraded) human, for the prediction error (None: the task's human).
      repredictions: step ``t`` -> the forecast re-predicted at ``t`` (step 0 = ``t``), cut.
      places: ``(object, release step) -> (x, y, z)`` where the prediction puts its objects down.
    """

    forecast: HumanForecast
    full_steps: int
    actions: tuple[str, ...]
    solved: bool
    seconds: float
    recorded: HumanForecast | None = None
    repredictions: dict[int, HumanForecast] = dataclasses.field(default_factory=dict)
    places: dict[tuple[str, int], np.ndarray] = dataclasses.field(default_factory=dict)


class PredictedHumans:
    """The predictions of the runs, by task name: the planner's forecaster and the record fields."""

    def __init__(self, observe_current: bool = False, world: str = "recorded") -> None:
        self.runs: dict[str, PredictedRun] = {}
        self.observe_current = observe_current
        self.world = world

    def add(self, task: SegmentTask, run: PredictedRun) -> None:
        self.runs[task.name] = run

    def forecaster(self, task: SegmentTask, step: int) -> HumanForecast:
        """The prediction seen at ``step`` (step 0 = now; the human is absent after its last predicted step).

        With re-predictions: the newest one made at or before ``step``, shifted to ``step``. With
        ``observe_current`` and the actual human present at ``step``: step 0 is the actual human's
        position and it carries (interval ``0 .. 0``) what the actual human carries at ``step``.
        """
        run = self.runs[task.name]
        made, forecast = 0, run.forecast
        if run.repredictions:
            made = max((t for t in run.repredictions if t <= step), default=None)
            if made is None:
                made = 0
            else:
                forecast = run.repredictions[made]
        seen = forecast.shifted(min(step - made, forecast.n_steps))
        if not (self.observe_current and task.human.present(step)):
            return seen
        positions = np.array(seen.positions if seen.n_steps else task.human.positions[step][None], float)
        positions[0] = task.human.positions[step]
        now = tuple(CarryInterval(obj, 0, 0) for obj in sorted(task.human.carrying(step)))
        return HumanForecast(positions, seen.radius, seen.carries + now, seen.dt)

    def record_fields(self, task: SegmentTask, record: dict) -> dict:
        """The prediction's fields of ``task``'s record, and its Experiment-B set IoU.

        ``iou``: ``|P ∩ O| / |P ∪ O|`` between the objects the predicted human (as the planner was
        first told, cut as configured) carries (``P``) and the task's objects (``O``).
        ``prediction_error_m``: mean / final ``||p̂_k - p_k||`` between that prediction and the
        recorded (degraded) human over the steps where both exist.
        """
        run = self.runs[task.name]
        forecast = run.forecast
        recorded = run.recorded if run.recorded is not None else task.human
        predicted = list(dict.fromkeys(c.obj for c in forecast.carries))
        objects = set(task.objects)
        union = set(predicted) | objects
        actual_objects = list(dict.fromkeys(c.obj for c in recorded.carries))
        n = min(forecast.n_steps, recorded.n_steps)
        gap = np.linalg.norm(forecast.positions[:n] - recorded.positions[:n], axis=1) if n else np.zeros(0)
        return {
            "run_seed": int(task.segment["run_seed"]),
            "world": self.world,
            "iou": len(set(predicted) & objects) / len(union) if union else 1.0,
            "predicted_human_objects": predicted,
            "predicted_human_path": np.round(forecast.positions, 4).tolist(),
            "recorded_human_path": np.round(recorded.positions, 4).tolist(),
            "prediction": {
                "seed": int(task.segment["run_seed"]), "actions": list(run.actions), "solved": bool(run.solved),
                "n_steps": forecast.n_steps, "full_steps": run.full_steps, "seconds": run.seconds,
                "carries": [{"obj": c.obj, "start": int(c.start), "end": int(c.end)} for c in forecast.carries],
                "objects_right": sorted(set(predicted) & set(actual_objects)),
                "objects_wrong": sorted(set(predicted) - set(actual_objects)),
                "objects_missed": sorted(set(actual_objects) - set(predicted)),
                "repredictions": sorted(run.repredictions),
            },
            "prediction_error_m": {"mean": float(gap.mean()) if n else None, "final": float(gap[-1]) if n else None,
                                   "steps": int(n)},
        }


def load_model(config: ExperimentConfig, log=print):
    """The trained predictor of ``config.prediction`` (trained first when missing and allowed)."""
    from predict.rollout import load_default_model

    path = config.prediction.model_config
    log(f"prediction model: {path or 'built-in default config'}")
    return load_default_model(Path(path) if path else None, train_if_missing=config.prediction.train_if_missing,
                              progress=False)


def held_out_recordings(config: ExperimentConfig, names: Sequence[str]) -> list[str]:
    """The predictor's held-out recordings among ``names`` (its ``windows.test_participants`` rule)."""
    from predict.config import load_predict_config
    from predict.data import split_participants

    path = config.prediction.model_config
    settings = load_predict_config(Path(path) if path else None)
    return split_participants(tuple(names), settings.windows)[1]


def split_summary(config: ExperimentConfig, tasks: Sequence[SegmentTask]) -> dict:
    """Which participants the runs' segments come from and which of them the predictor was trained on."""
    from predict.config import load_predict_config

    path = config.prediction.model_config
    settings = load_predict_config(Path(path) if path else None)
    recordings = sorted({t.segment.get("recording", "") for t in tasks} - {""})
    participants = sorted({r.split("_")[0] for r in recordings})
    rule = list(settings.windows.test_participants) or ["the dataset's last participant"]
    return {"recordings": recordings, "participants": participants, "predictor_test_participants": rule,
            "segments": config.prediction.segments}


def _seed_at(seed: int, step: int) -> int:
    """The seed of a re-prediction at ``step`` of the run with seed ``seed``."""
    return int(np.random.SeedSequence([int(seed), int(step)]).generate_state(1)[0])


def repredict_steps(task: SegmentTask, period: int) -> list[int]:
    """Steps ``k period`` (``k >= 1``) at which the recorded human is present: the re-prediction moments."""
    return [t for t in range(period, task.human.n_steps, period)]


def predict_runs(model, sources: dict[str, tuple], tasks: Sequence[SegmentTask], config: PredictionConfig,
                 trigger_period: int = 10) -> PredictedHumans:
    """The prediction of every task in ``tasks`` (one batched call of the predictor for all), and with
    ``repredict_every`` every re-prediction (a second batched call); ``sources[task.name] = (recording,
    segment, seed)``."""
    from predict.rollout import predict_many, segment_job, start_job

    out = PredictedHumans(config.observe_current, config.world)
    jobs, owners = [], []
    for task in tasks:
        recording, segment, seed = sources[task.name]
        jobs.append(start_job(model, recording, segment, seed, task.scene))
        owners.append((task, 0))
    start = time.perf_counter()
    first = predict_many(model, jobs)
    share = (time.perf_counter() - start) / max(len(jobs), 1)
    for (task, _), (forecast, details) in zip(owners, first):
        cut = dataclasses.replace(cut_after_carries(forecast, config.carries_kept), radius=task.human.radius)
        out.add(task, PredictedRun(cut, int(details.positions.shape[0]), tuple(details.actions),
                                   bool(details.solved), share, task.human, places=place_points(details)))
    if config.repredict_every is None:
        return out
    jobs, owners = [], []
    period = trigger_period * config.repredict_every
    for task in tasks:
        recording, segment, seed = sources[task.name]
        for t in repredict_steps(task, period):
            frame = int(segment.start) + task.frames_per_step * t
            jobs.append(segment_job(model, recording, segment, frame, _seed_at(seed, t), task.scene))
            owners.append((task, t))
    if jobs:
        start = time.perf_counter()
        again = predict_many(model, jobs)
        share = (time.perf_counter() - start) / len(jobs)
        for (task, t), (forecast, _) in zip(owners, again):
            done = sum(1 for c in task.human.carries if c.end < t)
            kept = None if config.carries_kept is None else max(config.carries_kept - done, 0)
            run = out.runs[task.name]
            run.repredictions[t] = dataclasses.replace(cut_after_carries(forecast, kept), radius=task.human.radius)
            out.runs[task.name] = dataclasses.replace(run, seconds=run.seconds + share)
    return out


def prepare_runs(config: ExperimentConfig, tasks: list[SegmentTask], pending: list[SegmentTask],
                 sources: dict[str, tuple] | None, model, log: Callable[[str], None] = print,
                 ) -> tuple[list[SegmentTask], Callable, Callable[[dict], dict]]:
    """``(tasks to run, forecaster, record extension)`` of Experiment B for the runs ``pending``.

    ``world: recorded``: the tasks unchanged, the forecaster :meth:`PredictedHumans.forecaster`.
    ``world: prediction``: each pending task's human replaced by its prediction
    (:func:`prediction_world_task`); the planner is told that human (the ground-truth forecaster).
    """
    from lgpjax.lgp.dynamic import ground_truth_forecaster

    model = model if model is not None else load_model(config, log)
    humans = predict_runs(model, sources or {}, pending, config.prediction, config.planner.trigger_period)
    by_name = {t.name: t for t in pending}

    def extend(record: dict) -> dict:
        return humans.record_fields(by_name[record["task"]], record)

    if config.prediction.world == "recorded":
        return tasks, humans.forecaster, extend
    replaced = {}
    for task in pending:
        run = humans.runs[task.name]
        replaced[task.name] = prediction_world_task(task, run.forecast, run.places)
    return [replaced.get(t.name, t) for t in tasks], ground_truth_forecaster, extend


def place_points(details) -> dict[tuple[str, int], np.ndarray]:
    """``(object, release step) -> (x, y, z)``: the hand goal of every predicted place (its carry ends there)."""
    carried = {c.end: c.obj for c in details.carries}
    return {(carried[e.last_step], int(e.last_step)): np.asarray(e.goal, float) for e in details.events
            if e.action == "place" and e.last_step in carried}
