"""What a run of ``lgpjax eval`` is, stored beside its results and checked before a resume.

``DIR/identity.json`` holds, besides the settings kept in ``DIR/config.json``:

* ``data``: the data directory (resolved path) and a fingerprint of its recordings: the
  count and total size of the files the MoGaze reader reads and one SHA-256 over each
  one's name, size and content SHA-256, in name order (:func:`data_fingerprint`);
* ``predictor`` (Experiment B only): a SHA-256 of the predictor's resolved settings (the
  file ``prediction.model_config`` names may change under the same name);
* ``code``: the package version and a SHA-256 over the source of the modules that make
  the records (every ``.py`` file of ``lgpjax`` and ``predict`` except the report and
  viewer modules, which only draw finished records), with each file's digest so that a
  mismatch names the files that changed.

:func:`check_resume` refuses a resume whose data fingerprint or code differs (the data
directory may move: the same recordings under another path are the same data), and a
directory that has results but no identity or no settings (nothing to compare with).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from lgpjax.data.loader import dataset_files, dataset_fingerprint, file_sha256
from lgpjax.errors import ConfigError
from lgpjax.fileio import decode_utf8, read_input_bytes

IDENTITY_FILE = "identity.json"
FORMAT = 1
MAX_IDENTITY_BYTES = 4 * 2**20
_SKIPPED_SOURCES = ("report", "viewer")


def data_fingerprint(directory: Path) -> dict:
    """``{"dir", "files", "bytes", "sha256"}`` of the recordings under ``directory``: the files the MoGaze
    reader reads (:func:`lgpjax.data.loader.dataset_files`), hashed by
    :func:`lgpjax.data.loader.dataset_fingerprint` (name, size and content SHA-256 of each, in name order),
    the same fingerprint ``lgpjax predict train`` records.

    Raises:
      DataError: a file cannot be read (the message names it).
    """
    directory = Path(directory)
    files = [p for p in dataset_files(directory) if p.is_file()]
    return {"dir": str(directory.resolve()), "files": len(files), "bytes": sum(p.stat().st_size for p in files),
            "sha256": dataset_fingerprint(directory)}


def code_fingerprint() -> dict:
    """``{"version", "sha256", "files"}``: the package version and the digests of the record-making source."""
    import lgpjax
    import predict

    files = {}
    for package in (lgpjax, predict):
        root = Path(package.__file__).parent
        for path in sorted(root.rglob("*.py")):
            if path.parent.name == "eval" and path.name.startswith(_SKIPPED_SOURCES):
                continue
            files[f"{root.name}/{path.relative_to(root).as_posix()}"] = file_sha256(path)[:16]
    digest = hashlib.sha256("".join(f"{k}\0{v}\n" for k, v in files.items()).encode()).hexdigest()
    return {"version": lgpjax.__version__, "sha256": digest, "files": files}


def run_identity(data: dict, predictor: dict | None = None) -> dict:
    """The identity document of a run on the data of fingerprint ``data`` with this code
    (and, for Experiment B, the predictor's resolved settings ``predictor``)."""
    identity = {"format": FORMAT, "data": data, "code": code_fingerprint()}
    if predictor is not None:
        identity["predictor"] = {"sha256": hashlib.sha256(json.dumps(predictor, sort_keys=True).encode()).hexdigest()}
    return identity


def read_identity(path: Path) -> dict:
    """The identity document in ``path``.

    Raises:
      ConfigError: unreadable, not UTF-8 / JSON, or not an identity document (names the file).
    """
    text = decode_utf8(read_input_bytes(path, limit=MAX_IDENTITY_BYTES, what="identity file"), path, "identity file")
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise ConfigError(f"{path}: not JSON ({error.msg} at line {error.lineno})") from None
    if (not isinstance(document, dict) or not isinstance(document.get("data"), dict)
            or not isinstance(document.get("code"), dict)):
        raise ConfigError(f"{path}: not a run identity (needs the objects 'data' and 'code')")
    return document


def check_resume(out: Path, stored_path: Path, current: dict) -> None:
    """Refuse resuming ``out`` when the identity stored in ``stored_path`` differs from ``current``.

    Raises:
      ConfigError: naming what differs (the data directories and fingerprints, the code
        version or up to three changed source files) and how to go on.
    """
    stored = read_identity(stored_path)
    how = "resume with the data and code that started the run, or start over with another --out"
    old, new = stored["data"], current["data"]
    if old.get("sha256") != new.get("sha256"):
        raise ConfigError(f"--resume {out}: the data differs from the run's ({new.get('dir')}: {new.get('files')} "
                          f"files, fingerprint {str(new.get('sha256'))[:12]}; the run used {old.get('dir')}: "
                          f"{old.get('files')} files, fingerprint {str(old.get('sha256'))[:12]}); {how}")
    if stored.get("predictor") != current.get("predictor"):
        raise ConfigError(f"--resume {out}: the predictor's settings differ from the run's (the file named by "
                          f"prediction.model_config changed, or prediction was switched); {how}")
    old, new = stored["code"], current["code"]
    if old.get("version") != new.get("version"):
        raise ConfigError(f"--resume {out}: the run was made by lgpjax {old.get('version')}, this is "
                          f"{new.get('version')}; {how}")
    if old.get("sha256") != new.get("sha256"):
        before = old.get("files") if isinstance(old.get("files"), dict) else {}
        after = new["files"]
        changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
        shown = ", ".join(changed[:3]) + (f" and {len(changed) - 3} more" if len(changed) > 3 else "")
        raise ConfigError(f"--resume {out}: the code differs from the run's (changed: {shown or 'unknown'}); {how}")


def require_identity(out: Path, settings_path: Path, identity_path: Path) -> None:
    """Refuse a resume of ``out`` that has results but lacks its settings or identity file.

    Raises:
      ConfigError: naming the missing file and how to start over.
    """
    for path in (settings_path, identity_path):
        if not path.exists():
            raise ConfigError(f"--resume {out}: {path.name} is missing, so the run's settings, data and code cannot "
                              f"be checked; start over with another --out (or remove {out / 'segments.jsonl'} to "
                              "start again in this directory)")


__all__ = ["IDENTITY_FILE", "check_resume", "code_fingerprint", "data_fingerprint", "read_identity",
           "require_identity", "run_identity"]
