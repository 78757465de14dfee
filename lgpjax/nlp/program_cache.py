"""Traced solver programs kept on disk, so that a new process skips tracing and lowering them.

JAX's persistent compilation cache (:mod:`lgpjax.nlp.compile_cache`) stores the *compiled*
executable, but finds it by a key computed from the lowered program: every new process still
traces the solver's Python code and lowers it to StableHLO before the cache is consulted
(about 3 s per padded shape on this project's 2-core CPU, for a solve of one or two seconds).
:func:`cached_jit` is ``jax.jit`` whose traced program is also kept, as a serialized
:mod:`jax.export` artifact (StableHLO bytecode in a flatbuffer, no pickle), under
``lgpjax.paths.cache_dir() / "programs"``: a later process deserializes it (milliseconds),
and the compiled executable then comes from the compilation cache as before.

A program is found by the SHA-256 of everything that determines it: the function's name, the
source of every module of the ``lgpjax`` package (any code change is a miss), the JAX and jaxlib
versions, the backend and its platform version, the ``jax_enable_x64`` flag, the default matmul
precision and dtype promotion, the static arguments (their ``repr``), and the tree structure,
shapes and dtypes of the array arguments. Programs are kept only on the CPU backend (the GPU
path compiles device-specific kernels that this cache does not cover), for arguments on one
device, and only while the compilation cache is on (``LGPJAX_COMPILE_CACHE``,
``--no-compile-cache``). An unreadable or corrupt file is traced again and rewritten; a program
that cannot be exported falls back to the plain ``jax.jit`` (the same results either way).
Files of an older source are never read again and are not removed (about 200 kB each); the
directory can be deleted at any time.
"""

from __future__ import annotations

import hashlib
import sys
import threading
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp

from lgpjax.backend import on_cpu

FORMAT = 1
"""Bump when the key or the file layout changes: every earlier file is then a miss."""

_BUILD = threading.Lock()  # one thread traces or loads a new program; the others find it in memory
_registered: set[type] = set()
_state = {"warned": False}  # one warning per process for a location that cannot be written


@cache
def source_fingerprint() -> str:
    """SHA-256 of every ``lgpjax`` module's source (relative path and bytes, in path order)."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def programs_dir() -> Path | None:
    """Where the programs are kept: ``cache_dir() / "programs"`` when the compilation cache is on and
    this is a CPU process, else None (no programs kept; also while ``jax_disable_jit`` or the NaN / Inf
    checks are on, which act on the traced program)."""
    from lgpjax.nlp.compile_cache import enable_compile_cache

    if (not on_cpu() or enable_compile_cache() is None or jax.config.jax_disable_jit
            or jax.config.jax_debug_nans or jax.config.jax_debug_infs):
        return None
    from lgpjax.paths import cache_dir

    return cache_dir() / "programs"


def register_types(types: Sequence[type]) -> None:
    """Let :mod:`jax.export` serialize these ``NamedTuple`` pytree types (arguments and results)."""
    from jax import export

    for t in types:
        if t not in _registered:
            export.register_namedtuple_serialization(t, serialized_name=f"{t.__module__}.{t.__qualname__}")
            _registered.add(t)


def _specs(leaves: Sequence[jax.Array]) -> tuple[jax.ShapeDtypeStruct, ...]:
    return tuple(jax.ShapeDtypeStruct(a.shape, a.dtype, weak_type=a.weak_type) for a in leaves)


def program_key(name: str, statics: tuple, treedef: Any, specs: Sequence[jax.ShapeDtypeStruct]) -> str:
    """The SHA-256 (hex) that names one program's file (see the module docstring for what it covers)."""
    import jaxlib

    device = jax.devices()[0]
    parts = (FORMAT, name, source_fingerprint(), jax.__version__, jaxlib.__version__, jax.default_backend(),
             getattr(device.client, "platform_version", ""), device.device_kind, bool(jax.config.jax_enable_x64),
             str(jax.config.jax_default_matmul_precision), str(jax.config.jax_numpy_dtype_promotion),
             repr(statics), str(treedef), [(tuple(s.shape), str(s.dtype), bool(s.weak_type)) for s in specs])
    return hashlib.sha256(repr(parts).encode()).hexdigest()


class CachedJit:
    """``jax.jit(fun, static_argnums=...)`` whose traced programs are kept on disk (module docstring).

    Calls take the same arguments as ``fun``; array arguments may be pytrees of ``NamedTuple``
    types registered with :func:`register_types`. One program per distinct static arguments and
    argument shapes, as ``jax.jit``; :meth:`_cache_size` counts them (for no-recompile checks).
    ``lower`` is the plain jitted function's.
    """

    def __init__(self, fun: Callable, static_argnums: Sequence[int] = ()):
        self.fun = fun
        self.static_argnums = tuple(sorted(static_argnums))
        self.jitted = jax.jit(fun, static_argnums=self.static_argnums)
        self.lower = self.jitted.lower
        self.name = f"{fun.__module__}.{fun.__qualname__}"
        self._programs: dict[tuple, Callable] = {}
        self.__doc__ = fun.__doc__
        self.__wrapped__ = fun

    def _cache_size(self) -> int:
        return len(self._programs)

    def __call__(self, *args):
        directory = programs_dir()
        statics = tuple(args[i] for i in self.static_argnums)
        dynamic = tuple(a for i, a in enumerate(args) if i not in self.static_argnums)
        leaves, treedef = jax.tree.flatten(dynamic)
        leaves = [jnp.asarray(a) for a in leaves]
        if directory is not None and any(len(a.sharding.device_set) > 1 for a in leaves):
            directory = None  # split over several devices: the plain jit (a program is kept for one device)
        specs = _specs(leaves)
        memo = (statics, treedef, specs, bool(jax.config.jax_enable_x64), directory)
        program = self._programs.get(memo)
        if program is None:
            with _BUILD:
                program = self._programs.get(memo)
                if program is None:
                    program = self._programs[memo] = self._load(directory, statics, treedef, specs)
        return program(*jax.tree.unflatten(treedef, leaves))

    def _plain(self, statics: tuple) -> Callable:
        return lambda *dynamic: self.jitted(*_with_statics(dynamic, self.static_argnums, statics))

    def _load(self, directory: Path | None, statics: tuple, treedef: Any, specs) -> Callable:
        """The program from its file, else traced, exported and written; the plain jit when none are kept
        (``directory`` None) or it cannot be exported."""
        from jax import export

        if directory is None:
            return self._plain(statics)
        path = directory / f"{self.fun.__name__}-{program_key(self.name, statics, treedef, specs)}.jaxexport"
        try:
            exported = export.deserialize(bytearray(path.read_bytes()))
        except Exception:  # noqa: BLE001 - a missing, unreadable or corrupt file: traced again and (re)written
            exported = None
        if exported is None:
            def bound(*dynamic):
                return self.fun(*_with_statics(dynamic, self.static_argnums, statics))

            bound.__name__, bound.__qualname__ = self.fun.__name__, self.fun.__qualname__  # in JAX's logs and profiles
            try:
                exported = export.export(jax.jit(bound))(*jax.tree.unflatten(treedef, specs))
                data = exported.serialize()
            except Exception as error:  # noqa: BLE001 - not exportable: the plain jit
                print(f"lgpjax: note: {self.name} is not kept on disk ({type(error).__name__}: "
                      f"{str(error).splitlines()[0] if str(error) else ''})", file=sys.stderr)
                return self._plain(statics)
            _write(path, data)
        return jax.jit(exported.call)


def _with_statics(dynamic: Sequence, static_argnums: Sequence[int], statics: Sequence) -> list:
    """The full argument list: ``statics`` at ``static_argnums``, the ``dynamic`` ones in the other places."""
    args: list = []
    it_dyn, it_st = iter(dynamic), iter(statics)
    for i in range(len(dynamic) + len(statics)):
        args.append(next(it_st) if i in static_argnums else next(it_dyn))
    return args


def _write(path: Path, data: bytes | bytearray) -> None:
    """Write a program file atomically; a location that cannot be written only costs the next process a trace."""
    from lgpjax.fileio import OutputPathError, atomic_write_bytes

    try:
        atomic_write_bytes(path, bytes(data))
    except OutputPathError as error:
        if not _state["warned"]:
            _state["warned"] = True
            print(f"lgpjax: warning: traced programs not kept: {error}", file=sys.stderr)


def cached_jit(*, static_argnums: Sequence[int] = ()) -> Callable[[Callable], CachedJit]:
    """Decorator: :class:`CachedJit` of the function with these static argument positions."""
    return lambda fun: CachedJit(fun, static_argnums)

