"""Training and evaluation windows for the motion networks, cut from MoGaze-format recordings.

A window is ``1 + n_obs + C n_pred`` poses at the network's rate (every ``k``-th 120 Hz frame,
``k = 120 / rate``) whose first call ends at a 120 Hz frame ``e``: pose 0 only gives the first
velocity, poses ``1 .. n_obs`` are observed, ``n_obs`` is the reference (now), poses
``n_obs + 1 .. n_obs + n_pred`` are the first call's prediction, and each further chained call
(``C = train_chunks`` for training windows, 1 for test windows) adds ``n_pred`` poses. Windows are
canonicalised at the reference (:func:`predict.poses.canonicalise`).

Two kinds (one network each):

* ``hand``: ``e`` within ``hand_event_tolerance_s`` of a grasp or a release (the first and last
  frame of a carry row of the segmentation); goal = the right wrist at ``e``;
* ``pelvis``: the pelvis moves at least ``walk_min_displacement`` between the reference and
  ``e`` (walking); goal = the pelvis at ``e``.

The goal of each call is the goal body's position at that call's last predicted frame, in the reference frame, from
the participant's own body model through the MJX forward kinematics (:class:`predict.fk.GoalFK`,
the function the goal loss differentiates, so a perfect prediction has zero goal loss). End frames are taken every ``stride_frames`` frames, so
windows of all sub-sample phases are used.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data.records import Recording
from lgpjax.data.segments import carries
from predict.config import WindowConfig
from predict.errors import PredictError
from predict.fk import KINDS, GoalFK
from predict.poses import canonicalise, frame_of


@dataclass
class Windows:
    """Canonicalised windows of one kind.

    Attributes:
      kind: ``hand`` or ``pelvis``.
      poses: ``float32 [N, 1 + n_obs + C n_pred, 66]``.
      goals: ``float32 [N, C, 3]``: the goal body at the last pose of each call, reference frame.
      body: ``int32 [N]``: row of the body table (:attr:`WindowSet.body_names`) of each window.
      recording: ``object [N]`` recording names; end_frame: ``int64 [N]`` the 120 Hz frame ``e``.
    """

    kind: str
    poses: np.ndarray
    goals: np.ndarray
    body: np.ndarray
    recording: np.ndarray
    end_frame: np.ndarray

    def __len__(self) -> int:
        return int(self.poses.shape[0])

    def subset(self, index: np.ndarray) -> Windows:
        return Windows(self.kind, self.poses[index], self.goals[index], self.body[index],
                       self.recording[index], self.end_frame[index])


@dataclass(frozen=True)
class NormStats:
    """Normalisation of the network inputs, from the training windows (``[66]`` each).

    Attributes:
      pose_mean, pose_std: of the canonical poses; vel_std: of the per-step pose differences.
    """

    pose_mean: np.ndarray
    pose_std: np.ndarray
    vel_std: np.ndarray

    def as_dict(self) -> dict[str, np.ndarray]:
        return {"pose_mean": self.pose_mean, "pose_std": self.pose_std, "vel_std": self.vel_std}

    @staticmethod
    def from_windows(windows: Windows, floor: float = 1e-3) -> NormStats:
        """Mean / std over every pose of every window, velocity std over every step; std >= ``floor``."""
        poses = windows.poses.astype(np.float64)
        vel = np.diff(poses, axis=1)
        return NormStats(
            pose_mean=poses.mean(axis=(0, 1)).astype(np.float32),
            pose_std=np.maximum(poses.std(axis=(0, 1)), floor).astype(np.float32),
            vel_std=np.maximum(vel.std(axis=(0, 1)), floor).astype(np.float32),
        )


def event_frames(recording: Recording) -> np.ndarray:
    """Grasp and release frames (first and last frame of every carry row), sorted."""
    frames = [f for c in carries(recording) for f in (c.start, c.end)]
    return np.unique(np.asarray(frames, dtype=np.int64))


def candidate_end_frames(recording: Recording, kind: str, config: WindowConfig, chunks: int = 1) -> np.ndarray:
    """End frames ``e`` of the first call of the windows of ``kind`` in ``recording`` (see the module docstring)."""
    k = config.frame_step
    span = k * (config.observed_steps + config.predicted_steps)
    tail = k * config.predicted_steps * (chunks - 1)
    grid = np.arange(span, recording.n_frames - tail, config.stride_frames, dtype=np.int64)
    if kind == "hand":
        events = event_frames(recording)
        if events.size == 0:
            return grid[:0]
        tol = round(config.hand_event_tolerance_s * fmt.FRAME_RATE_HZ)
        pos = np.searchsorted(events, grid)
        nearest = np.minimum(np.abs(grid - events[np.clip(pos - 1, 0, len(events) - 1)]),
                             np.abs(events[np.clip(pos, 0, len(events) - 1)] - grid))
        return grid[nearest <= tol]
    if kind == "pelvis":
        xy = recording.human[:, 0:2]
        ref = grid - k * config.predicted_steps
        moved = np.linalg.norm(xy[grid] - xy[ref], axis=1)
        return grid[moved >= config.walk_min_displacement]
    raise PredictError(f"unknown window kind {kind!r}; known: {', '.join(KINDS)}")


def cut_windows(recording: Recording, end_frames: np.ndarray, kind: str, config: WindowConfig, fk: GoalFK,
                body_row: np.ndarray, body_index: int = 0, chunks: int = 1) -> Windows:
    """The canonicalised windows of ``recording`` whose first call ends at ``end_frames``, with ``chunks`` calls.

    ``body_row`` is the recording's row of the body table (:meth:`GoalFK.body_row`), ``body_index``
    its index; the goal is the goal body's position at the end frame (MuJoCo forward kinematics).
    """
    k = config.frame_step
    n_obs, n_pred = config.observed_steps, config.predicted_steps
    end_frames = np.asarray(end_frames, dtype=np.int64)
    length = 1 + n_obs + chunks * n_pred
    offsets = k * (np.arange(length) - (n_obs + n_pred))
    frames = end_frames[:, None] + offsets[None, :]
    if end_frames.size and (frames.min() < 0 or frames.max() >= recording.n_frames):
        raise PredictError(f"recording {recording.name}: windows need frames {frames.min()}..{frames.max()}, "
                           f"the recording has 0..{recording.n_frames - 1}")
    poses = recording.human[frames]  # [N, L, 66]
    call_ends = frames[:, n_obs + n_pred::n_pred]  # [N, chunks]
    goal_world = fk.positions_host(recording.human[call_ends.reshape(-1)], body_row)[:, KINDS.index(kind)]
    goal_world = goal_world.reshape(len(end_frames), chunks, 3)
    origin, phi = frame_of(poses[:, n_obs])
    out = canonicalise(poses, origin, phi, n_obs).astype(np.float32)
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    dx, dy = goal_world[..., 0] - origin[:, None, 0], goal_world[..., 1] - origin[:, None, 1]
    goals = np.stack([c * dx + s * dy, -s * dx + c * dy, goal_world[..., 2]], axis=-1).astype(np.float32)
    n = len(end_frames)
    return Windows(kind, out, goals, np.full(n, body_index, np.int32),
                   np.full(n, recording.name, dtype=object), end_frames)


def concat_windows(parts: list[Windows], kind: str, config: WindowConfig, chunks: int = 1) -> Windows:
    if not parts:
        length = 1 + config.observed_steps + chunks * config.predicted_steps
        return Windows(kind, np.zeros((0, length, 66), np.float32), np.zeros((0, chunks, 3), np.float32),
                       np.zeros(0, np.int32), np.zeros(0, object), np.zeros(0, np.int64))
    return Windows(kind, *(np.concatenate([getattr(p, f) for p in parts])
                           for f in ("poses", "goals", "body", "recording", "end_frame")))


def split_participants(names: tuple[str, ...], config: WindowConfig) -> tuple[list[str], list[str]]:
    """``(train recordings, test recordings)``: the test participants' recordings are held out."""
    participants = sorted({n.split("_")[0] for n in names}, key=lambda p: (len(p), p))
    test = list(config.test_participants) or participants[-1:]
    unknown = [p for p in test if p not in participants]
    if unknown:
        raise PredictError(f"windows.test_participants {unknown} are not in the dataset (participants: "
                           f"{', '.join(participants)})")
    test_recs = [n for n in names if n.split("_")[0] in test]
    train_recs = [n for n in names if n.split("_")[0] not in test]
    if not train_recs:
        raise PredictError(f"no training recordings left after holding out {test}")
    return train_recs, test_recs


@dataclass
class WindowSet:
    """Train and test windows of both kinds plus the body table.

    Attributes:
      train, test: kind -> :class:`Windows` (a split may be empty when not collected).
      body_names: recording name of each body-table row (one body per recording).
      body_pos: ``[n_bodies, nbody, 3]`` the body table (:meth:`GoalFK.body_table`).
    """

    train: dict[str, Windows]
    test: dict[str, Windows]
    body_names: tuple[str, ...]
    body_pos: np.ndarray


class WindowCollector:
    """Collects the windows of recordings one at a time (so each recording is loaded once).

    ``add(recording)`` puts a recording's windows into its split (the test participants' are
    test windows); ``finish()`` subsamples (seeded) to the configured maxima. Training windows have
    ``train_chunks`` calls, test windows one.
    """

    def __init__(self, names: tuple[str, ...], config: WindowConfig, fk: GoalFK, *, seed: int = 0,
                 kinds: tuple[str, ...] = KINDS, splits: tuple[str, ...] = ("train", "test")):
        self.config, self.fk, self.kinds, self.splits = config, fk, kinds, splits
        self.train_recs, self.test_recs = split_participants(names, config)
        self.rng = np.random.default_rng(seed)
        self.parts: dict[tuple[str, str], list[Windows]] = {}
        self.body_names: list[str] = []
        self.body_rows: list[np.ndarray] = []

    def _chunks(self, split: str) -> int:
        return self.config.train_chunks if split == "train" else 1

    def _limit(self, split: str) -> int:
        return self.config.max_test_windows if split == "test" else self.config.max_train_windows

    def _per_recording_limit(self, split: str) -> int:
        """Windows kept per recording before the final subsample: 1.5 x an even share of the split's maximum."""
        n = len(self.test_recs if split == "test" else self.train_recs)
        return int(np.ceil(1.5 * self._limit(split) / max(n, 1)))

    def add(self, recording: Recording) -> None:
        split = "test" if recording.name in self.test_recs else "train"
        if split not in self.splits:
            return
        row = self.fk.body_row(recording.fixed_offsets)
        index = len(self.body_rows)
        self.body_names.append(recording.name)
        self.body_rows.append(row)
        for kind in self.kinds:
            ends = candidate_end_frames(recording, kind, self.config, self._chunks(split))
            cap = self._per_recording_limit(split)
            if len(ends) > cap:  # bound the work per recording before the final subsample
                ends = np.sort(self.rng.choice(ends, cap, replace=False))
            self.parts.setdefault((split, kind), []).append(
                cut_windows(recording, ends, kind, self.config, self.fk, row, index, self._chunks(split)))

    def finish(self) -> WindowSet:
        out: dict[str, dict[str, Windows]] = {"train": {}, "test": {}}
        for split in self.splits:
            for kind in self.kinds:
                w = concat_windows(self.parts.get((split, kind), []), kind, self.config, self._chunks(split))
                if len(w) > self._limit(split):
                    w = w.subset(np.sort(self.rng.choice(len(w), self._limit(split), replace=False)))
                if len(w) == 0:
                    recs = self.train_recs if split == "train" else self.test_recs
                    raise PredictError(f"no {split} windows of kind {kind!r} in recordings {', '.join(recs)}")
                out[split][kind] = w
        if not self.body_rows:
            raise PredictError("no recordings were added to the window collector")
        return WindowSet(out["train"], out["test"], tuple(self.body_names), np.stack(self.body_rows))


def build_window_set(dataset: Mapping[str, Recording], config: WindowConfig, fk: GoalFK, *, seed: int = 0,
                     kinds: tuple[str, ...] = KINDS, splits: tuple[str, ...] = ("train", "test")) -> WindowSet:
    """Windows of every recording of ``dataset`` (see :class:`WindowCollector`)."""
    collector = WindowCollector(tuple(dataset), config, fk, seed=seed, kinds=kinds, splits=splits)
    for name in dataset:
        collector.add(dataset[name])
    return collector.finish()
