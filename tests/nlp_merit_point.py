"""A merit evaluation point shared by the derivative and banded-solve tests: one padded problem
(static, windowed, moving discs; holds; ``x_prev``), a point ``x`` with garbage on the padded
steps, and random multipliers / penalties away from the PHR kink; plus the dense assembly of bands.
"""

from __future__ import annotations

from dataclasses import replace
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

import nlp_reference as ref
from lgpjax.nlp import Bucket, Obstacle, build_batch, to_device
from lgpjax.nlp import derivatives

BUCKET = Bucket(16, 6, 3)
"""12-step problems padded to 16 steps, 6 static slots (5 used), 3 moving slots (2 used). Kept small:
the compile time of the derivatives grows with the number of disc slots."""


@partial(jax.jit, static_argnums=3)
def newton_system(x, mult, p, hessian, exact):
    """Jitted :func:`lgpjax.nlp.derivatives.newton_system` (one compile per bucket and Hessian mode)."""
    return derivatives.newton_system(x, mult, p, hessian, exact)


class MeritPoint:
    """One problem on the device (no batch axis), a point ``x [S, 2]`` and multipliers, plus numpy copies."""

    def __init__(self, seed: int, *, inside: bool = False, bucket: Bucket = BUCKET):
        rng = np.random.default_rng(seed)
        self.problem = ref.random_problem(rng, T=12, n_static=3, n_window=2, n_moving=1, n_moving_window=1,
                                          holds=True, x_prev=True, pid=f"d{seed}", velocity=2.0)
        p = self.problem
        if inside:  # put the path through a disc that is present at every step: an indefinite exact Hessian
            p = self.problem = replace(p, obstacles=p.obstacles + (Obstacle((0.0, 0.0), 0.6),), x0=(-0.9, 0.05),
                                       weights=replace(p.weights, acceleration=0.05))
        T, S = p.T, bucket.steps
        for _ in range(100):
            traj = ref.random_trajectory(rng, p)
            if inside:
                traj[1:] = np.linspace([-0.75, 0.1], [0.75, -0.05], T) + rng.normal(0, 0.02, (T, 2))
            lam_eq = rng.normal(0, 2.0, T)
            mu_eq = rng.uniform(10.0, 500.0, T)
            lam_in = rng.uniform(0.0, 3.0, T)
            mu_in = rng.uniform(10.0, 500.0, T)
            g = ref.inequalities(p, traj)
            if all(abs(v + lam_in[s - 1] / mu_in[s - 1]) > 2e-3 for s, v in g.items()):  # away from the PHR kink
                break
        self.traj, self.lam_eq, self.mu_eq, self.lam_in, self.mu_in = traj, lam_eq, mu_eq, lam_in, mu_in
        batch = to_device(build_batch([p], bucket))
        self.p = jax.tree.map(lambda a: a[0], batch)
        x = np.repeat(traj[-1:], S, axis=0)
        x[:T] = traj[1:]
        x[T:] += rng.normal(0, 1.0, (S - T, 2))  # padded steps: anything
        self.x = jnp.asarray(x)
        pad = lambda a, fill: jnp.asarray(np.concatenate([a, np.full(S - T, fill)]))  # noqa: E731
        self.mult = derivatives.Multipliers(pad(lam_eq, 7.0), pad(mu_eq, 3.0), pad(lam_in, 5.0), pad(mu_in, 9.0))
        self.T, self.S = T, S

    def numpy_merit(self, x_free: np.ndarray) -> float:
        traj = np.vstack([np.asarray(self.problem.x0)[None], x_free])
        return ref.merit(self.problem, traj, self.lam_eq, self.mu_eq, self.lam_in, self.mu_in)

    def system(self, hessian: str, exact: bool = False):
        out = newton_system(self.x, self.mult, self.p, hessian, jnp.asarray(exact))
        return tuple(np.asarray(a) for a in out)


def dense_from_bands(D, L1, L2, n: int) -> np.ndarray:
    """The symmetric ``[2n, 2n]`` matrix of the first ``n`` steps' blocks (``L1[i]`` = block (i, i-1), ``L2[i]`` = (i, i-2))."""
    H = np.zeros((2 * n, 2 * n))
    for i in range(n):
        H[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = D[i]
        for k, L in ((1, L1), (2, L2)):
            if i >= k:
                H[2 * i : 2 * i + 2, 2 * (i - k) : 2 * (i - k) + 2] = L[i]
                H[2 * (i - k) : 2 * (i - k) + 2, 2 * i : 2 * i + 2] = L[i].T
    return H
