"""The MoGaze file format: file names, dataset names, column names, body names.

One place that both the loader (``lgpjax.data.loader``) and the generator
(``lgpjax.data.synth.generator``) read, so that a generated dataset and a real MoGaze
download are the same thing to the rest of the project.

Per recording ``pN_M`` (120 Hz):

* ``pN_M_human_data.hdf5``: dataset ``data`` ``float [T, 66]`` with attributes
  ``description`` (66 byte-string column names, :data:`HUMAN_COLUMNS`),
  ``startframe`` (int), ``keys_fixed`` / ``values_fixed`` (fixed segment offsets
  in metres, names like ``pelvisTransZ``; :data:`FIXED_KEYS`).
* ``pN_M_object_data.hdf5``: group ``bodies``, one ``float [T, 7]`` dataset per
  body named ``"<word> <id>"``, columns x y z qx qy qz qw. The body name comes
  from ``scene.xml`` by id, never from key order.
* ``pN_M_segmentations.hdf5``: dataset ``segments`` with dtype
  :data:`SEGMENT_DTYPE`; label = carried object or ``null``.
* ``pN_M_gaze_data.hdf5`` (optional): dataset ``gaze`` ``[T, GAZE_COLUMNS]``;
  columns 2:5 gaze point, last column confidence; attribute ``calibration``
  (xyzw quaternion).
* ``pN_M_instructions.json`` (optional; this project's addition): the task of
  each stretch of the recording, see :data:`INSTRUCTIONS_SUFFIX`.
"""

from __future__ import annotations

import numpy as np

FRAME_RATE_HZ = 120.0
PLANNER_RATE_HZ = 10.0

RECORDINGS: tuple[str, ...] = (
    "p1_1", "p1_2", "p2_1", "p3_1", "p4_1", "p5_1", "p6_1", "p6_2", "p7_1", "p7_2", "p7_3",
)
RECORDINGS_WITHOUT_GAZE: tuple[str, ...] = ("p3_1",)

HUMAN_SUFFIX = "_human_data.hdf5"
OBJECT_SUFFIX = "_object_data.hdf5"
SEGMENT_SUFFIX = "_segmentations.hdf5"
GAZE_SUFFIX = "_gaze_data.hdf5"
INSTRUCTIONS_SUFFIX = "_instructions.json"
SCENE_FILE = "scene.xml"
MANIFEST_FILE = "lgpjax_dataset.json"  # written last by this project's generator: "the dataset is complete"

HUMAN_DATASET = "data"
OBJECT_GROUP = "bodies"
SEGMENT_DATASET = "segments"
GAZE_DATASET = "gaze"
GAZE_COLUMNS = 6  # columns 2:5 gaze point (x, y, z), last column confidence
GAZE_POINT = slice(2, 5)

# Kinematic chain of the human model (humoro's human.urdf): (joint, parent); parent None = the
# base frame (after baseRotZ). The hips hang from the base, not from the pelvis joint. Each joint
# is a fixed translation in its parent's frame, then rotations about local X, then Y, then Z.
JOINT_PARENTS: tuple[tuple[str, str | None], ...] = (
    ("pelvis", None),
    ("torso", "pelvis"),
    ("neck", "torso"),
    ("head", "neck"),
    ("linnerShoulder", "torso"),
    ("lShoulder", "linnerShoulder"),
    ("lElbow", "lShoulder"),
    ("lWrist", "lElbow"),
    ("rinnerShoulder", "torso"),
    ("rShoulder", "rinnerShoulder"),
    ("rElbow", "rShoulder"),
    ("rWrist", "rElbow"),
    ("lHip", None),
    ("lKnee", "lHip"),
    ("lAnkle", "lKnee"),
    ("lToe", "lAnkle"),
    ("rHip", None),
    ("rKnee", "rHip"),
    ("rAnkle", "rKnee"),
    ("rToe", "rAnkle"),
)
JOINTS: tuple[str, ...] = tuple(j for j, _ in JOINT_PARENTS)
BASE_COLUMNS: tuple[str, ...] = (
    "baseTransX", "baseTransY", "baseTransZ", "baseRotX", "baseRotY", "baseRotZ",
)
HUMAN_COLUMNS: tuple[str, ...] = BASE_COLUMNS + tuple(
    f"{j}Rot{a}" for j in JOINTS for a in "XYZ"
)
assert len(HUMAN_COLUMNS) == 66
# Fixed offsets (``keys_fixed``): translation of a joint's origin in its parent's frame, metres.
# Only these axes exist as prismatic joints in humoro's human.urdf; the others are zero.
OFFSET_AXES: dict[str, str] = {
    "pelvis": "Z", "torso": "XYZ", "neck": "Z", "head": "YZ",
    "linnerShoulder": "XYZ", "lShoulder": "X", "lElbow": "X", "lWrist": "XYZ",
    "rinnerShoulder": "XYZ", "rShoulder": "X", "rElbow": "X", "rWrist": "XYZ",
    "lHip": "X", "lKnee": "Z", "lAnkle": "XYZ", "lToe": "YZ",
    "rHip": "X", "rKnee": "Z", "rAnkle": "XYZ", "rToe": "YZ",
}
FIXED_KEYS: tuple[str, ...] = tuple(f"{j}Trans{a}" for j in JOINTS for a in OFFSET_AXES[j])
assert len(FIXED_KEYS) == 37

# Bodies of the object files (scene.xml names). Locations map to planner names via
# lgpjax.geometry.scene.BODY_TO_LOCATION.
FURNITURE_BODIES: tuple[str, ...] = ("table", "laiva_shelf", "vesken_shelf", "red_chair", "blue_chair")
CHAIR_BODIES: tuple[str, ...] = ("red_chair", "blue_chair")
MOVABLE_OBJECTS: tuple[str, ...] = (
    "cup_red", "cup_green", "cup_blue", "cup_pink",
    "plate_red", "plate_green", "plate_blue", "plate_pink",
    "jug", "bowl",
)
GOGGLES = "goggles"
BODIES: tuple[str, ...] = FURNITURE_BODIES + MOVABLE_OBJECTS + (GOGGLES,)

NULL_LABEL = "null"
SEGMENT_DTYPE = np.dtype([("start", "<i8"), ("end", "<i8"), ("label", "S32")])

# Task names used in instructions files and segment listings.
TASKS: tuple[str, ...] = (
    "set_table_1", "set_table_2", "set_table_3", "set_table_4",
    "clear_table_1", "clear_table_2", "clear_table_3", "clear_table_4",
)
MAX_PERSONS = 4  # the table has four seats
