"""Re-parsing only what an edit changed.

:func:`tbtc.syntax.parser.parse` parses a file one statement at a time
(:func:`~tbtc.syntax.parser.statement_pieces`), and a statement's nodes depend on nothing
but its own text and where it starts.  So a statement whose text and start are those of
the last parse is the last parse's statement, object and all; only the others are parsed
again, each padded to its place so that its spans (and its syntax errors) are the ones
the whole parse gives.  The result is what :func:`parse` returns, comments aside (the
formatter parses the whole text itself).
"""
from __future__ import annotations

from tbtc.deep import deep
from tbtc.errors import Diagnostic, TbtError, TbtSyntaxError
from tbtc.syntax import ast as A
from tbtc.syntax.parser import parse, statement_pieces

__all__ = ["IncrementalParser"]

_Key = tuple[str, int, int]          # the piece's text, its line and column


class IncrementalParser:
    """One per document: remembers the pieces of its last parse."""

    def __init__(self) -> None:
        self._pieces: dict[_Key, tuple[tuple[A.Stmt, ...], tuple[Diagnostic, ...]]] = {}
        self.reused = 0               # pieces of the last parse taken from the one before

    def parse(self, text: str, file: str) -> A.Module:
        """The module of ``text``; raises :class:`TbtSyntaxError` as :func:`parse` does."""
        module, diags = self.parse_partial(text, file)
        if diags:
            raise TbtSyntaxError(diags)
        return module

    @deep     # a statement may nest as deep as the parser allows
    def parse_partial(self, text: str, file: str) -> tuple[A.Module, list[Diagnostic]]:
        """The statements that parse, and the syntax errors of those that do not."""
        pieces: dict[_Key, tuple[tuple[A.Stmt, ...], tuple[Diagnostic, ...]]] = {}
        stmts: list[A.Stmt] = []
        diags: list[Diagnostic] = []
        line, offset, self.reused = 1, 0, 0
        for start, end in statement_pieces(text):
            line += text.count("\n", offset, start)
            offset = start
            col = start - (text.rfind("\n", 0, start) + 1) + 1
            key = (text[start:end], line, col)
            got = self._pieces.get(key)
            if got is None:
                got = _parse_piece(key, file)
            else:
                self.reused += 1
            pieces[key] = got
            stmts.extend(got[0])
            diags.extend(got[1])
        self._pieces = pieces
        return A.Module(tuple(stmts), (), file), diags


def _parse_piece(key: _Key, file: str) -> tuple[tuple[A.Stmt, ...], tuple[Diagnostic, ...]]:
    piece, line, col = key
    try:
        return parse("\n" * (line - 1) + " " * (col - 1) + piece, file).stmts, ()
    except TbtError as err:
        return (), err.diagnostics
