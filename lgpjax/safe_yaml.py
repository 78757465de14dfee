"""YAML input with bounds: ``yaml.safe_load`` semantics, but no alias bomb, no deep nesting, no duplicate keys.

:func:`load_yaml_file` reads a file of at most :data:`MAX_YAML_BYTES` bytes, requires UTF-8
(an invalid byte is reported with its offset) and parses it with :class:`BoundedLoader`, a
:class:`yaml.SafeLoader` that

* refuses nesting deeper than :data:`MAX_DEPTH` collections while composing (the composer
  recurses once per level, so a few thousand levels would exhaust Python's stack);
* refuses a document whose tree, with every alias expanded, has more than
  :data:`MAX_NODES` nodes or is deeper than :data:`MAX_DEPTH` (a "billion laughs" file of
  nine nested alias levels is a few hundred bytes but expands to 10^9 nodes; PyYAML shares
  the aliased objects, but every later walk over the values, a message quoting them
  included, would expand them). The expanded size is counted on the node graph with one
  memoised pass, ``size(n) = 1 + sum(size(c) for c in children(n))``, so counting costs the
  graph's size, not the expansion's; a recursive alias (``&a [*a]``) is refused; the nodes
  are also counted while composing, so a file of many small nodes stops early;
* refuses a mapping that names a key twice (``yaml.safe_load`` keeps the last value
  silently); merge keys (``<<``) still override as in YAML 1.1.

Everything else (tags, scalars, merge keys, ``.inf``) is ``yaml.safe_load``'s. Every
failure is a :class:`~lgpjax.errors.ConfigError` naming the file (and the line where the
parser knows it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from lgpjax.errors import ConfigError
from lgpjax.fileio import decode_utf8, format_size, read_input_bytes

MAX_YAML_BYTES = 2**20
"""Largest YAML file read (1 MiB): every config of the project is a few KiB, and PyYAML's pure-Python
parser (needed for the bounds below) takes seconds per MiB."""

MAX_DEPTH = 64
"""Deepest nesting of collections accepted (the configs nest four levels)."""

MAX_NODES = 20_000
"""Most nodes accepted in a document, also with its aliases expanded (the shipped configs have a few hundred)."""


class YamlLimitError(yaml.YAMLError):
    """A document over one of the loader's bounds (carries the position where it was found)."""

    def __init__(self, message: str, mark: yaml.Mark | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.mark = mark


class BoundedLoader(yaml.SafeLoader):
    """:class:`yaml.SafeLoader` with a nesting bound while composing and a duplicate-key check."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0

    def fetch_flow_collection_start(self, TokenClass: Any) -> None:
        # the scanner keeps a possible simple key per flow level and walks all of them per
        # token: unbounded flow nesting ("[[[[...") would cost time quadratic in the depth
        if self.flow_level >= MAX_DEPTH:
            raise YamlLimitError(f"nested deeper than {MAX_DEPTH} levels", self.get_mark())
        super().fetch_flow_collection_start(TokenClass)

    def add_indent(self, column: int) -> bool:
        if len(self.indents) >= MAX_DEPTH:
            raise YamlLimitError(f"nested deeper than {MAX_DEPTH} levels", self.get_mark())
        return super().add_indent(column)

    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise YamlLimitError(f"nested deeper than {MAX_DEPTH} levels", mark)
            self._nodes += 1
            if self._nodes > MAX_NODES:
                raise YamlLimitError(f"more than {MAX_NODES} nodes", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> dict:
        if isinstance(node, MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge" or not isinstance(key_node, ScalarNode):
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.setdefault(key, key_node.start_mark)
                except TypeError:
                    continue  # an unhashable key: the base class reports it
                if first is not key_node.start_mark:
                    raise YamlLimitError(f"duplicate key {_short(key)} (first at line {first.line + 1})",
                                         key_node.start_mark)
        return super().construct_mapping(node, deep=deep)


def _short(value: Any, width: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


def check_expansion(root: Node) -> None:
    """Refuse ``root`` when its alias-expanded tree has more than :data:`MAX_NODES` nodes,
    is deeper than :data:`MAX_DEPTH` or is recursive.

    One iterative post-order pass over the node graph, memoising ``(size, depth)`` per node
    (``size = 1 + sum of the children's``, ``depth = 1 + max of the children's``).

    Raises:
      YamlLimitError: with the position of the node where the bound was passed.
    """
    done: dict[int, tuple[int, int]] = {}
    active: set[int] = set()
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, expanded = stack.pop()
        key = id(node)
        if key in done and not expanded:
            continue
        children = _children(node)
        if not expanded:
            if key in active:
                continue
            active.add(key)
            stack.append((node, True))
            for child in children:
                if id(child) in active:
                    raise YamlLimitError("recursive alias (a collection that contains itself)", child.start_mark)
                if id(child) not in done:
                    stack.append((child, False))
            continue
        active.discard(key)
        size, depth = 1, 1
        for child in children:
            child_size, child_depth = done[id(child)]
            size += child_size
            depth = max(depth, child_depth + 1)
        if size > MAX_NODES:
            raise YamlLimitError(f"expands to more than {MAX_NODES} nodes through its aliases", node.start_mark)
        if depth > MAX_DEPTH:
            raise YamlLimitError(f"nested deeper than {MAX_DEPTH} levels through its aliases", node.start_mark)
        done[key] = (size, depth)


def _children(node: Node) -> list[Node]:
    if isinstance(node, SequenceNode):
        return list(node.value)
    if isinstance(node, MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def parse_yaml(text: str, source: str) -> Any:
    """``text`` as ``yaml.safe_load`` reads it, within the module's bounds; errors name ``source``."""
    loader = BoundedLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        check_expansion(node)
        return loader.construct_document(node)
    except YamlLimitError as error:
        where = f":{error.mark.line + 1}:{error.mark.column + 1}" if error.mark is not None else ""
        raise ConfigError(f"{source}{where}: refused YAML: {error.message}") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ConfigError(f"{source}{where}: malformed YAML: {problem}") from None
    except (ValueError, OverflowError) as error:  # a scalar the constructor cannot convert (a 5000-digit int)
        raise ConfigError(f"{source}: malformed YAML: {_short(str(error), 120)}") from None
    finally:
        loader.dispose()


def load_yaml_file(path: str | Path, what: str = "config") -> Any:
    """The YAML document in ``path`` (at most :data:`MAX_YAML_BYTES`, UTF-8), parsed by :func:`parse_yaml`.

    Raises:
      ConfigError: unreadable, too large, not UTF-8 or refused YAML; the message names the file.
    """
    data = read_input_bytes(path, limit=MAX_YAML_BYTES, what=what)
    return parse_yaml(decode_utf8(data, path, what), str(path))


__all__ = ["MAX_DEPTH", "MAX_NODES", "MAX_YAML_BYTES", "BoundedLoader", "check_expansion", "format_size",
           "load_yaml_file", "parse_yaml"]
