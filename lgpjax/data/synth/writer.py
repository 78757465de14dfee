"""Write synthetic recordings in the exact MoGaze format (what ``lgpjax.data.loader`` and humoro read).

* human file: dataset ``data`` float64 ``[T, 66]``; attributes ``description`` (byte
  strings), ``startframe`` (int64), ``keys_fixed`` (byte strings), ``values_fixed`` (float64);
* object file: group ``bodies`` with datasets ``"body <id>"`` float64 ``[T, 7]``, ids from
  ``scene.xml``;
* segmentation file: dataset ``segments`` of ``format.SEGMENT_DTYPE``, resizable like the
  humoro segment manager writes it, end frame *inclusive* (``RecordingArrays.segments`` are
  end-exclusive; row ``(s, e, label)`` is written as ``(s, e - 1, label)``, so the next row
  starts at ``end + 1`` as in the real files);
* gaze file: dataset ``gaze`` float64 ``[T, 6]`` with attribute ``calibration`` (xyzw);
* instructions: JSON, see :func:`lgpjax.data.loader.read_instructions`.

Datasets are gzip-compressed with the shuffle filter: transparent to every HDF5 reader.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.loader import INSTRUCTIONS_FORMAT, INSTRUCTIONS_VERSION, recording_files
from lgpjax.data.records import RecordingArrays

# Body ids of scene.xml. Deliberately neither alphabetical nor in format.BODIES order, so a
# reader that maps names by key order gets them wrong (h5py lists "body 10" before "body 2").
SCENE_IDS: dict[str, int] = {
    "table": 1, "cup_red": 2, "laiva_shelf": 3, "vesken_shelf": 4, "plate_blue": 5, "jug": 6,
    "goggles": 7, "plate_green": 8, "plate_red": 9, "cup_green": 10, "cup_blue": 11,
    "red_chair": 12, "cup_pink": 13, "plate_pink": 14, "bowl": 15, "blue_chair": 16,
}
# Display colours (r, g, b) for scene.xml.
BODY_COLORS: dict[str, tuple[float, float, float]] = {
    "table": (0.6, 0.45, 0.3), "laiva_shelf": (0.55, 0.4, 0.25), "vesken_shelf": (0.9, 0.9, 0.9),
    "red_chair": (0.8, 0.1, 0.1), "blue_chair": (0.1, 0.2, 0.8),
    "cup_red": (0.9, 0.1, 0.1), "cup_green": (0.1, 0.7, 0.2), "cup_blue": (0.1, 0.3, 0.9),
    "cup_pink": (1.0, 0.6, 0.7), "plate_red": (0.9, 0.1, 0.1), "plate_green": (0.1, 0.7, 0.2),
    "plate_blue": (0.1, 0.3, 0.9), "plate_pink": (1.0, 0.6, 0.7), "jug": (0.9, 0.9, 0.6),
    "bowl": (0.95, 0.95, 0.95), "goggles": (0.1, 0.1, 0.1),
}
# Real gaze files carry a calibration rotation; this is the one printed by humoro's notebook for p1_1.
DEFAULT_CALIBRATION = np.array([-0.31145353, 0.37690775, -0.56556629, 0.66413253])

_COMPRESSION = {"compression": "gzip", "compression_opts": 4, "shuffle": True}


def write_scene_xml(directory: str | Path, ids: dict[str, int] | None = None) -> Path:
    """Write ``scene.xml`` with one ``<body id name><meshfile/><color>a r g b</color></body>`` per body."""
    ids = dict(SCENE_IDS if ids is None else ids)
    root = ET.Element("scene")
    for name, body_id in sorted(ids.items(), key=lambda kv: kv[1]):
        body = ET.SubElement(root, "body", {"id": str(body_id), "name": name})
        ET.SubElement(body, "meshfile", {"src": f"meshes/{name}.stl"})
        color = ET.SubElement(body, "color")
        r, g, b = BODY_COLORS.get(name, (0.5, 0.5, 0.5))
        color.text = f"1 {r} {g} {b}"
    ET.indent(root)
    path = Path(directory) / fmt.SCENE_FILE
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path


def _as_bytes(names) -> np.ndarray:
    return np.array([n.encode("utf-8") for n in names])


def _check_arrays(name: str, arrays: RecordingArrays, offsets: dict[str, float]) -> int:
    human = np.asarray(arrays.human)
    if human.ndim != 2 or human.shape[1] != len(fmt.HUMAN_COLUMNS):
        raise DataError(f"{name}: human array has shape {human.shape}, expected (T, {len(fmt.HUMAN_COLUMNS)})")
    n = human.shape[0]
    missing = [b for b in fmt.BODIES if b not in arrays.objects]
    if missing:
        raise DataError(f"{name}: no object trajectory for {missing}")
    for body, traj in arrays.objects.items():
        if np.shape(traj) != (n, 7):
            raise DataError(f"{name}: object {body} has shape {np.shape(traj)}, expected ({n}, 7)")
    if [k for k in fmt.FIXED_KEYS if k not in offsets]:
        raise DataError(f"{name}: body offsets lack some of format.FIXED_KEYS")
    previous = 0
    for start, end, label in arrays.segments:
        if start != previous or end <= start:
            raise DataError(f"{name}: segments must be consecutive end-exclusive ranges from 0, got ({start}, {end}, {label})")
        previous = end
    if previous != n:
        raise DataError(f"{name}: segments cover frames 0..{previous}, the recording has {n}")
    return n


def write_recording(
    directory: str | Path,
    name: str,
    arrays: RecordingArrays,
    offsets: dict[str, float],
    ids: dict[str, int] | None = None,
) -> dict[str, Path]:
    """Write the MoGaze files of one recording; returns the written paths by kind.

    Args:
      directory: target directory (must exist).
      name: recording name (``p1_1``).
      arrays: the synthesised content (segments end-exclusive, see the module docstring).
      offsets: fixed segment offsets (``BodyParams.offsets``) for ``keys_fixed``/``values_fixed``.
      ids: body name -> scene.xml id (default :data:`SCENE_IDS`).
    """
    import h5py

    ids = SCENE_IDS if ids is None else ids
    n = _check_arrays(name, arrays, offsets)
    files = recording_files(directory, name)
    with h5py.File(files["human"], "w") as h5:
        dset = h5.create_dataset(fmt.HUMAN_DATASET, data=np.asarray(arrays.human, dtype=np.float64), **_COMPRESSION)
        dset.attrs["description"] = _as_bytes(fmt.HUMAN_COLUMNS)
        dset.attrs["startframe"] = np.int64(0)
        dset.attrs["keys_fixed"] = _as_bytes(fmt.FIXED_KEYS)
        dset.attrs["values_fixed"] = np.array([offsets[k] for k in fmt.FIXED_KEYS], dtype=np.float64)
    with h5py.File(files["objects"], "w") as h5:
        group = h5.create_group(fmt.OBJECT_GROUP)
        for body in fmt.BODIES:
            group.create_dataset(
                f"body {ids[body]}", data=np.asarray(arrays.objects[body], dtype=np.float64), **_COMPRESSION
            )
    rows = np.array(
        [(s, e - 1, label.encode("utf-8")) for s, e, label in arrays.segments], dtype=fmt.SEGMENT_DTYPE
    )
    with h5py.File(files["segments"], "w") as h5:
        h5.create_dataset(fmt.SEGMENT_DATASET, data=rows, maxshape=(None,), chunks=True)
    if arrays.gaze is not None:
        gaze = np.asarray(arrays.gaze, dtype=np.float64)
        if gaze.ndim != 2 or gaze.shape[0] != n or gaze.shape[1] < 5:
            raise DataError(f"{name}: gaze has shape {gaze.shape}, expected ({n}, {fmt.GAZE_COLUMNS})")
        with h5py.File(files["gaze"], "w") as h5:
            dset = h5.create_dataset(fmt.GAZE_DATASET, data=gaze, **_COMPRESSION)
            dset.attrs["calibration"] = DEFAULT_CALIBRATION
    stretches = [{"task": t["task"], "start": int(t["start"]), "end": int(t["end"]) - 1} for t in arrays.tasks]
    doc = {
        "format": INSTRUCTIONS_FORMAT, "version": INSTRUCTIONS_VERSION, "recording": name,
        "frame_rate": fmt.FRAME_RATE_HZ, "stretches": stretches,
    }
    files["instructions"].write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return {k: p for k, p in files.items() if p.exists()}
