"""Where the data lives: a given directory, ``LGPJAX_DATA_DIR``, or the default dataset in the cache.

Resolution order of :func:`resolve_data_dir`:

1. an explicit directory (``--data-dir DIR`` or the positional ``DIR`` of the CLI): used as
   is, real MoGaze or generated; it must exist;
2. the environment variable ``LGPJAX_DATA_DIR``: same;
3. the default synthetic dataset ``lgpjax.paths.cache_dir() / "mogaze_synth_v<V>_seed<seed>"``,
   generated on first use; ``V`` is ``lgpjax.data.synth.generator.GENERATOR_VERSION``, so a
   dataset written by an older generator is never reused (it stays where it is; remove it
   to free the space).

An unusable cache location (``LGPJAX_CACHE`` pointing at a file, a read-only directory,
``/proc``) is a :class:`DataError` naming the path and what to do, raised before any work.

Generation is atomic: the files are written into a hidden temporary sibling directory that
is renamed into place only once complete (with its manifest), so an interrupted run never
leaves a directory that looks like a dataset. Two processes generating at once both finish;
the second rename loses and its copy is removed.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from lgpjax.data.errors import DataError

DATA_DIR_ENV = "LGPJAX_DATA_DIR"
DEFAULT_SEED = 0


def default_dataset_dir(seed: int = DEFAULT_SEED) -> Path:
    """``cache_dir() / "mogaze_synth_v<GENERATOR_VERSION>_seed<seed>"`` (not created)."""
    from lgpjax.data.synth.generator import GENERATOR_VERSION
    from lgpjax.fileio import check_seed
    from lgpjax.paths import cache_dir

    seed = check_seed(seed)
    return cache_dir() / f"mogaze_synth_v{GENERATOR_VERSION}_seed{seed}"


def _check_cache_location(path: Path) -> None:
    """Refuse, before generating, a cache location that cannot hold the dataset."""
    from lgpjax.fileio import OutputPathError, check_output_path

    try:
        check_output_path(path, kind="dir", flag="")
    except OutputPathError as error:
        raise DataError(
            f"cache location unusable: {error} (set LGPJAX_CACHE to a writable directory, or give a "
            "dataset directory)"
        ) from None


def generate_atomically(target: str | Path, seed: int = DEFAULT_SEED, *, recordings=None,
                        progress: bool = False, workers: int = 1, replace: bool = False):
    """Generate a dataset into ``target`` through a temporary sibling renamed at the end.

    ``target`` must not exist, be an empty directory, or (with ``replace``) be a dataset this
    generator completed (it has the manifest): ``replace`` never deletes anything else, such
    as a real MoGaze download. The finished directory gets the mode of a new directory
    (``0o777 & ~umask``).

    Returns the :class:`~lgpjax.data.synth.generator.DatasetSummary` (its ``directory`` is ``target``),
    or None when another process completed ``target`` first.
    """
    from lgpjax.data.synth.generator import generate_dataset
    from lgpjax.fileio import check_output_path, check_seed, default_dir_mode

    seed = check_seed(seed)
    target = Path(target)
    check_output_path(target, kind="dir")
    if target.exists():
        if target.is_dir() and not any(target.iterdir()):
            target.rmdir()
        elif not replace:
            raise DataError(f"{target}: exists and is not empty (pass --force to replace a generated dataset)")
        elif not _is_complete(target):
            raise DataError(
                f"{target}: exists and is not a dataset this generator wrote (no complete lgpjax_dataset.json); "
                "--force replaces only generated datasets, so remove or rename it yourself"
            )
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    except OSError as error:
        raise DataError(f"{target}: cannot create the dataset directory ({error.strerror or error})") from None
    try:
        summary = generate_dataset(tmp / "data", seed=seed, recordings=recordings,
                                   progress=progress, workers=workers)
        os.chmod(tmp / "data", default_dir_mode())
        if replace and target.exists():
            old = target.with_name(f".{target.name}.old-{os.getpid()}")
            target.rename(old)
            shutil.rmtree(old, ignore_errors=True)
        try:
            (tmp / "data").rename(target)
        except OSError:
            if _is_complete(target):
                return None  # someone else finished first
            raise
        summary.directory = target
        return summary
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _is_complete(directory: Path) -> bool:
    from lgpjax.data.synth.generator import read_manifest

    return directory.is_dir() and read_manifest(directory) is not None


def ensure_default_dataset(seed: int = DEFAULT_SEED, *, progress: bool = True, workers: int | None = None) -> Path:
    """The default dataset directory for ``seed``, generating it first if it is not complete."""
    from lgpjax.data.synth.generator import default_workers

    path = default_dataset_dir(seed)
    try:
        if _is_complete(path):
            return path
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            raise DataError(
                f"{path}: exists but is not a complete generated dataset (no manifest); remove it to regenerate"
            )
    except OSError as error:
        raise DataError(f"cache location unusable: {path} ({error.strerror or error}); set LGPJAX_CACHE "
                        "to a writable directory, or give a dataset directory") from None
    _check_cache_location(path)
    generate_atomically(path, seed, progress=progress, workers=default_workers() if workers is None else workers)
    return path


def resolve_data_dir(directory: str | Path | None = None, *, seed: int = DEFAULT_SEED, progress: bool = True) -> Path:
    """The MoGaze directory to read (see the module docstring for the order)."""
    if directory is not None:
        path = Path(directory)
        source = "given directory"
    elif os.environ.get(DATA_DIR_ENV):
        path = Path(os.environ[DATA_DIR_ENV])
        source = f"${DATA_DIR_ENV}"
    else:
        return ensure_default_dataset(seed, progress=progress)
    if not path.is_dir():
        if path.exists():
            raise DataError(f"{path}: is a file, expected a MoGaze directory ({source})")
        raise DataError(
            f"{path}: MoGaze directory not found ({source}); generate one with `lgpjax data generate --out {path}`"
        )
    return path
