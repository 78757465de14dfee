"""Batched forward kinematics of the MoGaze human with ``mujoco.mjx``.

``make_human_fk(body)`` compiles the MJCF of :func:`lgpjax.data.mjcf.human_mjcf`
and puts it on the device (``mjx.put_model``); :func:`human_positions` runs
``mjx.kinematics`` under ``jax.vmap`` and ``jax.jit`` on ``[N, 66]`` rows and
returns world positions of the tracked bodies (wrists, pelvis, head).

Precision: the result has the precision JAX runs at. Call inside
``with jax.enable_x64(True):`` for float64 (agreement with the numpy FK to
~1e-12 m); in float32 the error is ~1e-6 m per metre of chain.
The model is a traced argument, so people with different bodies share one
compilation per batch size.

Every use of ``mujoco.mjx`` in the project goes through :func:`import_mjx`, which keeps what
the import prints off stdout (commands whose stdout is JSON stay parseable).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgpjax.data.errors import DataError
from lgpjax.data.format import HUMAN_COLUMNS
from lgpjax.data.mjcf import human_mjcf
from lgpjax.data.records import BodyParams

TRACKED_BODIES: tuple[str, ...] = ("pelvis", "head", "lWrist", "rWrist")


def import_mjx():
    """The ``mujoco.mjx`` module, imported with what it prints to stdout captured.

    MuJoCo 4.1's ``mujoco.mjx`` prints ``Failed to import warp: ...`` (its optional Warp backend)
    to stdout when imported; that would corrupt the JSON a command prints. The captured text goes
    to the ``lgpjax`` logger at debug level.
    """
    import sys

    module = sys.modules.get("mujoco.mjx")
    if module is not None:
        return module
    import contextlib
    import io
    import logging

    captured = io.StringIO()
    with contextlib.redirect_stdout(captured):
        from mujoco import mjx
    if captured.getvalue().strip():
        logging.getLogger("lgpjax").debug("import of mujoco.mjx printed: %s", captured.getvalue().strip())
    return mjx


@dataclass(frozen=True)
class HumanFK:
    """A compiled human model for batched FK.

    Attributes:
      model: the MuJoCo ``MjModel`` (host).
      qpos_from_columns: ``int [66]``; ``qpos[k] = row[qpos_from_columns[k]]``.
      body_ids: ``int [len(bodies)]`` MuJoCo body ids of ``bodies``.
      bodies: names of the returned bodies.
    """

    model: object
    qpos_from_columns: np.ndarray
    body_ids: np.ndarray
    bodies: tuple[str, ...]


def make_human_fk(body: BodyParams, bodies: tuple[str, ...] = TRACKED_BODIES) -> HumanFK:
    """Compile ``body``'s human MJCF; checks that every ``HUMAN_COLUMNS`` name is a 1-DoF joint of the model."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(human_mjcf(body))
    if model.nq != len(HUMAN_COLUMNS):
        raise DataError(f"human MJCF has nq={model.nq}, expected {len(HUMAN_COLUMNS)}")
    qpos_from_columns = np.empty(model.nq, dtype=np.int64)
    for col, name in enumerate(HUMAN_COLUMNS):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise DataError(f"human MJCF lacks joint {name!r}")
        qpos_from_columns[model.jnt_qposadr[jid]] = col
    ids = []
    for b in bodies:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b)
        if bid < 0:
            raise DataError(f"human MJCF has no body {b!r}")
        ids.append(bid)
    return HumanFK(model, qpos_from_columns, np.asarray(ids, dtype=np.int64), tuple(bodies))


def _kinematics_positions(mx, qpos, body_ids):
    """``[N, nq] -> [N, len(body_ids), 3]`` world body positions (vmapped ``mjx.kinematics``)."""
    import jax

    mjx = import_mjx()
    data0 = mjx.make_data(mx)

    def one(q):
        d = mjx.kinematics(mx, data0.replace(qpos=q))
        return d.xpos[body_ids]

    return jax.vmap(one)(qpos)


_JITTED = {}


def human_positions(fk: HumanFK, human_rows: np.ndarray) -> dict[str, np.ndarray]:
    """World positions ``body -> [N, 3]`` of ``fk.bodies`` for joint rows ``[N, 66]`` (HUMAN_COLUMNS order).

    Runs ``jit(vmap(mjx.kinematics))``; one compilation per (N, precision).
    """
    import jax
    import jax.numpy as jnp

    mjx = import_mjx()

    rows = np.asarray(human_rows)
    if rows.ndim != 2 or rows.shape[1] != len(HUMAN_COLUMNS):
        raise DataError(f"human rows have shape {rows.shape}, expected [N, {len(HUMAN_COLUMNS)}]")
    dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
    mx = mjx.put_model(fk.model)
    if "fn" not in _JITTED:
        _JITTED["fn"] = jax.jit(_kinematics_positions)
    qpos = jnp.asarray(rows[:, fk.qpos_from_columns], dtype=dtype)
    with jax.named_scope("mjx_human_fk"):
        out = np.asarray(_JITTED["fn"](mx, qpos, jnp.asarray(fk.body_ids)))
    return {b: out[:, i, :] for i, b in enumerate(fk.bodies)}
