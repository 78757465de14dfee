"""Evaluation: single planning and Dynamic LGP on the set-table segments, the paper's tables and figures.

  lgpjax.eval.config   :class:`ExperimentConfig`, the whole experiment as one frozen, YAML-loadable config.
  lgpjax.eval.runner   :func:`run_experiment`: segments x modes in lockstep, ``segments.jsonl`` with resume.
  lgpjax.eval.metrics  :func:`summarize`: the paper's table from the per-segment records.
  lgpjax.eval.prediction  Experiment B: the predictor's rollout for the planner, the recorded human for the world.
  lgpjax.eval.report   ``report.md``, PNG figures and the GIF animation.
  lgpjax.eval.cli      ``lgpjax eval``.
"""

from lgpjax.eval.config import ExperimentConfig, PredictionConfig, ReportConfig
from lgpjax.eval.metrics import PAPER_EXPERIMENT_A, PAPER_EXPERIMENT_B, summarize

__all__ = ["PAPER_EXPERIMENT_A", "PAPER_EXPERIMENT_B", "ExperimentConfig", "PredictionConfig", "ReportConfig",
           "summarize"]
