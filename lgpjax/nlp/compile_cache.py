"""JAX's persistent compilation cache under the project's cache directory (on by default).

A second process that solves the same shapes loads the compiled solver from disk instead
of compiling it again. :func:`enable_compile_cache` is called by the solver's entry points
(:func:`lgpjax.nlp.solver.solve_problems`, :func:`lgpjax.nlp.ranking.ranking_costs`, the
CLI); it points JAX at ``lgpjax.paths.cache_dir() / "xla"`` unless

* the environment variable ``LGPJAX_COMPILE_CACHE`` is ``0`` / ``false`` / ``off`` (or
  the CLI flag ``--no-compile-cache`` is given): the cache stays off;
* the user already configured ``jax_compilation_cache_dir``: that choice is kept;
* the directory cannot be created or written: a one-line warning, and the cache stays off.

Every compilation taking at least ``MIN_COMPILE_SECONDS`` is stored.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ENV = "LGPJAX_COMPILE_CACHE"
MIN_COMPILE_SECONDS = 0.2
_state: dict[str, object] = {"done": False, "path": None}


def cache_disabled_by_env() -> bool:
    """True when ``LGPJAX_COMPILE_CACHE`` turns the cache off."""
    from lgpjax.paths import switched_off

    return switched_off(ENV)


def enable_compile_cache(*, disabled: bool = False) -> Path | None:
    """Turn on the persistent cache once per process; returns its directory (None when off)."""
    if _state["done"]:
        return _state["path"]  # type: ignore[return-value]
    _state["done"] = True
    if disabled or cache_disabled_by_env():
        return None
    import jax

    if jax.config.jax_compilation_cache_dir:
        _state["path"] = Path(jax.config.jax_compilation_cache_dir)
        return _state["path"]  # type: ignore[return-value]
    from lgpjax.paths import cache_dir

    path = cache_dir() / "xla"
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as error:
        print(f"lgpjax: warning: compilation cache off: cannot write {path} ({error.strerror})", file=sys.stderr)
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    _state["path"] = path
    return path
