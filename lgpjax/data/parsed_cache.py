"""Parsed-recording cache: a second load of an unchanged recording reads one ``.npz``, not its HDF5 files.

:func:`lgpjax.data.loader.load_recording` goes through :func:`load_or_read`. Reading the
gzip-compressed HDF5 files of a recording and checking them takes about a second per recording
of the default dataset (11 to 14 s for Experiment A's 11); reading the parsed arrays back
takes about a second of CPU for all 11.

What is cached
  The :class:`~lgpjax.data.records.Recording` that the loader returns, after all its
  validation: every array (``human``, ``objects``, the start and end of ``segments``,
  ``gaze``, ``gaze_calibration``) in an uncompressed ``.npz`` read with ``allow_pickle=False``
  (a 2-D array made mostly of repeated rows, such as a body at rest, is stored as its runs:
  the first row of each and where it starts), and the rest (names, offsets, labels, tasks,
  ``extra`` but the directory) as JSON text inside the same ``.npz``. Only a read that
  succeeded is stored; a recording whose metadata would not come back exactly from JSON (a
  tuple or a numpy scalar in ``extra``, say) is simply not cached.

Where
  ``lgpjax.paths.cache_dir() / "parsed" / "<slot>.npz"`` and its ``<slot>.hashes.json``, one
  pair per recording and directory: ``slot`` is the SHA-256 of the resolved directory and the
  recording name, so a changed recording replaces its entry instead of adding one. The
  directory can be removed at any time.

Key and invalidation
  An entry is used only when the key stored inside it equals the key computed now: the SHA-256
  of :data:`FORMAT_VERSION`, :func:`code_version` (the source of the loader, ``format``,
  ``records``, ``human_model`` and this module, and the installed numpy and h5py versions),
  the recording name and the SHA-256 of the content of every file the loader reads
  (``scene.xml``, the human, object and segmentation files, and the gaze and instructions
  files, or their absence). Any changed byte in a source file, a changed loader or a bumped
  :data:`FORMAT_VERSION` is a miss: the files are read and validated again, so a corrupt
  source raises the loader's :class:`~lgpjax.data.errors.DataError` exactly as without the cache.

  Hashing the files (0.3 s for the 250 MB default dataset) is skipped for a file whose
  ``(device, inode, size, mtime_ns, ctime_ns)`` equals the one in ``<slot>.hashes.json``: the
  content hash computed then is reused. A hash is recorded as reusable only if the file's
  last change was more than :data:`SETTLED_SECONDS` before it was computed, so a rewrite
  within one tick of the file-system clock cannot go unnoticed (git's "racy" index entries);
  every write changes ``ctime``, which programs cannot set back.

Failures
  A missing, truncated or corrupt entry is a miss, and is rewritten: the zip CRC of every
  member is checked as it is read, and every array's dtype and shape. Entries are written
  atomically (:func:`lgpjax.fileio.atomic_write_bytes`), and not at all if a source file
  changed while it was read. A location that cannot be written costs one line on stderr
  (``lgpjax: warning: parsed-data cache off: ...``); the load goes on as without the cache.

Off switch
  ``LGPJAX_PARSED_CACHE=0`` (or ``false`` / ``off`` / ``no``): the files are read every time
  and no entry is read or written.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import stat as stat_module
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from lgpjax.data.records import Recording

ENV = "LGPJAX_PARSED_CACHE"
FORMAT_VERSION = 1
"""Layout of an entry; bump it whenever what is stored or how it is stored changes."""
SUBDIR = "parsed"
SETTLED_SECONDS = 2.0
"""A stored content hash is reused for an unchanged ``stat`` only if the file had not changed for
this long when the hash was computed (coarse file-system clocks tick every few milliseconds)."""

_CODE_MODULES = ("lgpjax.data.loader", "lgpjax.data.format", "lgpjax.data.records",
                 "lgpjax.data.human_model", "lgpjax.data.parsed_cache")
_FIELDS = frozenset({"name", "human", "human_columns", "fixed_offsets", "startframe", "objects", "segments",
                     "gaze", "gaze_calibration", "tasks", "frame_rate", "extra"})
_state: dict[str, object] = {"code": None, "unwritable": set()}  # cache directories that failed a write


def cache_disabled_by_env() -> bool:
    """True when ``LGPJAX_PARSED_CACHE`` turns the cache off."""
    from lgpjax.paths import switched_off

    return switched_off(ENV)


def parsed_cache_dir() -> Path:
    """``lgpjax.paths.cache_dir() / "parsed"`` (not created)."""
    from lgpjax.paths import cache_dir

    return cache_dir() / SUBDIR


def code_version() -> str:
    """SHA-256 (hex) of the code that decides what a recording parses to (computed once per process)."""
    if _state["code"] is None:
        import importlib.metadata
        import importlib.util

        digest = hashlib.sha256()
        for module in _CODE_MODULES:
            spec = importlib.util.find_spec(module)
            origin = spec.origin if spec is not None else None
            digest.update(f"{module}\0".encode())
            digest.update(Path(origin).read_bytes() if origin else b"?")
        for package in ("numpy", "h5py"):
            try:
                version = importlib.metadata.version(package)
            except importlib.metadata.PackageNotFoundError:
                version = "?"
            digest.update(f"\0{package}={version}".encode())
        _state["code"] = digest.hexdigest()
    return _state["code"]  # type: ignore[return-value]


def entry_path(directory: str | Path, name: str) -> Path:
    """The cache file of recording ``name`` of ``directory`` (whether it exists or not)."""
    slot = hashlib.sha256(f"{Path(directory).resolve()}\0{name}".encode()).hexdigest()[:32]
    return parsed_cache_dir() / f"{slot}.npz"


def file_sha256(path: Path) -> str:
    """SHA-256 (hex) of the bytes of ``path``, read in 1 MiB blocks (also :func:`lgpjax.data.loader.file_sha256`).

    Raises:
      OSError: the file cannot be read.
    """
    digest = hashlib.sha256()
    buffer = bytearray(1 << 20)
    view = memoryview(buffer)
    with open(path, "rb", buffering=0) as handle:
        while n := handle.readinto(buffer):
            digest.update(view[:n])
    return digest.hexdigest()


def _stat_tuple(st: os.stat_result) -> list[int]:
    return [st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns]


def _fingerprint(sources: Mapping[str, tuple[Path, bool]], stored: Mapping) -> dict[str, dict] | None:
    """Per source file ``{"sha256", "stat", "settled"}`` (``None`` for an absent optional file).

    Returns None when a required file is missing or a file cannot be read (the loader then
    reports it). ``stored`` is a previous result (the entry's hash file), whose hashes are reused for
    files whose stat did not change (see the module docstring).
    """
    result: dict[str, dict | None] = {}
    for role, (path, required) in sources.items():
        try:
            st = path.stat()
        except OSError:
            st = None
        if st is None or not stat_module.S_ISREG(st.st_mode):
            if required:
                return None
            result[role] = None
            continue
        stat = _stat_tuple(st)
        old = stored.get(role)
        if isinstance(old, dict) and old.get("settled") is True and old.get("stat") == stat \
                and isinstance(old.get("sha256"), str):
            result[role] = {"sha256": old["sha256"], "stat": stat, "settled": True}
            continue
        now = time.time_ns()
        try:
            digest = file_sha256(path)
        except (OSError, ValueError):
            return None
        settled = now - max(st.st_mtime_ns, st.st_ctime_ns) > SETTLED_SECONDS * 1e9
        result[role] = {"sha256": digest, "stat": stat, "settled": settled}
    return result  # type: ignore[return-value]


def _content(files: Mapping[str, dict | None] | None) -> dict | None:
    """Role -> (content hash, stat) of a :func:`_fingerprint` result."""
    if files is None:
        return None
    return {role: None if info is None else (info["sha256"], info["stat"]) for role, info in files.items()}


def _key(name: str, files: Mapping[str, dict | None]) -> str:
    content = {role: (None if info is None else info["sha256"]) for role, info in sorted(files.items())}
    text = json.dumps({"format": FORMAT_VERSION, "code": code_version(), "name": name, "files": content},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _plain(value: object) -> bool:
    """True when ``value`` comes back from JSON exactly, types included."""
    kind = type(value)
    if value is None or kind in (str, bool, int):
        return True
    if kind is float:
        return bool(np.isfinite(value))
    if kind is list:
        return all(_plain(v) for v in value)  # type: ignore[union-attr]
    if kind is dict:
        return all(type(k) is str and _plain(v) for k, v in value.items())  # type: ignore[union-attr]
    return False


def _encode(recording: Recording, directory: Path, key: str) -> memoryview | None:
    """The ``.npz`` bytes of an entry, or None when ``recording`` cannot be stored exactly."""
    if {f.name for f in dataclasses.fields(recording)} != _FIELDS:
        return None  # a field this module does not know: never drop it silently
    extra = dict(recording.extra)
    if extra.get("directory", str(directory)) != str(directory):
        return None
    if "directory" in extra:
        extra["directory"] = None  # the directory being read is put back on load
    objects = list(recording.objects.items())
    segments = recording.segments
    if segments.dtype.names != ("start", "end", "label"):
        return None
    meta = {
        "format": FORMAT_VERSION, "key": key, "name": recording.name,
        "human_columns": list(recording.human_columns), "fixed_offsets": recording.fixed_offsets,
        "startframe": recording.startframe, "objects": [body for body, _ in objects],
        "labels": segments["label"].tolist(), "tasks": recording.tasks, "frame_rate": recording.frame_rate,
        "extra": extra, "has_gaze": recording.gaze is not None,
        "has_calibration": recording.gaze_calibration is not None,
        "has_directory": "directory" in recording.extra,
    }
    if not _plain(meta) or not all(type(c) is str for c in recording.human_columns) \
            or not all(type(v) is str for v in meta["labels"]):
        return None
    named = {"human": recording.human, **{f"object_{i}": array for i, (_, array) in enumerate(objects)},
             "gaze": recording.gaze, "gaze_calibration": recording.gaze_calibration,
             "segments_start": np.asarray(segments["start"], dtype=np.int64),
             "segments_end": np.asarray(segments["end"], dtype=np.int64)}
    arrays: dict[str, np.ndarray] = {}
    runs: dict[str, int] = {}
    for label, array in named.items():
        if array is None:
            continue
        wanted = np.int64 if label.startswith("segments_") else np.float64  # what _decode accepts
        if not isinstance(array, np.ndarray) or array.dtype != wanted:
            return None
        starts = _run_starts(array)
        if starts is None:
            arrays[label] = array
        else:
            arrays[f"{label}.rows"], arrays[f"{label}.starts"] = array[starts], starts
            runs[label] = int(array.shape[0])
    meta["runs"] = runs
    arrays["meta"] = np.frombuffer(json.dumps(meta, allow_nan=False).encode(), dtype=np.uint8)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getbuffer()


def _run_starts(array: np.ndarray) -> np.ndarray | None:
    """First row of each run of bitwise-equal rows of a 2-D array, when that halves it or better.

    The object trajectories of a recording are mostly at rest (the furniture always), so their
    runs take a few percent of the rows; motion-capture data has none and is stored as is.
    """
    if array.ndim != 2 or array.shape[0] < 2 or array.dtype.itemsize != 8 or not array.flags.c_contiguous:
        return None
    bits = array.view(np.uint64)
    change = np.ones(array.shape[0], dtype=bool)
    np.any(bits[1:] != bits[:-1], axis=1, out=change[1:])
    starts = np.flatnonzero(change).astype(np.int64)
    return starts if 2 * len(starts) <= array.shape[0] else None


def _array(npz, label: str, dtype, ndim: int, runs: Mapping[str, int]) -> np.ndarray:
    """Member ``label`` of an entry (expanded from its runs if stored so), checked for dtype and rank."""
    if label in runs:
        rows, starts, n = npz[f"{label}.rows"], npz[f"{label}.starts"], runs[label]
        if starts.dtype != np.int64 or starts.ndim != 1 or rows.ndim != 2 or len(rows) != len(starts) \
                or type(n) is not int or not len(starts) or starts[0] != 0 or starts[-1] >= n \
                or np.any(np.diff(starts) <= 0):
            raise ValueError(f"{label}: bad runs")
        array = np.repeat(rows, np.diff(starts, append=n), axis=0)
    else:
        array = npz[label]
    if array.dtype != dtype or array.ndim != ndim or not array.flags.c_contiguous:
        raise ValueError(f"{label}: {array.dtype} {array.shape}")
    return array


def _decode(path: Path, key: str, directory: Path) -> Recording | None:
    """The :class:`Recording` of the entry at ``path`` (one read of the file), None when it is of another
    format or key; raises on any inconsistency."""
    f8, i8 = np.dtype(np.float64), np.dtype(np.int64)
    with np.load(path, allow_pickle=False) as npz:
        meta = json.loads(npz["meta"].tobytes().decode("utf-8"))
        if not isinstance(meta, dict) or meta.get("format") != FORMAT_VERSION or meta.get("key") != key:
            return None
        names, runs = meta["objects"], meta["runs"]
        members = ["human", "segments_start", "segments_end", *(f"object_{i}" for i in range(len(names)))]
        members += ["gaze"] if meta["has_gaze"] else []
        members += ["gaze_calibration"] if meta["has_calibration"] else []
        if not isinstance(runs, dict) or not set(runs) <= set(members):
            raise ValueError("runs")
        expected = {"meta"} | {m for label in members
                               for m in ((f"{label}.rows", f"{label}.starts") if label in runs else (label,))}
        if set(npz.files) != expected:
            raise ValueError(f"members {sorted(npz.files)}")
        human = _array(npz, "human", f8, 2, runs)
        if human.shape[1] != len(meta["human_columns"]):
            raise ValueError(f"human {human.shape}")
        n = human.shape[0]
        objects = {}
        for i, body in enumerate(names):
            array = _array(npz, f"object_{i}", f8, 2, runs)
            if array.shape != (n, 7) or body in objects:
                raise ValueError(f"object {body} {array.shape}")
            objects[body] = array
        start = _array(npz, "segments_start", i8, 1, runs)
        end = _array(npz, "segments_end", i8, 1, runs)
        if not (len(start) == len(end) == len(meta["labels"])):
            raise ValueError("segments")
        gaze = _array(npz, "gaze", f8, 2, runs) if meta["has_gaze"] else None
        calibration = _array(npz, "gaze_calibration", f8, 1, runs) if meta["has_calibration"] else None
    if calibration is not None and calibration.shape != (4,):
        raise ValueError(f"calibration {calibration.shape}")
    segments = np.empty(len(meta["labels"]), dtype=[("start", "<i8"), ("end", "<i8"), ("label", object)])
    segments["start"] = start
    segments["end"] = end
    segments["label"] = meta["labels"]
    extra = dict(meta["extra"])
    if meta["has_directory"]:
        extra["directory"] = str(directory)
    return Recording(
        name=meta["name"], human=human, human_columns=tuple(meta["human_columns"]),
        fixed_offsets=dict(meta["fixed_offsets"]), startframe=meta["startframe"], objects=objects,
        segments=segments, gaze=gaze, gaze_calibration=calibration, tasks=meta["tasks"],
        frame_rate=meta["frame_rate"], extra=extra,
    )


def _read_hashes(path: Path) -> dict:
    """The ``files`` of the hash file at ``path`` (``{}`` when absent or unreadable)."""
    try:
        doc = json.loads(path.read_bytes().decode("utf-8"))
    except Exception:  # noqa: BLE001 - any damage: hash the files again
        return {}
    ok = isinstance(doc, dict) and doc.get("format") == FORMAT_VERSION and isinstance(doc.get("files"), dict)
    return doc["files"] if ok else {}


def _store(path: Path, data: memoryview | bytes) -> None:
    """Write an entry atomically; on failure warn once and write no more entries there in this process."""
    from lgpjax.fileio import OutputPathError, atomic_write_bytes

    try:
        atomic_write_bytes(path, data)
    except (OutputPathError, OSError) as error:
        _state["unwritable"].add(str(path.parent))  # type: ignore[union-attr]
        reason = error.strerror if isinstance(error, OSError) and error.strerror else _short(error)
        print(f"lgpjax: warning: parsed-data cache off: cannot write {path.parent} ({reason})", file=sys.stderr)


def _short(error: BaseException) -> str:
    """The reason in parentheses at the end of an :class:`~lgpjax.fileio.OutputPathError` message."""
    text = str(error)
    if text.endswith(")") and "(" in text:
        return text[text.rindex("(") + 1:-1]
    return text


def load_or_read(directory: str | Path, name: str, sources: Mapping[str, tuple[Path, bool]],
                 read: Callable[[], Recording]) -> Recording:
    """Recording ``name`` of ``directory`` from its cache entry, else ``read()`` (then stored).

    Args:
      directory: the MoGaze directory (put into ``extra["directory"]`` as given).
      name: the recording name.
      sources: role -> ``(path, required)`` for every file that ``read`` reads; an optional file
        that does not exist is part of the key as absent. A required file that is missing or
        unreadable bypasses the cache, so ``read`` reports it.
      read: the uncached loader; its errors propagate unchanged.
    """
    directory = Path(directory)
    if cache_disabled_by_env():
        return read()
    try:
        path = entry_path(directory, name)
    except (OSError, RuntimeError, ValueError):
        return read()
    hashes_path = path.with_suffix(".hashes.json")
    stored = _read_hashes(hashes_path)
    files = _fingerprint(sources, stored)
    if files is None:
        return read()
    try:
        key = _key(name, files)
    except OSError:  # the loader's source cannot be read: no code version, no cache
        return read()
    try:
        recording = _decode(path, key, directory)
    except Exception:  # noqa: BLE001 - a missing or damaged entry is a miss and is (re)written below
        recording = None
    if recording is None:
        recording = read()
        if str(path.parent) in _state["unwritable"]:  # type: ignore[operator]
            return recording
        if _content(_fingerprint(sources, files)) != _content(files):
            return recording  # a file changed while it was read: its content may not be the key's
        try:
            data = _encode(recording, directory, key)
        except Exception:  # noqa: BLE001 - what cannot be stored is not stored
            data = None
        if data is None:
            return recording
        _store(path, data)
    if files != stored and str(path.parent) not in _state["unwritable"]:  # type: ignore[operator]
        _store(hashes_path, json.dumps({"format": FORMAT_VERSION, "files": files}).encode())
    return recording


__all__ = ["ENV", "FORMAT_VERSION", "cache_disabled_by_env", "code_version", "entry_path", "load_or_read",
           "parsed_cache_dir"]
