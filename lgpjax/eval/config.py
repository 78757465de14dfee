"""The whole experiment as one frozen config (``configs/experiment_gt.yaml`` is its YAML form).

Every parameter of a run is a field here or in a nested config: the data and the segment
selection, the degraded ground-truth human, the planner (trigger, timeout, skeleton cap,
tie rule, phase durations, NLP weights and solver settings), the executor's clearance
checks, the planning modes and the report. Load it with :func:`load_experiment_config`
(strict keys and types, ``yaml.safe_load``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from lgpjax.config import load_config
from lgpjax.errors import ConfigError
from lgpjax.lgp.executor import ExecutorConfig
from lgpjax.lgp.ground_truth import GroundTruthHuman
from lgpjax.lgp.planner import DYNAMIC, SINGLE, ModeConfig, PlannerConfig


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
      human: the degraded ground-truth human.
      planner: planner settings shared by the modes.
      executor: execution and clearance checks.
      modes: the planning modes run on every segment, in order.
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
    planner: PlannerConfig = PlannerConfig()
    executor: ExecutorConfig = ExecutorConfig()
    modes: tuple[ModeConfig, ...] = (SINGLE, DYNAMIC)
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
