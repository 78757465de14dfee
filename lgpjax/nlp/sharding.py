"""Spreading a batch of NLPs over several devices with JAX's own sharding (``jax.sharding``).

The solver's work is independent per problem (the batch-level loop conditions are
reductions over the batch), so the batch axis is split over a one-axis device mesh
(``"batch"``) and ``jit`` partitions every vmapped computation across the devices, with the
few batch-wide reductions (``any running?``) as cross-device all-reduces. On one host
this uses all GPUs (or, with ``XLA_FLAGS=--xla_force_host_platform_device_count=K``, K CPU
devices); across hosts, start every process with ``jax.distributed.initialize()`` and pass
``jax.devices()`` (all hosts' devices) to :func:`batch_mesh`.

Sharded results equal unsharded ones up to floating-point rounding (XLA may compile the
per-device shards with other instruction orders).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lgpjax.errors import ConfigError

AXIS = "batch"


def batch_mesh(devices: int | Sequence | None = None):
    """A one-axis mesh named ``"batch"`` over ``devices`` (an int: the first that many of
    ``jax.devices()``; None: all of them)."""
    import jax
    from jax.sharding import Mesh

    available = jax.devices()
    if devices is None:
        chosen = available
    elif isinstance(devices, int):
        if not 1 <= devices <= len(available):
            raise ConfigError(f"devices={devices}: this process sees {len(available)} device(s): {available}")
        chosen = available[:devices]
    else:
        chosen = list(devices)
        if not chosen:
            raise ConfigError("devices: an empty list of devices")
    return Mesh(np.asarray(chosen), (AXIS,))


def shard(tree, mesh):
    """Place every leaf of ``tree`` (leading axis = batch) split along the batch over ``mesh``."""
    import jax
    from jax.sharding import NamedSharding, PartitionSpec

    sharding = NamedSharding(mesh, PartitionSpec(AXIS))
    return jax.tree.map(lambda a: jax.device_put(a, sharding), tree)


def padded_width(n: int, mesh=None) -> int:
    """The batch width for ``n`` problems: a power of two (times the device count with a mesh)."""
    from lgpjax.nlp.batch import pow2_at_least

    d = 1 if mesh is None else int(mesh.devices.size)
    return d * pow2_at_least(-(-n // d))


WIDTH_STEP = 8
"""Batch widths above this are rounded up to a multiple of it (below, to a power of two): a batch of
64 problems and 26 homotopy starts runs 96 lanes, not 128 (a padding lane costs a full lane)."""


def batch_width(n: int, mesh=None) -> int:
    """The first width of a solve of ``n`` problems: a power of two up to :data:`WIDTH_STEP`, above it
    the next multiple of :data:`WIDTH_STEP` (per device, times the device count with a mesh)."""
    d = 1 if mesh is None else int(mesh.devices.size)
    per = -(-n // d)
    if per <= WIDTH_STEP:
        return padded_width(n, mesh)
    return d * WIDTH_STEP * -(-per // WIDTH_STEP)


def sorted_width(n: int) -> int:
    """The width of a CPU sorted solve (:func:`lgpjax.nlp.solver.solve` on CPUs) of ``n`` problems: the
    smallest power of two from 8 holding them. Padding lanes start finished and their lane chunks are
    skipped, but the per-step masks still run over every lane (measured on 2 CPU cores: 64 NLPs in 128
    lanes cost 1.29x their cost in 64); powers of two keep that under 2x and the widths of a run few."""
    return max(8, padded_width(n))
