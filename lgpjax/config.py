"""Typed configuration from YAML: frozen dataclasses, ``yaml.safe_load`` only, strict keys.

``load_config(path, Config)`` reads a YAML mapping and builds ``Config(**mapping)``
after checking that every key is a field of ``Config`` (a misspelt key is an
error that names it and lists the known ones) and that every value has the
field's type. Supported field types: ``int``, ``float`` (an int is accepted),
``str``, ``bool``, ``X | None``, ``Literal[...]``, ``tuple[X, ...]`` /
``tuple[X, Y]`` (from a YAML list), and nested frozen dataclasses (from a nested
mapping, checked the same way; the error names the dotted path, e.g.
``experiment.yaml: setting 'solver.tol' ...``). Missing keys take the dataclass
defaults.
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


def _is_dataclass_type(annotation: Any) -> bool:
    return isinstance(annotation, type) and dataclasses.is_dataclass(annotation)


def _convert(annotation: Any, value: Any, where: str, source: str) -> Any:
    """``value`` checked against ``annotation`` and converted (lists -> tuples, mappings -> dataclasses).

    Raises:
      ConfigError: naming ``source`` and the dotted setting ``where``.
    """
    def bad() -> ConfigError:
        return ConfigError(f"{source}: setting {where!r} must be {_describe(annotation)}, got {value!r}")

    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(annotation)
        if value is None:
            if type(None) in options:
                return None
            raise bad()
        for option in options:
            if option is type(None):
                continue
            try:
                return _convert(option, value, where, source)
            except ConfigError:
                continue
        raise bad()
    if origin is typing.Literal:
        if value in typing.get_args(annotation) and not isinstance(value, bool):
            return value
        raise bad()
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise bad()
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{where}[{i}]", source) for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise bad()
        return tuple(_convert(a, v, f"{where}[{i}]", source) for i, (a, v) in enumerate(zip(args, value)))
    if _is_dataclass_type(annotation):
        if isinstance(value, annotation):
            return value
        return _build(value, annotation, source, prefix=f"{where}.")
    if annotation is type(None):
        if value is None:
            return None
        raise bad()
    if annotation is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise bad()
    if annotation is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise bad()
    if isinstance(annotation, type):
        if isinstance(value, annotation):
            return value
        raise bad()
    return value


def _describe(annotation: Any) -> str:
    if isinstance(annotation, type):
        return f"<class {annotation.__name__!r}>" if not _is_dataclass_type(annotation) else "a mapping"
    return str(annotation)


def _build(mapping: Any, cls: type[C], source: str, prefix: str = "") -> C:
    if mapping is None:
        mapping = {}
    if not isinstance(mapping, dict):
        what = f"setting {prefix[:-1]!r}" if prefix else "expected a mapping of settings,"
        if prefix:
            raise ConfigError(f"{source}: {what} must be a mapping, got {type(mapping).__name__}")
        raise ConfigError(f"{source}: {what} got {type(mapping).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    values = {}
    for key, value in mapping.items():
        if key not in fields:
            raise ConfigError(
                f"{source}: unknown setting {prefix + str(key)!r}; known: {', '.join(sorted(prefix + f for f in fields))}"
            )
        values[key] = _convert(hints[key], value, prefix + key, source)
    try:
        return cls(**values)
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None


def config_from_mapping(mapping: Any, cls: type[C], *, source: str = "<config>") -> C:
    """Build ``cls`` from a mapping with strict key and type checks (errors name ``source``)."""
    return _build(mapping, cls, source)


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
