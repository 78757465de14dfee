"""The whole experiment as one frozen config (``configs/experiment_gt.yaml`` is its YAML form).

Every parameter of a run is a field here or in a nested config: the data and the segment
selection, the degraded ground-truth human, the predicted human (Experiment B,
``configs/experiment_pred.yaml``), the planner (trigger, timeout, skeleton cap, tie rule,
phase durations, NLP weights and solver settings), the executor's clearance checks, the
planning modes and the report. Load it with :func:`load_experiment_config` (strict keys
and types, ``yaml.safe_load``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from lgpjax.config import load_config
from lgpjax.errors import ConfigError
from lgpjax.lgp.executor import ExecutorConfig
from lgpjax.lgp.ground_truth import GroundTruthHuman
from lgpjax.lgp.planner import DYNAMIC, DYNAMIC_IN_TIME, SINGLE, SINGLE_IN_TIME, ModeConfig, PlannerConfig


@dataclass(frozen=True)
class ReportConfig:
    """What the report draws.

    Attributes:
      figures: write the PNG figures.
      animation: write the GIF animation of one segment.
      example_segment: index (among the evaluated segments) of the segment drawn in the
        path figure and the animation; None: the first where every mode succeeds (else 0).
      animation_mode: the mode animated (None: the last mode).
      animation_stride: planner steps per GIF frame.
      animation_fps: GIF frames per second.
    """

    figures: bool = True
    animation: bool = True
    example_segment: int | None = None
    animation_mode: str | None = None
    animation_stride: int = 2
    animation_fps: int = 10

    def __post_init__(self) -> None:
        if self.example_segment is not None and self.example_segment < 0:
            raise ConfigError(f"report.example_segment must be >= 0 or null, got {self.example_segment}")
        if self.animation_stride < 1 or self.animation_fps < 1:
            raise ConfigError("report.animation_stride and report.animation_fps must be >= 1")


@dataclass(frozen=True)
class PredictionConfig:
    """The predicted human the planner is told about (the paper's Experiment B).

    With ``enabled`` every selected segment runs once per seed of ``seeds``: the predictor's
    long-term rollout of the whole task from the segment start (stochastic by seed) is what
    the planner sees (forecast shifted to each planning moment: positions, radius and the
    ``human-carry`` timeline). What the executor simulates is ``world``.

    Attributes:
      enabled: plan against the prediction (False: Experiment A, the degraded ground truth).
      world: ``prediction`` (the paper's Experiment B): the predicted human, cut after
        ``carries_kept`` carries (null: uncut), *is* the world: it moves its objects and the
        executor checks clearance against it; the planner is told the same prediction.
        ``recorded`` (a robustness test beyond the paper): the world follows the segment's
        recorded human degraded by ``human.carries_kept``; the planner is told the prediction.
      repredict_every: ``world: recorded`` only: re-run the hierarchical prediction from the
        recorded human's observed state (its last second of poses, the object it carries, the
        objects where they are now) at every ``repredict_every``-th planning moment (trigger) of
        Dynamic LGP, batched across runs; the planner plans against the newest forecast. A
        re-prediction at step ``t`` keeps ``carries_kept`` minus the actual human's carries
        finished before ``t`` (so the human's total stays ``carries_kept``). null: predicted once,
        at the segment start (the paper).
      model_config: the predictor's settings (YAML, ``predict.config.PredictConfig``); None:
        the built-in default model (``configs/predict/default.yaml``).
      train_if_missing: train the model first when its checkpoints are missing.
      seeds: one run per seed and segment (the paper: 5 stochastic prediction runs).
      segments: ``held_out``: ``count`` segments of the predictor's held-out test participants
        (its ``windows.test_participants``: neither its networks nor its task policy saw them),
        spread evenly over theirs as ``spread`` does; ``spread``: ``count`` segments spread evenly
        over all ordered selected ones, ``round(i (n - 1) / (count - 1))`` for ``i = 0 .. count - 1``
        (the data package's fixed prediction list, ``lgpjax data segments --prediction``; most
        of them of training participants); ``all``: every selected segment.
      count: segments of ``spread`` / ``held_out`` (the paper: 8).
      carries_kept: the predicted human is cut after the end of its ``carries_kept``-th
        predicted carry, as the actual human is after its ``human.carries_kept``-th recorded
        one (None: the whole predicted rollout).
      observe_current: at every planning moment the robot also sees the actual human *now*:
        step 0 of the forecast is the actual human's position and its carried objects, the
        later steps stay the prediction's (False: the prediction alone, made at the segment
        start).
    """

    enabled: bool = False
    world: Literal["prediction", "recorded"] = "prediction"
    model_config: str | None = None
    train_if_missing: bool = True
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    segments: Literal["spread", "held_out", "all"] = "held_out"
    count: int = 8
    carries_kept: int | None = 3
    observe_current: bool = False
    repredict_every: int | None = None

    def __post_init__(self) -> None:
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ConfigError(f"prediction.seeds must be distinct and non-empty, got {list(self.seeds)}")
        if self.segments not in ("spread", "held_out", "all"):
            raise ConfigError(f"prediction.segments must be spread, held_out or all, got {self.segments!r}")
        if self.count < 1:
            raise ConfigError(f"prediction.count must be >= 1, got {self.count}")
        if self.carries_kept is not None and self.carries_kept < 0:
            raise ConfigError(f"prediction.carries_kept must be >= 0 or null, got {self.carries_kept}")
        if self.world not in ("prediction", "recorded"):
            raise ConfigError(f"prediction.world must be prediction or recorded, got {self.world!r}")
        if self.repredict_every is not None:
            if not isinstance(self.repredict_every, int) or self.repredict_every < 1:
                raise ConfigError(f"prediction.repredict_every must be an integer >= 1 or null, "
                                  f"got {self.repredict_every!r}")
            if self.world != "recorded":
                raise ConfigError("prediction.repredict_every needs prediction.world: recorded (in world: "
                                  "prediction the world is the prediction; re-predicting it changes nothing observed)")
        if self.observe_current and self.world != "recorded":
            raise ConfigError("prediction.observe_current needs prediction.world: recorded")


@dataclass(frozen=True)
class ExperimentConfig:
    """One evaluation.

    Attributes:
      name: label in the outputs.
      data_dir: MoGaze-format directory (None: ``$LGPJAX_DATA_DIR`` or the default synthetic
        dataset, generated on first use).
      seed: seed of the default synthetic dataset.
      domain: PDDL domain file (a name under ``configs/domains`` or a path).
      tasks: instructions whose stretches are segments.
      min_carries, max_carries: carried-object counts of a selected segment.
      human: the degraded ground-truth human (with ``prediction.enabled``: the actual human
        the executor checks against).
      prediction: the predicted human the planner sees instead (Experiment B).
      planner: planner settings shared by the modes.
      executor: execution and clearance checks.
      modes: the planning modes run on every segment, in order (default: the paper's two and
        the same two planning in time).
      reference_mode: the mode the path ratio divides by (single planning).
      report: figures and animation.
    """

    name: str = "experiment_a_ground_truth"
    data_dir: str | None = None
    seed: int = 0
    domain: str = "set_table.pddl"
    tasks: tuple[str, ...] = ("set_table_2", "set_table_3")
    min_carries: int = 4
    max_carries: int = 7
    human: GroundTruthHuman = GroundTruthHuman()
    prediction: PredictionConfig = PredictionConfig()
    planner: PlannerConfig = PlannerConfig()
    executor: ExecutorConfig = ExecutorConfig()
    modes: tuple[ModeConfig, ...] = (SINGLE, DYNAMIC, SINGLE_IN_TIME, DYNAMIC_IN_TIME)
    reference_mode: str = "single"
    report: ReportConfig = ReportConfig()

    def __post_init__(self) -> None:
        names = [m.name for m in self.modes]
        if not names:
            raise ConfigError("modes must name at least one planning mode")
        if len(set(names)) != len(names):
            raise ConfigError(f"mode names must be distinct, got {names}")
        if self.reference_mode not in names:
            raise ConfigError(f"reference_mode {self.reference_mode!r} is not one of the modes {names}")
        if not 0 <= self.min_carries <= self.max_carries:
            raise ConfigError(f"need 0 <= min_carries <= max_carries, got {self.min_carries}, {self.max_carries}")
        if self.report.animation_mode is not None and self.report.animation_mode not in names:
            raise ConfigError(f"report.animation_mode {self.report.animation_mode!r} is not one of the modes {names}")

    def to_json(self) -> dict:
        """The resolved settings as plain JSON (tuples become lists)."""
        return dataclasses.asdict(self)

    def domain_path(self) -> Path:
        from lgpjax.paths import configs_dir

        path = Path(self.domain)
        if path.is_absolute() or path.exists():
            return path
        return configs_dir() / "domains" / self.domain


def load_experiment_config(path: str | Path) -> ExperimentConfig:
    """``path`` (YAML) as an :class:`ExperimentConfig`; errors name the file and the dotted setting."""
    return load_config(path, ExperimentConfig)
