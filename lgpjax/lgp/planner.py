"""Planning from a state: search, candidate NLPs, ranking order, the running skeleton's re-solve.

The three levels of LGP for one planning moment (step ``t``, robot at ``x_0``):

1. **Search** (:func:`search_candidates`): all tie-shortest skeletons from the planning
   state (deduced geometry plus the human's intention, :mod:`lgpjax.lgp.state`) to the
   goal, enumerated in the search's lexicographic order up to ``max_skeletons``.
2. **Candidates**: each skeleton's trajectory NLP from :func:`lgpjax.lgp.skeleton_nlp`
   (the only builder) with the mode's path initialisation and the human discs of
   :func:`lgpjax.lgp.human_obstacles.human_obstacles`.
3. **Ranking** (:func:`rank_order`): by the objective on the straight initial path.
   Ties are frequent (with ``outer`` landmarks every round trip between the same
   locations costs the same), so the rule is: sort by cost; a run of costs that lie
   within ``tie_rtol * max(1, |c_first|)`` of the first cost of the run is a tie, and a
   tie is ordered by the skeleton's position in the search's lexicographic enumeration
   (action tuples compared as strings, the order :meth:`SearchResult.skeletons` yields).

The running skeleton of Dynamic LGP is re-solved from the elapsed time
(:func:`remaining_problem`): the actions whose phase has not ended, as an NLP from the
robot's current position with the first ``e`` steps of the first remaining phase
already done, warm-started from the previous solution shifted in time.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from lgpjax.errors import ConfigError
from lgpjax.geometry.forecast import HumanForecast
from lgpjax.lgp.human_obstacles import HumanObstacles, human_obstacles
from lgpjax.lgp.nlp_calls import NLPSettings
from lgpjax.lgp.skeleton_nlp import Phase, PhaseDurations, skeleton_nlp, skeleton_phases
from lgpjax.lgp.task import SegmentTask
from lgpjax.nlp.problem import NLPProblem, NLPSolution, Waypoint, Weights
from lgpjax.symbolic import UnreachableGoalError, ground, make_problem, search
from lgpjax.symbolic.problem import Fact

Action = tuple[str, ...]
Skeleton = tuple[Action, ...]


@dataclass(frozen=True)
class PlannerConfig:
    """Settings shared by both planning modes.

    Attributes:
      trigger_period: Dynamic LGP re-plans every this many steps (10 at 10 Hz: 1 s).
      timeout_steps: a run that has not reached its goal after this many steps fails.
      max_skeletons: cap on the tie-shortest skeletons ranked per search (their exact
        count is reported with how many were ranked).
      lookahead_steps: the human's intention window in steps (None: the whole forecast).
      tie_rtol: relative width of a tie in ranking cost (module docstring).
      candidates_per_round: skeletons of each segment solved per rank round (1: strictly
        one at a time in rank order; more: fewer rounds, the first feasible in rank order
        among them is still the one taken).
      durations: phase lengths of move / pick / place in steps.
      weights: NLP cost weights.
      margin: NLP clearance margin (m) on the smooth distance.
      nlp: solver settings.
    """

    trigger_period: int = 10
    timeout_steps: int = 1000
    max_skeletons: int = 5040
    lookahead_steps: int | None = None
    tie_rtol: float = 1e-9
    candidates_per_round: int = 1
    durations: PhaseDurations = PhaseDurations()
    weights: Weights = Weights()
    margin: float = 0.0
    nlp: NLPSettings = NLPSettings()

    def __post_init__(self) -> None:
        for name in ("trigger_period", "timeout_steps", "max_skeletons", "candidates_per_round"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"planner.{name} must be an integer >= 1, got {value!r}")
        if self.lookahead_steps is not None and (not isinstance(self.lookahead_steps, int) or self.lookahead_steps < 1):
            raise ConfigError(f"planner.lookahead_steps must be an integer >= 1 or null, got {self.lookahead_steps!r}")
        if not self.tie_rtol >= 0:
            raise ConfigError(f"planner.tie_rtol must be >= 0, got {self.tie_rtol!r}")
        for name in ("move", "pick", "place"):
            if not isinstance(getattr(self.durations, name), int) or getattr(self.durations, name) < 1:
                raise ConfigError(f"planner.durations.{name} must be an integer >= 1, got {getattr(self.durations, name)!r}")


@dataclass(frozen=True)
class ModeConfig:
    """One planning mode.

    Attributes:
      name: label in results (``single``, ``dynamic``, ...).
      replan: False: single planning (plan once at step 0, execute open loop; fail when no
        skeleton of that search is feasible). True: Dynamic LGP (Algorithm 1).
      init_mode: path initialisation of new candidates, ``outer`` or ``nearest``.
      human_obstacles: how the human enters the NLPs.
    """

    name: str = "dynamic"
    replan: bool = True
    init_mode: Literal["outer", "nearest"] = "nearest"
    human_obstacles: HumanObstacles = HumanObstacles("current")

    def __post_init__(self) -> None:
        if not self.name or not all(ch.isalnum() or ch in "_-" for ch in self.name):
            raise ConfigError(f"mode name must be a non-empty word of letters, digits, _ or -, got {self.name!r}")
        if self.init_mode not in ("outer", "nearest"):
            raise ConfigError(f"mode {self.name}: init_mode must be outer or nearest, got {self.init_mode!r}")


SINGLE = ModeConfig("single", replan=False, init_mode="outer", human_obstacles=HumanObstacles("placements"))
DYNAMIC = ModeConfig("dynamic", replan=True, init_mode="nearest", human_obstacles=HumanObstacles("current"))


@dataclass(frozen=True)
class Candidate:
    """One skeleton of a search with its NLP.

    Attributes:
      skeleton: the actions.
      index: its position in the search's lexicographic enumeration (the tie-break).
      problem: its trajectory NLP from the planning moment.
    """

    skeleton: Skeleton
    index: int
    problem: NLPProblem


def search_skeletons(task: SegmentTask, state: frozenset[Fact], cap: int) -> tuple[list[Skeleton], int, int, float, str | None]:
    """``(skeletons, length, count, seconds, error)``: tie-shortest skeletons from ``state``, at most ``cap``."""
    start = time.perf_counter()
    problem = make_problem(
        task.domain, {o: "object" for o in task.objects}, state, task.problem.goal_pos,
        goal_negative=task.problem.goal_neg, name=task.name,
    )
    try:
        result = search(ground(task.domain, problem))
    except UnreachableGoalError as error:
        return [], 0, 0, time.perf_counter() - start, f"goal unreachable from the deduced state: {error}"
    skeletons = [tuple(tuple(a) for a in s) for s in result.skeletons(cap)]
    return skeletons, int(result.length), int(result.count), time.perf_counter() - start, None


def candidate_problem(
    task: SegmentTask,
    skeleton: Skeleton,
    x0: np.ndarray,
    x_prev: np.ndarray | None,
    forecast: HumanForecast,
    mode: ModeConfig,
    config: PlannerConfig,
    problem_id: str,
) -> NLPProblem:
    """The NLP of ``skeleton`` from ``x0`` with the mode's initialisation and human discs."""
    horizon = skeleton_phases(skeleton, config.durations)[-1].end
    humans = human_obstacles(forecast, task.scene, mode.human_obstacles, horizon)
    problem = skeleton_nlp(
        skeleton, task.scene, x0, problem_id=problem_id, durations=config.durations, init_mode=mode.init_mode,
        extra_obstacles=humans, weights=config.weights, margin=config.margin,
    )
    return _with_previous(problem, x_prev)


def _with_previous(problem: NLPProblem, x_prev: np.ndarray | None) -> NLPProblem:
    if x_prev is None or "x_prev" not in {f.name for f in dataclasses.fields(NLPProblem)}:
        return problem
    return dataclasses.replace(problem, x_prev=(float(x_prev[0]), float(x_prev[1])))


def rank_order(costs: Sequence[float], indices: Sequence[int], tie_rtol: float) -> list[int]:
    """Positions of ``costs`` in rank order with the tie rule of the module docstring.

    Args:
      costs: ``[N]`` ranking costs.
      indices: ``[N]`` lexicographic positions of the skeletons (the tie-break).
      tie_rtol: relative tie width.
    """
    costs = np.asarray(costs, dtype=float)
    keys = np.where(np.isfinite(costs), costs, np.inf)
    order = sorted(range(len(costs)), key=lambda i: (keys[i], indices[i]))
    out: list[int] = []
    i = 0
    while i < len(order):
        first = keys[order[i]]
        j = i + 1
        while j < len(order) and keys[order[j]] - first <= tie_rtol * max(1.0, abs(first)):
            j += 1
        out.extend(sorted(order[i:j], key=lambda k: indices[k]))
        i = j
    return out


def remaining_phases(phases: Sequence[Phase], elapsed: int) -> tuple[int, int]:
    """``(i, e)``: the first phase that has not ended after ``elapsed`` plan steps, and its steps done."""
    for i, phase in enumerate(phases):
        if phase.end > elapsed:
            return i, max(0, elapsed - phase.start)
    return len(phases), 0


def shift_problem(problem: NLPProblem, elapsed: int) -> NLPProblem:
    """The NLP with its first ``elapsed`` steps done: step ``s`` becomes ``s - elapsed``.

    Waypoints move ``elapsed`` steps earlier; one that ended is dropped, a hold that has
    begun starts at step 1. The initial path drops its first ``elapsed`` rows. Obstacles
    are kept as they are (the caller gives discs built for the shifted horizon).
    """
    if elapsed == 0:
        return problem
    if not 0 < elapsed < problem.T:
        raise ConfigError(f"problem {problem.id!r}: cannot shift T = {problem.T} by {elapsed} steps")
    waypoints = []
    for w in problem.waypoints:
        last = w.last - elapsed
        if last < 1:
            continue
        t = max(1, w.t - elapsed)
        waypoints.append(Waypoint(t, w.center, w.radius, last if last > t else None))
    init = None if problem.init is None else np.asarray(problem.init)[elapsed:]
    return dataclasses.replace(problem, T=problem.T - elapsed, waypoints=tuple(waypoints), init=init,
                               init_multipliers=None)


def remaining_problem(
    task: SegmentTask,
    skeleton: Skeleton,
    elapsed_plan_steps: int,
    x0: np.ndarray,
    x_prev: np.ndarray | None,
    forecast: HumanForecast,
    mode: ModeConfig,
    config: PlannerConfig,
    warm: NLPSolution | None,
    warm_shift: int,
    problem_id: str,
) -> tuple[NLPProblem, int]:
    """``(problem, first)``: the running skeleton's NLP from now, and the index of its first remaining action.

    Args:
      task, skeleton: the task and the running skeleton (all its actions).
      elapsed_plan_steps: steps of the skeleton executed so far.
      x0, x_prev: the robot's position now and one step before.
      forecast: the human from now.
      mode, config: settings.
      warm: the previous solution of this skeleton (warm start), or None.
      warm_shift: steps elapsed since ``warm``'s ``x_0``.
      problem_id: the NLP's id.
    """
    from lgpjax.nlp.warm import shifted_warm_start

    phases = skeleton_phases(skeleton, config.durations)
    first, done = remaining_phases(phases, elapsed_plan_steps)
    rest = skeleton[first:]
    full = skeleton_nlp(rest, task.scene, x0, problem_id=problem_id, durations=config.durations,
                        init_mode=mode.init_mode, weights=config.weights, margin=config.margin)
    problem = shift_problem(full, done)
    humans = human_obstacles(forecast, task.scene, mode.human_obstacles, problem.T)
    static = tuple(o for o in full.obstacles)
    init, multipliers = (problem.init, None)
    if warm is not None:
        init, multipliers = shifted_warm_start(warm, warm_shift, problem.T)
    problem = dataclasses.replace(problem, obstacles=static + humans, init=np.asarray(init, float),
                                  init_multipliers=multipliers)
    return _with_previous(problem, x_prev), first


@dataclass(frozen=True)
class PlanResult:
    """The outcome of :func:`plan`.

    Attributes:
      skeleton: the chosen skeleton (None when planning failed).
      trajectory: ``[T + 1, 2]`` its robot path from the start (None when planning failed).
      solution: its NLP solution (None when planning failed).
      failure_reason: why there is no plan, or None.
      search: the search's numbers (``length``, ``count``, ``ranked``, ``seconds``, ``error``).
      nlps_solved: NLPs solved until the first feasible one (or all).
    """

    skeleton: Skeleton | None
    trajectory: np.ndarray | None
    solution: NLPSolution | None
    failure_reason: str | None
    search: dict
    nlps_solved: int


def plan(task: SegmentTask, mode: ModeConfig = SINGLE, config: PlannerConfig = PlannerConfig(), *,
         forecaster=None) -> PlanResult:
    """Single planning at step 0: search, rank every tie-shortest skeleton, solve in rank order.

    Args:
      task: the task (e.g. :func:`lgpjax.lgp.ground_truth.ground_truth_task`).
      mode: path initialisation and human discs (default: the reference's single planning).
      config: planner settings.
      forecaster: ``(task, step) -> HumanForecast`` (default: the task's true human).
    """
    from lgpjax.lgp.lockstep import plan_once

    if forecaster is None:
        return plan_once(task, mode, config)
    return plan_once(task, mode, config, forecaster=forecaster)
