"""PDDL lexer and s-expression reader with 1-based line / column positions.

Words are lower-cased (PDDL is case-insensitive); ``;`` starts a comment to the
end of the line. Errors are :class:`PddlSyntaxError` naming the file, line and
column and what was expected.

Nesting is limited to :data:`MAX_DEPTH` levels: the reader itself uses an explicit
stack, but every later stage (the domain reader, error messages, freeing the tree)
walks the tree recursively, so a file of 10^5 ``(`` would otherwise cost seconds and
hundreds of MB before failing. The check stops at the first ``(`` too deep, before
reading further.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from lgpjax.symbolic.errors import PddlSyntaxError

MAX_DEPTH = 64
"""Deepest nesting of parentheses accepted. PDDL forms of this planner nest at most about
8 levels (define > action > :precondition > and > not > atom, plus time specifiers); 64
leaves room for generated files while keeping every recursive walk far from Python's limit."""


@dataclass(frozen=True)
class Token:
    """A word of the source (lower-cased) with its 1-based position."""

    text: str
    line: int
    column: int


@dataclass(frozen=True)
class SList:
    """A parenthesised list ``( item ... )`` with the position of its ``(``."""

    items: tuple["Token | SList", ...]
    line: int
    column: int


Node = Token | SList


def tokenize(text: str, filename: str = "<string>") -> Iterator[Token]:
    """Split ``text`` into ``(``, ``)`` and words; ``;`` starts a comment to the end of the line."""
    line, col, i, n = 1, 1, 0, len(text)
    while i < n:
        ch = text[i]
        if ch == "\n":
            line, col, i = line + 1, 1, i + 1
        elif ch.isspace():
            col, i = col + 1, i + 1
        elif ch == ";":
            while i < n and text[i] != "\n":
                i += 1
        elif ch in "()":
            yield Token(ch, line, col)
            col, i = col + 1, i + 1
        else:
            start = i
            while i < n and not text[i].isspace() and text[i] not in "();":
                i += 1
            word = text[start:i]
            if any(ord(c) < 32 for c in word):
                raise PddlSyntaxError(f"unexpected control character in {word!r}", filename, line, col)
            yield Token(word.lower(), line, col)
            col += i - start


def read_sexpr(text: str, filename: str = "<string>") -> SList:
    """Parse exactly one top-level ``( ... )`` form."""
    stack: list[tuple[list[Node], Token]] = []
    result: SList | None = None
    for tok in tokenize(text, filename):
        if result is not None:
            raise PddlSyntaxError(
                f"expected end of file after the closing ')' of the definition, found {tok.text!r}",
                filename,
                tok.line,
                tok.column,
            )
        if tok.text == "(":
            if len(stack) >= MAX_DEPTH:
                raise PddlSyntaxError(
                    f"parentheses nested deeper than {MAX_DEPTH} levels (PDDL needs far fewer; an unbalanced "
                    f"or generated file?)", filename, tok.line, tok.column,
                )
            stack.append(([], tok))
        elif tok.text == ")":
            if not stack:
                raise PddlSyntaxError("unexpected ')' with no matching '('", filename, tok.line, tok.column)
            items, opener = stack.pop()
            node = SList(tuple(items), opener.line, opener.column)
            if stack:
                stack[-1][0].append(node)
            else:
                result = node
        else:
            if not stack:
                raise PddlSyntaxError(f"expected '(', found {tok.text!r}", filename, tok.line, tok.column)
            stack[-1][0].append(tok)
    if stack:
        opener = stack[-1][1]
        end_line = text.count("\n") + 1
        end_col = len(text) - (text.rfind("\n") + 1) + 1
        raise PddlSyntaxError(
            f"expected ')' to close the '(' opened at line {opener.line} column {opener.column}, found end of file",
            filename,
            end_line,
            end_col,
        )
    if result is None:
        raise PddlSyntaxError("expected '(define ...)', found an empty file", filename, 1, 1)
    return result
