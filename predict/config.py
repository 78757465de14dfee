"""Settings of the human-motion predictor (``configs/predict/*.yaml``), as frozen dataclasses.

Every number the paper does not give (network size, window lengths, learning rates, the IRL
horizon and features, the data split) is a choice of this project; each field says what it
is. YAML files are read with :func:`lgpjax.config.load_config` (strict keys and types). Every
section checks its values when built (from YAML, or by ``dataclasses.replace`` with a command-line
override): every number finite (``.inf`` / ``.nan`` are refused), positive where zero makes no
sense, seeds in ``0 .. 2^63-1``; a bad value is a :class:`~lgpjax.errors.ConfigError` naming it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

from lgpjax.errors import ConfigError


def _finite(where: str, section: object) -> None:
    """Every float (or tuple of floats) field of the dataclass ``section`` is finite."""
    for f in dataclasses.fields(section):
        value = getattr(section, f.name)
        for x in value if isinstance(value, tuple) else (value,):
            if isinstance(x, float) and not math.isfinite(x):
                raise ConfigError(f"{where}.{f.name} must be a finite number, got {value!r}")


def _seed(where: str, seed: int) -> None:
    from lgpjax.fileio import MAX_SEED

    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"{where}.seed must be an integer in 0..2^63-1, got {seed!r}")


def _positive(where: str, **values: float) -> None:
    for name, value in values.items():
        if not value > 0:
            raise ConfigError(f"{where}.{name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class WindowConfig:
    """How training / evaluation windows are cut from the 120 Hz recordings.

    Attributes:
      rate_hz: the network's rate; 120 Hz must be a whole multiple of it (10 Hz = every 12th frame,
        the planner's rate, so a predicted step is a planner step).
      observed_steps: observed poses fed to the encoder (10 = 1 s at 10 Hz).
      predicted_steps: poses predicted by the decoder (10 = 1 s; the errors at 0.1 / 0.5 / 1 s need >= 1 s).
      train_chunks: network calls chained per training window: call ``c + 1`` sees the last ``1 + n_obs``
        poses of the history and of the calls before it (its own predictions, re-expressed in its own
        frame), as in the long-term rollout; the loss covers every call. 1 = plain one-call windows.
        Evaluation windows always have one call.
      hand_event_tolerance_s: a manipulation (hand-goal) window is one whose last predicted frame lies
        within this many seconds of a grasp or release (the first / last frame of a carry row).
      walk_min_displacement: a walking (pelvis-goal) window is one whose pelvis moves at least this
        far (m) between the last observed and the last predicted frame.
      stride_frames: 120 Hz frames between the end frames of consecutive candidate windows
        (windows of every sub-sample phase are used, so the data is not tied to one 10 Hz grid).
      max_train_windows: at most this many training windows per network (a seeded subset).
      max_test_windows: at most this many test windows per network.
      test_participants: participants (``p7``) whose recordings are held out for evaluation;
        empty = the last participant of the dataset in numeric order.
    """

    rate_hz: float = 10.0
    observed_steps: int = 10
    predicted_steps: int = 10
    train_chunks: int = 3
    hand_event_tolerance_s: float = 0.3
    walk_min_displacement: float = 0.3
    stride_frames: int = 6
    max_train_windows: int = 12000
    max_test_windows: int = 3000
    test_participants: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        _finite("windows", self)
        _positive("windows", rate_hz=self.rate_hz, observed_steps=self.observed_steps,
                  predicted_steps=self.predicted_steps, train_chunks=self.train_chunks,
                  stride_frames=self.stride_frames,
                  max_train_windows=self.max_train_windows, max_test_windows=self.max_test_windows,
                  hand_event_tolerance_s=self.hand_event_tolerance_s)
        if self.walk_min_displacement < 0:
            raise ConfigError(f"windows.walk_min_displacement must be >= 0, got {self.walk_min_displacement}")
        step = 120.0 / self.rate_hz
        if abs(step - round(step)) > 1e-9:
            raise ConfigError(f"windows.rate_hz must divide 120 Hz into whole frames, got {self.rate_hz}")

    @property
    def frame_step(self) -> int:
        """120 Hz frames per network step (12 at 10 Hz)."""
        return round(120.0 / self.rate_hz)


@dataclass(frozen=True)
class ModelConfig:
    """The GRU encoder-decoder (``predict.rnn.MotionGRU``).

    Attributes:
      hidden: GRU state size (encoder and decoder).
      output_init_scale: scale of the output layer's initial weights; small, so an untrained
        network predicts (almost) zero velocity, the baseline it has to beat.
    """

    hidden: int = 128
    output_init_scale: float = 0.01

    def __post_init__(self) -> None:
        _finite("model", self)
        _positive("model", hidden=self.hidden, output_init_scale=self.output_init_scale)


@dataclass(frozen=True)
class LossConfig:
    """Weights of the training loss (``predict.losses``).

    Attributes:
      base_position: weight of the base-translation MSE (m^2), mean over predicted steps.
      rotation: weight of the quaternion distance ``1 - <q, q*>^2`` over the base and the 20 joint
        rotations, mean over rotations and predicted steps.
      goal: weight of ``||g - phi(x_T)||^2`` (m^2): the goal body (right wrist or pelvis) at the last
        predicted step, through the MuJoCo MJX forward kinematics of the participant's body.
    """

    base_position: float = 1.0
    rotation: float = 1.0
    goal: float = 1.0

    def __post_init__(self) -> None:
        _finite("loss", self)
        for name in ("base_position", "rotation", "goal"):
            if getattr(self, name) < 0:
                raise ConfigError(f"loss.{name} must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class TrainConfig:
    """The optax training loop (``predict.train``).

    Attributes:
      steps: optimiser steps per network.
      batch_size: windows per step (sampled with replacement, seeded per step).
      learning_rate: peak Adam learning rate (cosine decay to 10 % after a linear warm-up).
      warmup_steps: linear warm-up steps.
      grad_clip: global gradient-norm clip.
      checkpoint_every: steps between checkpoints (and at the end).
      seed: seed of parameter initialisation and batch sampling.
    """

    steps: int = 1200
    batch_size: int = 32
    learning_rate: float = 2e-3
    warmup_steps: int = 100
    grad_clip: float = 1.0
    checkpoint_every: int = 500
    seed: int = 0

    def __post_init__(self) -> None:
        _finite("train", self)
        _seed("train", self.seed)
        _positive("train", steps=self.steps, batch_size=self.batch_size, learning_rate=self.learning_rate,
                  grad_clip=self.grad_clip, checkpoint_every=self.checkpoint_every)
        if self.warmup_steps < 0:
            raise ConfigError(f"train.warmup_steps must be >= 0, got {self.warmup_steps}")


@dataclass(frozen=True)
class PolicyConfig:
    """The high-level human policy (``predict.policy``): MaxEnt IRL over the symbolic task MDP.

    Attributes:
      task: the instruction whose stretches are the demonstrations (the one-person set-table task).
      horizon_slack: the MDP horizon of a demonstration with k objects is ``max(4 k, its actions) +
        horizon_slack`` (4 k = go to the source, pick, go to the table, place, per object; a
        demonstration may move an object twice).
      steps: optimiser steps of the IRL gradient ascent (Adam, full batch).
      learning_rate: Adam learning rate.
      l2: L2 penalty ``l2 / 2 ||theta||^2`` on the reward weights (per demonstration).
      rollouts_per_demo: stochastic policy rollouts per held-out demonstration in the
        leave-one-participant-out evaluation.
      seed: seed of those rollouts.
    """

    task: str = "set_table_1"
    horizon_slack: int = 2
    steps: int = 300
    learning_rate: float = 0.05
    l2: float = 0.01
    rollouts_per_demo: int = 50
    seed: int = 0

    def __post_init__(self) -> None:
        _finite("policy", self)
        _seed("policy", self.seed)
        _positive("policy", steps=self.steps, learning_rate=self.learning_rate,
                  rollouts_per_demo=self.rollouts_per_demo)
        if self.horizon_slack < 0 or self.l2 < 0:
            raise ConfigError("policy.horizon_slack and policy.l2 must be >= 0")


@dataclass(frozen=True)
class RolloutConfig:
    """Goal heuristics of the long-term prediction (``predict.goals``, ``predict.rollout``).

    Attributes:
      walk_speed_range: cruise walking speed (m/s), drawn per walk: sub-goals advance along the
        path at this speed with cosine ramps.
      ramp_s: duration of the speed ramps at the start and end of a walk (s).
      reach_distance: horizontal distance (m) between the pelvis and the hand target at a stance.
      arrive_tolerance: a walk ends when the predicted pelvis is this close (m) to the stance.
      max_walk_factor: a walk is cut after ``max_walk_factor`` times its nominal duration.
      free_spacing: a surface point is free when no object rests within this distance (m).
      surface_grid: points per side of the grid of candidate placement points on a surface.
      clearance: walking paths keep this clearance (m) from furniture obstacle circles.
      policy_horizon_slack: the plan of a task with k objects is sampled with horizon ``4 k + slack``;
        looser than the training horizon because two- and three-person tasks have more objects than
        the one-person demonstrations, and a plan that misses its goal by one wasted action is useless.
      plan_samples: plans drawn from the policy per prediction; the one the human would walk least
        for is kept (``predict.rollout.choose_plan``: straight-line walks from the pelvis extrapolated
        ``lead_s`` ahead along its observed velocity, each pick taking the object of its kind at its
        location with the least leg cost). 1 = the first drawn plan.
      lead_s: how far ahead (s) the observed pelvis velocity is extrapolated for that walking cost.
      walk_discount: the walking cost is ``sum_i walk_discount^i d_i`` over the plan's legs ``d_i``
        (1: the total walk; < 1 weighs the first legs most: people fetch what is near first).
      first_pick_samples: beside the ``plan_samples`` draws, plans drawn per way the task can start with
        a pick (each location and kind with an object to move; ``predict.rollout.first_picks``), the
        policy going on from there: every object the human may go for first is then a candidate.
      facing_weight: the first leg, from the observed human, costs ``d (1 + facing_weight (1 - cos
        theta))``, ``theta`` the angle between where the human faces and the direction to the leg's
        target (people turn to what they go for); 0: the plain distance.
    """

    walk_speed_range: tuple[float, float] = (1.0, 1.35)
    ramp_s: float = 0.9
    reach_distance: float = 0.45
    arrive_tolerance: float = 0.15
    max_walk_factor: float = 2.0
    free_spacing: float = 0.15
    surface_grid: int = 7
    clearance: float = 0.05
    policy_horizon_slack: int = 8
    plan_samples: int = 16
    lead_s: float = 0.0
    walk_discount: float = 0.5
    first_pick_samples: int = 4
    facing_weight: float = 0.5

    def __post_init__(self) -> None:
        _finite("rollout", self)
        if self.policy_horizon_slack < 0:
            raise ConfigError(f"rollout.policy_horizon_slack must be >= 0, got {self.policy_horizon_slack}")
        if not 0 < self.walk_discount <= 1:
            raise ConfigError(f"rollout.walk_discount must be in (0, 1], got {self.walk_discount!r}")
        if not isinstance(self.plan_samples, int) or self.plan_samples < 1 or self.lead_s < 0:
            raise ConfigError(f"rollout.plan_samples must be an integer >= 1 and rollout.lead_s >= 0, got "
                              f"{self.plan_samples!r}, {self.lead_s!r}")
        if self.facing_weight < 0:
            raise ConfigError(f"rollout.facing_weight must be >= 0, got {self.facing_weight!r}")
        if not isinstance(self.first_pick_samples, int) or self.first_pick_samples < 0:
            raise ConfigError(f"rollout.first_pick_samples must be an integer >= 0, got {self.first_pick_samples!r}")
        lo, hi = self.walk_speed_range
        if not 0 < lo <= hi:
            raise ConfigError(f"rollout.walk_speed_range must be 0 < low <= high, got {self.walk_speed_range}")
        _positive("rollout", ramp_s=self.ramp_s, reach_distance=self.reach_distance,
                  arrive_tolerance=self.arrive_tolerance, max_walk_factor=self.max_walk_factor,
                  free_spacing=self.free_spacing, surface_grid=self.surface_grid)


@dataclass(frozen=True)
class PredictConfig:
    """Everything ``lgpjax predict train|eval|rollout`` reads.

    Attributes:
      name: the run's name (default working directory ``<cache>/predict/<name>``).
      data_dir: MoGaze-format directory; null = ``$LGPJAX_DATA_DIR`` or the default synthetic dataset.
      workdir: where checkpoints and reports go; null = ``lgpjax.paths.cache_dir() / "predict" / name``.
      windows, model, loss, train, policy, rollout: see their classes.
    """

    name: str = "default"
    data_dir: str | None = None
    workdir: str | None = None
    windows: WindowConfig = WindowConfig()
    model: ModelConfig = ModelConfig()
    loss: LossConfig = LossConfig()
    train: TrainConfig = TrainConfig()
    policy: PolicyConfig = PolicyConfig()
    rollout: RolloutConfig = RolloutConfig()

    def __post_init__(self) -> None:
        if not self.name or "/" in self.name:
            raise ConfigError(f"name must be a non-empty string without '/', got {self.name!r}")
        from lgpjax.config import check_finite

        check_finite(self, source="predict config")  # .inf / .nan: the YAML loader refuses them already

    def resolved_workdir(self) -> Path:
        """``workdir``, or ``cache_dir() / "predict" / name``."""
        from lgpjax.paths import cache_dir

        return Path(self.workdir) if self.workdir else cache_dir() / "predict" / self.name

    def to_json(self) -> dict:
        """The settings as a JSON-ready mapping (tuples become lists)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))


def load_predict_config(path: str | Path | None) -> PredictConfig:
    """``configs/predict/default.yaml``-style file -> :class:`PredictConfig` (None: the defaults)."""
    from lgpjax.config import load_config

    return PredictConfig() if path is None else load_config(path, PredictConfig)
