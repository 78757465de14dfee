"""One planning task: the static description a planner run starts from.

A :class:`SegmentTask` holds everything a single-planning or Dynamic LGP run of one
segment needs, all host-side and fixed for the run:

* the symbolic problem (objects, initial and goal facts) in its domain;
* the 2-D scene (locations, chairs) and the robot's start;
* the objects' initial positions, and for the objects the *human* moves, their
  recorded positions per planner step (``object_tracks``);
* the true human (:class:`lgpjax.geometry.HumanForecast` from step 0): what the
  executor checks clearance against and, for ground-truth planning, what the planner
  is told;
* the human's original duration, for the task-time metric.

Tasks come from a recording (:func:`lgpjax.lgp.ground_truth.ground_truth_task`) or
are built directly (tests, scripted scenarios) with :func:`make_task`.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from lgpjax.data.format import FRAME_RATE_HZ
from lgpjax.errors import LgpjaxError
from lgpjax.geometry.forecast import HumanForecast
from lgpjax.lgp.phases import DEFAULT_DT
from lgpjax.geometry.scene import Scene
from lgpjax.symbolic import Domain, Problem, ground, make_problem
from lgpjax.symbolic.problem import Fact

FRAMES_PER_STEP = int(round(FRAME_RATE_HZ * DEFAULT_DT))
"""Recording frames per planner step at the default rates (a run's: ``PlannerConfig.frames_per_step``)."""


class TaskError(LgpjaxError):
    """A planning task is inconsistent (the message names the task and the field)."""


@dataclass(frozen=True, eq=False)
class SegmentTask:
    """The static description of one planner run.

    Attributes:
      name: label, e.g. ``"p1_1:5233-12721"``.
      domain: the PDDL domain.
      problem: the symbolic problem (initial state and goal of the whole segment).
      scene: locations and chairs.
      objects: the task's objects (those the segment moves), in a fixed order.
      object_start: object -> ``(x, y, z)`` at step 0.
      object_tracks: object -> ``[n, 3]`` positions at steps ``0 .. n - 1`` for objects the
        human moves (held at the last row afterwards, until the robot picks the object).
      human: the true human from step 0 (absent after its last step).
      human_objects: objects the (degraded) human carries.
      human_duration_frames: the human's original duration of the whole segment in
        recording frames (the denominator of the task-time reduction).
      segment: JSON-ready origin of the task (recording, start, end, ...), or ``{}``.
      frames_per_step: recording frames per planner step.
    """

    name: str
    domain: Domain
    problem: Problem
    scene: Scene
    objects: tuple[str, ...]
    object_start: Mapping[str, np.ndarray]
    human: HumanForecast
    object_tracks: Mapping[str, np.ndarray] = field(default_factory=dict)
    human_objects: tuple[str, ...] = ()
    human_duration_frames: int = 0
    segment: Mapping = field(default_factory=dict)
    frames_per_step: int = FRAMES_PER_STEP

    def __post_init__(self) -> None:
        missing = [o for o in self.objects if o not in self.object_start]
        if missing:
            raise TaskError(f"task {self.name}: object_start has no position for {missing}")
        for obj, track in self.object_tracks.items():
            if obj not in self.objects:
                raise TaskError(f"task {self.name}: object_tracks has {obj!r}, which is not a task object")
            arr = np.asarray(track, dtype=float)
            if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1 or not np.all(np.isfinite(arr)):
                raise TaskError(f"task {self.name}: object_tracks[{obj!r}] must be a finite [n >= 1, 3] array, "
                                f"got shape {list(arr.shape)}")
        for obj, xyz in self.object_start.items():
            arr = np.asarray(xyz, dtype=float)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise TaskError(f"task {self.name}: object_start[{obj!r}] must be a finite (x, y, z), got {xyz!r}")
        if self.frames_per_step < 1:
            raise TaskError(f"task {self.name}: frames_per_step must be >= 1, got {self.frames_per_step}")

    @functools.cached_property
    def grounded(self):
        """The grounded problem (:func:`lgpjax.symbolic.ground`), built once per task."""
        return ground(self.domain, self.problem)

    @property
    def robot_start(self) -> tuple[float, float]:
        return self.scene.robot_start

    @property
    def human_end_step(self) -> int:
        """Steps with a human: the human is present at steps ``0 .. human_end_step - 1``."""
        return self.human.n_steps

    @property
    def robot_objects(self) -> tuple[str, ...]:
        """The task's objects the human does not carry: the robot's share."""
        return tuple(o for o in self.objects if o not in self.human_objects)

    @property
    def goal_locations(self) -> dict[str, str]:
        """Object -> the location of its goal ``on`` fact."""
        return {f[1]: f[2] for f in self.problem.goal_pos if f[0] == "on" and len(f) == 3}

    def object_position(self, obj: str, step: int) -> np.ndarray:
        """Where ``obj`` is at ``step`` if the robot never touched it: its track, else its start."""
        track = self.object_tracks.get(obj)
        if track is None:
            return np.asarray(self.object_start[obj], dtype=float)
        track = np.asarray(track, dtype=float)
        return track[min(max(step, 0), track.shape[0] - 1)]


def make_task(
    name: str,
    domain: Domain,
    scene: Scene,
    object_start: Mapping[str, Sequence[float]],
    init: set[Fact] | frozenset[Fact],
    goal: set[Fact] | frozenset[Fact],
    human: HumanForecast,
    *,
    object_tracks: Mapping[str, np.ndarray] | None = None,
    human_objects: Sequence[str] = (),
    human_duration_frames: int | None = None,
    segment: Mapping | None = None,
) -> SegmentTask:
    """A task from its pieces (objects typed ``object``; the domain's constants are added)."""
    objects = tuple(object_start)
    problem = make_problem(domain, {o: "object" for o in objects}, init, goal, name=name)
    duration = human_duration_frames if human_duration_frames is not None else human.n_steps * FRAMES_PER_STEP
    return SegmentTask(
        name=name,
        domain=domain,
        problem=problem,
        scene=scene,
        objects=objects,
        object_start={o: np.asarray(v, dtype=float) for o, v in object_start.items()},
        human=human,
        object_tracks={o: np.asarray(t, dtype=float) for o, t in (object_tracks or {}).items()},
        human_objects=tuple(human_objects),
        human_duration_frames=int(duration),
        segment=dict(segment or {}),
    )
