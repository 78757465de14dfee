"""The simulated world at the planner's step (10 Hz): the robot follows its trajectory, objects attach and detach, clearance is checked.

One :func:`execute_step` moves the world from step ``t`` to ``t + 1``:

* the robot moves to the next point of its plan's trajectory (or stays where it is
  without a plan or after its end);
* at the last step of a ``pick X L`` phase the object attaches to the robot when the pick
  is possible there (robot inside ``L``'s area circle, ``X`` resting on ``L``, the robot
  free, the human not carrying ``X``); at the last step of a ``place X L`` phase it
  detaches onto ``L`` (robot inside ``L``'s area and carrying ``X``) and rests at
  ``c_L + place_depth r_obs(L) (x - c_L) / ||x - c_L||``, on the furniture beside the
  robot. A pick or place that is not possible is recorded and not performed;
* clearance at ``t + 1``: with ``rho`` the robot radius, the robot collides with a
  furniture or chair disc ``(c, r)`` when ``||x - c|| - r - rho < -tol`` and with the true
  human (present at ``t + 1``, radius ``r_h``) when ``||x - p_{t+1}|| - r_h - rho < -tol``.

Objects the robot never touched are where the task says at each step (their recorded
track for the human's objects, else their start).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lgpjax.errors import ConfigError
from lgpjax.lgp.phases import DEFAULT_DT, Phase
from lgpjax.lgp.task import SegmentTask

CARRY_HEIGHT = 1.0  # m, z of an object the robot carries (drawing only)


@dataclass(frozen=True)
class ExecutorConfig:
    """Settings of the simulated execution.

    Attributes:
      clearance_tolerance: a clearance below ``-clearance_tolerance`` (m) is a collision
        (the NLP's own feasibility tolerance is 1e-3 m).
      stop_on_collision: end the run at the first collision (False: record it and go on,
        so that the rest of the run is still measured; the run fails either way).
      place_depth: a placed object rests at this fraction of the location's obstacle
        radius from its centre, towards the robot.
    """

    clearance_tolerance: float = 2e-3
    stop_on_collision: bool = False
    place_depth: float = 0.5

    def __post_init__(self) -> None:
        if not self.clearance_tolerance >= 0:
            raise ConfigError(f"executor.clearance_tolerance must be >= 0, got {self.clearance_tolerance!r}")
        if not 0 <= self.place_depth <= 1:
            raise ConfigError(f"executor.place_depth must be in [0, 1], got {self.place_depth!r}")


@dataclass(frozen=True)
class Collision:
    """The robot disc overlaps ``name`` at ``step`` by ``-clearance`` metres.

    ``robot_speed`` / ``human_speed``: their speeds (m/s) over the step into the collision
    (who walked into whom).
    """

    step: int
    name: str
    clearance: float
    robot_speed: float = 0.0
    human_speed: float = 0.0

    def describe(self) -> str:
        return (f"collision with {self.name} at step {self.step} (clearance {self.clearance:.3f} m, "
                f"robot {self.robot_speed:.2f} m/s)")


@dataclass
class World:
    """The simulated state at ``step``.

    Attributes:
      step: the current planner step.
      robot: ``(x, y)`` of the robot now; robot_prev: at the step before.
      carry: the object the robot holds, or None.
      touched: positions of the objects the robot has picked (carried or placed since).
      placed: objects the robot has placed, in order.
      events: executed and refused picks / places ``{"step", "action", "done", "why"}``.
      min_clearance: the smallest clearance (m) so far to each disc (furniture by location
        name, chairs by name, ``human``).
    """

    step: int
    robot: np.ndarray
    robot_prev: np.ndarray
    carry: str | None = None
    touched: dict[str, np.ndarray] = field(default_factory=dict)
    placed: list[str] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    min_clearance: dict[str, float] = field(default_factory=dict)

    @staticmethod
    def start(task: SegmentTask) -> "World":
        x0 = np.asarray(task.robot_start, dtype=float)
        return World(step=0, robot=x0.copy(), robot_prev=x0.copy())

    def object_xyz(self, task: SegmentTask) -> dict[str, np.ndarray]:
        """Every task object's position now."""
        out = {}
        for obj in task.objects:
            if obj == self.carry:
                out[obj] = np.array([self.robot[0], self.robot[1], CARRY_HEIGHT])
            elif obj in self.touched:
                out[obj] = self.touched[obj]
            else:
                out[obj] = task.object_position(obj, self.step)
        return out


def scene_discs(task: SegmentTask) -> list[tuple[str, np.ndarray, float]]:
    """``(name, centre, radius)`` of the furniture (named by location) and chair discs."""
    discs = [(loc.name, np.asarray(loc.center, float), float(loc.obstacle_radius)) for loc in task.scene.locations]
    discs += [(c.name, np.asarray(c.center, float), float(c.radius)) for c in task.scene.chairs]
    return discs


def clearances(task: SegmentTask, robot_xy: np.ndarray, step: int) -> list[tuple[str, float]]:
    """``(name, ||x - c|| - r - rho)`` for every furniture / chair disc and the true human at ``step``."""
    rho = task.scene.robot_radius
    x = np.asarray(robot_xy, float)
    out = [(name, float(np.linalg.norm(x - c) - r - rho)) for name, c, r in scene_discs(task)]
    p = task.human.position(step)
    if p is not None:
        out.append(("human", float(np.linalg.norm(x - p) - task.human.radius - rho)))
    return out


def _pick_refusal(task: SegmentTask, world: World, obj: str, location: str) -> str | None:
    loc = task.scene.location(location)
    if not loc.contains(world.robot):
        return f"robot is not inside {location}'s area"
    if world.carry is not None:
        return f"robot already carries {world.carry}"
    if obj in task.human.carrying(world.step):
        return f"the human carries {obj}"
    where = world.object_xyz(task)[obj]
    if task.scene.location_at(where) != location:
        return f"{obj} does not rest on {location}"
    return None


def _place_refusal(task: SegmentTask, world: World, obj: str, location: str) -> str | None:
    if world.carry != obj:
        return f"robot does not carry {obj}"
    if not task.scene.location(location).contains(world.robot):
        return f"robot is not inside {location}'s area"
    return None


def execute_step(
    task: SegmentTask, world: World, target: np.ndarray | None, ending: Phase | None, config: ExecutorConfig,
    *, dt: float = DEFAULT_DT,
) -> list[Collision]:
    """Advance ``world`` by one step (module docstring); returns the collisions at the new step.

    Args:
      task: the task.
      world: the state at step ``t`` (updated in place to ``t + 1``).
      target: the robot's position at ``t + 1`` (None: stay).
      ending: the plan phase whose last step is ``t + 1`` (its pick / place takes effect), or None.
      config: executor settings.
      dt: the planner step (s; the planner config's), for the speeds of a collision.
    """
    world.robot_prev = world.robot
    if target is not None:
        world.robot = np.asarray(target, dtype=float).copy()
    world.step += 1
    if ending is not None and ending.action[0] in ("pick", "place"):
        _, obj, location = ending.action
        if ending.action[0] == "pick":
            why = _pick_refusal(task, world, obj, location)
            if why is None:
                world.carry = obj
                world.touched[obj] = np.array([world.robot[0], world.robot[1], CARRY_HEIGHT])
        else:
            why = _place_refusal(task, world, obj, location)
            if why is None:
                loc = task.scene.location(location)
                c = np.asarray(loc.center, float)
                d = world.robot - c
                n = float(np.linalg.norm(d))
                u = d / n if n > 1e-12 else np.array([1.0, 0.0])
                xy = c + config.place_depth * loc.obstacle_radius * u
                z = float(task.object_start[obj][2])
                world.touched[obj] = np.array([xy[0], xy[1], z])
                world.carry = None
                world.placed.append(obj)
        world.events.append({"step": world.step, "action": list(ending.action), "done": why is None, "why": why})
    tol = config.clearance_tolerance
    gaps = clearances(task, world.robot, world.step)
    for name, gap in gaps:
        world.min_clearance[name] = min(gap, world.min_clearance.get(name, np.inf))
    hits = [(name, gap) for name, gap in gaps if gap < -tol]
    if not hits:
        return []
    robot_speed = float(np.linalg.norm(world.robot - world.robot_prev)) / dt
    now, before = task.human.position(world.step), task.human.position(world.step - 1)
    human_speed = float(np.linalg.norm(now - before)) / dt if now is not None and before is not None else 0.0
    return [Collision(world.step, name, gap, robot_speed, human_speed if name == "human" else 0.0)
            for name, gap in hits]
