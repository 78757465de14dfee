"""An exclusive lock on an output directory: one ``lgpjax eval`` writes a directory at a time.

:func:`output_lock` takes an advisory ``flock`` on ``DIR/.lock`` without waiting; a second
process that asks for the same directory is refused at once with the holder's process id.
The kernel releases the lock when the holder ends in any way (exit, kill -9), so a stale
lock file never blocks a later run; the file itself is left in place (removing it would
let two processes lock two different files of the same name).
"""

from __future__ import annotations

import errno
import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from lgpjax.fileio import OutputPathError, default_file_mode, make_output_dir

LOCK_FILE = ".lock"


@contextmanager
def output_lock(directory: str | Path, *, flag: str = "--out", command: str = "lgpjax eval") -> Iterator[Path]:
    """Hold an exclusive lock on ``directory`` (created if missing) for the ``with`` block.

    Raises:
      OutputPathError: another process holds the lock (the message names its pid), or the
        lock file cannot be created or locked.
    """
    out = make_output_dir(directory)
    path = out / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), default_file_mode())
    except OSError as error:
        raise OutputPathError(f"{flag} {out}: cannot create the lock file {path} ({error.strerror or error})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                holder = _read_holder(fd)
                raise OutputPathError(f"{flag} {out}: in use by another {command}{holder}; wait for it to end "
                                      "or choose another directory") from None
            raise OutputPathError(f"{flag} {out}: cannot lock {path} ({error.strerror or error})") from None
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except OSError:
            pass  # the pid is a courtesy for the message; the lock holds without it
        yield out
    finally:
        os.close(fd)


def _read_holder(fd: int) -> str:
    try:
        text = os.pread(fd, 32, 0).decode("ascii").strip()
    except (OSError, UnicodeDecodeError):
        return ""
    return f" (pid {text})" if text.isdigit() else ""
