"""Errors of the MoGaze data layer: every message names the file and, where known, the dataset."""

from __future__ import annotations

from lgpjax.errors import LgpjaxError


class DataError(LgpjaxError):
    """A MoGaze file or directory is missing, corrupt, or does not follow the format."""
