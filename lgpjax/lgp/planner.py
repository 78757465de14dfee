"""Planning pieces: settings, search, candidate NLPs (with timing variants), ranking order, re-solves.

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

Timing variants (:func:`candidate_variants`): with a mode's ``waits`` ``(0, w_1, ..)``, a
skeleton whose move ``i`` goes into a location the forecast human occupies (inside its
area circle at some step of the move or the holds that follow it, nominal timing) gets
one variant per ``w``: ``w`` idle steps (a free ``wait`` phase) before the first such move.
With a mode's ``park`` every variant ends with a free ``park`` phase up to the forecast's
last step. Ranking uses the variant without a wait; all variants of a candidate are
solved in one batch and the cheapest feasible one is taken (ties: the shorter wait).

The running plan of Dynamic LGP is re-solved from the elapsed time
(:func:`remaining_problem`): its phases that have not ended, as an NLP from the
robot's current position with the first ``e`` steps of the first remaining phase
already done, warm-started from the previous solution shifted in time; a park phase is
re-timed to end with the forecast.

Time base: :attr:`PlannerConfig.dt` is the planner step of a run; the NLPs are built
with it, a forecast with another ``dt`` is an error, the executor's speeds use it, and
:attr:`PlannerConfig.frames_per_step` converts recording frames to planner steps.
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
from lgpjax.geometry.regions import location_mask
from lgpjax.lgp.human_obstacles import HumanObstacles, human_obstacles
from lgpjax.lgp.nlp_calls import NLPSettings
from lgpjax.lgp.phases import (
    DEFAULT_DT, Phase, PhaseDurations, actions_of, rebased, remaining_phases, skeleton_phases, timed_phases, with_park,
)
from lgpjax.data.format import FRAME_RATE_HZ
from lgpjax.lgp.skeleton_nlp import phases_nlp
from lgpjax.lgp.task import SegmentTask
from lgpjax.nlp.problem import NLPProblem, NLPSolution, Waypoint, Weights
from lgpjax.nlp.warm import shifted_warm_start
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
      dt: the planner step (s): the one time base of a run (module docstring).
      recording_rate_hz: frames per second of the recordings (MoGaze: 120); a planner
        step is ``recording_rate_hz * dt`` frames (an integer).
      feasibility_check: how Dynamic LGP checks the running skeleton at a trigger:
        ``remaining``: its remaining actions must lead from ``s_t`` to the goal;
        ``reference``: the reference's check, the *whole* skeleton (executed actions
        included) applied from ``s_t`` while a move remains; when it fails the robot
        waits one trigger and searches at the next.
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
    dt: float = DEFAULT_DT
    recording_rate_hz: float = FRAME_RATE_HZ
    feasibility_check: Literal["remaining", "reference"] = "remaining"

    @property
    def frames_per_step(self) -> int:
        """Recording frames per planner step (``recording_rate_hz * dt``)."""
        return int(round(self.recording_rate_hz * self.dt))

    def __post_init__(self) -> None:
        if not (isinstance(self.dt, (int, float)) and self.dt > 0):
            raise ConfigError(f"planner.dt must be > 0, got {self.dt!r}")
        if not (isinstance(self.recording_rate_hz, (int, float)) and self.recording_rate_hz > 0):
            raise ConfigError(f"planner.recording_rate_hz must be > 0, got {self.recording_rate_hz!r}")
        frames = self.recording_rate_hz * self.dt
        if abs(frames - round(frames)) > 1e-9 or round(frames) < 1:
            raise ConfigError(f"planner.recording_rate_hz * planner.dt must be a whole number of frames >= 1, "
                              f"got {frames!r}")
        if self.feasibility_check not in ("remaining", "reference"):
            raise ConfigError(f"planner.feasibility_check must be remaining or reference, got {self.feasibility_check!r}")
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
      park: after its last action the robot keeps planning a free ``park`` phase up to the
        end of the human's forecast (re-optimised at every trigger in Dynamic LGP), so it
        stays clear of the human after its own task.
      waits: idle lengths (steps) of the timing variants of each candidate (module
        docstring); ``(0,)``: no variants.
      evade: Dynamic LGP with ``park`` only: when a trigger finds no feasible plan, the robot
        plans a park phase alone (keeping clear of the forecast human, ending on the nearest
        location's limit circle) instead of standing still, and searches again at the next
        trigger (False: it stands still, the paper's behaviour).
    """

    name: str = "dynamic"
    replan: bool = True
    init_mode: Literal["outer", "nearest"] = "nearest"
    human_obstacles: HumanObstacles = HumanObstacles("current")
    park: bool = False
    waits: tuple[int, ...] = (0,)
    evade: bool = False

    def __post_init__(self) -> None:
        if not self.name or not all(ch.isalnum() or ch in "_-" for ch in self.name):
            raise ConfigError(f"mode name must be a non-empty word of letters, digits, _ or -, got {self.name!r}")
        if self.init_mode not in ("outer", "nearest"):
            raise ConfigError(f"mode {self.name}: init_mode must be outer or nearest, got {self.init_mode!r}")
        waits = tuple(self.waits)
        if (not waits or waits[0] != 0 or any(not isinstance(w, int) or isinstance(w, bool) or w < 0 for w in waits)
                or len(set(waits)) != len(waits)):
            raise ConfigError(f"mode {self.name}: waits must be distinct integers >= 0 starting with 0, got {list(waits)}")
        object.__setattr__(self, "waits", waits)
        if self.evade and not (self.replan and self.park):
            raise ConfigError(f"mode {self.name}: evade needs replan: true and park: true (it plans a park phase "
                              "alone when a trigger finds no plan)")


SINGLE = ModeConfig("single", replan=False, init_mode="outer", human_obstacles=HumanObstacles("placements"))
DYNAMIC = ModeConfig("dynamic", replan=True, init_mode="nearest", human_obstacles=HumanObstacles("current"))
SINGLE_IN_TIME = ModeConfig("single_in_time", replan=False, init_mode="nearest", human_obstacles=HumanObstacles("moving"),
                            park=True, waits=(0, 10, 20, 40))
"""Single planning in time: the forecast human as a moving disc over the whole horizon, waits, a final park."""
DYNAMIC_IN_TIME = ModeConfig("dynamic_in_time", replan=True, init_mode="nearest",
                             human_obstacles=HumanObstacles("moving"), park=True, waits=(0, 10, 20, 40))
"""Dynamic LGP in time: as :data:`SINGLE_IN_TIME`, re-planned and re-optimised at every trigger."""


@dataclass(frozen=True)
class Candidate:
    """One skeleton of a search with its timing variants' NLPs.

    Attributes:
      skeleton: the actions.
      index: its position in the search's lexicographic enumeration (the tie-break).
      variants: ``(phases, problem)`` per timing variant, the one without a wait first.
    """

    skeleton: Skeleton
    index: int
    variants: tuple[tuple[tuple[Phase, ...], NLPProblem], ...]

    @property
    def problem(self) -> NLPProblem:
        """The NLP without a wait (the one ranked)."""
        return self.variants[0][1]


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


def check_forecast(forecast: HumanForecast, config: PlannerConfig) -> None:
    """Raise :class:`ConfigError` when ``forecast``'s step is not the planner's (one time base)."""
    if abs(float(forecast.dt) - float(config.dt)) > 1e-12:
        raise ConfigError(f"the human forecast has dt = {forecast.dt!r} s but the planner plans at dt = {config.dt!r} s; "
                          "build the forecast at the planner's step")


def park_end(forecast: HumanForecast, mode: ModeConfig, elapsed: int = 0) -> int | None:
    """The plan step a park phase ends at: the forecast's last step (None without ``mode.park``)."""
    return elapsed + forecast.n_steps - 1 if mode.park and forecast.n_steps > 1 else None


def occupied_move(phases: Sequence[Phase], forecast: HumanForecast, task: SegmentTask) -> int | None:
    """Index (among the skeleton's actions) of the first move into a location the forecast human
    occupies (inside its area circle) at some step of that move or of the holds after it."""
    n = forecast.n_steps
    if n == 0:
        return None
    actions = [p for p in phases if not p.free]
    for i, phase in enumerate(actions):
        if phase.action[0] != "move":
            continue
        end = phase.end
        for later in actions[i + 1:]:
            if later.action[0] == "move":
                break
            end = later.end
        lo, hi = phase.start + 1, min(end, n - 1)
        if lo > hi:
            continue
        if np.any(location_mask(forecast.positions[lo: hi + 1], [task.scene.location(phase.location)])):
            return i
    return None


def phases_problem(task: SegmentTask, phases: Sequence[Phase], x0: np.ndarray, x_prev: np.ndarray | None,
                   forecast: HumanForecast, mode: ModeConfig, config: PlannerConfig, problem_id: str) -> NLPProblem:
    """The NLP of timed ``phases`` from ``x0`` with the mode's initialisation and human discs."""
    horizon = phases[-1].end
    humans = human_obstacles(forecast, task.scene, mode.human_obstacles, horizon)
    problem = phases_nlp(phases, task.scene, x0, problem_id=problem_id, init_mode=mode.init_mode,
                         extra_obstacles=humans, weights=config.weights, dt=config.dt, margin=config.margin)
    return _with_previous(problem, x_prev)


def candidate_variants(
    task: SegmentTask,
    skeleton: Skeleton,
    x0: np.ndarray,
    x_prev: np.ndarray | None,
    forecast: HumanForecast,
    mode: ModeConfig,
    config: PlannerConfig,
    problem_id: str,
) -> tuple[tuple[tuple[Phase, ...], NLPProblem], ...]:
    """``(phases, problem)`` of every timing variant of ``skeleton`` (module docstring), no wait first."""
    park = park_end(forecast, mode)
    nominal = timed_phases(skeleton, config.durations, park_until=park)
    waits = [0]
    where = None
    if len(mode.waits) > 1:
        where = occupied_move(nominal, forecast, task)
        if where is not None:
            waits = list(mode.waits)
    out = []
    for w in waits:
        phases = nominal if w == 0 else timed_phases(skeleton, config.durations, wait_before=where, wait=w,
                                                      park_until=park)
        pid = problem_id if w == 0 else f"{problem_id}|w{w}"
        out.append((tuple(phases), phases_problem(task, phases, x0, x_prev, forecast, mode, config, pid)))
    return tuple(out)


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
    """The NLP of ``skeleton`` from ``x0`` with the mode's initialisation and human discs (no wait): the
    first of :func:`candidate_variants`, without building the others."""
    phases = timed_phases(skeleton, config.durations, park_until=park_end(forecast, mode))
    return phases_problem(task, phases, x0, x_prev, forecast, mode, config, problem_id)


def _with_previous(problem: NLPProblem, x_prev: np.ndarray | None) -> NLPProblem:
    if x_prev is None:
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
    phases: Sequence[Phase],
    elapsed_plan_steps: int,
    x0: np.ndarray,
    x_prev: np.ndarray | None,
    forecast: HumanForecast,
    mode: ModeConfig,
    config: PlannerConfig,
    warm: NLPSolution | None,
    warm_shift: int,
    problem_id: str,
) -> tuple[NLPProblem, list[Phase]]:
    """``(problem, phases)``: the running plan's NLP from now and its phases from now (rebased to 0).

    Args:
      task: the task.
      phases: the running plan's timed phases (plan steps; all of them).
      elapsed_plan_steps: steps of the plan executed so far.
      x0, x_prev: the robot's position now and one step before.
      forecast: the human from now.
      mode, config: settings (a park phase is re-timed to end with ``forecast``).
      warm: the previous solution of this plan (warm start), or None.
      warm_shift: steps elapsed since ``warm``'s ``x_0``.
      problem_id: the NLP's id.
    """
    first, done = remaining_phases(phases, elapsed_plan_steps)
    rest = rebased(phases[first:])
    if mode.park:
        rest = with_park(rest, park_end(forecast, mode, done))
    full = phases_nlp(rest, task.scene, x0, problem_id=problem_id, init_mode=mode.init_mode,
                      weights=config.weights, dt=config.dt, margin=config.margin)
    problem = shift_problem(full, done)
    humans = human_obstacles(forecast, task.scene, mode.human_obstacles, problem.T)
    static = tuple(full.obstacles)
    init, multipliers = (problem.init, None)
    if warm is not None:
        init, multipliers = shifted_warm_start(warm, warm_shift, problem.T)
    problem = dataclasses.replace(problem, obstacles=static + humans, init=np.asarray(init, float),
                                  init_multipliers=multipliers)
    return _with_previous(problem, x_prev), rest


__all__ = [
    "Action", "Candidate", "ModeConfig", "PlannerConfig", "Skeleton", "actions_of", "candidate_problem",
    "candidate_variants", "check_forecast", "park_end", "rank_order", "remaining_phases", "remaining_problem",
    "search_skeletons", "shift_problem", "skeleton_phases",
]
