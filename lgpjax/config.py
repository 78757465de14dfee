"""Typed configuration from YAML: frozen dataclasses, ``yaml.safe_load`` only, strict keys.

``load_config(path, Config)`` reads a YAML mapping and builds ``Config(**mapping)``
after checking that every key is a field of ``Config`` (a misspelt key is an
error that names it and lists the known ones) and that every value has the
field's type (``int``, ``float``, ``str``, ``bool``, or ``X | None``). Missing keys
take the dataclass defaults.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from lgpjax.errors import ConfigError

C = TypeVar("C")


def _accepts(annotation: Any, value: Any) -> bool:
    """True when ``value`` fits the (resolved) field type ``annotation``."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return any(_accepts(a, value) for a in typing.get_args(annotation))
    if annotation is type(None):
        return value is None
    if annotation is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if annotation is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(annotation, type):
        return isinstance(value, annotation)
    return True


def config_from_mapping(mapping: Any, cls: type[C], *, source: str = "<config>") -> C:
    """Build ``cls`` from a mapping with strict key and type checks (errors name ``source``)."""
    if mapping is None:
        mapping = {}
    if not isinstance(mapping, dict):
        raise ConfigError(f"{source}: expected a mapping of settings, got {type(mapping).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}
    for key, value in mapping.items():
        if key not in fields:
            raise ConfigError(f"{source}: unknown setting {key!r}; known: {', '.join(sorted(fields))}")
        if not _accepts(hints[key], value):
            raise ConfigError(f"{source}: setting {key!r} must be {hints[key]}, got {value!r}")
    return cls(**mapping)


def load_config(path: str | Path, cls: type[C]) -> C:
    """Read ``path`` (YAML, ``yaml.safe_load``) into the frozen dataclass ``cls``."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise ConfigError(f"{path}: cannot read config ({error.strerror})") from None
    try:
        mapping = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ConfigError(f"{path}{where}: malformed YAML: {problem}") from None
    return config_from_mapping(mapping, cls, source=str(path))
