"""Long-term prediction of a whole task: policy -> actions -> goals -> chained network predictions.

:func:`predict_forecast` is the planner's entry point::

    from predict.rollout import load_default_model, predict_forecast
    model = load_default_model()                      # trains the default config first if needed
    forecast, details = predict_forecast(model, recording, segment, seed=0)

For a task segment of a recording (:func:`predict_forecast`: from its start; :func:`segment_job`:
from any frame of it, the human observed there) it

1. builds the task (its objects, where they are now, where they end, the object the human carries
   now) and draws plans from the MaxEnt policy (``predict.policy``; stochastic by ``seed``; horizon
   ``4 k + rollout.policy_horizon_slack`` for k objects): ``rollout.plan_samples`` of them, plus
   ``rollout.first_pick_samples`` per way to start with a pick (:func:`candidate_plans`), without
   their symbolic cycles, keeping the one the human would walk least for, its first leg weighted by
   where the human faces (:func:`choose_plan`, :func:`plan_legs`);
2. turns each action into goals (``predict.goals``): ``go_L`` walks to the stance in front of the
   next hand target at L (the object to pick, or the closest free point to place on), with
   pelvis sub-goals one second's walk ahead of the human's progress along the path, at a walking
   speed drawn per walk; ``pick`` / ``place`` is one call of the hand network with the object /
   placement point as goal; a pick takes the task object of its kind at L that the plan's choice
   resolved (:func:`plan_legs`: the least leg cost from where the plan has the human);
3. chains the networks at 10 Hz: every call sees the last ``1 + n_obs`` poses (the recorded ones
   before the prediction moment, then its own predictions), canonicalised at the latest, and
   predicts ``n_pred`` poses; a walk ends once the pelvis is within ``arrive_tolerance`` of its
   stance, or after ``max_walk_factor`` times the schedule's duration. :func:`predict_many` runs
   many predictions at once, batching their network calls;
4. returns the planner's :class:`lgpjax.geometry.forecast.HumanForecast` (pelvis ``(x, y)`` per 10 Hz
   step, step 0 = the prediction moment; ``human-carry`` intervals from each grasp step to its release
   step) and a :class:`LongTermPrediction` with the full-body poses, the plan, the events and the
   ``human-at`` timeline.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data.records import Recording
from lgpjax.data.scene_from_data import scene_from_recording
from lgpjax.data.segments import TaskSegment
from lgpjax.geometry.forecast import CarryInterval, HumanForecast
from lgpjax.geometry.regions import location_mask
from lgpjax.geometry.scene import Scene
from predict.config import PredictConfig, load_predict_config
from predict.errors import PredictError
from predict.features import (
    GO_ACTIONS,
    PICK_ACTIONS,
    build_mdp,
    object_kind,
    strip_cycles,
    task_instance,
    task_instance_at,
)
from predict.goals import (
    arc_length_of,
    closest_free_point,
    path_length,
    point_at,
    rest_height,
    stance,
    surface_points,
    walk_duration,
    walk_time_at,
    walked_distance,
    walking_path,
)
from predict.policy import TaskPolicy, read_policy_file
from predict.poses import canonicalise, frame_of, heading, pelvis_positions, uncanonicalise
from predict.train import (
    NETWORK_BY_NAME,
    TrainedNetwork,
    load_network,
    make_model,
    stats_arrays,
)


@dataclass(frozen=True)
class PlannedEvent:
    """One action of the predicted plan as executed: the steps it spans, its object and hand / pelvis goal."""

    action: str
    location: str
    obj: str
    first_step: int
    last_step: int
    goal: tuple[float, float, float]


@dataclass(frozen=True)
class LongTermPrediction:
    """Everything a long-term prediction produced, beyond the forecast.

    Attributes:
      recording, start, end: the segment (120 Hz frames).
      seed: the seed of the stochastic choices.
      poses: ``[N, 66]`` predicted full-body poses at 10 Hz (world frame); row 0 = the recorded pose
        at the segment start.
      positions: ``[N, 2]`` pelvis ``(x, y)`` of ``poses`` (the forecast's positions).
      actions: the sampled symbolic plan (no-op stays removed).
      solved: whether the plan reaches the task's goal.
      events: the executed actions with their steps and goals.
      carries: the ``human-carry`` intervals (steps, inclusive).
      human_at: location -> ``bool [N]``, pelvis inside the location's area circle.
    """

    recording: str
    start: int
    end: int
    seed: int
    poses: np.ndarray
    positions: np.ndarray
    actions: tuple[str, ...]
    solved: bool
    events: tuple[PlannedEvent, ...]
    carries: tuple[CarryInterval, ...]
    human_at: dict[str, np.ndarray] = field(default_factory=dict)

    def to_json(self) -> dict:
        def spans(mask: np.ndarray) -> list[list[int]]:
            edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
            return [[int(a), int(b) - 1] for a, b in zip(edges[::2], edges[1::2])]

        return {
            "recording": self.recording, "start": self.start, "end": self.end, "seed": self.seed,
            "n_steps": len(self.poses), "actions": list(self.actions), "solved": self.solved,
            "events": [{"action": e.action, "location": e.location, "object": e.obj, "first_step": e.first_step,
                        "last_step": e.last_step, "goal": [round(g, 4) for g in e.goal]} for e in self.events],
            "carries": [{"obj": c.obj, "start": c.start, "end": c.end} for c in self.carries],
            "human_at": {loc: spans(m) for loc, m in self.human_at.items()},
        }


class MotionPredictor:
    """The trained hand-goal and pelvis-goal networks behind one jitted ``apply``.

    :meth:`predict_batch` runs ``B`` calls of one network at once (in chunks of :data:`CALL_WIDTH`, so that one
    shape compiles and a window's prediction does not depend on its batch).
    """

    def __init__(self, config: PredictConfig, hand: TrainedNetwork, pelvis: TrainedNetwork):
        self.config = config
        self.networks = {"hand": hand, "pelvis": pelvis}
        self.stats = {k: stats_arrays(n.stats) for k, n in self.networks.items()}
        self._apply = jax.jit(make_model(config).apply)

    def predict_batch(self, kind: str, histories: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """``[B, n_pred, 66]`` world poses after ``histories [B, 1 + n_obs, 66]`` towards ``goals [B, 3]``.

        Each window is canonicalised at its own latest pose (origin ``o``, heading ``phi``), its goal
        seen from there as ``Rz(-phi) (g - (o, 0))``, and the prediction mapped back to the world.
        """
        net = self.networks[kind]
        return apply_windows(self._apply, net.params, self.stats[kind], histories,
                             self.config.windows.observed_steps, goals)


CALL_WIDTH = 64
"""Windows per network call: a batch is cut into chunks of this many, the last one padded. With one shape for every
call a window's prediction does not depend on which other windows share its call (XLA's float results for one row
can differ between batch shapes), so :func:`predict_many` equals running its jobs one at a time."""


def apply_windows(apply, params, stats, histories: np.ndarray, n_obs: int, goals: np.ndarray | None = None
                  ) -> np.ndarray:
    """``[B, n_pred, 66]`` world poses of one network call ``apply(params, local, goal, goal_mask, stats)`` after
    ``histories [B, 1 + n_obs, 66]`` (see :meth:`MotionPredictor.predict_batch`); ``goals [B, 3]`` in the world,
    or None for the goal input held at zero (mask 0). Run in chunks of :data:`CALL_WIDTH` windows."""
    histories = np.asarray(histories, np.float64)
    B = histories.shape[0]
    origin, phi = frame_of(histories[:, n_obs])
    local = canonicalise(histories, origin, phi, n_obs)
    if goals is None:
        goal, mask = np.zeros((B, 3)), np.zeros((B,))
    else:
        goals = np.asarray(goals, np.float64)
        c, s = np.cos(phi), np.sin(phi)
        dx, dy = goals[:, 0] - origin[:, 0], goals[:, 1] - origin[:, 1]
        goal = np.stack([c * dx + s * dy, -s * dx + c * dy, goals[:, 2]], axis=-1)
        mask = np.ones((B,))
    chunks = []
    for lo in range(0, B, CALL_WIDTH):
        rows = np.arange(lo, lo + CALL_WIDTH).clip(max=B - 1)  # the last chunk padded with its last window
        out = apply(params, jnp.asarray(local[rows], jnp.float32), jnp.asarray(goal[rows], jnp.float32),
                    jnp.asarray(mask[rows], jnp.float32), stats)
        chunks.append(np.asarray(out, np.float64)[: min(CALL_WIDTH, B - lo)])
    out = np.concatenate(chunks)
    return np.stack([uncanonicalise(out[b], origin[b], phi[b], float(histories[b, -1, 5])) for b in range(B)])


@dataclass
class ModelBundle:
    """What :func:`predict_forecast` needs: settings, the task policy and the two goal networks."""

    config: PredictConfig
    policy: TaskPolicy
    predictor: MotionPredictor

    @staticmethod
    def load(config: PredictConfig, workdir: Path | None = None) -> ModelBundle:
        """From ``workdir`` (default ``config.resolved_workdir()``): ``policy.json`` and the goal networks."""
        workdir = Path(workdir) if workdir is not None else config.resolved_workdir()
        from predict.identity import check_model_file, read_identity

        policy, doc = read_policy_file(workdir / "policy.json")
        check_model_file(workdir / "policy.json", doc.get("identity"), read_identity(workdir))
        hand = load_network(config, NETWORK_BY_NAME["hand_goal"], workdir)
        pelvis = load_network(config, NETWORK_BY_NAME["pelvis_goal"], workdir)
        return ModelBundle(config, policy, MotionPredictor(config, hand, pelvis))


def load_default_model(config_path: str | Path | None = None, *, train_if_missing: bool = True,
                       progress: bool = True) -> ModelBundle:
    """The trained model of ``config_path`` (default: the built-in default settings).

    When its checkpoints are missing and ``train_if_missing``, trains it first with
    :func:`predict.pipeline.train_all` (the default config took 8.4 minutes on a shared 2-core CPU).
    """
    config = load_predict_config(config_path)
    try:
        return ModelBundle.load(config)
    except PredictError:
        if not train_if_missing:
            raise
    from predict.pipeline import train_all

    train_all(config, progress=progress)
    return ModelBundle.load(config)


def observed_history(recording: Recording, frame: int, n_obs: int, frame_step: int) -> np.ndarray:
    """The recorded poses ``[1 + n_obs, 66]`` at ``frame - frame_step k`` (k = n_obs .. 0), clamped at frame 0."""
    frames = np.clip(frame - frame_step * np.arange(n_obs, -1, -1), 0, recording.n_frames - 1)
    return np.asarray(recording.human[frames], np.float64)


@dataclass(frozen=True)
class ObservedHuman:
    """What a prediction starts from: the human's recent motion and the objects now.

    Attributes:
      history: ``[1 + n_obs, 66]`` world poses at the network's rate, the last one = now.
      objects: every movable object's ``(x, y, z)`` now.
      fixed_offsets: the participant's body offsets (pelvis position, goal heights).
      held: the object the human carries now, or None.
    """

    history: np.ndarray
    objects: dict[str, np.ndarray]
    fixed_offsets: dict[str, float]
    held: str | None = None


def observe_recording(recording: Recording, frame: int, config: PredictConfig) -> ObservedHuman:
    """The recorded human at ``frame``: its last ``1 + n_obs`` poses and the objects (nothing held; a
    :func:`segment_job` sets the object carried from its task instance)."""
    w = config.windows
    history = observed_history(recording, frame, w.observed_steps, w.frame_step)
    objects = {o: np.asarray(recording.objects[o][frame, :3], float) for o in fmt.MOVABLE_OBJECTS}
    return ObservedHuman(history, objects, dict(recording.fixed_offsets))


class _Rollout:
    """Mutable state of one long-term prediction (poses so far, objects, events).

    Its network calls are generator steps (:meth:`call` yields ``(kind, window, goal)`` and receives
    the predicted poses), so that :func:`predict_many` can batch the calls of many rollouts.
    """

    def __init__(self, bundle: ModelBundle, observed: ObservedHuman, scene: Scene, rng: np.random.Generator):
        cfg = bundle.config
        self.bundle, self.scene, self.rng = bundle, scene, rng
        self.offsets = observed.fixed_offsets
        self.rc = cfg.rollout
        self.n_obs = cfg.windows.observed_steps
        self.history = np.asarray(observed.history, np.float64)
        self.poses = [self.history[-1]]  # step 0 = now
        self.objects = {o: np.asarray(p, float).copy() for o, p in observed.objects.items()}
        self.events: list[PlannedEvent] = []
        self.carries: list[CarryInterval] = []
        self.held: tuple[str, int] | None = (observed.held, 0) if observed.held else None
        # pelvis goal height: the standing pelvis height of the observed poses (base z + pelvis offset)
        self.pelvis_height = float(np.median(self.history[:, 2]) + self.offsets.get("pelvisTransZ", 0.0))

    @property
    def step(self) -> int:
        return len(self.poses) - 1

    def pelvis(self) -> np.ndarray:
        return pelvis_positions(np.asarray(self.poses[-1:]), self.offsets)[0]

    def _window(self) -> np.ndarray:
        rows = list(self.history[:-1]) + self.poses
        return np.asarray(rows[-(self.n_obs + 1):])

    def call(self, kind: str, goal: np.ndarray):
        new = yield (kind, self._window(), np.asarray(goal, float))
        self.poses.extend(list(new))
        return new

    def resting(self) -> np.ndarray:
        held = {self.held[0]} if self.held else set()
        return np.array([p for o, p in self.objects.items() if o not in held]).reshape(-1, 3)

    def walk(self, location: str, target_xyz: np.ndarray):
        """Pelvis-network calls along the path to the stance for ``target_xyz`` at ``location``."""
        loc = self.scene.location(location)
        here = self.pelvis()
        goal_xy = stance(loc, target_xyz[:2], here, self.rc.reach_distance, self.scene.human_radius)
        path = walking_path(here, goal_xy, self.scene, self.rc.clearance)
        length = path_length(path)
        speed = float(self.rng.uniform(*self.rc.walk_speed_range))
        duration, _ = walk_duration(length, speed, self.rc.ramp_s)
        first = self.step + 1
        chunk = self.bundle.config.windows.predicted_steps / self.bundle.config.windows.rate_hz
        calls = int(np.ceil(self.rc.max_walk_factor * max(duration, chunk) / chunk))
        for _ in range(calls):
            progress = arc_length_of(path, self.pelvis())
            t = walk_time_at(progress, length, speed, self.rc.ramp_s)
            sub = point_at(path, walked_distance(t + chunk, length, speed, self.rc.ramp_s))
            yield from self.call("pelvis", np.array([sub[0], sub[1], self.pelvis_height]))
            if np.linalg.norm(self.pelvis() - goal_xy) <= self.rc.arrive_tolerance:
                break
        self.events.append(PlannedEvent(f"go_{location}", location, "", first, self.step,
                                        (float(goal_xy[0]), float(goal_xy[1]), self.pelvis_height)))

    def manipulate(self, action: str, location: str, obj: str, target_xyz: np.ndarray):
        first = self.step + 1
        yield from self.call("hand", target_xyz)
        self.events.append(PlannedEvent(action, location, obj, first, self.step,
                                        tuple(float(v) for v in target_xyz)))
        if action == "place":
            obj_held, since = self.held
            self.carries.append(CarryInterval(obj_held, since, self.step))
            self.objects[obj_held] = np.asarray(target_xyz, float)
            self.held = None
        else:
            self.held = (obj, self.step)


def _plan_targets(state: _Rollout, actions: tuple[str, ...], task_objects: tuple[str, ...],
                  where: dict[str, str], at: PlanStart, facing_weight: float, held: str | None = None
                  ) -> list[list]:
    """Per action ``[action, location, object, hand target]`` (the target None until the rollout sets it); the
    objects as :func:`plan_legs` resolves them from ``at`` (the rule the plan was chosen by); ``held``: the
    object carried at the start."""
    xy = {o: np.asarray(p[:2], float) for o, p in state.objects.items()}
    location = at.location if at.location is not None else state.scene.location_at(state.pelvis())
    out = []
    for leg in plan_legs(actions, task_objects, where, at.start, xy, state.scene, location, held or "",
                         at.facing, facing_weight):
        if leg.action in PICK_ACTIONS and not leg.obj:
            raise PredictError(f"plan picks a {PICK_ACTIONS[leg.action]} at {leg.location}, where no task object "
                               f"of that kind is")
        out.append([leg.action, leg.location, leg.obj, None])
    return out


def facing_direction(pose: np.ndarray) -> np.ndarray:
    """The unit ``(x, y)`` direction the human faces at ``pose [66]``: the base frame's ``-y`` axis (the MoGaze
    body faces ``-y``, :data:`lgpjax.data.human_model.EYE_POINT`), ``Rz(phi) (0, -1) = (sin phi, -cos phi)``
    with ``phi`` the base heading (:func:`predict.poses.heading`)."""
    phi = float(heading(np.asarray(pose, np.float64)))
    return np.array([np.sin(phi), -np.cos(phi)])


def first_leg_cost(target_xy: np.ndarray, start_xy: np.ndarray, facing: np.ndarray | None, weight: float) -> float:
    """The cost of walking from the observed human to ``target_xy``: ``d (1 + w (1 - cos theta))``, ``d`` the
    straight distance, ``theta`` the angle between the direction to the target and ``facing`` (the human turns
    to what it goes for; ``w = 0`` or no ``facing``: ``d``)."""
    gap = np.asarray(target_xy, float) - np.asarray(start_xy, float)
    d = float(np.linalg.norm(gap))
    if facing is None or weight == 0.0 or d < 1e-9:
        return d
    return d * (1.0 + weight * (1.0 - float(gap @ facing) / d))


@dataclass(frozen=True)
class PlanLeg:
    """One action of a plan resolved to objects: the pick's object, the carried object of a place, the
    straight walk ``leg`` (m; the first leg from the observed human weighted by :func:`first_leg_cost`) of a
    pick / place, None for a ``go`` or a pick with no object of its kind where the human is."""

    action: str
    location: str
    obj: str
    leg: float | None


def plan_legs(actions: tuple[str, ...], objects: tuple[str, ...], where: dict[str, str], start_xy: np.ndarray,
              objects_xy: dict[str, np.ndarray], scene: Scene, location: str | None = None, held: str = "",
              facing: np.ndarray | None = None, facing_weight: float = 0.0) -> list[PlanLeg]:
    """The plan's actions resolved from ``start_xy``: each pick takes the object of its kind at its location with
    the least leg cost from the position so far (``d = ||o - p||``, then ``p = o``); each place puts the carried
    object at its location, a leg to the location's edge (``d = max(||c - p|| - r_obs, 0)``, then ``p`` the point
    of that edge nearest to ``p``, ``c + r_obs (p - c) / ||p - c||``, or ``p`` itself within it: the side of the
    table the human puts it down at is the side it comes from, which decides what is near next). The
    first pick / place leg from the start costs :func:`first_leg_cost` (``facing``, ``facing_weight``), the others
    ``d``. ``location``: where the human is at the start (a plan may begin with a pick there); ``held``: the object
    carried at the start."""
    where = dict(where)
    pos = np.asarray(start_xy, float)
    first = True
    out: list[PlanLeg] = []

    def cost(target: np.ndarray, shrink: float = 0.0) -> float:
        """``max(||target - pos|| - shrink, 0)``, on the first leg times its facing factor."""
        plain = float(np.linalg.norm(np.asarray(target, float) - pos))
        d = max(plain - shrink, 0.0)
        if first and plain > 1e-9:
            d *= first_leg_cost(target, pos, facing, facing_weight) / plain
        return d

    for action in actions:
        if action in GO_ACTIONS:
            location = GO_ACTIONS[action]
            out.append(PlanLeg(action, location, "", None))
        elif action in PICK_ACTIONS:
            kind = PICK_ACTIONS[action]
            options = sorted(o for o in objects if object_kind(o) == kind and where.get(o) == location)
            if not options:
                out.append(PlanLeg(action, location or "", "", None))
                continue
            legs = {o: cost(objects_xy[o]) for o in options}
            obj = min(options, key=lambda o: legs[o])
            out.append(PlanLeg(action, location or "", obj, legs[obj]))
            pos, first, held = np.asarray(objects_xy[obj], float), False, obj
            where[obj] = ""
        elif location is not None:  # place
            loc = scene.location(location)
            c = np.asarray(loc.center, float)
            out.append(PlanLeg(action, location, held, cost(c, loc.obstacle_radius)))
            if held:
                where[held] = location
            gap = float(np.linalg.norm(pos - c))
            pos = c + (pos - c) * (loc.obstacle_radius / gap) if gap > loc.obstacle_radius else pos
            first, held = False, ""
        else:
            out.append(PlanLeg(action, "", held, None))
    return out


def plan_walk(actions: tuple[str, ...], objects: tuple[str, ...], where: dict[str, str], start_xy: np.ndarray,
              objects_xy: dict[str, np.ndarray], scene: Scene, discount: float = 1.0,
              location: str | None = None, facing: np.ndarray | None = None, facing_weight: float = 0.0) -> float:
    """The plan's walk ``sum_i discount^i d_i`` over the pick / place legs ``d_i`` of :func:`plan_legs` (m)."""
    legs = [leg.leg for leg in plan_legs(actions, objects, where, start_xy, objects_xy, scene, location,
                                         facing=facing, facing_weight=facing_weight) if leg.leg is not None]
    return float(sum(d * discount ** i for i, d in enumerate(legs)))


@dataclass(frozen=True)
class PlanStart:
    """Where the choice of a plan sees the human: the pelvis ``start`` (extrapolated ``rollout.lead_s`` along its
    observed velocity), the direction it ``faces`` now, the location it is at (None: between locations)."""

    start: np.ndarray
    facing: np.ndarray
    location: str | None


def plan_start(config: PredictConfig, observed: ObservedHuman, instance) -> PlanStart:
    """The :class:`PlanStart` of ``observed`` for ``instance`` (``rollout.lead_s``)."""
    pelvis = pelvis_positions(np.asarray(observed.history), observed.fixed_offsets)
    seconds = (len(pelvis) - 1) / config.windows.rate_hz
    velocity = (pelvis[-1] - pelvis[0]) / seconds if seconds > 0 else np.zeros(2)
    here = instance.position if instance.position in GO_ACTIONS.values() else None
    return PlanStart(pelvis[-1] + config.rollout.lead_s * velocity, facing_direction(observed.history[-1]), here)


def first_picks(instance) -> list[tuple[str, ...]]:
    """The ways the task can start with a pick: per location ``L`` and kind ``k`` with a task object of kind ``k``
    resting at ``L`` away from its goal, ``(go_L, pick_k)`` (``(pick_k,)`` where the human is); none while the
    human carries an object (it is put down first)."""
    if instance.held:
        return []
    out = []
    for location in GO_ACTIONS.values():
        for action, kind in PICK_ACTIONS.items():
            if not any(object_kind(o) == kind and instance.initial.get(o) == location != instance.goal[o]
                       for o in instance.objects):
                continue
            out.append((action,) if instance.position == location else (f"go_{location}", action))
    return out


def candidate_plans(bundle: ModelBundle, mdp, instance, rng: np.random.Generator) -> list:
    """The plans :func:`choose_plan` chooses from: ``rollout.plan_samples`` drawn from the policy, and per way to
    start (:func:`first_picks`) ``rollout.first_pick_samples`` drawn from the policy after that start (so that
    every object the human may go for first is among them, however unlikely the policy finds its kind); each
    without its cycles (:func:`predict.features.strip_cycles`: an object picked and put back where it was). With
    ``plan_samples = 1`` the one plan the policy draws first."""
    rc = bundle.config.rollout
    pi = bundle.policy.policy(mdp, instance.horizon(rc.policy_horizon_slack))
    plans = [bundle.policy.rollout(mdp, rng, pi) for _ in range(rc.plan_samples)]
    if rc.plan_samples == 1:
        return plans
    plans += [bundle.policy.rollout(mdp, rng, pi, prefix=prefix)
              for prefix in first_picks(instance) for _ in range(rc.first_pick_samples)]
    s0 = mdp.state_index(instance.initial_state())
    return [replace(p, actions=tuple(strip_cycles(p.actions, mdp, s0))) for p in plans]


def choose_plan(bundle: ModelBundle, mdp, instance, observed: ObservedHuman, scene: Scene, rng: np.random.Generator,
                at: PlanStart | None = None):
    """Of :func:`candidate_plans`, the one with the least :func:`plan_walk` (discount ``rollout.walk_discount``,
    the first leg weighted by the human's facing with ``rollout.facing_weight``) from ``at`` (None:
    :func:`plan_start` of ``observed``; the first on ties; a plan that misses the goal only when all do)."""
    rc = bundle.config.rollout
    plans = candidate_plans(bundle, mdp, instance, rng)
    if len(plans) == 1:
        return plans[0]
    at = plan_start(bundle.config, observed, instance) if at is None else at
    where = {o: loc for o, loc in instance.initial.items() if o != instance.held}
    xy = {o: np.asarray(observed.objects[o][:2], float) for o in instance.objects}
    costs = [plan_walk(p.actions, instance.objects, where, at.start, xy, scene, rc.walk_discount, at.location,
                       at.facing, rc.facing_weight)
             + (0.0 if p.solved else 1e3)
             for p in plans]
    return plans[int(np.argmin(costs))]


def _rollout(bundle: ModelBundle, observed: ObservedHuman, instance, scene: Scene, seed: int, meta: tuple):
    """Generator of one long-term prediction (module docstring): yields network requests, returns
    ``(forecast, details)``."""
    rng = np.random.default_rng(seed)
    mdp = build_mdp(instance)
    at = plan_start(bundle.config, observed, instance)  # one start for the choice and the execution
    plan = choose_plan(bundle, mdp, instance, observed, scene, rng, at)
    state = _Rollout(bundle, observed, scene, rng)
    where = {o: loc for o, loc in instance.initial.items() if o != instance.held}
    rc = bundle.config.rollout
    steps = _plan_targets(state, plan.actions, instance.objects, where, at, rc.facing_weight, instance.held or None)
    for i, (action, location, obj, _) in enumerate(steps):
        if action in GO_ACTIONS:
            nxt = steps[i + 1] if i + 1 < len(steps) else None
            if nxt is not None and nxt[0] not in GO_ACTIONS:
                target = _hand_target(state, nxt[0], location, nxt[2], rc)
                nxt[3] = target
            else:
                c = np.asarray(scene.location(location).center)
                target = np.array([c[0], c[1], 0.0])
            yield from state.walk(location, target)
        else:
            target = steps[i][3] if steps[i][3] is not None else _hand_target(state, action, location, obj, rc)
            yield from state.manipulate(action, location, obj, target)
    if state.held is not None:  # a plan that ends holding an object: carried to the end of the forecast
        state.carries.append(CarryInterval(state.held[0], state.held[1], state.step))
    poses = np.asarray(state.poses)
    positions = pelvis_positions(poses, observed.fixed_offsets)
    held = location_mask(positions, scene)  # [n, L]
    human_at = {loc.name: held[:, i] for i, loc in enumerate(scene.locations)}
    dt = 1.0 / bundle.config.windows.rate_hz
    forecast = HumanForecast(positions, scene.human_radius, tuple(state.carries), dt)
    name, start, end = meta
    details = LongTermPrediction(name, int(start), int(end), int(seed), poses, positions,
                                 plan.actions, plan.solved, tuple(state.events), forecast.carries, human_at)
    return forecast, details


@dataclass(frozen=True)
class PredictionJob:
    """One long-term prediction to make: the observed human, the task from there, the scene and the seed.

    ``instance`` is a :class:`predict.features.TaskInstance` (its ``held`` = ``observed.held``);
    ``recording``, ``start``, ``end`` label the result.
    """

    observed: ObservedHuman
    instance: object
    scene: Scene
    seed: int
    recording: str = ""
    start: int = -1
    end: int = -1


def predict_many(bundle: ModelBundle, jobs: list[PredictionJob]) -> list[tuple[HumanForecast, LongTermPrediction]]:
    """Every job's ``(forecast, details)``; the network calls of all jobs are batched (per network, one
    batched call for every job waiting on that network). Equal to running the jobs one at a time."""
    gens = [_rollout(bundle, j.observed, j.instance, j.scene, j.seed, (j.recording, j.start, j.end)) for j in jobs]
    results: list = [None] * len(jobs)
    waiting: dict[int, tuple] = {}
    for i, gen in enumerate(gens):
        try:
            waiting[i] = next(gen)
        except StopIteration as stop:
            results[i] = stop.value
    predictor = bundle.predictor
    while waiting:
        for kind in ("hand", "pelvis"):
            ids = [i for i, req in waiting.items() if req[0] == kind]
            if not ids:
                continue
            out = predictor.predict_batch(kind, np.stack([waiting[i][1] for i in ids]),
                                          np.stack([waiting[i][2] for i in ids]))
            for i, poses in zip(ids, out):
                try:
                    waiting[i] = gens[i].send(poses)
                except StopIteration as stop:
                    results[i] = stop.value
                    del waiting[i]
    return results


def predict_forecast(bundle: ModelBundle, recording: Recording, segment: TaskSegment, seed: int = 0, *,
                     scene: Scene | None = None) -> tuple[HumanForecast, LongTermPrediction]:
    """Predict the human over the whole task ``segment`` of ``recording`` (see the module docstring).

    Args:
      bundle: the trained model (:func:`load_default_model`).
      recording: the recording (only poses up to the segment start, the object poses and the furniture
        at the start, and the segment's objects and their goal locations are used).
      segment: the task segment (``lgpjax.data.segments.TaskSegment``).
      seed: seed of the stochastic choices (plan, objects, walking speeds); equal seeds give equal results.
      scene: the planner's scene (default ``scene_from_recording(recording, segment.start)``).

    Returns:
      ``(forecast, details)``: the :class:`HumanForecast` (dt 0.1 s when the network runs at 10 Hz; the human is
      absent after the last predicted step) and the :class:`LongTermPrediction`.
    """
    scene = scene_from_recording(recording, segment.start) if scene is None else scene
    return predict_many(bundle, [start_job(bundle, recording, segment, seed, scene)])[0]


def start_job(bundle: ModelBundle, recording: Recording, segment: TaskSegment, seed: int, scene: Scene
              ) -> PredictionJob:
    """The prediction of the whole task ``segment`` from its start (:func:`predict_forecast`'s job)."""
    return PredictionJob(observe_recording(recording, segment.start, bundle.config),
                         task_instance(recording, segment, scene), scene, seed, recording.name, int(segment.start),
                         int(segment.end))


def segment_job(bundle: ModelBundle, recording: Recording, segment: TaskSegment, frame: int, seed: int,
                scene: Scene) -> PredictionJob:
    """The prediction of the rest of ``segment`` from the recorded human at ``frame`` (its poses, the object
    it carries, where the objects are): :func:`predict.features.task_instance_at`."""
    instance = task_instance_at(recording, segment, scene, frame)
    # the carried object is the instance's (not re-derived from the segment's carries)
    observed = replace(observe_recording(recording, frame, bundle.config), held=instance.held or None)
    return PredictionJob(observed, instance, scene, seed, recording.name, int(frame), int(segment.end))


def _hand_target(state: _Rollout, action: str, location: str, obj: str, rc) -> np.ndarray:
    """The hand goal of a pick (the object) or a place (closest free surface point to the pelvis)."""
    if action in PICK_ACTIONS:
        return state.objects[obj].copy()
    loc = state.scene.location(location)
    resting = state.resting()
    height = rest_height(loc, resting)
    candidates = surface_points(loc, height, rc.surface_grid)
    return closest_free_point(candidates, resting, rc.free_spacing, state.pelvis())
