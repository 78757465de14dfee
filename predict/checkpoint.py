"""Checkpoints of the motion networks: flax msgpack with a checked header, written atomically.

File layout::

    LGPJAX-PREDICT-CHECKPOINT\\n
    {"format": ..., "version": 1, "payload_bytes": n, "sha256": "...", "meta": {...}}\\n
    <n bytes: flax.serialization.msgpack_serialize({"params", "opt_state", "stats", "step"})>

``meta`` holds what must agree for a checkpoint to be loaded into a model: the network's name
and the settings that decide parameter shapes and input meaning (model and window settings).
Loading checks, in order: the magic line, the header, the payload length and SHA-256 (a
truncated or altered file), the msgpack decoding, ``meta`` against the expected values, and the
tree of parameter / optimiser arrays leaf by leaf (names and shapes) against freshly initialised
ones. Each failure is a :class:`predict.errors.CheckpointError` naming the file and what
differs. No pickle anywhere.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from flax import serialization
from flax.traverse_util import flatten_dict

from predict.errors import CheckpointError

MAGIC = b"LGPJAX-PREDICT-CHECKPOINT\n"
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
    """Write a checkpoint atomically (temporary file in the same directory, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = serialization.msgpack_serialize({
        "params": serialization.to_state_dict(_host(params)),
        "opt_state": serialization.to_state_dict(_host(opt_state)),
        "stats": {k: np.asarray(v) for k, v in stats.items()},
        "step": int(step),
    })
    header = {"format": FORMAT, "version": VERSION, "payload_bytes": len(payload),
              "sha256": hashlib.sha256(payload).hexdigest(), "meta": meta}
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(MAGIC)
            f.write(json.dumps(header, sort_keys=True).encode() + b"\n")
            f.write(payload)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_header(path: str | Path) -> tuple[dict, bytes]:
    """``(header, payload)`` of a checkpoint file, with the integrity checks of the module docstring."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    data = path.read_bytes()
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


def _leaves(tree) -> dict[str, tuple]:
    flat = flatten_dict(tree, sep="/") if isinstance(tree, dict) and tree else {}
    return {k: tuple(np.shape(v)) for k, v in flat.items()}


def _check_tree(path: Path, what: str, stored, template) -> None:
    want = _leaves(serialization.to_state_dict(_host(template)))
    have = _leaves(stored)
    missing = sorted(set(want) - set(have))
    extra = sorted(set(have) - set(want))
    if missing or extra:
        raise CheckpointError(
            f"{path}: {what} do not match the model: missing {missing[:3]}{' ...' if len(missing) > 3 else ''}, "
            f"unexpected {extra[:3]}{' ...' if len(extra) > 3 else ''}")
    for key in sorted(want):
        if want[key] != have[key]:
            raise CheckpointError(f"{path}: {what} '{key}' has shape {list(have[key])}, the model expects "
                                  f"{list(want[key])}")


def load_checkpoint(path: str | Path, *, params_template, opt_state_template=None,
                    expect_meta: dict | None = None) -> Checkpoint:
    """Load ``path`` onto the templates (fresh parameters / optimiser state of the same model).

    Args:
      expect_meta: entries of ``meta`` that must be equal (e.g. network name, model settings).
    """
    path = Path(path)
    header, payload = read_header(path)
    try:
        body = serialization.msgpack_restore(payload)
    except Exception as error:  # noqa: BLE001 (msgpack raises many unrelated types on garbage)
        raise CheckpointError(f"{path}: corrupt checkpoint payload ({type(error).__name__}: {error})") from None
    if not isinstance(body, dict) or not {"params", "opt_state", "stats", "step"} <= set(body):
        raise CheckpointError(f"{path}: checkpoint payload lacks params / opt_state / stats / step")
    meta = header.get("meta", {})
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
    stats = {k: np.asarray(v) for k, v in body["stats"].items()}
    return Checkpoint(int(body["step"]), params, opt_state, stats, meta)
