"""Typed configuration from YAML: frozen dataclasses, ``yaml.safe_load`` only, strict keys.

``load_config(path, Config)`` reads a YAML mapping and builds ``Config(**mapping)``
after checking that every key is a field of ``Config`` (a misspelt key is an
error that names it and lists the known ones) and that every value has the
field's type. Supported field types: ``int``, ``float`` (an int is accepted),
``str``, ``bool``, ``X | None``, ``Literal[...]``, ``tuple[X, ...]`` /
``tuple[X, Y]`` (from a YAML list), and nested frozen dataclasses (from a nested
mapping, checked the same way; the error names the dotted path, e.g.
``experiment.yaml: setting 'solver.tol' ...``). Missing keys take the dataclass
defaults. A ``float`` setting must be finite (``.inf`` and ``.nan`` are refused: no setting
of the project means anything at infinity) and an ``int`` one must fit a signed 64-bit
integer; values quoted in messages are shortened.

The file is read by :func:`lgpjax.safe_yaml.load_yaml_file`: at most 4 MiB, UTF-8, with
``yaml.safe_load`` semantics but bounded alias expansion and nesting and no duplicate keys.
This is the one loader of every command that takes a config (``eval``, ``predict``, and
the predictor settings an evaluation names); :func:`check_finite` repeats the value check
on a config built in code.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from lgpjax.errors import ConfigError

C = TypeVar("C")

INT_LIMIT = 2**63 - 1
"""Largest magnitude of an ``int`` setting (a signed 64-bit integer, what arrays and JSON readers hold)."""


def short_repr(value: Any, width: int = 80) -> str:
    """``repr(value)`` for a message: a huge int as ``~1.0e+300``, anything longer than ``width`` cut with ``...``."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**15:
        digits = len(str(abs(value))) if abs(value) < 10**4000 else None
        if digits is not None:
            sign = "-" if value < 0 else ""
            return f"{sign}~{int(str(abs(value))[:2]) / 10:.1f}e+{digits - 1} (an integer of {digits} digits)"
        return "an integer of more than 4000 digits"
    if isinstance(value, float):
        return repr(value) if not math.isfinite(value) else f"{value:.6g}"
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


def _is_dataclass_type(annotation: Any) -> bool:
    return isinstance(annotation, type) and dataclasses.is_dataclass(annotation)


def _convert(annotation: Any, value: Any, where: str, source: str) -> Any:
    """``value`` checked against ``annotation`` and converted (lists -> tuples, mappings -> dataclasses).

    Raises:
      ConfigError: naming ``source`` and the dotted setting ``where``.
    """
    def bad() -> ConfigError:
        return ConfigError(f"{source}: setting {where!r} must be {_describe(annotation)}, got {short_repr(value)}")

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
            if isinstance(value, int) and abs(value) > INT_LIMIT:
                raise ConfigError(f"{source}: setting {where!r} must be a finite number of at most 9.2e+18, "
                                  f"got {short_repr(value)}")
            if not math.isfinite(value):
                raise ConfigError(f"{source}: setting {where!r} must be a finite number, got {value}")
            return float(value)
        raise bad()
    if annotation is int:
        if isinstance(value, int) and not isinstance(value, bool):
            if abs(value) > INT_LIMIT:
                raise ConfigError(f"{source}: setting {where!r} must be an integer within +-(2^63 - 1), "
                                  f"got {short_repr(value)}")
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
    if len(mapping) > 10_000:
        raise ConfigError(f"{source}: {len(mapping)} settings in {prefix[:-1] or 'the file'}; not a config")
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    values = {}
    for key, value in mapping.items():
        if key not in fields:
            raise ConfigError(
                f"{source}: unknown setting {short_repr(prefix + str(key))}; "
                f"known: {', '.join(sorted(prefix + f for f in fields))}"
            )
        values[key] = _convert(hints[key], value, prefix + key, source)
    try:
        return cls(**values)
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None


def check_finite(config: Any, *, source: str = "<config>", where: str = "") -> None:
    """Refuse a non-finite float anywhere in the dataclass ``config`` (fields, nested configs, tuples).

    The YAML loader refuses ``.inf`` / ``.nan`` already; this check covers a config built in code.

    Raises:
      ConfigError: naming ``source`` and the dotted setting.
    """
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        for f in dataclasses.fields(config):
            check_finite(getattr(config, f.name), source=source, where=f"{where}{f.name}.")
    elif isinstance(config, (tuple, list)):
        for i, item in enumerate(config):
            check_finite(item, source=source, where=f"{where[:-1]}[{i}].")
    elif isinstance(config, float) and not math.isfinite(config):
        raise ConfigError(f"{source}: setting {where[:-1]!r} must be a finite number, got {config}")


def config_from_mapping(mapping: Any, cls: type[C], *, source: str = "<config>") -> C:
    """Build ``cls`` from a mapping with strict key and type checks (errors name ``source``)."""
    return _build(mapping, cls, source)


def load_config(path: str | Path, cls: type[C]) -> C:
    """Read ``path`` (YAML, :func:`lgpjax.safe_yaml.load_yaml_file`) into the frozen dataclass ``cls``.

    Raises:
      ConfigError: the file cannot be read, is over the loader's bounds, is not UTF-8, not YAML,
        names an unknown setting or a value of the wrong type or range (the message names the file).
    """
    from lgpjax.safe_yaml import load_yaml_file

    mapping = load_yaml_file(path, "config")
    return config_from_mapping(mapping, cls, source=str(path))
