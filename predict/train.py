"""Training of the motion networks: optax loop, seeded batches, checkpoints, resume.

Four networks share one architecture (``predict.rnn.MotionGRU``) and one compiled train step
(:data:`NETWORKS`): the hand-goal and pelvis-goal networks and the same two without goal input.
Training windows of every network are padded to ``windows.max_train_windows`` rows on the
device and batches are drawn inside the jitted step (``randint`` over the valid rows with the key
``fold_in(key, step)``), so nothing recompiles between networks or steps and a resumed run draws
the same batches as an uninterrupted one.

Optimiser: ``clip_by_global_norm(grad_clip)`` then Adam with a linear warm-up and a cosine decay
to 10 % of ``learning_rate`` over ``steps``. A checkpoint is written every ``checkpoint_every``
steps and at the end (``predict.checkpoint``); an existing checkpoint of the same network and
settings is resumed (or returned as is when it has all its steps). Before every checkpoint (and
every 50 steps) the losses since the last check and the parameters are checked finite: a diverged
run stops with a :class:`~predict.errors.PredictError` and the last good checkpoint stays on disk.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from predict.checkpoint import load_checkpoint, read_header, save_checkpoint
from predict.config import ModelConfig, PredictConfig
from predict.data import NormStats, Windows
from predict.errors import PredictError
from predict.fk import KINDS, GoalFK
from predict.losses import motion_loss
from predict.poses import from_frame, point_to_frame, to_frame
from predict.rnn import MotionGRU


@dataclass(frozen=True)
class NetworkSpec:
    """One network: its name (checkpoint file stem), window kind and whether it sees the goal.

    The goal networks are trained on all chained calls of a window (they are chained in the
    long-term rollout); the unconditioned ones, which only serve as the one-call baseline of the
    evaluation, on the first call (weights ``(1, 0, ..)``: the same compiled step, nothing of their
    one-second accuracy traded for the long horizons they never predict).
    """

    name: str
    kind: str
    use_goal: bool

    @property
    def chained(self) -> bool:
        return self.use_goal


NETWORKS: tuple[NetworkSpec, ...] = (
    NetworkSpec("hand_goal", "hand", True),
    NetworkSpec("hand_nogoal", "hand", False),
    NetworkSpec("pelvis_goal", "pelvis", True),
    NetworkSpec("pelvis_nogoal", "pelvis", False),
)
NETWORK_BY_NAME = {spec.name: spec for spec in NETWORKS}


def network_meta(spec: NetworkSpec, config: PredictConfig) -> dict:
    """What a checkpoint must agree on to be loaded: the network and every shape / input setting."""
    w = config.windows
    return {
        "network": spec.name, "kind": spec.kind, "use_goal": spec.use_goal,
        "model": dataclasses.asdict(config.model),
        "window": {"rate_hz": w.rate_hz, "observed_steps": w.observed_steps, "predicted_steps": w.predicted_steps},
    }


def make_model(config: PredictConfig) -> MotionGRU:
    return MotionGRU(hidden=config.model.hidden, n_pred=config.windows.predicted_steps,
                     output_init_scale=config.model.output_init_scale)


def make_optimizer(config: PredictConfig) -> optax.GradientTransformation:
    t = config.train
    warmup = min(t.warmup_steps, max(t.steps - 1, 0))
    schedule = optax.warmup_cosine_decay_schedule(0.0, t.learning_rate, warmup, max(t.steps, warmup + 1),
                                                  end_value=0.1 * t.learning_rate)
    return optax.chain(optax.clip_by_global_norm(t.grad_clip), optax.adam(schedule))


def stats_arrays(stats: NormStats | dict) -> dict[str, jax.Array]:
    d = stats.as_dict() if isinstance(stats, NormStats) else stats
    return {k: jnp.asarray(d[k], jnp.float32) for k in ("pose_mean", "pose_std", "vel_std")}


@dataclass
class TrainedNetwork:
    """Parameters of one trained network with its normalisation and training record."""

    spec: NetworkSpec
    params: dict
    stats: dict[str, np.ndarray]
    step: int
    history: list[dict] = field(default_factory=list)
    seconds: float = 0.0


class MotionTrainer:
    """Compiled train and predict steps for one :class:`PredictConfig` (shared by all networks).

    Args:
      config: the settings.
      fk: the goal-body kinematics; body_pos: the body table ``[n_bodies, nbody, 3]`` of the windows.
        With ``loss.goal = 0`` the goal term (and its MJX kinematics) is left out of the train step.
    """

    def __init__(self, config: PredictConfig, fk: GoalFK, body_pos: np.ndarray):
        self.config = config
        self.fk = fk
        self._loss_fk = fk if config.loss.goal > 0 else None
        self.body_pos = jnp.asarray(body_pos, jnp.float32)
        self.model = make_model(config)
        self.optimizer = make_optimizer(config)
        self.n_obs = config.windows.observed_steps
        self._train_step = jax.jit(self._step)
        self._predict = jax.jit(self.model.apply)

    # ------------------------------------------------------------ parameters
    def init_params(self, key: jax.Array) -> dict:
        L = 1 + self.n_obs
        return self.model.init(key, jnp.zeros((1, L, 66)), jnp.zeros((1, 3)), jnp.ones((1,)),
                               stats_arrays({"pose_mean": np.zeros(66), "pose_std": np.ones(66),
                                             "vel_std": np.ones(66)}))

    def init_state(self, spec: NetworkSpec) -> tuple[dict, optax.OptState]:
        key = jax.random.fold_in(jax.random.key(self.config.train.seed), NETWORKS.index(spec))
        params = self.init_params(key)
        return params, self.optimizer.init(params)

    # ------------------------------------------------------------ steps
    def unroll(self, params, poses, goals, stats, goal_on, call_weights=None):
        """Chained calls on windows ``poses [B, 1 + n_obs + C n_pred, 66]`` with goals ``[B, C, 3]``.

        Every call sees the last ``1 + n_obs`` poses so far (the recorded history, then also its
        predecessors' predictions) re-expressed in the frame of the latest one (a ``stop_gradient``
        reference; for the first call that frame is the window's own), and its prediction is mapped
        back to the window's frame. A ``lax.scan`` over the calls, so the compiled step does not grow
        with C; a call of weight 0 (``call_weights [C]``) is skipped by a ``lax.cond`` and holds the
        last pose instead. Returns the predicted poses ``[B, C n_pred, 66]`` in the window's frame.
        """
        B, C = goals.shape[:2]
        on = jnp.full((B,), goal_on, poses.dtype)
        weights = jnp.ones((C,), poses.dtype) if call_weights is None else call_weights
        n_keep = self.n_obs + 1
        n_pred = self.config.windows.predicted_steps

        def predict(history, goal):
            ref = jax.lax.stop_gradient(history[:, -1])
            local = to_frame(history, ref)
            return from_frame(self.model.apply(params, local, point_to_frame(goal, ref), on, stats), ref)

        def hold(history, goal):
            return jnp.repeat(history[:, -1:], n_pred, axis=1)

        def call(history, inputs):
            goal, weight = inputs
            pred = jax.lax.cond(weight > 0, predict, hold, history, goal)
            return jnp.concatenate([history, pred], axis=1)[:, -n_keep:], pred

        _, preds = jax.lax.scan(call, poses[:, :n_keep], (jnp.swapaxes(goals, 0, 1), weights))  # [C, B, n_pred, 66]
        return jnp.swapaxes(preds, 0, 1).reshape(B, -1, poses.shape[-1])

    def loss(self, params, poses, goals, body, stats, goal_body, goal_on, call_weights=None):
        """``(total, parts)`` on a batch of windows (see :meth:`unroll`); the goal term at the end of every call."""
        B, C = goals.shape[:2]
        pred = self.unroll(params, poses, goals, stats, goal_on, call_weights).reshape(B, C, -1, poses.shape[-1])
        target = poses[:, self.n_obs + 1:].reshape(B, C, -1, poses.shape[-1])
        return motion_loss(pred, target, goals, goal_body, body, self._loss_fk, self.config.loss, self.body_pos,
                           call_weights)

    def call_weights(self, spec: NetworkSpec) -> jax.Array:
        """``[C]``: all calls for a chained network, the first call only otherwise."""
        C = self.config.windows.train_chunks
        return jnp.ones((C,), jnp.float32) if spec.chained else jnp.zeros((C,), jnp.float32).at[0].set(1.0)

    def _step(self, params, opt_state, data, n_valid, stats, goal_body, goal_on, step, key, call_weights):
        batch = self.config.train.batch_size
        idx = jax.random.randint(jax.random.fold_in(key, step), (batch,), 0, n_valid)
        poses, goals, body = data["poses"][idx], data["goals"][idx], data["body"][idx]

        def objective(p):
            return self.loss(p, poses, goals, body, stats, goal_body, goal_on, call_weights)

        (total, parts), grads = jax.value_and_grad(objective, has_aux=True)(params)
        updates, opt_state = self.optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, total, parts

    def device_data(self, windows: Windows) -> tuple[dict, jax.Array]:
        """Windows padded to ``max_train_windows`` rows (one shape for every network) and their count."""
        cap = self.config.windows.max_train_windows
        n = len(windows)
        if n == 0 or n > cap:
            raise PredictError(f"{n} training windows of kind {windows.kind!r}; need 1..{cap}")
        pad = cap - n
        poses = np.concatenate([windows.poses, np.zeros((pad,) + windows.poses.shape[1:], np.float32)])
        goals = np.concatenate([windows.goals, np.zeros((pad,) + windows.goals.shape[1:], np.float32)])
        body = np.concatenate([windows.body, np.zeros(pad, np.int32)])
        return ({"poses": jnp.asarray(poses), "goals": jnp.asarray(goals), "body": jnp.asarray(body)},
                jnp.asarray(n, jnp.int32))

    def predict(self, params, stats, history: np.ndarray, goals: np.ndarray, goal_on: float,
                batch: int = 256) -> np.ndarray:
        """One call: predicted poses ``[N, n_pred, 66]`` for ``history [N, 1 + n_obs, 66]`` and goals ``[N, 3]``
        (fixed-size jitted batches)."""
        n = len(history)
        out = np.zeros((n, self.config.windows.predicted_steps, 66), np.float32)
        s = stats_arrays(stats)
        for i in range(0, n, batch):
            h = np.zeros((batch,) + history.shape[1:], np.float32)
            g = np.zeros((batch, 3), np.float32)
            m = min(batch, n - i)
            h[:m], g[:m] = history[i:i + m], goals[i:i + m]
            on = jnp.full((batch,), goal_on, jnp.float32)
            out[i:i + m] = np.asarray(self._predict(params, jnp.asarray(h), jnp.asarray(g), on, s))[:m]
        return out

    # ------------------------------------------------------------ loop
    def fit(self, spec: NetworkSpec, windows: Windows, workdir: Path, *, restart: bool = False,
            progress: bool = True, log: Callable[[str], None] = print, stop_at: int | None = None,
            identity: str | None = None) -> TrainedNetwork:
        """Train ``spec`` on ``windows`` (resuming ``workdir/<name>.ckpt`` unless ``restart``).

        ``stop_at`` ends this run after that many steps (with a checkpoint), e.g. to continue later.
        ``identity`` (``predict.identity``) is stored in the checkpoint's meta; an existing checkpoint of
        another identity belongs to a model this directory no longer holds and is trained anew, not resumed.
        The losses and parameters are checked finite before every checkpoint (:func:`_check_finite`).

        Raises:
          PredictError: a step gave a non-finite loss or parameters (the last good checkpoint stays).
        """
        t = self.config.train
        last = t.steps if stop_at is None else min(int(stop_at), t.steps)
        path = Path(workdir) / f"{spec.name}.ckpt"
        params, opt_state = self.init_state(spec)
        stats = NormStats.from_windows(windows).as_dict()
        start, history = 0, []
        if path.exists() and not restart and identity is not None and _stored_identity(path) != identity:
            log(f"{spec.name}: {path} belongs to an earlier model of this directory; training anew")
            restart = True
        if path.exists() and not restart:
            ckpt = load_checkpoint(path, params_template=params, opt_state_template=opt_state,
                                   expect_meta=network_meta(spec, self.config))
            params, opt_state, stats, start = ckpt.params, ckpt.opt_state, ckpt.stats, ckpt.step
            history = list(ckpt.meta.get("history", []))
            if start >= t.steps:
                log(f"{spec.name}: checkpoint {path} has {start} steps (>= {t.steps}), not training")
                return TrainedNetwork(spec, params, stats, start, history)
            log(f"{spec.name}: resuming {path} at step {start}")
        data, n_valid = self.device_data(windows)
        s = stats_arrays(stats)
        goal_body = jnp.asarray(KINDS.index(spec.kind), jnp.int32)
        goal_on = jnp.asarray(1.0 if spec.use_goal else 0.0, jnp.float32)
        weights = self.call_weights(spec)
        key = jax.random.key(t.seed + 1000 + NETWORKS.index(spec))
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=t.steps, initial=start, desc=f"train {spec.name}", unit="step", leave=True)
        t0 = time.perf_counter()
        running = []
        unchecked = []  # (step, device loss) since the last finiteness check
        saved = start if path.exists() and not restart else None
        try:
            for step in range(start, last):
                params, opt_state, total, parts = self._train_step(
                    params, opt_state, data, n_valid, s, goal_body, goal_on, jnp.asarray(step, jnp.int32), key, weights)
                running.append((total, parts))
                unchecked.append((step + 1, total))
                done = step + 1
                save = done % t.checkpoint_every == 0 or done == last
                if done % 50 == 0 or save:
                    _check_finite(spec, path, unchecked, params if save else None, saved)
                    unchecked = []
                if done % 50 == 0 or done == last:
                    host = [(float(a), {k: float(v) for k, v in b.items()}) for a, b in running]
                    running = []
                    record = {"step": done, "loss": float(np.mean([h[0] for h in host])),
                              **{k: float(np.mean([h[1][k] for h in host])) for k in host[0][1]}}
                    history.append(record)
                    if bar is not None:
                        bar.set_postfix(loss=f"{record['loss']:.4g}", goal=f"{record['goal']:.3g}")
                if bar is not None:
                    bar.update(1)
                if save:
                    meta = {**network_meta(spec, self.config), "history": history, "identity": identity}
                    save_checkpoint(path, params=params, opt_state=opt_state, step=done, stats=stats, meta=meta)
                    saved = done
        finally:
            if bar is not None:
                bar.close()
        seconds = time.perf_counter() - t0
        return TrainedNetwork(spec, params, stats, max(last, start), history, seconds)


def _stored_identity(path: Path) -> object:
    """The ``identity`` recorded in the checkpoint's header (None when it has none)."""
    header, _ = read_header(path)
    meta = header.get("meta")
    return meta.get("identity") if isinstance(meta, dict) else None


def _check_finite(spec: NetworkSpec, path: Path, losses: list[tuple[int, jax.Array]], params,
                  saved: int | None) -> None:
    """Stop training when a loss of ``losses`` (``(step, loss)``) or a leaf of ``params`` is not finite.

    Called before every checkpoint (and every 50 steps), so the file on disk stays the last one whose
    losses and parameters were all finite.

    Raises:
      PredictError: naming the network, the first bad step and the checkpoint kept.
    """
    values = np.asarray(jax.device_get([loss for _, loss in losses]), np.float64)
    bad = np.flatnonzero(~np.isfinite(values))
    what = None
    if bad.size:
        what = f"step {losses[bad[0]][0]} gave the loss {values[bad[0]]}"
    elif params is not None and not all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree.leaves(params)):
        what = f"step {losses[-1][0]} gave non-finite parameters"
    if what is None:
        return
    kept = (f"the last good checkpoint {path} (step {saved}) is kept" if saved is not None
            else f"no checkpoint of this run was written to {path}")
    raise PredictError(f"{spec.name}: training diverged: {what}; stopped, {kept} (lower train.learning_rate, "
                       "train.grad_clip or the loss weights)")


@functools.lru_cache(maxsize=8)
def _params_template(model_config: ModelConfig, observed_steps: int, predicted_steps: int) -> dict:
    """Freshly initialised parameters (host arrays) of the network of these settings: the names, shapes
    and dtypes a checkpoint is checked against (its values are never used). Cached: initialising traces
    the GRU scans, about a second on a busy CPU, and a command loads up to four networks."""
    model = MotionGRU(hidden=model_config.hidden, n_pred=predicted_steps,
                      output_init_scale=model_config.output_init_scale)
    params = model.init(jax.random.key(0), jnp.zeros((1, 1 + observed_steps, 66)), jnp.zeros((1, 3)),
                        jnp.ones((1,)),
                        stats_arrays({"pose_mean": np.zeros(66), "pose_std": np.ones(66), "vel_std": np.ones(66)}))
    return jax.tree.map(np.asarray, params)


def load_network(config: PredictConfig, spec: NetworkSpec, workdir: Path | None = None) -> TrainedNetwork:
    """A trained network from ``workdir/<name>.ckpt`` (no optimiser state), checked against ``config``
    and, when the directory records its training identity, against that (``predict.identity``)."""
    from predict.identity import check_model_file, read_identity

    workdir = Path(workdir) if workdir is not None else config.resolved_workdir()
    params = _params_template(config.model, config.windows.observed_steps, config.windows.predicted_steps)
    path = workdir / f"{spec.name}.ckpt"
    ckpt = load_checkpoint(path, params_template=params, expect_meta=network_meta(spec, config))
    check_model_file(path, ckpt.meta.get("identity"), read_identity(workdir))
    return TrainedNetwork(spec, ckpt.params, ckpt.stats, ckpt.step, list(ckpt.meta.get("history", [])))


def write_json(path: Path, doc: dict) -> None:
    """Write ``doc`` as indented JSON with :func:`lgpjax.fileio.atomic_write_json` (creating the directory)."""
    from lgpjax.fileio import atomic_write_json

    atomic_write_json(path, doc)
