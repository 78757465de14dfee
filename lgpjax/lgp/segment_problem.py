"""The symbolic problem of one data segment.

* objects of the task = the objects the segment moves;
* initial ``(on X L)`` from each object's position at the segment start (the
  location whose area circle contains it), plus ``(agent-free)`` and
  ``(agent-avoid-human)``;
* goal ``(on X L)`` from the positions at the segment end (an object still carried
  by the human at the end counts as on the table), plus ``(agent-at table)``.
"""

from __future__ import annotations

import numpy as np

from lgpjax.data.records import Recording
from lgpjax.data.segments import TaskSegment
from lgpjax.errors import LgpjaxError
from lgpjax.geometry.scene import Scene
from lgpjax.symbolic import Domain, Problem, make_problem


def _rest_location(scene: Scene, recording: Recording, obj: str, frame: int) -> str:
    position = np.asarray(recording.objects[obj][frame, :3], dtype=float)
    location = scene.location_at(position)
    if location is None:
        raise LgpjaxError(
            f"{recording.name} frame {frame}: object {obj} at ({position[0]:.2f}, {position[1]:.2f}) "
            "rests inside no location's area"
        )
    return location


def segment_problem(domain: Domain, scene: Scene, recording: Recording, segment: TaskSegment) -> Problem:
    """The set-table problem of ``segment``: move its objects from their start to their end locations."""
    if not segment.objects:
        raise LgpjaxError(f"{recording.name} segment {segment.start}-{segment.end} moves no objects")
    carried_at_end = {c.obj for c in segment.carries if c.start <= segment.end <= c.end}
    init = {("agent-free",), ("agent-avoid-human",)}
    goal = {("agent-at", "table")}
    for obj in segment.objects:
        init.add(("on", obj, _rest_location(scene, recording, obj, segment.start)))
        end = "table" if obj in carried_at_end else _rest_location(scene, recording, obj, segment.end)
        goal.add(("on", obj, end))
    return make_problem(
        domain,
        {obj: "object" for obj in segment.objects},
        init,
        goal,
        name=f"{recording.name}_{segment.start}_{segment.end}",
    )
