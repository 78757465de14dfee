"""The long-term predictor against simple baselines, on the held-out participants' task segments.

Prediction moments: in every selected set-table segment of the test participants
(``windows.test_participants``), the frames ``start + k every_s`` (120 Hz) with at least
one second of the segment left. From each moment, every method predicts the human's
pelvis ``p̂_k`` at the 10 Hz steps ``k = 1 .. K`` to the segment's end, and (where it
can) the sequence of objects it carries with each carry's start step:

* ``constant_velocity``: ``p̂_k = p_0 + k dt v``, ``v`` the pelvis velocity over the last
  observed ``cv_window_s`` seconds; no objects;
* ``nearest_object``: the remaining task as straight walks at the mean walking speed
  ``v̄`` of ``rollout.walk_speed_range``: to ``reach_distance`` from the nearest remaining
  object (one still away from its goal location; equally near objects, such as the ones of a
  shelf column, which share their ``(x, y)``, by name, never by the recorded order), a
  ``dwell_s`` pick, to the edge of the object's goal location, a ``dwell_s`` place, again (an
  object carried now goes to its goal first); objects in that order;
* ``unconditioned``: the pelvis network without a goal (``pelvis_nogoal``, its goal input
  held at zero) chained one second at a time from the observed poses; no objects;
* ``goal_conditioned``: the hierarchy (:func:`predict.rollout.segment_job`: the task policy's
  plan from the observed symbolic state, goal heuristics, the goal networks);
  ``goal_conditioned_one_plan``: the same with ``rollout.plan_samples = 1`` (the first plan
  the policy draws, not the least walking of several).

Metrics at a horizon of ``h`` seconds (``H = min(10 h, K)`` steps; ``None`` = the whole rest
of the task, ``H = K``), per moment and method, then averaged over moments (and seeds):

* pelvis error ``(1 / H) sum_{k=1..H} ||p̂_k - p_k||`` (m); a prediction that ends early
  stays at its last point;
* objects right: ``|P_H ∩ A_H| / |P_H|``, ``P_H`` / ``A_H`` the objects whose predicted /
  recorded carry starts within ``H`` steps (one carried now starts at step 0); moments
  with an empty ``P_H`` do not count;
* order accuracy: the share of positions ``i < |A_H|`` of the recorded object sequence
  ``a`` within ``H`` whose predicted object is the same, ``p_i = a_i``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from lgpjax.data.records import Recording
from lgpjax.data.scene_from_data import scene_from_recording
from lgpjax.data.segments import TaskSegment, find_segments
from lgpjax.data.timelines import pelvis_xy
from lgpjax.geometry.scene import Scene
from predict.errors import PredictError

METHODS: tuple[str, ...] = ("constant_velocity", "nearest_object", "unconditioned", "goal_conditioned_one_plan",
                            "goal_conditioned")
HORIZONS_S: tuple[float | None, ...] = (1.0, 3.0, 10.0, None)
FRAMES_PER_STEP = 12


@dataclass(frozen=True)
class BaselineSettings:
    """How the comparison is run.

    Attributes:
      every_s: seconds between prediction moments within a segment.
      seeds: seeds of the stochastic hierarchy per moment.
      cv_window_s: the constant-velocity baseline's velocity window (s).
      dwell_s: the nearest-object baseline's pause per pick and per place (s; the hierarchy's
        hand call lasts one network call, 1 s).
      max_segments: at most this many held-out segments (None: all).
    """

    every_s: float = 5.0
    seeds: tuple[int, ...] = (0, 1)
    cv_window_s: float = 0.5
    dwell_s: float = 1.0
    max_segments: int | None = None

    def __post_init__(self) -> None:
        if not self.every_s > 0 or not self.cv_window_s > 0 or self.dwell_s < 0 or not self.seeds:
            raise PredictError("baselines: every_s and cv_window_s must be > 0, dwell_s >= 0, seeds non-empty")


@dataclass(frozen=True)
class Prediction:
    """One method's prediction from one moment: pelvis ``[n, 2]`` at steps ``1 .. n``, objects with carry starts."""

    positions: np.ndarray
    objects: tuple[tuple[str, int], ...] = ()
    has_objects: bool = True


@dataclass(frozen=True)
class Moment:
    """A prediction moment: the segment, its frame, the recorded future and the recorded objects from there."""

    recording: str
    segment: TaskSegment
    frame: int
    future: np.ndarray  # [K, 2] recorded pelvis at steps 1 .. K
    objects: tuple[tuple[str, int], ...]  # recorded (object, carry start step) from the frame on, in order


def moments(recording: Recording, segment: TaskSegment, every_s: float) -> list[Moment]:
    """The prediction moments of ``segment`` (module docstring)."""
    out = []
    step_frames = int(round(every_s * 120))
    for frame in range(int(segment.start), int(segment.end) - 120, step_frames):
        steps = np.arange(frame + FRAMES_PER_STEP, int(segment.end) + 1, FRAMES_PER_STEP)
        future = pelvis_xy(recording, steps)
        objects = []
        for c in segment.carries:
            if c.end < frame:
                continue
            objects.append((c.obj, max(0, int(np.ceil((c.start - frame) / FRAMES_PER_STEP)))))
        out.append(Moment(recording.name, segment, frame, future, tuple(objects)))
    return out


def constant_velocity(recording: Recording, frame: int, n: int, window_s: float) -> Prediction:
    """``p_0 + k dt v`` for ``k = 1 .. n`` (module docstring)."""
    back = int(round(window_s * 120))
    p0, p1 = pelvis_xy(recording, np.array([max(frame - back, 0), frame]))
    v = (p1 - p0) / (min(back, frame) / 120.0) if frame > 0 else np.zeros(2)
    k = np.arange(1, n + 1)[:, None] * 0.1
    return Prediction(p1[None] + k * v[None], (), has_objects=False)


def _walk(start: np.ndarray, goal: np.ndarray, speed: float, dt: float = 0.1) -> list[np.ndarray]:
    """Points every ``dt`` along the straight line ``start -> goal`` at ``speed`` (ending at the goal)."""
    d = float(np.linalg.norm(goal - start))
    steps = max(int(np.ceil(d / (speed * dt))), 1)
    share = np.minimum(1.0, (np.arange(1, steps + 1) * speed * dt) / max(d, 1e-9))
    return list(start + (goal - start) * share[:, None])


def nearest_object(instance, scene: Scene, objects_xyz: Mapping[str, np.ndarray], here: np.ndarray, n: int,
                   speed: float, reach: float, dwell_s: float) -> Prediction:
    """Straight walks to the nearest remaining object, then its goal location (module docstring)."""
    # by name: a segment's objects come in the order of their recorded carries, which the baseline must not see when
    # two objects are equally near (a shelf column holds its objects at one (x, y), one above the other)
    remaining = sorted(o for o in instance.objects if o != instance.held and instance.initial[o] != instance.goal[o])
    path: list[np.ndarray] = []
    order: list[tuple[str, int]] = []
    pos = np.asarray(here, float)
    dwell_steps = int(round(dwell_s * 10))

    def go(target: np.ndarray, stop: float) -> None:
        nonlocal pos
        gap = target - pos
        dist = float(np.linalg.norm(gap))
        end = pos if dist <= stop else target - gap / dist * stop
        path.extend(_walk(pos, end, speed))
        pos = path[-1]

    def place(obj: str) -> None:
        loc = scene.location(instance.goal[obj])
        go(np.asarray(loc.center, float), loc.obstacle_radius + scene.human_radius)
        path.extend([pos] * dwell_steps)

    if instance.held:
        order.append((instance.held, 0))
        place(instance.held)
    while remaining and len(path) < n:
        obj = min(remaining, key=lambda o: float(np.linalg.norm(np.asarray(objects_xyz[o])[:2] - pos)))
        remaining.remove(obj)
        go(np.asarray(objects_xyz[obj], float)[:2], reach)
        order.append((obj, len(path)))
        path.extend([pos] * dwell_steps)
        place(obj)
    if not path:
        path = [pos]
    return Prediction(np.asarray(path[:max(n, 1)]), tuple(order))


def _unconditioned(apply, net, stats, config, histories: np.ndarray, n: int, offsets: Sequence[dict]) -> list[np.ndarray]:
    """Chained calls of the goal-less pelvis network from each ``histories[b]``, ``n`` steps each."""
    from predict.poses import pelvis_positions
    from predict.rollout import apply_windows

    n_obs = config.windows.observed_steps
    rows = [list(h) for h in histories]
    calls = int(np.ceil(n / config.windows.predicted_steps))
    for _ in range(calls):
        window = np.stack([np.asarray(r[-(n_obs + 1):]) for r in rows])
        out = apply_windows(apply, net.params, stats, window, n_obs)
        for b, poses in enumerate(out):
            rows[b].extend(poses)
    return [pelvis_positions(np.asarray(r[n_obs + 1: n_obs + 1 + n]), offsets[b]) for b, r in enumerate(rows)]


def _unconditioned_predictions(config, items) -> list[list[Prediction]]:
    """The goal-less pelvis network's chained prediction from every moment (one batch per call)."""
    import jax

    from predict.rollout import observe_recording
    from predict.train import NETWORK_BY_NAME, load_network, make_model, stats_arrays

    net = load_network(config, NETWORK_BY_NAME["pelvis_nogoal"])
    model = make_model(config)
    observed = [observe_recording(recording, m.frame, config) for m, _, recording in items]
    longest = max(len(m.future) for m, _, _ in items)
    paths = _unconditioned(jax.jit(model.apply), net, stats_arrays(net.stats), config,
                           np.stack([o.history for o in observed]), longest, [o.fixed_offsets for o in observed])
    return [[Prediction(p[: len(m.future)], (), has_objects=False)] for p, (m, _, _) in zip(paths, items)]


def score(prediction: Prediction, moment: Moment, horizon_s: float | None) -> dict:
    """The three metrics of one prediction at one horizon (module docstring); None where undefined."""
    K = len(moment.future)
    H = K if horizon_s is None else min(int(round(horizon_s * 10)), K)
    p = prediction.positions
    if len(p) == 0:
        p = moment.future[:1] * np.nan
    idx = np.minimum(np.arange(H), len(p) - 1)
    error = float(np.mean(np.linalg.norm(p[idx] - moment.future[:H], axis=1))) if H else None
    if not prediction.has_objects:
        return {"pelvis_error_m": error, "objects_right": None, "order_accuracy": None}
    actual = [o for o, s in moment.objects if s <= H]
    predicted = [o for o, s in prediction.objects if s <= H]
    right = len(set(predicted) & set(actual)) / len(set(predicted)) if predicted else None
    sequence = [o for o, _ in prediction.objects]
    order = (sum(1 for i, o in enumerate(actual) if i < len(sequence) and sequence[i] == o) / len(actual)
             if actual else None)
    return {"pelvis_error_m": error, "objects_right": right, "order_accuracy": order}


def _mean(values) -> dict:
    v = np.asarray([x for x in values if x is not None], float)
    return {"mean": float(v.mean()) if v.size else None, "std": float(v.std()) if v.size else None, "n": int(v.size)}


def compare(bundle, dataset: Mapping[str, Recording], test_recordings: Sequence[str],
            settings: BaselineSettings = BaselineSettings(), log=print,
            methods: Sequence[str] = METHODS) -> dict:
    """Every method on every prediction moment of the test recordings' selected segments (module docstring)."""
    from predict.features import task_instance_at
    from predict.rollout import predict_many, segment_job
    config = bundle.config
    t0 = time.perf_counter()
    items = []  # (moment, scene, recording)
    for name in test_recordings:
        recording = dataset[name]
        for segment in find_segments(recording):
            scene = scene_from_recording(recording, segment.start)  # once per segment, shared by its moments
            items.extend((m, scene, recording) for m in moments(recording, segment, settings.every_s))
    segments_seen = sorted({(m.recording, int(m.segment.start)) for m, _, _ in items})
    if settings.max_segments is not None:
        keep = set(segments_seen[: settings.max_segments])
        items = [it for it in items if (it[0].recording, int(it[0].segment.start)) in keep]
        segments_seen = sorted(keep)
    if not items:
        raise PredictError(f"no prediction moments in the test recordings {list(test_recordings)}")
    rc = config.rollout
    speed = float(np.mean(rc.walk_speed_range))
    preds: dict[str, list[list[Prediction]]] = {m: [] for m in METHODS}
    for moment, scene, recording in items:
        n = len(moment.future)
        preds["constant_velocity"].append([constant_velocity(recording, moment.frame, n, settings.cv_window_s)])
        instance = task_instance_at(recording, moment.segment, scene, moment.frame)
        objects_xyz = {o: np.asarray(recording.objects[o][moment.frame, :3], float) for o in instance.objects}
        here = pelvis_xy(recording, np.array([moment.frame]))[0]
        preds["nearest_object"].append([nearest_object(instance, scene, objects_xyz, here, n, speed,
                                                       rc.reach_distance, settings.dwell_s)])
    t_simple = time.perf_counter() - t0
    # the unconditioned network, all moments in one batch per chained call
    t1 = time.perf_counter()
    if "unconditioned" in methods:
        preds["unconditioned"] = _unconditioned_predictions(config, items)
    t_uncond = time.perf_counter() - t1
    # the goal-conditioned hierarchy: every moment and seed in one batched predict_many
    t2 = time.perf_counter()
    one_plan = dataclasses.replace(bundle, config=dataclasses.replace(
        config, rollout=dataclasses.replace(config.rollout, plan_samples=1)))
    for method, model_bundle in (("goal_conditioned_one_plan", one_plan), ("goal_conditioned", bundle)):
        if method not in methods:
            continue
        jobs, owners = [], []
        for i, (moment, scene, recording) in enumerate(items):
            for seed in settings.seeds:
                jobs.append(segment_job(model_bundle, recording, moment.segment, moment.frame, seed, scene))
                owners.append(i)
        results = predict_many(model_bundle, jobs)
        grouped: list[list[Prediction]] = [[] for _ in items]
        for i, (forecast, _) in zip(owners, results):
            objects = tuple((c.obj, int(c.start)) for c in forecast.carries)
            positions = forecast.positions[1:] if forecast.n_steps > 1 else forecast.positions[:1]
            grouped[i].append(Prediction(positions, objects))
        preds[method] = grouped
    t_goal = time.perf_counter() - t2
    table: dict = {}
    for method in [m for m in METHODS if m in methods and preds[m]]:
        table[method] = {}
        for h in HORIZONS_S:
            rows = [score(p, m, h) for (m, _, _), ps in zip(items, preds[method]) for p in ps]
            table[method]["whole" if h is None else f"{h:g}s"] = {
                k: _mean(r[k] for r in rows) for k in ("pelvis_error_m", "objects_right", "order_accuracy")}
    log(f"{len(items)} prediction moments in {len(segments_seen)} segments; simple baselines {t_simple:.1f} s, "
        f"unconditioned {t_uncond:.1f} s, goal-conditioned (2 x {len(jobs)} rollouts) {t_goal:.1f} s")
    return {
        "test_recordings": list(test_recordings), "segments": [f"{r}:{s}" for r, s in segments_seen],
        "moments": len(items), "settings": {"every_s": settings.every_s, "seeds": list(settings.seeds),
                                            "cv_window_s": settings.cv_window_s, "dwell_s": settings.dwell_s,
                                            "walk_speed": speed},
        "seconds": {"simple": t_simple, "unconditioned": t_uncond, "goal_conditioned": t_goal},
        "table": table,
    }


def format_table(report: dict) -> str:
    """The comparison as a Markdown table (one row per method and metric, one column per horizon)."""
    cols = ["1s", "3s", "10s", "whole"]
    lines = ["| method | metric | 1 s | 3 s | 10 s | whole task |", "|---|---|---|---|---|---|"]
    names = {"pelvis_error_m": "pelvis error (m)", "objects_right": "objects right", "order_accuracy": "order accuracy"}
    for method in [m for m in METHODS if m in report["table"]]:
        for key, label in names.items():
            cells = []
            for c in cols:
                s = report["table"][method][c][key]
                cells.append("–" if s["mean"] is None else f"{s['mean']:.3f}")
            lines.append(f"| {method} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def figure(report: dict, path) -> None:
    """Pelvis error against horizon, one line per method (PNG)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lgpjax.fileio import atomic_write_bytes

    cols, xs = ["1s", "3s", "10s", "whole"], [1, 3, 10, 30]
    fig, ax = plt.subplots(figsize=(6, 4))
    for method in [m for m in METHODS if m in report["table"]]:
        ys = [report["table"][method][c]["pelvis_error_m"]["mean"] for c in cols]
        ax.plot(xs, ys, marker="o", label=method.replace("_", " "))
    ax.set_xscale("log")
    ax.set_xticks(xs)
    ax.set_xticklabels(["1 s", "3 s", "10 s", "whole task"])
    ax.set_xlabel("horizon")
    ax.set_ylabel("mean pelvis error over the horizon (m)")
    participants = ", ".join(sorted({r.split("_")[0] for r in report["test_recordings"]}))
    ax.set_title(f"{report.get('role', 'held-out')} {participants}: "
                 f"{report['moments']} prediction moments")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())
