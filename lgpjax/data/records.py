"""In-memory records shared by the MoGaze loader, the generator and the motion synthesiser.

* :class:`Recording` is what ``lgpjax.data.loader`` returns for one recording of a
  MoGaze directory (real or generated): arrays at 120 Hz, names decoded.
* :class:`RecordingPlan` (with :class:`BodyParams`, :class:`Carry`,
  :class:`TaskStretch`) is what ``lgpjax.data.synth.generator`` decides for one synthetic
  recording; ``lgpjax.data.synth.motion.synthesize_recording`` turns it into
  :class:`RecordingArrays`, which the generator writes in the MoGaze format.

Shapes are given in brackets; ``T`` is the number of 120 Hz frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class BodyParams:
    """A participant's body.

    Attributes:
      height: standing height (m).
      offsets: fixed segment offsets, ``lgpjax.data.format.FIXED_KEYS`` -> metres
        (translation of each joint's origin in its parent's frame).
    """

    height: float
    offsets: dict[str, float]


@dataclass(frozen=True)
class Carry:
    """One pick-and-place by the human.

    Attributes:
      obj: object body name (``cup_red``, ...).
      source: location the object is picked from (``table``, ``small_shelf``, ``big_shelf``).
      target: location it is placed on.
      target_xyz: where the object rests after the place (world frame, m).
    """

    obj: str
    source: str
    target: str
    target_xyz: tuple[float, float, float]


@dataclass(frozen=True)
class TaskStretch:
    """A stretch of a recording with one instruction (``set_table_2``, ``clear_table_1``, ...)."""

    task: str
    carries: tuple[Carry, ...]


@dataclass(frozen=True)
class RecordingPlan:
    """Everything the generator decides for one synthetic recording.

    Attributes:
      name: recording name (``p1_1``).
      participant: participant id (``p1``); recordings of one participant share a body.
      body: the participant's body.
      furniture: furniture body name -> (x, y, yaw) on the floor.
      initial_objects: movable object -> (x, y, z) rest position at frame 0.
      tasks: the task stretches, in order.
      start_xy: the human's pelvis position at frame 0.
      seed: seed of this recording's own random stream (pauses, gait phase, noise).
    """

    name: str
    participant: str
    body: BodyParams
    furniture: dict[str, tuple[float, float, float]]
    initial_objects: dict[str, tuple[float, float, float]]
    tasks: tuple[TaskStretch, ...]
    start_xy: tuple[float, float]
    seed: int


@dataclass
class RecordingArrays:
    """Synthesised 120 Hz content of one recording, ready to be written.

    Attributes:
      human: ``float64 [T, 66]`` joint data in ``HUMAN_COLUMNS`` order.
      objects: body name -> ``float64 [T, 7]`` (x y z qx qy qz qw) for every body of
        ``lgpjax.data.format.BODIES`` (furniture, movable objects, goggles).
      segments: ``(start, end, label)`` frame ranges; label = carried object or ``"null"``;
        consecutive, covering ``[0, T)``, end exclusive.
      gaze: ``float64 [T, GAZE_COLUMNS]`` or None.
      tasks: one ``{"task", "start", "end"}`` dict per task stretch (120 Hz frames, end exclusive).
    """

    human: np.ndarray
    objects: dict[str, np.ndarray]
    segments: list[tuple[int, int, str]]
    gaze: np.ndarray | None
    tasks: list[dict]


@dataclass
class Recording:
    """One recording as loaded from a MoGaze directory (120 Hz).

    Attributes:
      name: recording name (``p1_1``).
      human: ``float [T, 66]`` joint data, columns as in ``human_columns``.
      human_columns: the 66 decoded column names from the ``description`` attribute.
      fixed_offsets: ``keys_fixed`` -> ``values_fixed`` (metres).
      startframe: the ``startframe`` attribute.
      objects: body name (from ``scene.xml``) -> ``float [T, 7]``.
      segments: structured array with fields start, end (int64) and label (str).
      gaze: ``float [T, k]`` or None when the recording has no gaze file.
      gaze_calibration: xyzw quaternion or None.
      tasks: instruction stretches ``{"task", "start", "end"}`` or None without instructions.
      frame_rate: frames per second (120).
    """

    name: str
    human: np.ndarray
    human_columns: tuple[str, ...]
    fixed_offsets: dict[str, float]
    startframe: int
    objects: dict[str, np.ndarray]
    segments: np.ndarray
    gaze: np.ndarray | None = None
    gaze_calibration: np.ndarray | None = None
    tasks: list[dict] | None = None
    frame_rate: float = 120.0
    extra: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.human.shape[0])
