"""Errors of the MoGaze data layer: every message names the file and, where known, the dataset."""

from __future__ import annotations

from pathlib import Path

from lgpjax.errors import LgpjaxError


class DataError(LgpjaxError):
    """A MoGaze file or directory is missing, corrupt, or does not follow the format."""


def data_error(path: str | Path, message: str, dataset: str | None = None) -> DataError:
    """A :class:`DataError` whose message starts with ``<file>[, dataset '<name>']: ``."""
    where = f"{path}" if dataset is None else f"{path}, dataset '{dataset}'"
    return DataError(f"{where}: {message}")
