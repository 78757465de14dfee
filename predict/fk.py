"""Differentiable forward kinematics of the goal bodies through MuJoCo MJX, one body per window.

The human MJCF (``lgpjax.data.mjcf.human_mjcf``, compiled by ``lgpjax.data.mjx_fk.make_human_fk``)
places every joint at its fixed offset through the model's ``body_pos``; people differ only
there. So one MJX model serves every participant: a *body table* ``body_pos [n_bodies, nbody,
3]`` holds each person's offsets and, per pose, ``mjx.kinematics`` runs on the model with that
pose's row swapped in (``jax.vmap`` over poses and rows). Gradients flow through
``mjx.kinematics`` to the pose (the goal loss of ``predict.losses``), and the same function
gives the goal targets of the training windows (there from the MuJoCo C library, the same model).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from lgpjax.data.mjx_fk import import_mjx, make_human_fk
from lgpjax.data.records import BodyParams
from predict.errors import PredictError

# The two goal-conditioned networks and the body each one's goal is for.
KINDS: tuple[str, ...] = ("hand", "pelvis")
GOAL_BODY: dict[str, str] = {"hand": "rWrist", "pelvis": "pelvis"}

# Fields of the compiled model that must agree between people for the body-table swap to be exact.
_SHARED_FIELDS = ("body_quat", "body_parentid", "jnt_axis", "jnt_pos", "jnt_type", "jnt_bodyid", "jnt_qposadr")


def _compile(offsets: dict[str, float]):
    # BodyParams.height is not used by the MJCF, only the offsets are.
    return make_human_fk(BodyParams(height=0.0, offsets=dict(offsets)), tuple(GOAL_BODY[k] for k in KINDS))


@dataclass(frozen=True, eq=False)
class GoalFK:
    """MJX kinematics of the goal bodies (:data:`KINDS` order: right wrist, pelvis).

    Attributes:
      model: the ``mjx.Model`` of a template body (its ``body_pos`` is replaced per pose).
      host_model: the template ``mujoco.MjModel``.
      qpos_from_columns: ``int [66]``, ``qpos[k] = pose[qpos_from_columns[k]]``.
      body_ids: ``int [len(KINDS)]`` MuJoCo ids of the goal bodies.
    """

    model: object
    host_model: object
    qpos_from_columns: np.ndarray
    body_ids: np.ndarray

    @staticmethod
    def create(template_offsets: dict[str, float] | None = None) -> GoalFK:
        """Compile the template model (any body; default: a 1.75 m body of ``make_body``)."""
        mjx = import_mjx()

        if template_offsets is None:
            from lgpjax.data.human_model import make_body

            template_offsets = make_body(np.random.default_rng(0), 1.75).offsets
        fk = _compile(template_offsets)
        return GoalFK(mjx.put_model(fk.model), fk.model, fk.qpos_from_columns, fk.body_ids)

    def body_row(self, offsets: dict[str, float]) -> np.ndarray:
        """``body_pos [nbody, 3]`` of a person with ``offsets`` (the ``fixed_offsets`` of a recording)."""
        model = _compile(offsets).model
        for field in _SHARED_FIELDS:
            if not np.array_equal(getattr(model, field), getattr(self.host_model, field)):
                raise PredictError(f"human model field {field} differs between bodies; "
                                   "the MJCF structure must not depend on the person")
        return np.asarray(model.body_pos)

    def body_table(self, offsets: list[dict[str, float]] | tuple[dict[str, float], ...]) -> np.ndarray:
        """``[n_bodies, nbody, 3]``: :meth:`body_row` of each person."""
        if not offsets:
            raise PredictError("the body table needs at least one body")
        return np.stack([self.body_row(o) for o in offsets])

    def positions(self, poses: jax.Array, body: jax.Array, body_pos: jax.Array) -> jax.Array:
        """World positions ``[B, len(KINDS), 3]`` of the goal bodies for ``poses [B, 66]`` of table rows ``body [B]``."""
        mjx = import_mjx()

        model = self.model
        data0 = mjx.make_data(model)
        ids = jnp.asarray(self.body_ids)
        qpos = poses[:, jnp.asarray(self.qpos_from_columns)]
        rows = jnp.asarray(body_pos, poses.dtype)[body]

        def one(q, row):
            d = mjx.kinematics(model.replace(body_pos=row), data0.replace(qpos=q))
            return d.xpos[ids]

        return jax.vmap(one)(qpos, rows)

    def positions_host(self, poses: np.ndarray, body_pos_row: np.ndarray) -> np.ndarray:
        """The same positions ``[N, len(KINDS), 3]`` (float64) from the MuJoCo C library (``mj_kinematics``)
        for many poses of one person: no compilation, for building training targets on the host."""
        import mujoco

        model = copy.copy(self.host_model)
        model.body_pos[:] = body_pos_row
        data = mujoco.MjData(model)
        poses = np.asarray(poses, np.float64)[:, self.qpos_from_columns]
        out = np.empty((len(poses), len(self.body_ids), 3))
        for i, q in enumerate(poses):
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            out[i] = data.xpos[self.body_ids]
        return out
