"""The kind of machine that backend-dependent defaults are chosen for.

Several defaults of the solver and the planner were measured on two kinds of machine, this
project's CPUs and NVIDIA GPUs, and differ between them: lanes in chunks or one wide batch,
the line search, the disc passes' unrolling, the linear solver, the planner's call width, the
traced-program cache. Every such choice asks :func:`on_cpu`: a backend that is not the CPU
(a GPU, or a TPU, which was never measured) takes the accelerator's choices, so the planner
and the solver never disagree about which machine they run on. Only the Pallas kernel of the
banded solve asks :func:`on_gpu` too: it is written for GPUs.
"""

from __future__ import annotations

import jax


def on_cpu() -> bool:
    """True when JAX's default backend is the CPU."""
    return jax.default_backend() == "cpu"


def on_gpu() -> bool:
    """True when JAX's default backend is a GPU (CUDA or ROCm)."""
    return jax.default_backend() == "gpu"
