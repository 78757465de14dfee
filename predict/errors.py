"""Errors of the prediction package; every message names the file, field or input at fault."""

from __future__ import annotations

from lgpjax.errors import LgpjaxError


class PredictError(LgpjaxError):
    """Bad input to the predictor (a segment it cannot represent, an empty data split, ...)."""


class CheckpointError(PredictError):
    """A checkpoint file is missing, corrupt, or does not match the model it is loaded into."""
