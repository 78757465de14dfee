"""Output helpers every command uses: check an output path before the work, write atomically.

* :func:`check_output_path` refuses, before any work starts, an output that would destroy an
  input (the same file, also through symbolic or hard links, or a directory holding an
  input), a directory where a file is expected (or the reverse), and a location that cannot
  be written (missing or unwritable parent, a parent that is a file, ``/proc``).
* :func:`atomic_write_bytes` / :func:`atomic_write_text` write a temporary file in the
  target's directory, ``fsync`` it and :func:`os.replace` it onto the target, so a reader
  never sees a partial file and an error leaves the old file as it was. The new file gets
  the old file's permission bits when it replaces one, else ``0o666 & ~umask`` — what
  ``open(path, "w")`` would give — not the ``0o600`` of :mod:`tempfile`.
* :func:`read_input_bytes` reads an input file with a size limit, so a device such as
  ``/dev/zero`` or a runaway file is refused instead of filling memory.
* :func:`check_seed` validates a random seed for :func:`numpy.random.default_rng`.

Every failure is an :class:`OutputPathError` (a :class:`~lgpjax.errors.ConfigError`): the
command line prints it on one line and exits with code 2.
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Literal

from lgpjax.errors import ConfigError

MAX_SEED = 2**63 - 1
"""Largest seed accepted: numpy seeds from any non-negative integer, but seeds are also
written to JSON manifests and directory names, where a signed 64-bit integer is the
portable limit."""

PathLike = str | os.PathLike[str]


class OutputPathError(ConfigError):
    """An output path that must not or cannot be written (the message names the path and why)."""


class InputFileError(ConfigError):
    """An input file that cannot be read or is too large (the message names the path and why)."""


def _umask() -> int:
    """The process umask: from ``/proc/self/status`` on Linux, else by setting and restoring it."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # no read-only call elsewhere; restored at once
    os.umask(mask)
    return mask


def default_file_mode() -> int:
    """``0o666 & ~umask``: the permission bits a newly created regular file gets."""
    return 0o666 & ~_umask()


def default_dir_mode() -> int:
    """``0o777 & ~umask``: the permission bits a newly created directory gets."""
    return 0o777 & ~_umask()


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _inside(path: Path, directory: Path) -> bool:
    """``path`` (resolved) lies inside ``directory`` (resolved), or is it."""
    try:
        path.resolve().relative_to(directory.resolve())
        return True
    except ValueError:
        return False


def check_output_path(
    path: PathLike,
    *,
    inputs: Iterable[PathLike | None] = (),
    kind: Literal["file", "dir"] = "file",
    flag: str = "--out",
) -> Path:
    """Check that ``path`` can be written as a ``kind`` without destroying any of ``inputs``.

    Call it before the work starts, so a bad path costs nothing. Checks, in order:

    1. ``path`` is none of ``inputs``: not the same file (:func:`os.path.samefile`, so
       symbolic and hard links to an input, and paths through a linked directory, count);
       for ``kind="dir"`` it also neither contains an input nor lies inside an input
       directory (a directory output is replaced as a whole). Pass the files a command reads
       (a dataset's files, not only its directory) so that ``DIR/new.png`` stays allowed
       while ``DIR/p1_1_human_data.hdf5`` is refused;
    2. for ``kind="file"``: ``path`` is not an existing directory; for ``kind="dir"``: not an
       existing file;
    3. the nearest existing ancestor of ``path`` is a directory this process may write (a
       missing parent is created later by the writer); paths under ``/proc`` and ``/sys`` are
       refused, as they take no new files even where :func:`os.access` says yes (root).

    Args:
      path: the output path as given.
      inputs: every file or directory the command reads (None entries are skipped).
      kind: ``"file"`` or ``"dir"``.
      flag: the option name used in messages.

    Returns:
      ``Path(path)``.

    Raises:
      OutputPathError: naming ``flag``, the path and the reason.
    """
    target = Path(path)
    where = f"{flag} {target}" if flag else str(target)
    for source in inputs:
        if source is None:
            continue
        source = Path(source)
        if not source.exists():
            continue
        if _same_file(target, source):
            raise OutputPathError(
                f"{where}: is the input {source} (writing it would destroy the input); choose another path"
            )
        if kind == "dir" and (_inside(source, target) or _inside(target, source)):
            raise OutputPathError(f"{where}: overlaps the input {source}; choose a directory outside it")
    if kind == "file" and target.is_dir():
        raise OutputPathError(f"{where}: is a directory, expected a file name")
    if kind == "dir" and target.exists() and not target.is_dir():
        raise OutputPathError(f"{where}: is a file, expected a directory")
    resolved = target.resolve()
    if resolved.parts[1:2] in (("proc",), ("sys",)):
        raise OutputPathError(f"{where}: lies under /{resolved.parts[1]}, which takes no user files")
    parent = resolved.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise OutputPathError(f"{where}: {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"{where}: directory {parent} is not writable")
    return target


_WRITE_HINTS = {
    errno.EFBIG: "the file-size limit of this process, see `ulimit -f`",
    errno.ENOSPC: "the file system is full",
    errno.EDQUOT: "the disk quota is used up",
}


def write_failure(error: OSError) -> str:
    """The reason of a failed write for a message: ``strerror`` plus what it usually means."""
    reason = error.strerror or str(error)
    hint = _WRITE_HINTS.get(error.errno)
    return f"{reason}: {hint}" if hint else reason


def _replace_mode(target: Path) -> int:
    """Permission bits for a file about to replace ``target``: the existing file's, else the default."""
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return default_file_mode()
    return stat.S_IMODE(st.st_mode)


def atomic_write_bytes(path: PathLike, data: bytes | Iterable[bytes]) -> Path:
    """Write ``data`` (bytes, or chunks of bytes) to ``path`` atomically, keeping permissions.

    A temporary file in ``path``'s directory is written, flushed and ``fsync``-ed, given the
    mode of the file it replaces (or ``0o666 & ~umask`` for a new file) and renamed onto
    ``path`` with :func:`os.replace`. On any error (including ``KeyboardInterrupt``) the
    temporary file is removed and ``path`` is left as it was. Missing parent directories are
    created. When ``path`` is a symbolic link, the link itself is replaced by the file.

    Raises:
      OutputPathError: the directory cannot be written (the message names the path).
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    except OSError as error:
        raise OutputPathError(f"{target}: cannot create a file in {directory} ({error.strerror or error})") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            if isinstance(data, (bytes, bytearray, memoryview)):
                handle.write(data)
            else:
                for chunk in data:
                    handle.write(chunk)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, _replace_mode(target))
        os.replace(tmp_name, target)
    except BaseException as error:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        if isinstance(error, IsADirectoryError):
            raise OutputPathError(f"{target}: is a directory, expected a file name") from None
        if isinstance(error, OSError) and not isinstance(error, (BlockingIOError, InterruptedError)):
            raise OutputPathError(f"{target}: cannot be written ({write_failure(error)})") from None
        raise
    return target


def atomic_write_text(path: PathLike, text: str | Iterable[str], encoding: str = "utf-8") -> Path:
    """:func:`atomic_write_bytes` of ``text`` (a string or an iterable of strings) encoded with ``encoding``."""
    if isinstance(text, str):
        return atomic_write_bytes(path, text.encode(encoding))
    return atomic_write_bytes(path, (piece.encode(encoding) for piece in text))


def atomic_write_json(path: PathLike, document: object, *, indent: int | None = 1, allow_nan: bool = False) -> Path:
    """Write ``document`` as JSON with :func:`atomic_write_text` (the text is built first, so a
    document that cannot be serialised leaves ``path`` untouched).

    Args:
      path: the output file.
      document: JSON-serialisable data.
      indent: as for :func:`json.dumps`.
      allow_nan: write non-finite floats as ``NaN`` / ``Infinity`` (not valid JSON); by default
        they raise ``ValueError``.

    Raises:
      OutputPathError: the file cannot be written.
    """
    import json

    return atomic_write_text(path, json.dumps(document, indent=indent, allow_nan=allow_nan) + "\n")


def check_seed(seed: object, *, flag: str = "--seed") -> int:
    """``seed`` itself when it is an int in ``0..MAX_SEED`` (a seed for :func:`numpy.random.default_rng`).

    Raises:
      ConfigError: ``seed`` is not an integer (bools are refused) or out of range; the message
        names ``flag``.
    """
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigError(f"{flag} must be an integer, got {seed!r}")
    if not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"{flag} must be an integer in 0..2^63-1 (a numpy seed), got {seed}")
    return seed


def format_size(n: int) -> str:
    """``n`` bytes as a short size (``4 MiB``, ``512 KiB``, ``17 bytes``)."""
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            value = n / scale
            return f"{value:.0f} {unit}" if value == int(value) else f"{value:.1f} {unit}"
    return f"{n} bytes"


def read_input_bytes(path: PathLike, *, limit: int, what: str) -> bytes:
    """The bytes of the input file ``path``, at most ``limit`` of them.

    At most ``limit + 1`` bytes are read, so an endless source (``/dev/zero``, a pipe) or a
    file far larger than any valid input costs at most ``limit`` bytes of memory.

    Args:
      path: the file.
      limit: the largest accepted size in bytes.
      what: what the file is, for messages (``"config"``, ``"PDDL file"``).

    Raises:
      InputFileError: the file is missing, a directory, unreadable or larger than ``limit``
        (the message names the path and the reason).
    """
    source = Path(path)
    try:
        with open(source, "rb") as handle:
            data = handle.read(limit + 1)
    except IsADirectoryError:
        raise InputFileError(f"{source}: is a directory, expected a {what}") from None
    except OSError as error:
        raise InputFileError(f"{source}: cannot read {what} ({error.strerror or error})") from None
    if len(data) > limit:
        raise InputFileError(f"{source}: larger than {format_size(limit)}, the limit for a {what}; not read further")
    return data


def decode_utf8(data: bytes, source: PathLike, what: str) -> str:
    """``data`` decoded as UTF-8; an invalid byte is an :class:`InputFileError` naming the file and offset."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise InputFileError(f"{source}: {what} is not UTF-8 text (invalid byte 0x{data[error.start]:02x} "
                             f"at byte offset {error.start})") from None


def read_json_input(path: PathLike, *, what: str, limit: int = 16 * 2**20, kind: type = dict) -> object:
    """The JSON document in ``path`` (at most ``limit`` bytes, UTF-8), which must be a ``kind``.

    Raises:
      InputFileError: unreadable, too large, not UTF-8, not JSON or not a ``kind`` (names the file).
    """
    import json

    text = decode_utf8(read_input_bytes(path, limit=limit, what=what), path, what)
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise InputFileError(f"{path}: {what} is not JSON ({error.msg} at line {error.lineno})") from None
    except RecursionError:
        raise InputFileError(f"{path}: {what} is nested too deeply") from None
    if not isinstance(document, kind):
        expected = {dict: "a JSON object", list: "a JSON list"}.get(kind, kind.__name__)
        raise InputFileError(f"{path}: {what} must be {expected}, got {type(document).__name__}")
    return document


def make_output_dir(path: PathLike) -> Path:
    """Create directory ``path`` (and parents) with the default directory mode; errors name the path."""
    target = Path(path)
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputPathError(f"{target}: cannot create the directory ({error.strerror or error})") from None
    return target


__all__ = [
    "InputFileError",
    "MAX_SEED",
    "OutputPathError",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_output_path",
    "check_seed",
    "default_dir_mode",
    "decode_utf8",
    "default_file_mode",
    "format_size",
    "make_output_dir",
    "read_input_bytes",
    "read_json_input",
    "write_failure",
]
