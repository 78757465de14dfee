"""Where the project's shipped files live.

``configs/`` (PDDL domains and problems, YAML configs) sits at the repository root
next to the ``lgpjax`` package; the README installs the project in editable mode
so it is found from the source tree.
"""

from __future__ import annotations

import os
from pathlib import Path

from lgpjax.errors import ConfigError

REPO_ROOT = Path(__file__).resolve().parents[1]


def configs_dir() -> Path:
    """Return the ``configs/`` directory (override with ``LGPJAX_CONFIGS``)."""
    path = Path(os.environ.get("LGPJAX_CONFIGS", REPO_ROOT / "configs"))
    if not path.is_dir():
        raise ConfigError(
            f"configs directory not found at {path}; install the project from its source tree "
            "with `pip install -e .` or set LGPJAX_CONFIGS"
        )
    return path


def cache_dir() -> Path:
    """Return the cache directory for generated data.

    ``LGPJAX_CACHE`` if set and not empty, else ``$XDG_CACHE_HOME/lgpjax``, else
    ``~/.cache/lgpjax``. Nothing is created or checked here; the data layer checks the
    location before it writes (``lgpjax.data.cache``).
    """
    explicit = os.environ.get("LGPJAX_CACHE")
    if explicit:
        return Path(explicit).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "lgpjax"


OFF_VALUES = ("0", "false", "off", "no")


def switched_off(variable: str) -> bool:
    """True when the environment variable ``variable`` is one of :data:`OFF_VALUES` (any case, spaces
    ignored): the switch of the project's on-by-default caches (``LGPJAX_COMPILE_CACHE``,
    ``LGPJAX_PARSED_CACHE``)."""
    return os.environ.get(variable, "").strip().lower() in OFF_VALUES
