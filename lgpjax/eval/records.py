"""``segments.jsonl``: one JSON record per (segment, mode) run, read back for a resume and the summary.

:func:`read_records` reads the file line by line in binary, each line at most
:data:`MAX_RECORD_BYTES`, and checks every record with :func:`check_record`: the fields the
summary and the resume use must be present with their JSON types. A bad line is an error
naming the file, the line and the field; only a last line without its newline (a write cut
off by a kill) is dropped, and removed from the file.
"""

from __future__ import annotations

import json
from pathlib import Path

from lgpjax.errors import ConfigError
from lgpjax.fileio import atomic_write_bytes

SEGMENTS_FILE = "segments.jsonl"
"""Name of the records file in an ``lgpjax eval --out`` directory."""
MAX_RECORD_BYTES = 64 * 2**20
"""Longest line of ``segments.jsonl`` read (64 MiB; a record with its paths is tens of KiB)."""

_NUMBER = (int, float)
_REQUIRED: dict[str, tuple] = {
    "segment": (dict,),
    "task": (str,),
    "mode": (str,),
    "success": (bool,),
    "failure_reason": (str, type(None)),
    "path_length": _NUMBER,
    "n_replans": (int,),
    "task_time_reduction": (*_NUMBER, type(None)),
    "iou": _NUMBER,
    "symbolic_plan_times": (list,),
    "nlp": (list,),
}
_OPTIONAL: dict[str, tuple] = {
    "goal_reached": (bool, type(None)),
    "n_collisions": (int,),
    "collisions": (list,),
    "searches": (list,),
    "robot_path": (list,),
    "human_path": (list,),
    "scene": (dict,),
    "robot_done_step": (int, type(None)),
    "min_clearance": (dict,),
    "object_paths": (dict,),
    "prediction": (dict,),
    "prediction_error_m": (dict,),
}
_ITEMS: dict[str, tuple] = {"symbolic_plan_times": _NUMBER, "nlp": (dict,), "collisions": (dict,), "searches": (dict,)}


class ResultsFileError(ConfigError):
    """``segments.jsonl`` cannot be used for a resume (the message names the file and line)."""


def _type_name(types: tuple) -> str:
    names = {bool: "true/false", int: "an integer", float: "a number", str: "a string", dict: "an object",
             list: "a list", type(None): "null"}
    return " or ".join(dict.fromkeys(names[t] for t in types))


def _is(value: object, types: tuple) -> bool:
    if isinstance(value, bool) and bool not in types:
        return False
    return isinstance(value, types)


def check_record(record: object, where: str) -> dict:
    """``record`` itself when it is a segment record (module docstring).

    Raises:
      ResultsFileError: ``where: field 'x' ...`` naming the first missing or mistyped field.
    """
    if not isinstance(record, dict):
        raise ResultsFileError(f"{where}: not a segment record (a JSON object), got {type(record).__name__}")
    if "mode" not in record or "segment" not in record:
        raise ResultsFileError(f"{where}: not a segment record (needs 'segment' and 'mode')")
    for fields, required in ((_REQUIRED, True), (_OPTIONAL, False)):
        for name, types in fields.items():
            if name not in record:
                if required:
                    raise ResultsFileError(f"{where}: field {name!r} is missing; remove the line to run it again")
                continue
            if not _is(record[name], types):
                raise ResultsFileError(f"{where}: field {name!r} must be {_type_name(types)}, got "
                                       f"{type(record[name]).__name__}; remove the line to run it again")
            if name in _ITEMS:
                bad = next((i for i, item in enumerate(record[name]) if not _is(item, _ITEMS[name])), None)
                if bad is not None:
                    raise ResultsFileError(f"{where}: field '{name}[{bad}]' must be {_type_name(_ITEMS[name])}; "
                                           "remove the line to run it again")
    segment = record["segment"]
    if "recording" in segment:
        for name, types in (("recording", (str,)), ("start", (int,)), ("end", (int,))):
            if not _is(segment.get(name), types):
                raise ResultsFileError(f"{where}: field 'segment.{name}' must be {_type_name(types)}; "
                                       "remove the line to run it again")
    if not _is(segment.get("run_seed"), (int, type(None))):
        raise ResultsFileError(f"{where}: field 'segment.run_seed' must be an integer or null")
    return record


def read_records(path: Path) -> list[dict]:
    """The checked records of ``path`` (none when it does not exist); a cut-off last line is dropped from the file.

    Raises:
      ResultsFileError: the file is not a regular file, cannot be read, or a line is not a
        segment record (not UTF-8, not JSON, longer than :data:`MAX_RECORD_BYTES`, a field
        missing or of the wrong type); the message names the file and the line.
    """
    path = Path(path)
    if not path.exists():
        return []
    if not path.is_file():
        raise ResultsFileError(f"{path}: is not a regular file (a directory?); move it away or choose another --out")
    records: list[dict] = []
    try:
        with open(path, "rb") as handle:
            number, kept = 0, 0
            while True:
                line = handle.readline(MAX_RECORD_BYTES + 1)
                if not line:
                    break
                number += 1
                where = f"{path}:{number}"
                complete = line.endswith(b"\n")
                if not complete and len(line) > MAX_RECORD_BYTES:
                    raise ResultsFileError(f"{where}: line longer than {MAX_RECORD_BYTES // 2**20} MiB; not a record")
                if line.strip():
                    try:
                        text = line.decode("utf-8")
                    except UnicodeDecodeError as error:  # never written by a record (JSON is ASCII here)
                        raise ResultsFileError(f"{where}: not UTF-8 (invalid byte 0x{line[error.start]:02x} at byte "
                                               f"offset {kept + error.start}); remove the line or start a new "
                                               "--out directory") from None
                    try:
                        record = json.loads(text)
                    except json.JSONDecodeError as error:
                        if not complete:  # a write cut off by a kill: drop it
                            handle.close()
                            _rewrite(path, kept, b"")
                            break
                        raise ResultsFileError(f"{where}: not a JSON record ({error.msg}); remove the line or "
                                               "start a new --out directory") from None
                    records.append(check_record(record, where))
                    if not complete:  # a whole record whose newline was cut: end it, so the next append starts a line
                        handle.close()
                        _rewrite(path, kept + len(line), b"\n")
                        break
                kept += len(line)
    except OSError as error:
        raise ResultsFileError(f"{path}: cannot be read ({error.strerror or error})") from None
    return records


def _rewrite(path: Path, size: int, tail: bytes) -> None:
    """Keep the first ``size`` bytes of ``path`` and add ``tail`` (written atomically)."""
    with open(path, "rb") as handle:
        data = handle.read(size)
    atomic_write_bytes(path, data + tail)


def append_record(path: Path, record: dict) -> None:
    """Append one JSON line to ``path`` and ``fsync`` it.

    Raises:
      OutputPathError: the write failed (file-size limit, full disk, ...); the message names the file.
    """
    from lgpjax.fileio import OutputPathError, write_failure

    import os

    line = json.dumps(record, separators=(",", ":")) + "\n"
    try:
        with open(path, "a", encoding="utf-8") as handle:
            handle.write(line)
            handle.flush()
            os.fsync(handle.fileno())
    except OSError as error:
        raise OutputPathError(f"{path}: cannot be written ({write_failure(error)})") from None
