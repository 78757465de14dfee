"""Multi-start: several initialisations of each problem, solved in the same batch.

Start 0 is the problem's own initial path (``init``, or the default straight path).
Start ``k >= 1`` adds a lateral detour to every free stretch of it: between two steps
``a < b`` that carry equalities (or the start ``0`` and the horizon ``T``), the path is
pushed sideways by ``A_k sin(pi (s - a) / (b - a)) n`` with ``n`` the unit normal of the
chord ``x_a -> x_b`` and ``A_k = +-c_k ||x_b - x_a||`` (a seeded random side per stretch,
``c_k`` cycling through 0.3, 0.6, 0.15), so the starts lie in different homotopy classes
around the discs. The bump vanishes at ``a`` and ``b``: waypoint steps keep their point.
Deterministic: the sides come from ``numpy.random.default_rng([k, crc32(problem.id)])``.

Homotopy starts (:func:`homotopy_paths`, ``SolverOptions.homotopy``): where a free stretch of
the initial path threads a gap, passing static discs (discs without motion, in their window
or not) on both sides of its chord closer than ``reach + HOMOTOPY_BAND``
(``reach = r + rho + margin``), the straight path leaves the solver in the basin it starts in, often a narrow gap between two discs where the isometric
potential charges every step. Two more starts then go round all those discs of each such
stretch on the left and on the right of its chord ``x_a -> x_b``: the path is pushed
sideways by ``A sin(pi (s - a) / (b - a)) n`` with ``A`` the smallest offset that clears every
such disc on that side by ``HOMOTOPY_BAND`` at its position along the chord (a disc at
fraction ``u`` of the chord, lateral offset ``c`` and reach ``R`` needs
``A sin(pi u) >= c + R + band`` on the left). A moving disc that a straight stretch meets (closer
than ``reach + HOMOTOPY_BAND`` at the same step) makes two classes alone, passing it on either side
(in space-time: ahead of it or behind it); it is cleared as a static disc at its centre of closest
approach. (Without it, a problem whose straight path walks into a crossing human squeezed past in
front of it at 2.3x the cost of IPOPT's path behind it.) A problem whose stretches thread no gap
and meet no moving disc gets no extra start.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from lgpjax.nlp.init_path import initial_path
from lgpjax.nlp.problem import NLPProblem

_AMPLITUDES = (0.3, 0.6, 0.15)

HOMOTOPY_BAND = 0.15
"""Clearance band (m) beyond a disc's reach within which a straight stretch counts as passing it,
and the clearance a homotopy start keeps from it (about the length over which the isometric
potential ``exp(-alpha d)`` falls by e at ``alpha = 7``)."""

_MIN_SINE = 0.2  # discs within the first / last tenth of a stretch are cleared as if at sin = 0.2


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
    out = full.copy()
    for a, b, length, _, normal in _free_stretches(problem, full):
        side = 1.0 if rng.random() < 0.5 else -1.0
        s = np.arange(a + 1, b)
        out[s] += (side * amplitude * length * np.sin(np.pi * (s - a) / (b - a)))[:, None] * normal
    return out[1:]


def _free_stretches(problem: NLPProblem, full: np.ndarray):
    """``(a, b, length, along, normal)`` of every stretch ``a < b`` between consecutive constrained
    steps of ``full`` (steps ``0..T``) with a free step inside and a chord longer than 1e-9 m:
    ``length = |x_b - x_a|``, ``along`` its unit vector, ``normal`` that turned by +90 degrees."""
    anchors = np.unique(np.concatenate([[0], _constrained_steps(problem), [problem.T]]))
    for a, b in zip(anchors[:-1], anchors[1:]):
        if b - a < 2:
            continue
        chord = full[b] - full[a]
        length = float(np.hypot(*chord))
        if length < 1e-9:
            continue
        along = chord / length
        yield int(a), int(b), length, along, np.array([-along[1], along[0]])


def _moving_crossings(problem: NLPProblem, full: np.ndarray, a: int, b: int, along: np.ndarray,
                      normal: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(u, c, reach)`` of every moving disc that the stretch ``a -> b`` of the path ``full`` (steps
    ``0..T``) passes closer than ``reach + HOMOTOPY_BAND`` at some free step ``a < s < b`` inside the
    disc's window, the disc's ends at ``a`` and ``b`` clear of the path's: the disc at its step of
    closest approach ``s*`` taken as a static one (chord fraction ``u`` of its centre at ``s*``,
    lateral offset ``c``)."""
    us, cs, rs = [], [], []
    steps = np.arange(a + 1, b)
    for o in problem.obstacles:
        if o.centers is None:
            continue
        lo, hi = (0, problem.T) if o.window is None else o.window
        s = steps[(steps >= lo) & (steps <= hi)]
        if s.size == 0:
            continue
        centers = np.asarray(o.centers, np.float64)
        reach = o.radius + problem.robot_radius + problem.margin
        clear = reach + HOMOTOPY_BAND
        gap = np.hypot(*(full[s] - centers[s]).T)
        k = int(np.argmin(gap))
        ends_free = (np.hypot(*(centers[a] - full[a])) > clear) and (np.hypot(*(centers[b] - full[b])) > clear)
        if gap[k] < clear and ends_free:
            rel = centers[s[k]] - full[a]
            us.append(float(rel @ along) / length)
            cs.append(float(rel @ normal))
            rs.append(reach)
    return np.asarray(us, np.float64), np.asarray(cs, np.float64), np.asarray(rs, np.float64)


def homotopy_paths(problem: NLPProblem) -> list[np.ndarray]:
    """The homotopy starts of ``problem`` (module docstring): ``[]`` when no free stretch of its
    initial path threads a gap between static discs or meets a moving disc, else the two paths
    ``[T, 2]`` going round the discs of each such stretch on the left and on the right.

    A moving disc that the straight stretch meets (closer than its reach plus the band at the same
    step) splits the paths into two classes alone, passing it on either side (in space-time: before
    or after it); it enters the amplitudes as a static disc at its centre of closest approach."""
    base = np.asarray(initial_path(problem) if problem.init is None else problem.init, dtype=np.float64)
    static = [o for o in problem.obstacles if o.centers is None]
    if not problem.obstacles:
        return []
    centers = np.array([o.center for o in static], dtype=np.float64).reshape(-1, 2)
    reach = np.array([o.radius for o in static], dtype=np.float64) + problem.robot_radius + problem.margin
    windows = np.array([(0, problem.T) if o.window is None else o.window for o in static], dtype=np.int64).reshape(-1, 2)
    full = np.vstack([np.asarray(problem.x0, np.float64)[None], base])  # steps 0..T
    bumps = []  # (a, b, normal, left amplitude, right amplitude)
    for a, b, length, along_unit, normal in _free_stretches(problem, full):
        rel = centers - full[a]
        u = rel @ along_unit / length  # fraction along the chord
        c = rel @ normal  # lateral offset, > 0 on the left
        present = (windows[:, 0] <= b) & (windows[:, 1] >= a)
        clear = reach + HOMOTOPY_BAND
        ends_free = (np.hypot(*(centers - full[a]).T) > clear) & (np.hypot(*(centers - full[b]).T) > clear)
        near = present & ends_free & (u > 0.0) & (u < 1.0) & (np.abs(c) < clear)
        mu, mc, mr = _moving_crossings(problem, full, a, b, along_unit, normal, length)
        if not (np.any(near & (c > 0)) and np.any(near & (c <= 0))) and mu.size == 0:
            continue  # no gap (discs, if any, on one side only) and no moving disc met
        u, c, r = np.concatenate([u[near], mu]), np.concatenate([c[near], mc]), np.concatenate([reach[near], mr])
        sine = np.maximum(np.sin(np.pi * np.clip(u, 0.0, 1.0)), _MIN_SINE)
        left = float(np.max((c + r + HOMOTOPY_BAND) / sine))
        right = float(np.min((c - r - HOMOTOPY_BAND) / sine))
        bumps.append((a, b, normal, max(left, 0.0), min(right, 0.0)))
    if not bumps:
        return []
    paths = []
    for side in (3, 4):
        out = full.copy()
        for a, b, normal, *amplitudes in bumps:
            s = np.arange(a + 1, b)
            out[s] += (amplitudes[side - 3] * np.sin(np.pi * (s - a) / (b - a)))[:, None] * normal
        paths.append(out[1:])
    return paths


def expand_starts(problems: Sequence[NLPProblem], starts: int,
                  homotopy: bool = False) -> tuple[list[NLPProblem], list[int]]:
    """``(expanded, owner)``: each problem repeated ``starts`` times with start ``k``'s path, and with
    ``homotopy`` followed by its :func:`homotopy_paths`; ``owner[j]`` = the index of its problem."""
    if starts == 1 and not homotopy:
        return list(problems), list(range(len(problems)))
    expanded, owner = [], []
    for i, p in enumerate(problems):
        for k in range(starts):
            expanded.append(p if k == 0 else replace(p, init=detour_path(p, k)))
            owner.append(i)
        if homotopy:
            for path in homotopy_paths(p):
                expanded.append(replace(p, init=path))
                owner.append(i)
    return expanded, owner
