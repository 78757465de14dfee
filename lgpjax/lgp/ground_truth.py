"""Experiment A's human: a segment's recorded human, degraded to its first carries.

The reference degrades the ground truth this way: the segment's human motion is kept up
to the end of the human's ``carries_kept``-th carry (3 in the paper) and removed after
it, so the robot must do the remaining objects. At the planner's step (10 Hz: every 12th
recording frame from the segment start, ``frame_k = start + 12 k``):

* the human is present at the steps ``k`` with ``frame_k <= cut``, ``cut`` the last frame
  of the kept carries (the whole segment when it has no more carries than that);
* ``human-carry X`` holds at step ``k`` when one of the kept carries of X covers
  ``frame_k`` (``start <= frame_k <= end``);
* the objects of the kept carries follow their recorded positions up to the cut and rest
  where they are after it; the other objects of the segment (the robot's share) stay at
  their start positions until the robot picks them.

The symbolic problem is the segment's (:func:`lgpjax.lgp.segment_problem`): objects =
what the segment moves, initial / goal ``on`` facts from the start / end positions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgpjax.data.format import FRAME_RATE_HZ
from lgpjax.data.records import Recording
from lgpjax.data.scene_from_data import scene_from_recording
from lgpjax.data.segments import TaskSegment
from lgpjax.data.timelines import object_positions, pelvis_xy, resample_step, sample_frames
from lgpjax.errors import ConfigError
from lgpjax.geometry.forecast import HumanForecast
from lgpjax.lgp.phases import DEFAULT_DT
from lgpjax.lgp.segment_problem import segment_problem
from lgpjax.lgp.task import SegmentTask
from lgpjax.geometry.scene import HUMAN_RADIUS
from lgpjax.symbolic import Domain


@dataclass(frozen=True)
class GroundTruthHuman:
    """How the recorded human is degraded.

    Attributes:
      carries_kept: the human keeps its first ``carries_kept`` carries of the segment and is
        removed after the last frame of the last one (the paper: 3). 0 removes the human.
      radius: radius of the human disc (m).
    """

    carries_kept: int = 3
    radius: float = HUMAN_RADIUS

    def __post_init__(self) -> None:
        if not isinstance(self.carries_kept, int) or self.carries_kept < 0:
            raise ConfigError(f"human.carries_kept must be an integer >= 0, got {self.carries_kept!r}")
        if not self.radius >= 0:
            raise ConfigError(f"human.radius must be >= 0, got {self.radius!r}")


def ground_truth_task(
    domain: Domain, recording: Recording, segment: TaskSegment, human: GroundTruthHuman = GroundTruthHuman(), *,
    dt: float = DEFAULT_DT, recording_rate_hz: float = FRAME_RATE_HZ,
) -> SegmentTask:
    """The Experiment-A task of ``segment``: scene at its start, degraded human, symbolic problem.

    ``dt`` and ``recording_rate_hz``: the planner's step and the recording's rate (the
    planner config's, :class:`lgpjax.lgp.planner.PlannerConfig`); a step is
    ``recording_rate_hz * dt`` frames.
    """
    scene = scene_from_recording(recording, segment.start)
    problem = segment_problem(domain, scene, recording, segment)
    step = resample_step(recording_rate_hz, 1.0 / dt)
    kept = segment.carries[: human.carries_kept]
    if human.carries_kept == 0:
        cut = segment.start - 1
    elif len(segment.carries) <= human.carries_kept:
        cut = segment.end
    else:
        cut = max(c.end for c in kept)
    frames = sample_frames(segment.start, max(cut, segment.start), recording_rate_hz, 1.0 / dt)
    if cut < segment.start:
        frames = frames[:0]
    positions = pelvis_xy(recording, frames) if frames.size else np.zeros((0, 2))
    carrying = [frozenset(c.obj for c in kept if c.start <= f <= c.end) for f in frames]
    forecast = HumanForecast.from_timeline(positions, carrying, radius=human.radius, dt=dt)
    human_objects = tuple(dict.fromkeys(c.obj for c in kept))
    objects = tuple(segment.objects)
    start_xyz = object_positions(recording, objects, np.array([segment.start]))[0]
    object_start = {o: start_xyz[i].astype(float) for i, o in enumerate(objects)}
    tracks = {}
    if frames.size:
        xyz = object_positions(recording, human_objects, frames) if human_objects else None
        for i, o in enumerate(human_objects):
            tracks[o] = xyz[:, i, :].astype(float)
    return SegmentTask(
        name=f"{segment.recording}:{segment.start}-{segment.end}",
        domain=domain,
        problem=problem,
        scene=scene,
        objects=objects,
        object_start=object_start,
        human=forecast,
        object_tracks=tracks,
        human_objects=human_objects,
        human_duration_frames=int(segment.end - segment.start + 1),
        segment={**segment.to_json(), "cut_frame": int(cut)},
        frames_per_step=step,
    )
