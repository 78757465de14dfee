"""Test-suite settings: nothing is written to the user's cache directory."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    """Point ``LGPJAX_CACHE`` at a fresh temporary directory for the whole session."""
    old = os.environ.get("LGPJAX_CACHE")
    os.environ["LGPJAX_CACHE"] = str(tmp_path_factory.mktemp("lgpjax_cache"))
    yield
    if old is None:
        os.environ.pop("LGPJAX_CACHE", None)
    else:
        os.environ["LGPJAX_CACHE"] = old
