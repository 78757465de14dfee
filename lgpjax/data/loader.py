"""Read a MoGaze directory (a real download or a generated one) into :class:`Recording` objects.

The format (DESIGN.md section 7, checked against the public ``humoro`` reader):

* ``scene.xml``: a root element whose ``<body id=.. name=..>`` children (each with
  ``<meshfile src=..>`` and ``<color>a r g b</color>``) give the name of every body id.
  Other child tags are ignored, as humoro does.
* ``pN_M_human_data.hdf5``: dataset ``data`` ``[T, 66]`` with attributes ``description``
  (column names, byte strings), ``startframe``, ``keys_fixed`` / ``values_fixed``.
* ``pN_M_object_data.hdf5``: group ``bodies`` with one ``[T, 7]`` dataset per body named
  ``"<word> <id>"``; the name comes from ``scene.xml`` through the id, never from the order
  of the keys (h5py lists keys alphabetically, so ``body 10`` comes before ``body 2``).
* ``pN_M_segmentations.hdf5``: dataset ``segments`` (start i8, end i8, label S32). The end
  frame is *inclusive*: the real files read ``(0, 2027, null), (2027, 2429, plate_red),
  (2430, 2817, null)``, the next segment starting at ``end`` or ``end + 1``; a duration is
  ``end - start + 1`` frames. Real files contain two ``null`` rows in a row in places.
* ``pN_M_gaze_data.hdf5`` (optional; p3_1 has none): dataset ``gaze`` ``[T', k]`` (``k >= 5``;
  columns 2:5 gaze point, last column confidence) with attribute ``calibration`` (xyzw).
  ``T'`` may differ from ``T`` by a frame in real files (p1_1: 53900 gaze rows, 53899 frames).
* ``pN_M_instructions.json`` (optional, this project's addition, see
  :func:`read_instructions`): the task of each stretch.

Every problem raises :class:`lgpjax.data.errors.DataError` naming the file and dataset.
Arrays are returned as float64 (the real files' dtype; float32 input is widened).
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError, data_error
from lgpjax.data.records import Recording

_RECORDING_NAME = re.compile(r"^p(\d+)_(\d+)$")
INSTRUCTIONS_FORMAT = "lgpjax-mogaze-instructions"
INSTRUCTIONS_VERSION = 1


@dataclass(frozen=True)
class SceneBody:
    """One ``<body>`` of ``scene.xml``.

    Attributes:
      id: the numeric id used in the object file's dataset names.
      name: body name (``table``, ``cup_red``, ...).
      meshfile: the ``<meshfile src=..>`` path (relative to the parent of the data directory), or "".
      color: ``(r, g, b, a)`` from ``<color>a r g b</color>``, or None.
    """

    id: int
    name: str
    meshfile: str = ""
    color: tuple[float, float, float, float] | None = None


def _decode(value) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.bytes_):
        return bytes(value).decode("utf-8")
    return str(value)


def _open_h5(path: Path):
    """Open ``path`` read-only with h5py; missing or corrupt files raise :class:`DataError`."""
    import h5py

    if not path.is_file():
        raise data_error(path, "file not found")
    try:
        return h5py.File(path, "r")
    except OSError as error:
        raise data_error(path, f"not a readable HDF5 file ({error})") from None


def _dataset(h5, path: Path, name: str):
    import h5py

    if name not in h5:
        raise data_error(path, f"missing dataset; the file has {sorted(h5.keys())}", name)
    node = h5[name]
    if not isinstance(node, h5py.Dataset):
        raise data_error(path, "is a group, expected a dataset", name)
    return node


def _float_array(node, path: Path, name: str, ndim: int = 2) -> np.ndarray:
    try:
        array = node[()]
    except OSError as error:  # truncated or corrupt chunks
        raise data_error(path, f"cannot be read ({error})", name) from None
    if not isinstance(array, np.ndarray) or array.dtype.kind not in "fiu":
        raise data_error(path, f"expected a numeric array, got dtype {getattr(array, 'dtype', type(array))}", name)
    if array.ndim != ndim:
        raise data_error(path, f"expected {ndim} dimensions, got shape {array.shape}", name)
    return np.asarray(array, dtype=np.float64)


def _check_finite(array: np.ndarray, path: Path, name: str, columns=None) -> None:
    bad = ~np.isfinite(array)
    if bad.any():
        rows, cols = np.nonzero(bad.reshape(array.shape[0], -1))
        col = int(cols[0])
        label = f"column {col}" if columns is None else f"column {col} ({columns[col]})"
        raise data_error(
            path, f"{int(bad.sum())} non-finite values, first at frame {int(rows[0])}, {label}", name
        )


def _string_list(attrs, key: str, path: Path, dataset: str) -> list[str]:
    if key not in attrs:
        raise data_error(path, f"missing attribute '{key}'", dataset)
    value = np.atleast_1d(np.asarray(attrs[key]))
    return [_decode(v) for v in value.tolist()]


def recording_files(directory: str | Path, name: str) -> dict[str, Path]:
    """Paths of the files of recording ``name`` (whether they exist or not)."""
    d = Path(directory)
    return {
        "human": d / f"{name}{fmt.HUMAN_SUFFIX}",
        "objects": d / f"{name}{fmt.OBJECT_SUFFIX}",
        "segments": d / f"{name}{fmt.SEGMENT_SUFFIX}",
        "gaze": d / f"{name}{fmt.GAZE_SUFFIX}",
        "instructions": d / f"{name}{fmt.INSTRUCTIONS_SUFFIX}",
    }


def _recording_sort_key(name: str) -> tuple[int, int]:
    m = _RECORDING_NAME.match(name)
    return (int(m.group(1)), int(m.group(2))) if m else (1 << 30, 0)


def list_recordings(directory: str | Path) -> list[str]:
    """Names ``pN_M`` of the recordings in ``directory`` (those with a human data file), in numeric order."""
    d = Path(directory)
    if not d.is_dir():
        raise DataError(f"{d}: MoGaze directory not found")
    names = []
    for path in d.iterdir():
        if path.name.endswith(fmt.HUMAN_SUFFIX):
            stem = path.name[: -len(fmt.HUMAN_SUFFIX)]
            if _RECORDING_NAME.match(stem):
                names.append(stem)
    return sorted(names, key=_recording_sort_key)


def read_scene(path: str | Path) -> dict[int, SceneBody]:
    """Body id -> :class:`SceneBody` from a MoGaze ``scene.xml``."""
    path = Path(path)
    if not path.is_file():
        raise data_error(path, "file not found (every MoGaze directory has a scene.xml)")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        raise data_error(path, f"not well-formed XML ({error})") from None
    bodies: dict[int, SceneBody] = {}
    for child in root:
        if child.tag != "body":
            continue
        if "id" not in child.attrib or "name" not in child.attrib:
            raise data_error(path, f"<body> element without id or name: {child.attrib}")
        try:
            body_id = int(child.attrib["id"])
        except ValueError:
            raise data_error(path, f"body id {child.attrib['id']!r} is not an integer") from None
        if body_id in bodies:
            raise data_error(path, f"body id {body_id} appears twice")
        meshfile, color = "", None
        for item in child:
            if item.tag == "meshfile":
                meshfile = item.attrib.get("src", "")
            elif item.tag == "color" and item.text:
                parts = item.text.split()
                try:
                    a, r, g, b = (float(p) for p in parts)
                except ValueError:
                    raise data_error(
                        path, f"body {body_id}: <color> must hold four numbers 'a r g b', got {item.text!r}"
                    ) from None
                color = (r, g, b, a)
        bodies[body_id] = SceneBody(body_id, child.attrib["name"], meshfile, color)
    if not bodies:
        raise data_error(path, "no <body> elements")
    names = [b.name for b in bodies.values()]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise data_error(path, f"body names appear more than once: {duplicates}")
    return bodies


def _read_human(path: Path) -> tuple[np.ndarray, dict[str, float], int]:
    with _open_h5(path) as h5:
        node = _dataset(h5, path, fmt.HUMAN_DATASET)
        data = _float_array(node, path, fmt.HUMAN_DATASET)
        columns = _string_list(node.attrs, "description", path, fmt.HUMAN_DATASET)
        keys = _string_list(node.attrs, "keys_fixed", path, fmt.HUMAN_DATASET)
        if "values_fixed" not in node.attrs:
            raise data_error(path, "missing attribute 'values_fixed'", fmt.HUMAN_DATASET)
        values = np.atleast_1d(np.asarray(node.attrs["values_fixed"], dtype=np.float64))
        startframe = int(np.asarray(node.attrs.get("startframe", 0)).reshape(-1)[0])
    ds = fmt.HUMAN_DATASET
    if data.shape[1] != len(fmt.HUMAN_COLUMNS):
        raise data_error(path, f"expected {len(fmt.HUMAN_COLUMNS)} columns, got shape {data.shape}", ds)
    if len(columns) != data.shape[1]:
        raise data_error(path, f"'description' names {len(columns)} columns, the data has {data.shape[1]}", ds)
    unknown = [c for c in columns if c not in fmt.HUMAN_COLUMNS]
    if unknown or len(set(columns)) != len(columns):
        raise data_error(
            path, f"'description' has unknown or repeated column names {unknown or columns}; expected "
            f"{', '.join(fmt.HUMAN_COLUMNS[:3])}, ...", ds,
        )
    if data.shape[0] < 2:
        raise data_error(path, f"expected at least 2 frames, got shape {data.shape}", ds)
    _check_finite(data, path, ds, columns)
    order = [columns.index(c) for c in fmt.HUMAN_COLUMNS]
    data = np.ascontiguousarray(data[:, order])
    if len(keys) != len(values):
        raise data_error(path, f"'keys_fixed' has {len(keys)} names, 'values_fixed' {len(values)} values", ds)
    fixed = dict(zip(keys, (float(v) for v in values)))
    missing = [k for k in fmt.FIXED_KEYS if k not in fixed]
    if missing:
        raise data_error(path, f"'keys_fixed' lacks {missing[:4]}{' ...' if len(missing) > 4 else ''}", ds)
    if not np.all(np.isfinite(values)):
        raise data_error(path, "'values_fixed' has non-finite values", ds)
    return data, fixed, startframe


def _body_id(key: str, path: Path) -> int:
    parts = key.split()
    try:
        return int(parts[-1])
    except (ValueError, IndexError):
        raise data_error(path, "body dataset name must be '<word> <id>'", f"{fmt.OBJECT_GROUP}/{key}") from None


def _read_objects(path: Path, scene: dict[int, SceneBody], scene_path: Path, n_frames: int) -> dict[str, np.ndarray]:
    import h5py

    objects: dict[str, np.ndarray] = {}
    with _open_h5(path) as h5:
        if fmt.OBJECT_GROUP not in h5 or not isinstance(h5[fmt.OBJECT_GROUP], h5py.Group):
            raise data_error(path, f"missing group; the file has {sorted(h5.keys())}", fmt.OBJECT_GROUP)
        group = h5[fmt.OBJECT_GROUP]
        for key in group.keys():
            name = f"{fmt.OBJECT_GROUP}/{key}"
            body_id = _body_id(key, path)
            if body_id not in scene:
                raise data_error(path, f"body id {body_id} is not in {scene_path} (ids {sorted(scene)})", name)
            body = scene[body_id].name
            if body not in fmt.BODIES:
                raise data_error(
                    path, f"body id {body_id} is named {body!r} in {scene_path}, which is not a MoGaze body "
                    f"({', '.join(fmt.BODIES)})", name,
                )
            if body in objects:
                raise data_error(path, f"a second dataset for body {body!r}", name)
            node = group[key]
            if not isinstance(node, h5py.Dataset):
                raise data_error(path, "is a group, expected a dataset", name)
            array = _float_array(node, path, name)
            if array.shape != (n_frames, 7):
                raise data_error(path, f"expected shape ({n_frames}, 7) (frames of the human data, x y z qx qy qz qw), got {array.shape}", name)
            _check_finite(array, path, name, ("x", "y", "z", "qx", "qy", "qz", "qw"))
            objects[body] = array
    missing = [b for b in fmt.BODIES if b not in objects]
    if missing:
        raise data_error(path, f"no dataset for bodies {missing}", fmt.OBJECT_GROUP)
    return objects


def _read_segments(path: Path, n_frames: int) -> np.ndarray:
    with _open_h5(path) as h5:
        node = _dataset(h5, path, fmt.SEGMENT_DATASET)
        names = node.dtype.names or ()
        ds = fmt.SEGMENT_DATASET
        if not {"start", "end", "label"} <= set(names):
            raise data_error(path, f"expected fields start, end, label, got dtype {node.dtype}", ds)
        try:
            raw = node[()]
        except OSError as error:
            raise data_error(path, f"cannot be read ({error})", ds) from None
    raw = np.atleast_1d(raw)
    labels = [_decode(v) for v in raw["label"].tolist()]
    seg = np.empty(len(raw), dtype=[("start", "<i8"), ("end", "<i8"), ("label", object)])
    seg["start"] = raw["start"]
    seg["end"] = raw["end"]
    seg["label"] = labels
    allowed = set(fmt.MOVABLE_OBJECTS) | {fmt.NULL_LABEL}
    for i, (s, e, label) in enumerate(zip(seg["start"], seg["end"], labels)):
        if label not in allowed:
            raise data_error(path, f"row {i}: unknown label {label!r} (expected 'null' or a movable object)", ds)
        if s < 0 or e < s or e > n_frames:
            raise data_error(path, f"row {i}: frames ({s}, {e}) outside 0..{n_frames - 1} or reversed", ds)
        if i and s < seg["end"][i - 1]:
            raise data_error(
                path, f"row {i}: starts at {s}, before the previous row ends at {seg['end'][i - 1]}", ds
            )
    return seg


def _read_gaze(path: Path) -> tuple[np.ndarray | None, np.ndarray | None]:
    if not path.is_file():
        return None, None
    with _open_h5(path) as h5:
        node = _dataset(h5, path, fmt.GAZE_DATASET)
        gaze = _float_array(node, path, fmt.GAZE_DATASET)
        calibration = None
        if "calibration" in node.attrs:
            calibration = np.asarray(node.attrs["calibration"], dtype=np.float64).reshape(-1)
            if calibration.shape != (4,) or not np.all(np.isfinite(calibration)):
                raise data_error(path, f"'calibration' must be 4 finite numbers (xyzw), got {calibration}", fmt.GAZE_DATASET)
    if gaze.shape[1] < 5:
        raise data_error(path, f"expected at least 5 columns (2:5 gaze point, last confidence), got {gaze.shape}", fmt.GAZE_DATASET)
    _check_finite(gaze, path, fmt.GAZE_DATASET)
    return gaze, calibration


def read_instructions(path: str | Path, n_frames: int | None = None) -> list[dict]:
    """The task stretches of an instructions file.

    Format (JSON, this project's addition to MoGaze)::

        {"format": "lgpjax-mogaze-instructions", "version": 1, "recording": "p1_1",
         "frame_rate": 120, "stretches": [{"task": "set_table_2", "start": 0, "end": 1234}, ...]}

    ``start``/``end`` are 120 Hz frames, ``end`` inclusive as in the segmentation files;
    stretches are ordered and do not overlap; ``task`` is one of ``format.TASKS``.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise data_error(path, "file not found") from None
    except UnicodeDecodeError as error:
        raise data_error(path, f"not UTF-8 text ({error})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as error:
        raise data_error(path, f"invalid JSON at line {error.lineno}, column {error.colno}: {error.msg}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("stretches"), list):
        raise data_error(path, "expected a JSON object with a 'stretches' list")
    if doc.get("format", INSTRUCTIONS_FORMAT) != INSTRUCTIONS_FORMAT:
        raise data_error(path, f"field 'format' is {doc.get('format')!r}, expected {INSTRUCTIONS_FORMAT!r}")
    stretches = []
    previous_end = -1
    for i, item in enumerate(doc["stretches"]):
        where = f"stretches[{i}]"
        if not isinstance(item, dict) or set(item) - {"task", "start", "end"} or not {"task", "start", "end"} <= set(item):
            raise data_error(path, f"{where} must be an object with exactly the fields task, start, end; got {item!r}")
        task, start, end = item["task"], item["start"], item["end"]
        if task not in fmt.TASKS:
            raise data_error(path, f"{where}.task {task!r} is not one of {', '.join(fmt.TASKS)}")
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in (start, end)):
            raise data_error(path, f"{where}: start and end must be integers, got {start!r}, {end!r}")
        if end < start or start <= previous_end or (n_frames is not None and end >= n_frames):
            raise data_error(
                path, f"{where}: frames ({start}, {end}) reversed, overlapping the previous stretch, "
                f"or past the last frame {None if n_frames is None else n_frames - 1}",
            )
        previous_end = end
        stretches.append({"task": task, "start": start, "end": end})
    return stretches


def load_recording(directory: str | Path, name: str) -> Recording:
    """Load recording ``name`` (``p1_1``) of the MoGaze directory ``directory``.

    ``human`` columns are returned in ``format.HUMAN_COLUMNS`` order (reordered by the
    ``description`` attribute if the file orders them differently); ``segments`` keeps the
    file's rows (end inclusive, double ``null`` rows kept); ``gaze`` and ``tasks`` are None
    when their files are absent.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise DataError(f"{directory}: MoGaze directory not found")
    files = recording_files(directory, name)
    scene_path = directory / fmt.SCENE_FILE
    scene = read_scene(scene_path)
    human, fixed, startframe = _read_human(files["human"])
    n_frames = human.shape[0]
    objects = _read_objects(files["objects"], scene, scene_path, n_frames)
    segments = _read_segments(files["segments"], n_frames)
    gaze, calibration = _read_gaze(files["gaze"])
    tasks = read_instructions(files["instructions"], n_frames) if files["instructions"].is_file() else None
    return Recording(
        name=name,
        human=human,
        human_columns=fmt.HUMAN_COLUMNS,
        fixed_offsets=fixed,
        startframe=startframe,
        objects=objects,
        segments=segments,
        gaze=gaze,
        gaze_calibration=calibration,
        tasks=tasks,
        frame_rate=fmt.FRAME_RATE_HZ,
        extra={"directory": str(directory), "scene_ids": {b.name: b.id for b in scene.values()}},
    )


class Dataset(Mapping):
    """A MoGaze directory as a read-only mapping ``name -> Recording``, loaded on first access.

    Loaded recordings are kept (``keep=True``) so that a second access costs nothing; pass
    ``keep=False`` to iterate over a large dataset in bounded memory.
    """

    def __init__(self, directory: str | Path, keep: bool = True):
        self.directory = Path(directory)
        self.names = tuple(list_recordings(self.directory))
        if not self.names:
            raise DataError(f"{self.directory}: no recordings (no files named pN_M{fmt.HUMAN_SUFFIX})")
        self._keep = keep
        self._loaded: dict[str, Recording] = {}

    def __getitem__(self, name: str) -> Recording:
        if name not in self.names:
            raise KeyError(name)
        if name in self._loaded:
            return self._loaded[name]
        recording = load_recording(self.directory, name)
        if self._keep:
            self._loaded[name] = recording
        return recording

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)


def load_dataset(directory: str | Path, keep: bool = True) -> Dataset:
    """Every recording of ``directory`` as a lazy :class:`Dataset` mapping (``dict(load_dataset(d))`` loads all)."""
    return Dataset(directory, keep=keep)
