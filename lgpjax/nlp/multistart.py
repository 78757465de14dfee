"""Multi-start: several initialisations of each problem, solved in the same batch.

Start 0 is the problem's own initial path (``init``, or the default straight path).
Start ``k >= 1`` adds a lateral detour to every free stretch of it: between two steps
``a < b`` that carry equalities (or the start ``0`` and the horizon ``T``), the path is
pushed sideways by ``A_k sin(pi (s - a) / (b - a)) n`` with ``n`` the unit normal of the
chord ``x_a -> x_b`` and ``A_k = +-c_k ||x_b - x_a||`` (a seeded random side per stretch,
``c_k`` cycling through 0.3, 0.6, 0.15), so the starts lie in different homotopy classes
around the discs. The bump vanishes at ``a`` and ``b``: waypoint steps keep their point.
Deterministic: the sides come from ``numpy.random.default_rng([k, crc32(problem.id)])``.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from lgpjax.nlp.init_path import initial_path
from lgpjax.nlp.problem import NLPProblem

_AMPLITUDES = (0.3, 0.6, 0.15)


def _constrained_steps(problem: NLPProblem) -> np.ndarray:
    """Sorted step numbers ``1..T`` that carry an equality."""
    steps = set()
    for wp in problem.waypoints:
        steps.update(range(wp.t, wp.last + 1))
    return np.asarray(sorted(steps), dtype=np.int64)


def detour_path(problem: NLPProblem, k: int) -> np.ndarray:
    """``[T, 2]``: start ``k``'s initial path (``k = 0``: the problem's own; see the module docstring)."""
    base = np.asarray(initial_path(problem) if problem.init is None else problem.init, dtype=np.float64)
    if k == 0:
        return base
    rng = np.random.default_rng([k, zlib.crc32(problem.id.encode())])
    amplitude = _AMPLITUDES[(k - 1) % len(_AMPLITUDES)]
    full = np.vstack([np.asarray(problem.x0, np.float64)[None], base])  # steps 0..T
    anchors = np.unique(np.concatenate([[0], _constrained_steps(problem), [problem.T]]))
    out = full.copy()
    for a, b in zip(anchors[:-1], anchors[1:]):
        if b - a < 2:
            continue
        chord = full[b] - full[a]
        length = float(np.hypot(*chord))
        if length < 1e-9:
            continue
        normal = np.array([-chord[1], chord[0]]) / length
        side = 1.0 if rng.random() < 0.5 else -1.0
        s = np.arange(a + 1, b)
        out[s] += (side * amplitude * length * np.sin(np.pi * (s - a) / (b - a)))[:, None] * normal
    return out[1:]


def expand_starts(problems: Sequence[NLPProblem], starts: int) -> tuple[list[NLPProblem], list[int]]:
    """``(expanded, owner)``: each problem repeated ``starts`` times with start ``k``'s path; ``owner[j]`` = its index."""
    if starts == 1:
        return list(problems), list(range(len(problems)))
    expanded, owner = [], []
    for i, p in enumerate(problems):
        for k in range(starts):
            expanded.append(p if k == 0 else replace(p, init=detour_path(p, k)))
            owner.append(i)
    return expanded, owner
