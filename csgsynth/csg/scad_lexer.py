"""Tokens of the OpenSCAD language, with their 1-based line and column.

The lexer is the first of the three reader stages (``scad_lexer`` -> ``scad_parser``
-> ``scad_eval``). Comments (``//`` and ``/* */``) and white space are dropped;
``include``/``use`` statements are reported as unsupported, since the reader reads a
single file.
"""

from __future__ import annotations

import re
from typing import NamedTuple

from ..errors import ScadError, UnsupportedError


class ScadUnsupportedError(ScadError, UnsupportedError):
    """A construct outside the subset csgsynth reads (e.g. ``hull``), with its position."""


KEYWORDS = frozenset({"module", "function", "if", "else", "for", "let", "each", "true", "false", "undef"})

# One pattern for every token; longest operators first, so "<=" is not "<" then "=".
# The "open_" groups catch an unterminated comment or string at its start.
_TOKEN = re.compile(
    r"""(?P<space>[ \t\r\n\f\v]+)
    |(?P<line_comment>//[^\n]*)
    |(?P<block_comment>/\*.*?\*/)
    |(?P<open_comment>/\*)
    |(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
    |(?P<ident>\$?[A-Za-z_][A-Za-z0-9_]*)
    |(?P<string>"(?:[^"\\]|\\.)*")
    |(?P<open_string>")
    |(?P<op><=|>=|==|!=|&&|\|\||[-+*/%^<>!?:=()\[\]{},;.\#])""",
    re.S | re.X,
)
_SKIPPED = frozenset({"space", "line_comment", "block_comment"})
_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", '"': '"', "\\": "\\"}
_ESCAPE = re.compile(r"\\(.)", re.S)


class Token(NamedTuple):
    """One token: ``kind`` is "number", "string", "ident", "keyword", "op" or "eof"."""

    kind: str
    text: str
    line: int
    column: int
    value: object = None


def tokenize(source: str, path: str | None = None) -> list[Token]:
    """Split OpenSCAD ``source`` into tokens, ending with one "eof" token.

    Raises
    ------
    ScadError
        On an unterminated comment or string, or a character outside the language.
    ScadUnsupportedError
        On ``include`` or ``use``.
    """
    tokens: list[Token] = []
    pos, line, line_start, n = 0, 1, 0, len(source)
    match_at = _TOKEN.match
    while pos < n:
        match = match_at(source, pos)
        column = pos - line_start + 1
        if match is None:
            raise ScadError(f"unexpected character {source[pos]!r}", line, column, path)
        kind, text = match.lastgroup, match.group()
        if kind == "open_comment":
            raise ScadError("unterminated comment '/*'", line, column, path)
        if kind == "open_string":
            raise ScadError("unterminated string", line, column, path)
        if kind == "number":
            tokens.append(Token("number", text, line, column, float(text)))
        elif kind == "ident":
            if text in ("include", "use"):
                raise ScadUnsupportedError(f"unsupported construct '{text}' (the reader reads one file)", line, column, path)
            tokens.append(Token("keyword" if text in KEYWORDS else "ident", text, line, column))
        elif kind == "string":
            value = _ESCAPE.sub(lambda m: _ESCAPES.get(m.group(1), m.group(1)), text[1:-1])
            tokens.append(Token("string", text, line, column, value))
        elif kind == "op":
            tokens.append(Token("op", text, line, column))
        newlines = text.count("\n") if kind in _SKIPPED or kind == "string" else 0
        if newlines:
            line += newlines
            line_start = pos + text.rindex("\n") + 1
        pos = match.end()
    tokens.append(Token("eof", "", line, pos - line_start + 1))
    return tokens


__all__ = ["Token", "tokenize", "KEYWORDS", "ScadUnsupportedError"]
