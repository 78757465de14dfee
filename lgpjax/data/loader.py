"""Read a MoGaze directory (a real download or a generated one) into :class:`Recording` objects.

The MoGaze format (checked against the public ``humoro`` reader):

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
* task labels in the segmentation file (optional): a dataset ``tasks`` next to
  ``segments``, same dtype and end-inclusive rows, labels from ``format.TASKS``
  (:func:`read_task_labels`); used when there is no instructions file.

``keys_fixed`` / ``values_fixed`` are read as humoro reads them (``dict(zip(keys,
values))``): any subset of the human model's prismatic joints (``format.FIXED_KEYS``) may
be present, names outside it are ignored (the real files also list the 23 translations
that the URDF does not have, e.g. ``pelvisTransX``), and a missing joint keeps the
template body's value (``lgpjax.data.human_model.TEMPLATE_OFFSETS``). The attributes may
be absent altogether (humoro then uses ``{}``). ``Recording.extra`` records which keys were
ignored and which came from the template.

Every problem raises :class:`lgpjax.data.errors.DataError` naming the file and dataset,
including corrupt HDF5 metadata (h5py raises ``KeyError``, ``RuntimeError``, ``OSError``,
``ValueError`` or ``UnicodeDecodeError`` for damaged headers; each is reported as
"corrupt or unreadable HDF5" with the file and dataset) and sizes that cannot be right
(a dataset claiming more than :data:`MAX_FRAMES` rows is refused before it is read).
Arrays are returned as float64 (the real files' dtype; float32 input is widened).
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data import parsed_cache
from lgpjax.data.errors import DataError, data_error
from lgpjax.data.parsed_cache import file_sha256
from lgpjax.data.records import Recording

_RECORDING_NAME = re.compile(r"^p(\d+)_(\d+)$")
INSTRUCTIONS_FORMAT = "lgpjax-mogaze-instructions"
INSTRUCTIONS_VERSION = 1
TASK_LABELS_DATASET = "tasks"
MAX_FRAMES = 10_000_000
"""Most rows a recording's dataset may claim (about 23 hours at 120 Hz; real recordings have
at most about 54,000). A damaged header can claim billions of rows; the claim is checked
before anything is read, so it fails here instead of in an allocation."""
MAX_COLUMNS = 1024
"""Most columns of a gaze dataset (real files have 6)."""

# What h5py raises for damaged metadata (headers, B-trees, heaps, attribute messages).
_H5_FAILURES = (KeyError, RuntimeError, OSError, ValueError, TypeError, UnicodeDecodeError,
                IndexError, OverflowError, SystemError, MemoryError)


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


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return text[:200] + (" ..." if len(text) > 200 else "")


@contextmanager
def _h5_guard(path: Path, dataset: str | None = None):
    """Turn what h5py raises on damaged metadata into a :class:`DataError` naming the file and dataset."""
    try:
        yield
    except DataError:
        raise
    except _H5_FAILURES as error:
        raise data_error(
            path, f"corrupt or unreadable HDF5 ({type(error).__name__}: {_one_line(error)})", dataset
        ) from None


def _open_h5(path: Path):
    """Open ``path`` read-only with h5py; missing or corrupt files raise :class:`DataError`."""
    import h5py

    if not path.is_file():
        raise data_error(path, "file not found")
    try:
        return h5py.File(path, "r")
    except _H5_FAILURES as error:
        raise data_error(path, f"not a readable HDF5 file ({_one_line(error)})") from None


def _dataset(h5, path: Path, name: str):
    import h5py

    if name not in h5:
        raise data_error(path, f"missing dataset; the file has {sorted(h5.keys())}", name)
    node = h5[name]
    if not isinstance(node, h5py.Dataset):
        raise data_error(path, "is a group, expected a dataset", name)
    return node


def _float_array(node, path: Path, name: str, ndim: int = 2, max_rows: int = MAX_FRAMES,
                 max_columns: int | None = None) -> np.ndarray:
    """The dataset ``node`` as float64, after checking dtype, rank and size from the header alone."""
    shape = tuple(int(n) for n in node.shape) if node.shape is not None else ()
    if node.dtype.kind not in "fiu":
        raise data_error(path, f"expected a numeric array, got dtype {node.dtype}", name)
    if len(shape) != ndim:
        raise data_error(path, f"expected {ndim} dimensions, got shape {shape}", name)
    if shape[0] > max_rows or (max_columns is not None and ndim > 1 and shape[1] > max_columns):
        raise data_error(
            path, f"claims shape {shape}, more than the {max_rows} rows"
            f"{'' if max_columns is None else f' / {max_columns} columns'} a recording can have "
            "(a damaged header?)", name,
        )
    try:
        array = node[()]
    except _H5_FAILURES as error:  # truncated or corrupt chunks
        raise data_error(path, f"cannot be read ({_one_line(error)})", name) from None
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
    try:
        return [_decode(v) for v in value.tolist()]
    except UnicodeDecodeError as error:
        raise data_error(path, f"attribute '{key}' is not UTF-8 text ({_one_line(error)})", dataset) from None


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


def dataset_files(directory: str | Path) -> list[Path]:
    """Every file of a MoGaze directory that this reader may read (``scene.xml``, the generator's
    manifest, each recording's files), whether it exists or not.

    For refusing an output path that would replace one of them
    (:func:`lgpjax.fileio.check_output_path` with ``inputs=dataset_files(d)``).
    """
    d = Path(directory)
    suffixes = (fmt.HUMAN_SUFFIX, fmt.OBJECT_SUFFIX, fmt.SEGMENT_SUFFIX, fmt.GAZE_SUFFIX, fmt.INSTRUCTIONS_SUFFIX)
    try:
        files = sorted(p for p in d.iterdir() if p.name.endswith(suffixes))
    except OSError:
        files = []
    return [d / fmt.SCENE_FILE, d / fmt.MANIFEST_FILE, *files]


def dataset_fingerprint(directory: str | Path) -> str:
    """SHA-256 (hex) identifying the contents of a MoGaze directory.

    The hash runs over the existing files of :func:`dataset_files` in name order: for each, its
    name, its size and the SHA-256 of its bytes. Two directories holding the same files give the
    same fingerprint wherever they are; any changed, added or removed recording changes it.

    Raises:
      DataError: a file cannot be read (the message names it).
    """
    import hashlib

    total = hashlib.sha256()
    for path in dataset_files(directory):
        if not path.is_file():
            continue
        try:
            digest = file_sha256(path)
        except OSError as error:
            raise DataError(f"{path}: cannot read ({error.strerror or error})") from None
        total.update(f"{path.name}\0{path.stat().st_size}\0{digest}\n".encode())
    return total.hexdigest()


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


def _read_fixed(attrs, path: Path) -> tuple[dict[str, float], dict]:
    """``keys_fixed`` / ``values_fixed`` as humoro reads them, completed from the template body.

    Returns ``(offsets over format.FIXED_KEYS, notes)`` with ``notes`` listing the names that
    were ignored (not prismatic joints of the model) and the joints that took the template value.
    """
    from lgpjax.data.human_model import TEMPLATE_OFFSETS

    ds = fmt.HUMAN_DATASET
    has_keys, has_values = "keys_fixed" in attrs, "values_fixed" in attrs
    if has_keys != has_values:
        present, absent = ("keys_fixed", "values_fixed") if has_keys else ("values_fixed", "keys_fixed")
        raise data_error(path, f"attribute '{present}' without '{absent}'", ds)
    keys: list[str] = []
    values = np.zeros(0)
    if has_keys:
        keys = _string_list(attrs, "keys_fixed", path, ds)
        raw = np.atleast_1d(np.asarray(attrs["values_fixed"]))
        if raw.dtype.kind not in "fiu" or raw.ndim != 1:
            raise data_error(path, f"'values_fixed' must be a list of numbers, got {raw.dtype} {raw.shape}", ds)
        values = raw.astype(np.float64)
        if len(keys) != len(values):
            raise data_error(path, f"'keys_fixed' has {len(keys)} names, 'values_fixed' {len(values)} values", ds)
    from_file = dict(zip(keys, (float(v) for v in values)))  # a repeated name: the last wins, as in humoro
    known = set(fmt.FIXED_KEYS)
    bad = [k for k in fmt.FIXED_KEYS if k in from_file and not np.isfinite(from_file[k])]
    if bad:
        raise data_error(path, f"'values_fixed' is not finite for {bad[:4]}", ds)
    offsets = {k: from_file.get(k, TEMPLATE_OFFSETS[k]) for k in fmt.FIXED_KEYS}
    notes = {
        "ignored_fixed_keys": sorted(k for k in from_file if k not in known),
        "template_fixed_keys": [k for k in fmt.FIXED_KEYS if k not in from_file],
    }
    return offsets, notes


def _read_human(path: Path) -> tuple[np.ndarray, dict[str, float], int, dict]:
    ds = fmt.HUMAN_DATASET
    with _h5_guard(path, ds), _open_h5(path) as h5:
        node = _dataset(h5, path, ds)
        data = _float_array(node, path, ds, max_columns=MAX_COLUMNS)
        columns = _string_list(node.attrs, "description", path, ds)
        fixed, notes = _read_fixed(node.attrs, path)
        raw_start = np.asarray(node.attrs.get("startframe", 0)).reshape(-1)
        if raw_start.size != 1 or raw_start.dtype.kind not in "iu":
            raise data_error(path, f"attribute 'startframe' must be one integer, got {raw_start.tolist()!r}", ds)
        startframe = int(raw_start[0])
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
    return data, fixed, startframe, notes


def _body_id(key: str, path: Path) -> int:
    parts = key.split()
    try:
        return int(parts[-1])
    except (ValueError, IndexError):
        raise data_error(path, "body dataset name must be '<word> <id>'", f"{fmt.OBJECT_GROUP}/{key}") from None


def _read_objects(path: Path, scene: dict[int, SceneBody], scene_path: Path, n_frames: int) -> dict[str, np.ndarray]:
    import h5py

    objects: dict[str, np.ndarray] = {}
    with _h5_guard(path, fmt.OBJECT_GROUP), _open_h5(path) as h5:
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
            if tuple(node.shape or ()) != (n_frames, 7):
                raise data_error(path, f"expected shape ({n_frames}, 7) (frames of the human data, x y z qx qy qz qw), got {node.shape}", name)
            array = _float_array(node, path, name)
            if array.shape != (n_frames, 7):
                raise data_error(path, f"expected shape ({n_frames}, 7) (frames of the human data, x y z qx qy qz qw), got {array.shape}", name)
            _check_finite(array, path, name, ("x", "y", "z", "qx", "qy", "qz", "qw"))
            objects[body] = array
    missing = [b for b in fmt.BODIES if b not in objects]
    if missing:
        raise data_error(path, f"no dataset for bodies {missing}", fmt.OBJECT_GROUP)
    return objects


def _segment_rows(h5, path: Path, name: str, n_frames: int, allowed: set[str], what: str) -> np.ndarray:
    """Rows ``(start, end, label)`` of one (start i8, end i8, label S32) dataset, checked."""
    node = _dataset(h5, path, name)
    names = node.dtype.names or ()
    if not {"start", "end", "label"} <= set(names):
        raise data_error(path, f"expected fields start, end, label, got dtype {node.dtype}", name)
    n_rows = int(node.shape[0]) if node.shape else 1
    if n_rows > 2 * n_frames + 2:
        raise data_error(path, f"claims {n_rows} rows for {n_frames} frames (a damaged header?)", name)
    try:
        raw = node[()]
    except _H5_FAILURES as error:
        raise data_error(path, f"cannot be read ({_one_line(error)})", name) from None
    raw = np.atleast_1d(raw)
    labels = []
    for i, value in enumerate(raw["label"].tolist()):
        try:
            labels.append(_decode(value))
        except UnicodeDecodeError:
            raise data_error(path, f"row {i}: label {value!r} is not UTF-8 text", name) from None
    seg = np.empty(len(raw), dtype=[("start", "<i8"), ("end", "<i8"), ("label", object)])
    seg["start"] = raw["start"]
    seg["end"] = raw["end"]
    seg["label"] = labels
    for i, (s, e, label) in enumerate(zip(seg["start"], seg["end"], labels)):
        if label not in allowed:
            raise data_error(path, f"row {i}: unknown label {label!r} (expected {what})", name)
        if s < 0 or e < s or e > n_frames:
            raise data_error(path, f"row {i}: frames ({s}, {e}) outside 0..{n_frames - 1} or reversed", name)
        if i and s < seg["end"][i - 1]:
            raise data_error(
                path, f"row {i}: starts at {s}, before the previous row ends at {seg['end'][i - 1]}", name
            )
    return seg


def _read_segments(path: Path, n_frames: int) -> tuple[np.ndarray, list[dict] | None]:
    """The carry rows of ``segments`` and, when the file has them, the task rows of ``tasks``."""
    with _h5_guard(path, fmt.SEGMENT_DATASET), _open_h5(path) as h5:
        seg = _segment_rows(h5, path, fmt.SEGMENT_DATASET, n_frames, set(fmt.MOVABLE_OBJECTS) | {fmt.NULL_LABEL},
                            "'null' or a movable object")
        tasks = None
        if TASK_LABELS_DATASET in h5:
            rows = _segment_rows(h5, path, TASK_LABELS_DATASET, n_frames, set(fmt.TASKS), f"one of {', '.join(fmt.TASKS)}")
            tasks = [{"task": str(label), "start": int(a), "end": int(b)}
                     for a, b, label in zip(rows["start"], rows["end"], rows["label"])]
            for i, t in enumerate(tasks):
                if i and t["start"] <= tasks[i - 1]["end"]:
                    raise data_error(path, f"row {i}: task stretches overlap", TASK_LABELS_DATASET)
    return seg, tasks


def read_task_labels(path: str | Path, n_frames: int) -> list[dict] | None:
    """The task stretches ``{"task", "start", "end"}`` (end inclusive) of a segmentation file's
    ``tasks`` dataset, or None when the file has no task labels."""
    return _read_segments(Path(path), n_frames)[1]


def _read_gaze(path: Path, n_frames: int = MAX_FRAMES) -> tuple[np.ndarray | None, np.ndarray | None]:
    if not path.is_file():
        return None, None
    with _h5_guard(path, fmt.GAZE_DATASET), _open_h5(path) as h5:
        node = _dataset(h5, path, fmt.GAZE_DATASET)
        # real gaze files may have a frame more or less than the human data
        gaze = _float_array(node, path, fmt.GAZE_DATASET, max_rows=min(MAX_FRAMES, 2 * n_frames + 120),
                            max_columns=MAX_COLUMNS)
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
    except OSError as error:
        raise data_error(path, f"cannot be read ({error.strerror or error})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as error:
        raise data_error(path, f"invalid JSON at line {error.lineno}, column {error.colno}: {error.msg}") from None
    except RecursionError:
        raise data_error(path, "JSON nested too deeply") from None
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
    file's rows (end inclusive, double ``null`` rows kept); ``gaze`` is None when its file is
    absent; ``tasks`` comes from the instructions file, else from the segmentation file's task
    labels, else is None (``extra["tasks_source"]`` says which).

    A recording read before with the same file contents and the same loader comes from the
    parsed cache instead of the HDF5 files (:mod:`lgpjax.data.parsed_cache`; off with
    ``LGPJAX_PARSED_CACHE=0``); any change to a file is read and validated again.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise DataError(f"{directory}: MoGaze directory not found")
    files = recording_files(directory, name)
    sources = {"scene": (directory / fmt.SCENE_FILE, True), "human": (files["human"], True),
               "objects": (files["objects"], True), "segments": (files["segments"], True),
               "gaze": (files["gaze"], False), "instructions": (files["instructions"], False)}
    return parsed_cache.load_or_read(directory, name, sources, lambda: _read_recording(directory, name))


def _read_recording(directory: Path, name: str) -> Recording:
    """:func:`load_recording` without the parsed cache: read and check every file."""
    files = recording_files(directory, name)
    scene_path = directory / fmt.SCENE_FILE
    scene = read_scene(scene_path)
    human, fixed, startframe, notes = _read_human(files["human"])
    n_frames = human.shape[0]
    objects = _read_objects(files["objects"], scene, scene_path, n_frames)
    segments, task_labels = _read_segments(files["segments"], n_frames)
    gaze, calibration = _read_gaze(files["gaze"], n_frames)
    if files["instructions"].is_file():
        tasks, tasks_source = read_instructions(files["instructions"], n_frames), "instructions"
    elif task_labels is not None:
        tasks, tasks_source = task_labels, "labels"
    else:
        tasks, tasks_source = None, None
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
        extra={"directory": str(directory), "scene_ids": {b.name: b.id for b in scene.values()},
               "tasks_source": tasks_source, **notes},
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
