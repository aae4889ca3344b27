"""Re-parsing only what an edit changed.

:func:`tbtc.syntax.parser.parse` parses a file one statement at a time
(:func:`~tbtc.syntax.parser.statement_pieces`), and a statement's nodes depend on nothing
but its own text and where it starts.  So a statement whose text and start are those of
the last parse is the last parse's statement, object and all; one whose text and column
are, but which moved by k lines (a line added or removed above it), is that statement
with every span moved by k lines; only the others are parsed again, each padded to its
place so that its spans (and its syntax errors) are the ones the whole parse gives.  The
result is what :func:`parse` returns, comments aside (the formatter parses the whole text
itself).
"""
from __future__ import annotations

from dataclasses import fields

from tbtc.deep import deep
from tbtc.errors import Diagnostic, TbtError, TbtSyntaxError
from tbtc.span import Span
from tbtc.syntax import ast as A
from tbtc.syntax.parser import parse, statement_pieces

__all__ = ["IncrementalParser"]

_Key = tuple[str, int, int]          # the piece's text, its line and column
_Parsed = tuple[tuple[A.Stmt, ...], tuple[Diagnostic, ...]]


class IncrementalParser:
    """One per document: remembers the pieces of its last parse."""

    def __init__(self) -> None:
        self._pieces: dict[_Key, _Parsed] = {}
        self._moved: dict[tuple[str, int], tuple[int, _Parsed]] = {}   # (text, col) -> line
        self.reused = 0               # pieces of the last parse taken as they were
        self.shifted = 0              # pieces of the last parse taken and moved

    def parse(self, text: str, file: str) -> A.Module:
        """The module of ``text``; raises :class:`TbtSyntaxError` as :func:`parse` does."""
        module, diags = self.parse_partial(text, file)
        if diags:
            raise TbtSyntaxError(diags)
        return module

    @deep     # a statement may nest as deep as the parser allows
    def parse_partial(self, text: str, file: str) -> tuple[A.Module, list[Diagnostic]]:
        """The statements that parse, and the syntax errors of those that do not."""
        pieces: dict[_Key, _Parsed] = {}
        stmts: list[A.Stmt] = []
        diags: list[Diagnostic] = []
        line, offset, self.reused, self.shifted = 1, 0, 0, 0
        for start, end in statement_pieces(text):
            line += text.count("\n", offset, start)
            offset = start
            col = start - (text.rfind("\n", 0, start) + 1) + 1
            key = (text[start:end], line, col)
            got = self._pieces.get(key)
            if got is not None:
                self.reused += 1
            else:
                was = self._moved.get((key[0], col))
                if was is not None and not was[1][1]:          # no syntax error: move it
                    got = tuple(_shift(s, line - was[0]) for s in was[1][0]), ()
                    self.shifted += 1
                else:
                    got = _parse_piece(key, file)
            pieces[key] = got
            stmts.extend(got[0])
            diags.extend(got[1])
        self._pieces = pieces
        self._moved = {(text, col): (line, got) for (text, line, col), got in pieces.items()}
        return A.Module(tuple(stmts), (), file), diags


def _parse_piece(key: _Key, file: str) -> tuple[tuple[A.Stmt, ...], tuple[Diagnostic, ...]]:
    piece, line, col = key
    try:
        return parse("\n" * (line - 1) + " " * (col - 1) + piece, file).stmts, ()
    except TbtError as err:
        return (), err.diagnostics


_SPANNED = ("Node", "Span", "Interval", "Inf")     # annotations of fields that hold spans


def _fields(cls: type) -> tuple[tuple[str, bool], ...]:
    """Each field of a syntax node, and whether it may hold a span (else it is copied)."""
    got = _FIELDS.get(cls)
    if got is None:
        got = _FIELDS[cls] = tuple((f.name, any(w in str(f.type) for w in _SPANNED))
                                   for f in fields(cls))
    return got


_FIELDS: dict[type, tuple[tuple[str, bool], ...]] = {}


def _shift(x, lines: int):
    """``x`` with every span ``lines`` lines further down (a node, a tuple, a span, None)."""
    cls = x.__class__
    if cls is Span:
        return Span(x.file, x.line + lines, x.column, x.end_line + lines if x.end_line else 0,
                    x.end_column)
    if cls is tuple:
        return tuple([_shift(y, lines) for y in x])
    if x is None:
        return None
    return cls(*[_shift(getattr(x, name), lines) if spanned else getattr(x, name)
                 for name, spanned in _fields(cls)])
