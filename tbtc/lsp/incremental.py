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

from dataclasses import fields, is_dataclass

from tbtc.deep import deep
from tbtc.errors import Diagnostic, TbtSyntaxError
from tbtc.span import Span
from tbtc.syntax import ast as A
from tbtc.syntax.parser import parse_piece, statement_pieces

__all__ = ["IncrementalParser"]

_Key = tuple[str, int, int]          # the piece's text, its line and column
_Parsed = tuple[tuple[A.Stmt, ...], tuple[Diagnostic, ...]]


class IncrementalParser:
    """One per document: remembers the pieces of its last parse."""

    def __init__(self) -> None:
        self._pieces: dict[_Key, _Parsed] = {}
        self._moved: dict[tuple[str, int], tuple[int, _Parsed]] = {}   # (text, col) -> line
        self.keys: dict[int, tuple[str, int]] = {}   # id of a statement -> (text, k)
        # id of a statement moved by the last parse -> (the one it moved from, lines, and
        # ids of the old syntax nodes -> the new ones)
        self.moved: dict[int, tuple[A.Stmt, int, dict[int, object]]] = {}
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
        keys: dict[int, tuple[str, int]] = {}
        moved: dict[int, tuple[A.Stmt, int, dict[int, object]]] = {}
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
                    lines, new = line - was[0], []
                    for old in was[1][0]:
                        nodes: dict[int, object] = {}
                        new.append(shift(old, lines, nodes))
                        moved[id(new[-1])] = (old, lines, nodes)
                    got = tuple(new), ()
                    self.shifted += 1
                else:
                    got = _parse_piece(key, file)
            pieces[key] = got
            for k, stmt in enumerate(got[0]):
                keys[id(stmt)] = (key[0], k)
            stmts.extend(got[0])
            diags.extend(got[1])
        self._pieces, self.keys, self.moved = pieces, keys, moved
        self._moved = {(text, col): (line, got) for (text, line, col), got in pieces.items()}
        return A.Module(tuple(stmts), (), file), diags

    def key_of(self, stmt: object) -> tuple[str, int] | None:
        """A statement of the last parse as its text and its rank in its piece: two of the
        same key are the same syntax tree but for their spans."""
        return self.keys.get(id(stmt))


def _parse_piece(key: _Key, file: str) -> tuple[tuple[A.Stmt, ...], tuple[Diagnostic, ...]]:
    piece, line, col = key
    stmts, diags = parse_piece(piece, line, col, file)
    return tuple(stmts), tuple(diags)


_SPANNED = ("Node", "Span", "Interval", "Inf", "Timed")   # in the annotation: may hold spans


def shift(x, lines: int, nodes: dict[int, object] | None = None):
    """``x`` with every span ``lines`` lines further down (a node, a tuple, a span, None);
    ``nodes`` is given ``id(old) -> new`` of every syntax node."""
    shifter = _SHIFTERS.get(x.__class__)
    if shifter is None:
        shifter = _make_shifter(x.__class__)
    return shifter(x, lines, {} if nodes is None else nodes)


def _span(x: Span, lines: int, nodes) -> Span:
    return _new_span(x.file, x.line + lines, x.column, x.end_line + lines if x.end_line else 0,
                     x.end_column)


_SPAN_SLOTS = tuple(getattr(Span, f.name).__set__ for f in fields(Span))


def _new_span(file: str, line: int, column: int, end_line: int, end_column: int) -> Span:
    """``Span(...)``, its slots set directly (as :func:`_make_shifter` does)."""
    new = object.__new__(Span)
    a, b, c, d, e = _SPAN_SLOTS
    a(new, file)
    b(new, line)
    c(new, column)
    d(new, end_line)
    e(new, end_column)
    return new


def _tuple(x: tuple, lines: int, nodes) -> tuple:
    return tuple([shift(y, lines, nodes) for y in x])


def _same(x, lines: int, nodes):
    return x


def _make_shifter(cls: type):
    """The shifter of a syntax node class, written out field by field: a span is moved in
    place, a child goes to its class's shifter (a generic walk with getattr took a third
    of a re-check after a new line)."""
    if not is_dataclass(cls):
        _SHIFTERS[cls] = _same
        return _same
    args = []
    for f in fields(cls):
        kind = str(f.type)
        if kind == "Span | None":
            args.append(f"None if x.{f.name} is None else Span(x.{f.name}.file, "
                        f"x.{f.name}.line + d, x.{f.name}.column, x.{f.name}.end_line + d "
                        f"if x.{f.name}.end_line else 0, x.{f.name}.end_column)")
        elif any(w in kind for w in _SPANNED):
            args.append(f"shift(x.{f.name}, d, m)")
        else:
            args.append(f"x.{f.name}")
    # the fields are set through their slots: a frozen dataclass's __init__ sets each with
    # object.__setattr__, which was most of the time
    sets = "".join(f"    set_{f.name}(new, {arg})\n" for f, arg in zip(fields(cls), args))
    code = f"def shifter(x, d, m):\n    new = m[id(x)] = new_(cls)\n{sets}    return new\n"
    scope: dict = {"cls": cls, "shift": shift, "Span": _new_span, "new_": object.__new__}
    scope.update({f"set_{f.name}": getattr(cls, f.name).__set__ for f in fields(cls)})
    exec(code, scope)                          # noqa: S102 - our own dataclass fields only
    _SHIFTERS[cls] = scope["shifter"]
    return scope["shifter"]


_SHIFTERS: dict[type, object] = {Span: _span, tuple: _tuple, type(None): _same, str: _same,
                                 int: _same, float: _same, bool: _same}
