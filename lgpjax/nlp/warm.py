"""Warm starts: a previous solution, shifted in time, as the start of a re-solve.

Dynamic LGP re-optimises the running skeleton every few steps from the elapsed time
``tau``: the new problem starts at ``x_0' = x_tau`` and has ``T' = T - tau`` steps, so
its step ``s`` is the old step ``s + tau``. The warm start is the old trajectory and
the old multipliers read at those steps:

    init'[s - 1] = x_{s + tau},  lambda'_s = lambda_{s + tau}   (s = 1 .. T'),

with the last old value repeated where the new horizon runs past the old one.
"""

from __future__ import annotations

import numpy as np

from lgpjax.errors import LgpjaxError
from lgpjax.nlp.problem import Multipliers, NLPSolution


def _shift_rows(values: np.ndarray, shift: int, length: int) -> np.ndarray:
    """``values[shift : shift + length]``, the last row repeated past the end (``values`` non-empty)."""
    idx = np.minimum(np.arange(shift, shift + length), values.shape[0] - 1)
    return np.asarray(values)[idx]


def shifted_warm_start(solution: NLPSolution, shift: int, horizon: int) -> tuple[np.ndarray, Multipliers | None]:
    """``(init [horizon, 2], multipliers or None)`` for a re-solve ``shift`` steps later.

    Args:
      solution: the previous solution (``trajectory [T + 1, 2]`` including ``x_0``).
      shift: elapsed steps ``tau >= 0`` since that solution's ``x_0``.
      horizon: ``T'`` of the new problem (>= 1).
    """
    if shift < 0 or horizon < 1:
        raise LgpjaxError(f"shifted_warm_start: need shift >= 0 and horizon >= 1, got {shift}, {horizon}")
    traj = np.asarray(solution.trajectory, dtype=np.float64)
    init = _shift_rows(traj, shift + 1, horizon)
    m = solution.multipliers
    if m is None:
        return init, None
    eq = np.asarray(m.equality, np.float64)
    ineq = np.asarray(m.inequality, np.float64)
    if eq.size == 0:
        return init, None
    return init, Multipliers(_shift_rows(eq, shift, horizon), _shift_rows(ineq, shift, horizon))
