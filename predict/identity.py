"""What a predictor's working directory was trained on, so that one directory holds one model.

``lgpjax predict train`` writes ``<workdir>/train_identity.json`` before it writes any model file::

    {"format": "lgpjax-predict-identity", "version": 1, "id": "<16 hex>",
     "data": {"fingerprint": "<sha256>", "dir": "..."}, "settings": {...}, "code_version": "..."}

``settings`` are the settings that decide what training produces (``windows``, ``model``,
``loss``, ``train``, ``policy`` of :class:`predict.config.PredictConfig`; not the run's name, its
directories or the rollout heuristics, which are read at prediction time), ``data.fingerprint``
is :func:`lgpjax.data.loader.dataset_fingerprint` of the training data. ``id`` is the first 16 hex
digits of the SHA-256 of the canonical JSON of ``{"data": fingerprint, "settings": settings}``; the
data's path and the code version are recorded but not part of it (a copied dataset is the same data).

Every checkpoint and ``policy.json`` of the directory carry that ``id``. Training on other data
or with other settings in a directory that holds a model is refused, naming what differs
(:func:`check_training_identity`); ``--restart`` replaces the whole model instead. Loading a
network whose ``id`` is not the directory's is refused too, so a model is never mixed from two runs.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from predict.config import PredictConfig
from predict.errors import PredictError

IDENTITY_FILE = "train_identity.json"
FORMAT = "lgpjax-predict-identity"
VERSION = 1
TRAINING_SETTINGS = ("windows", "model", "loss", "train", "policy")
"""The sections of :class:`PredictConfig` that decide the trained model."""
MODEL_FILES = ("policy.json", "hand_goal.ckpt", "hand_nogoal.ckpt", "pelvis_goal.ckpt", "pelvis_nogoal.ckpt")
"""Files of a trained model in a working directory."""


def training_identity(config: PredictConfig, data_dir: str | Path) -> dict:
    """The identity document of training ``config`` on the dataset in ``data_dir`` (see the module docstring)."""
    from lgpjax import __version__
    from lgpjax.data.loader import dataset_fingerprint

    settings = {k: v for k, v in config.to_json().items() if k in TRAINING_SETTINGS}
    fingerprint = dataset_fingerprint(data_dir)
    key = json.dumps({"data": fingerprint, "settings": settings}, sort_keys=True, separators=(",", ":"))
    return {"format": FORMAT, "version": VERSION, "id": hashlib.sha256(key.encode()).hexdigest()[:16],
            "data": {"fingerprint": fingerprint, "dir": str(Path(data_dir).resolve())},
            "settings": settings, "code_version": __version__}


def read_identity(workdir: str | Path) -> dict | None:
    """The identity document of ``workdir``, None when it has none.

    Raises:
      PredictError: the file exists but is not an identity document (the message names it).
    """
    path = Path(workdir) / IDENTITY_FILE
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise PredictError(f"{path}: unreadable training identity ({error}); retrain with "
                           "`lgpjax predict train --restart`") from None
    if (not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("id"), str)
            or not isinstance(doc.get("settings"), dict) or not isinstance(doc.get("data"), dict)):
        raise PredictError(f"{path}: not a training identity ({FORMAT} with id, data and settings); retrain "
                           "with `lgpjax predict train --restart`")
    return doc


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    """``'train.steps: 4 -> 8'`` for every leaf setting that differs between the two mappings."""
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out.extend(_differences(a, b, f"{prefix}{key}."))
        elif a != b:
            out.append(f"{prefix}{key}: {json.dumps(a)} -> {json.dumps(b)}")
    return out


def check_training_identity(workdir: Path, identity: dict, *, restart: bool, all_networks: bool) -> None:
    """Refuse to train ``identity`` into ``workdir`` when it holds a model of another identity.

    Allowed: a directory without model files; one whose identity equals ``identity`` (resuming);
    and, with ``restart`` and every network retrained, any directory (the whole model is replaced).

    Raises:
      PredictError: naming the directory, what differs (data fingerprint and directory, each
        changed setting) and how to proceed.
    """
    if restart and all_networks:
        return
    old = read_identity(workdir)
    present = [name for name in MODEL_FILES if (workdir / name).exists()]
    if old is not None and old["id"] == identity["id"]:
        return
    if old is None and not present:
        return
    if old is None:
        what = f"holds a model ({', '.join(present)}) without a record of its training data and settings"
    else:
        changes = []
        if old["data"].get("fingerprint") != identity["data"]["fingerprint"]:
            changes.append(f"data {old['data'].get('dir')} (fingerprint {str(old['data'].get('fingerprint'))[:12]}) "
                           f"-> {identity['data']['dir']} (fingerprint {identity['data']['fingerprint'][:12]})")
        changes.extend(_differences(old["settings"], identity["settings"]))
        what = f"holds a model trained on other data or settings ({'; '.join(changes) or 'identity ' + old['id']})"
    how = ("retrain every network (--restart without --network)" if restart
           else "use another --workdir, or --restart to replace the whole model")
    raise PredictError(f"--workdir {workdir}: {what}; training here would mix two models: {how}")


def check_model_file(path: Path, stored: object, identity: dict | None) -> None:
    """Refuse a model file (checkpoint, ``policy.json``) whose recorded identity ``stored`` is not
    the working directory's ``identity`` (None: a directory without an identity file, nothing to check).

    Raises:
      PredictError: naming the file and both identities.
    """
    if identity is None or stored == identity["id"]:
        return
    raise PredictError(f"{path}: belongs to another training run (identity {json.dumps(stored)}) than "
                       f"{Path(path).parent / IDENTITY_FILE} ({identity['id']}): a mixed model; retrain with "
                       "`lgpjax predict train --restart`")


__all__ = ["IDENTITY_FILE", "MODEL_FILES", "check_model_file", "check_training_identity", "read_identity",
           "training_identity"]
