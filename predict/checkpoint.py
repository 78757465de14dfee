"""Checkpoints of the motion networks: flax msgpack with a checked header, written atomically.

File layout::

    LGPJAX-PREDICT-CHECKPOINT\\n
    {"format": ..., "version": 1, "payload_bytes": n, "sha256": "...", "meta": {...}}\\n
    <n bytes: flax.serialization.msgpack_serialize({"params", "opt_state", "stats", "step"})>

``meta`` holds what must agree for a checkpoint to be loaded into a model: the network's name
and the settings that decide parameter shapes and input meaning (model and window settings).
Loading checks, in order: the magic line, the header, the payload length and SHA-256 (a
truncated or altered file), the msgpack decoding, the types of ``meta`` (a mapping; its
``history`` a list of mappings), ``step`` (an integer >= 0) and ``stats`` (``pose_mean``,
``pose_std``, ``vel_std``: finite float vectors ``[66]``, the standard deviations > 0),
``meta`` against the expected values, and the tree of parameter / optimiser arrays leaf by
leaf against freshly initialised ones: the same names, shapes and dtypes, every floating
value finite. Each failure is a :class:`predict.errors.CheckpointError` naming the file and
the field at fault (``<file>: corrupt checkpoint: ...`` for a damaged file). No pickle
anywhere.

Files are written with :func:`lgpjax.fileio.atomic_write_bytes`, as every other output:
temporary file, ``fsync``, rename; a replaced checkpoint keeps its permission bits, a new
one gets ``0o666 & ~umask``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from flax import serialization
from flax.traverse_util import flatten_dict

from predict.errors import CheckpointError

MAGIC = b"LGPJAX-PREDICT-CHECKPOINT\n"
STATS_KEYS = ("pose_mean", "pose_std", "vel_std")
"""The normalisation statistics a checkpoint carries (``predict.data.NormStats``), each ``[STATS_WIDTH]``."""
STATS_WIDTH = 66  # one pose row: predict.poses.N_COLUMNS
FORMAT = "lgpjax-predict-checkpoint"
VERSION = 1


@dataclass
class Checkpoint:
    """A loaded checkpoint: ``params`` and ``opt_state`` rebuilt on the given templates."""

    step: int
    params: Any
    opt_state: Any
    stats: dict[str, np.ndarray]
    meta: dict


def _host(tree):
    import jax

    return jax.tree.map(np.asarray, tree)


def save_checkpoint(path: str | Path, *, params, opt_state, step: int, stats: dict[str, np.ndarray],
                    meta: dict) -> Path:
    """Write a checkpoint with :func:`lgpjax.fileio.atomic_write_bytes` (temporary file, fsync, rename).

    Raises:
      lgpjax.fileio.OutputPathError: the file cannot be written (the message names it).
    """
    from lgpjax.fileio import atomic_write_bytes

    path = Path(path)
    payload = serialization.msgpack_serialize({
        "params": serialization.to_state_dict(_host(params)),
        "opt_state": serialization.to_state_dict(_host(opt_state)),
        "stats": {k: np.asarray(v) for k, v in stats.items()},
        "step": int(step),
    })
    header = {"format": FORMAT, "version": VERSION, "payload_bytes": len(payload),
              "sha256": hashlib.sha256(payload).hexdigest(), "meta": meta}
    return atomic_write_bytes(path, (MAGIC, json.dumps(header, sort_keys=True).encode() + b"\n", payload))


def read_header(path: str | Path) -> tuple[dict, bytes]:
    """``(header, payload)`` of a checkpoint file, with the integrity checks of the module docstring."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        data = path.read_bytes()
    except OSError as error:
        raise CheckpointError(f"{path}: cannot read the checkpoint ({error.strerror or error})") from None
    if not data.startswith(MAGIC):
        raise CheckpointError(f"{path}: not an lgpjax predictor checkpoint (bad magic line)")
    end = data.find(b"\n", len(MAGIC))
    if end < 0:
        raise CheckpointError(f"{path}: corrupt checkpoint (header line not terminated)")
    try:
        header = json.loads(data[len(MAGIC):end])
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise CheckpointError(f"{path}: corrupt checkpoint header ({error})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise CheckpointError(f"{path}: header format is {header.get('format') if isinstance(header, dict) else header!r}, "
                              f"expected {FORMAT!r}")
    if header.get("version") != VERSION:
        raise CheckpointError(f"{path}: checkpoint version {header.get('version')!r}, this code reads {VERSION}")
    payload = data[end + 1:]
    if len(payload) != header.get("payload_bytes"):
        raise CheckpointError(f"{path}: corrupt checkpoint: payload has {len(payload)} bytes, the header says "
                              f"{header.get('payload_bytes')} (truncated file?)")
    if hashlib.sha256(payload).hexdigest() != header.get("sha256"):
        raise CheckpointError(f"{path}: corrupt checkpoint: payload SHA-256 does not match its header")
    return header, payload


def _corrupt(path: Path, what: str) -> CheckpointError:
    return CheckpointError(f"{path}: corrupt checkpoint: {what}")


def _leaves(tree) -> dict[str, Any]:
    """``'a/b/c' -> leaf`` of a nested mapping (an empty mapping has no leaves)."""
    return flatten_dict(tree, sep="/") if isinstance(tree, dict) and tree else {}


def _array_leaf(value) -> np.ndarray | None:
    """``value`` as a numeric array when msgpack restored it as one (array or numpy scalar), else None."""
    if isinstance(value, (np.ndarray, np.generic)):
        array = np.asarray(value)
        if array.dtype.kind in "biufc":
            return array
    return None


def _check_tree(path: Path, what: str, stored, template) -> None:
    """``stored`` has the leaves of ``template``: names, shapes, dtypes; floating leaves finite."""
    want = {k: np.asarray(v) for k, v in _leaves(serialization.to_state_dict(_host(template))).items()}
    if not isinstance(stored, dict):
        raise _corrupt(path, f"{what} are a {type(stored).__name__}, expected a mapping of arrays")
    have = _leaves(stored)
    missing = sorted(set(want) - set(have))
    extra = sorted(set(have) - set(want))
    if missing or extra:
        raise _corrupt(
            path, f"{what} do not match the model: missing {missing[:3]}{' ...' if len(missing) > 3 else ''}, "
                  f"unexpected {extra[:3]}{' ...' if len(extra) > 3 else ''}")
    for key in sorted(want):
        array = _array_leaf(have[key])
        if array is None:
            raise _corrupt(path, f"{what} '{key}' is a {type(have[key]).__name__}, expected an array")
        if array.shape != want[key].shape:
            raise _corrupt(path, f"{what} '{key}' has shape {list(array.shape)}, the model expects "
                                 f"{list(want[key].shape)}")
        if array.dtype != want[key].dtype:
            raise _corrupt(path, f"{what} '{key}' has dtype {array.dtype}, the model expects {want[key].dtype}")
        if array.dtype.kind in "fc" and not np.all(np.isfinite(array)):
            raise _corrupt(path, f"{what} '{key}' holds {int(np.size(array) - np.isfinite(array).sum())} "
                                 "non-finite values (NaN or infinity)")


def _check_stats(path: Path, stats) -> dict[str, np.ndarray]:
    """The normalisation statistics: :data:`STATS_KEYS`, finite float ``[STATS_WIDTH]``, deviations > 0."""
    if not isinstance(stats, dict):
        raise _corrupt(path, f"field 'stats' is a {type(stats).__name__}, expected a mapping")
    out = {}
    for key in STATS_KEYS:
        if key not in stats:
            raise _corrupt(path, f"field 'stats' lacks '{key}'")
        array = _array_leaf(stats[key])
        if array is None or array.dtype.kind != "f":
            kind = type(stats[key]).__name__ if array is None else f"an array of dtype {array.dtype}"
            raise _corrupt(path, f"'stats.{key}' is {kind}, expected floats")
        if array.shape != (STATS_WIDTH,):
            raise _corrupt(path, f"'stats.{key}' has shape {list(array.shape)}, expected [{STATS_WIDTH}]")
        if not np.all(np.isfinite(array)):
            raise _corrupt(path, f"'stats.{key}' holds non-finite values (NaN or infinity)")
        if key != "pose_mean" and not np.all(array > 0):
            raise _corrupt(path, f"'stats.{key}' holds values <= 0 (a standard deviation must be > 0)")
        out[key] = array
    return out


def _check_meta(path: Path, header: dict) -> dict:
    meta = header.get("meta", {})
    if not isinstance(meta, dict):
        raise _corrupt(path, f"header field 'meta' is a {type(meta).__name__}, expected a mapping")
    history = meta.get("history", [])
    if not isinstance(history, list) or not all(isinstance(h, dict) for h in history):
        raise _corrupt(path, "header field 'meta.history' must be a list of mappings")
    return meta


def _check_step(path: Path, step) -> int:
    if isinstance(step, (bool, np.bool_)) or not isinstance(step, (int, np.integer)) or int(step) < 0:
        raise _corrupt(path, f"field 'step' is {step!r}, expected an integer >= 0")
    return int(step)


def load_checkpoint(path: str | Path, *, params_template, opt_state_template=None,
                    expect_meta: dict | None = None) -> Checkpoint:
    """Load ``path`` onto the templates (fresh parameters / optimiser state of the same model).

    Args:
      expect_meta: entries of ``meta`` that must be equal (e.g. network name, model settings).

    Raises:
      CheckpointError: see the module docstring for the checks, in order.
    """
    path = Path(path)
    header, payload = read_header(path)
    try:
        body = serialization.msgpack_restore(payload)
    except Exception as error:  # noqa: BLE001 (msgpack raises many unrelated types on garbage)
        raise CheckpointError(f"{path}: corrupt checkpoint payload ({type(error).__name__}: {error})") from None
    if not isinstance(body, dict) or not {"params", "opt_state", "stats", "step"} <= set(body):
        raise CheckpointError(f"{path}: checkpoint payload lacks params / opt_state / stats / step")
    meta = _check_meta(path, header)
    step = _check_step(path, body["step"])
    stats = _check_stats(path, body["stats"])
    for key, value in (expect_meta or {}).items():
        stored = json.loads(json.dumps(meta.get(key)))
        wanted = json.loads(json.dumps(value))
        if stored != wanted:
            raise CheckpointError(f"{path}: checkpoint was written with {key} = {json.dumps(stored)}, this model has "
                                  f"{json.dumps(wanted)}")
    _check_tree(path, "parameters", body["params"], params_template)
    params = serialization.from_state_dict(params_template, body["params"])
    opt_state = None
    if opt_state_template is not None:
        _check_tree(path, "optimiser state", body["opt_state"], opt_state_template)
        opt_state = serialization.from_state_dict(opt_state_template, body["opt_state"])
    return Checkpoint(step, params, opt_state, stats, meta)
