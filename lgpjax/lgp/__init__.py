"""Logic-geometric programming: from data segments and skeletons to trajectory NLPs, plans and runs.

  lgpjax.lgp.segment_problem  the symbolic problem of a MoGaze segment.
  lgpjax.lgp.skeleton_nlp     the trajectory NLP of a skeleton in a scene (the only builder).
  lgpjax.lgp.task             :class:`SegmentTask`, the static description of one planner run.
  lgpjax.lgp.ground_truth     Experiment A's task of a segment: the recorded human, degraded.
  lgpjax.lgp.human_obstacles  a :class:`~lgpjax.geometry.HumanForecast` as NLP discs.
  lgpjax.lgp.state            deduced symbolic state plus the human's intention.
  lgpjax.lgp.phases           a skeleton in time: phases, waits, the final park phase.
  lgpjax.lgp.planner          settings, search, candidates and timing variants, ranking order, re-solves.
  lgpjax.lgp.moment           one planning moment as a pure step that requests batched ranks / solves.
  lgpjax.lgp.dynamic          one segment's run: single planning or Dynamic LGP (Algorithm 1).
  lgpjax.lgp.record           a finished run's record and its interference numbers.
  lgpjax.lgp.executor         the world at the planner's step: execution, attach / detach, clearance checks.
  lgpjax.lgp.lockstep         the scheduler: many runs in lockstep, their requests merged into batched calls; :func:`plan`.
  lgpjax.lgp.nlp_calls        the planner's only calls into the NLP solver.
"""

from lgpjax.lgp.dynamic import Run, ground_truth_forecaster
from lgpjax.lgp.executor import ExecutorConfig
from lgpjax.lgp.ground_truth import GroundTruthHuman, ground_truth_task
from lgpjax.lgp.human_obstacles import HumanObstacles, human_at_onsets, human_obstacles
from lgpjax.lgp.lockstep import PlanResult, ShapeBucket, Timers, plan, run_lockstep, run_segment
from lgpjax.lgp.nlp_calls import NLPSettings
from lgpjax.lgp.planner import DYNAMIC, SINGLE, ModeConfig, PlannerConfig
from lgpjax.lgp.segment_problem import segment_problem
from lgpjax.lgp.skeleton_nlp import Phase, PhaseDurations, skeleton_nlp, skeleton_phases
from lgpjax.lgp.task import SegmentTask, make_task

__all__ = [
    "DYNAMIC",
    "SINGLE",
    "ExecutorConfig",
    "GroundTruthHuman",
    "HumanObstacles",
    "ModeConfig",
    "NLPSettings",
    "Phase",
    "PhaseDurations",
    "PlanResult",
    "PlannerConfig",
    "Run",
    "SegmentTask",
    "ShapeBucket",
    "Timers",
    "ground_truth_forecaster",
    "ground_truth_task",
    "human_at_onsets",
    "human_obstacles",
    "make_task",
    "plan",
    "run_lockstep",
    "run_segment",
    "segment_problem",
    "skeleton_nlp",
    "skeleton_phases",
]
