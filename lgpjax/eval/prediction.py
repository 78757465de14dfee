"""Experiment B's two humans: the predictor's rollout for the planner, the recorded human for the world.

Every selected segment runs once per prediction seed. Per run:

* the **actual human** is the segment's recorded human, degraded as in Experiment A
  (kept up to the end of its ``human.carries_kept``-th carry, removed after it; the
  objects of those carries follow their recorded tracks). The executor checks clearance
  against it and it moves the objects; a collision with it fails the run;
* the **predicted human** is :func:`predict.rollout.predict_forecast` of the whole task
  from the segment start (the recorded second before it as history, stochastic by the
  run's seed), cut after the end of its ``prediction.carries_kept``-th predicted carry.
  The planner sees only this: at step ``t`` the forecast shifted by ``t`` (positions,
  radius and the ``human-carry`` intervals: objects it carries in the look-ahead window
  count as done, ``human-carry`` facts of step 0 enter the deduced state). It is made
  once, at the segment start; nothing of the actual human's future reaches the planner.
  With ``prediction.observe_current`` the robot also sees the actual human at each
  planning moment (its position and carried objects at step 0 of the forecast).

The record of a run gets the prediction's fields (:meth:`PredictedHumans.record_fields`);
its ``iou`` is the set IoU ``|P ∩ O| / |P ∪ O|`` between the objects the predicted human
carries (``P``) and the task's objects (``O``), the paper's Experiment-B IoU.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgpjax.eval.config import ExperimentConfig, PredictionConfig
from lgpjax.geometry.forecast import CarryInterval, HumanForecast
from lgpjax.lgp.task import SegmentTask

PREDICTION_STAGE = "prediction"
"""The stage timer of the predictor's rollouts (beside lockstep's stages)."""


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
        return [s for s in segments if s.recording in set(test_recordings)][: config.count]
    return prediction_segments(segments, config.count)


@dataclass(frozen=True)
class PredictedRun:
    """One run's prediction.

    Attributes:
      forecast: what the planner sees from step 0 (cut after the kept carries).
      full_steps: steps of the whole predicted rollout before the cut.
      actions: the predicted symbolic plan; solved: whether it reaches the task's goal.
      seconds: wall time of the rollout.
    """

    forecast: HumanForecast
    full_steps: int
    actions: tuple[str, ...]
    solved: bool
    seconds: float


class PredictedHumans:
    """The predictions of the runs, by task name: the planner's forecaster and the record fields."""

    def __init__(self, observe_current: bool = False) -> None:
        self.runs: dict[str, PredictedRun] = {}
        self.observe_current = observe_current

    def add(self, task: SegmentTask, run: PredictedRun) -> None:
        self.runs[task.name] = run

    def forecaster(self, task: SegmentTask, step: int) -> HumanForecast:
        """The prediction seen at ``step`` (step 0 = now; the human is absent after its last predicted step).

        With ``observe_current`` and the actual human present at ``step``: step 0 is the actual
        human's position ``p_step`` and it carries (interval ``0 .. 0``) what the actual human
        carries at ``step``; steps ``1 ..`` are the prediction's.
        """
        forecast = self.runs[task.name].forecast
        seen = forecast.shifted(min(step, forecast.n_steps))
        if not (self.observe_current and task.human.present(step)):
            return seen
        positions = np.array(seen.positions if seen.n_steps else task.human.positions[step][None], float)
        positions[0] = task.human.positions[step]
        now = tuple(CarryInterval(obj, 0, 0) for obj in sorted(task.human.carrying(step)))
        return HumanForecast(positions, seen.radius, seen.carries + now, seen.dt)

    def record_fields(self, task: SegmentTask, record: dict) -> dict:
        """The prediction's fields of ``task``'s record, and its Experiment-B set IoU.

        ``prediction_error_m``: mean / final ``||p̂_k - p_k||`` over the steps where both the
        predicted and the actual human exist.
        """
        run = self.runs[task.name]
        forecast = run.forecast
        predicted = list(dict.fromkeys(c.obj for c in forecast.carries))
        objects = set(task.objects)
        union = set(predicted) | objects
        n = min(forecast.n_steps, task.human.n_steps)
        gap = np.linalg.norm(forecast.positions[:n] - task.human.positions[:n], axis=1) if n else np.zeros(0)
        return {
            "run_seed": int(task.segment["run_seed"]),
            "iou": len(set(predicted) & objects) / len(union) if union else 1.0,
            "iou_actual_human": record.get("iou"),
            "predicted_human_objects": predicted,
            "predicted_human_path": np.round(forecast.positions, 4).tolist(),
            "prediction": {
                "seed": int(task.segment["run_seed"]), "actions": list(run.actions), "solved": bool(run.solved),
                "n_steps": forecast.n_steps, "full_steps": run.full_steps, "seconds": run.seconds,
                "carries": [{"obj": c.obj, "start": int(c.start), "end": int(c.end)} for c in forecast.carries],
                "objects_right": sorted(set(predicted) & set(task.human_objects)),
                "objects_wrong": sorted(set(predicted) - set(task.human_objects)),
                "objects_missed": sorted(set(task.human_objects) - set(predicted)),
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


def predict_runs(model, sources: dict[str, tuple], tasks: Sequence[SegmentTask], carries_kept: int | None,
                 observe_current: bool = False) -> PredictedHumans:
    """The prediction of every task in ``tasks``; ``sources[task.name] = (recording, segment, seed)``."""
    from predict.rollout import predict_forecast

    out = PredictedHumans(observe_current)
    for task in tasks:
        recording, segment, seed = sources[task.name]
        start = time.perf_counter()
        forecast, details = predict_forecast(model, recording, segment, seed=seed, scene=task.scene)
        forecast = dataclasses.replace(cut_after_carries(forecast, carries_kept), radius=task.human.radius)
        out.add(task, PredictedRun(forecast, int(details.positions.shape[0]), tuple(details.actions),
                                   bool(details.solved), time.perf_counter() - start))
    return out
