"""What the language server knows of one .tbt file: its tokens, its definitions and every
occurrence of a name, with positions as an editor counts them.

Nothing here needs pygls: the server (:mod:`tbtc.lsp.server`) only translates these
plain values into protocol messages.  Positions inside this package are tbtc's (1-based
line and column, columns in characters, an end column one past the last character);
:class:`Source` converts them to the protocol's (0-based, columns in UTF-16 code units).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, fields
from pathlib import Path

from tbtc.span import Span
from tbtc.syntax import ast as A
from tbtc.syntax.fastparse import KEYWORDS

__all__ = ["Source", "Token", "tokens", "Def", "Occurrence", "FileIndex", "StmtIndex",
           "index_module", "index_statement",
           "OPERATOR_KEYWORDS", "FUTURE_KEYWORDS", "word_at"]

# keywords that other branches are adding to the grammar (past time, quantifiers,
# release): highlighted and completed already, and harmless while the parser lacks them
FUTURE_KEYWORDS = frozenset("Y O H S previous once historically since period all any sum "
                            "release R".split())
OPERATOR_KEYWORDS = frozenset(KEYWORDS - {"import", "signal", "const", "param", "let", "tbt",
                                          "real", "int", "bool"}) | FUTURE_KEYWORDS

_TOKEN = re.compile(
    r"(?P<comment>#[^\n]*)|(?P<string>\"[^\"\n]*\")"
    r"|(?P<number>(?:\d+\.(?!\.)\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<operator><->|->|<=|>=|==|!=|\.\.|[-+*/^<>!&|])"
    r"|(?P<punct>[()\[\],;:=])|(?P<other>[^ \t\f\r\n])")
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class Source:
    """A file's text, cut into lines, and the conversion of its positions to the protocol's."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.lines = text.split("\n")
        self.ascii = text.isascii()      # then a column is a UTF-16 offset, plus one

    def line(self, line: int) -> str:
        return self.lines[line - 1] if 1 <= line <= len(self.lines) else ""

    def to_lsp(self, line: int, column: int) -> tuple[int, int]:
        """tbtc's (line, column) to the protocol's (line, UTF-16 character)."""
        if self.ascii:
            return max(line - 1, 0), max(column - 1, 0)
        head = self.line(line)[:max(column - 1, 0)]
        units = len(head) if head.isascii() else len(head.encode("utf-16-le")) // 2
        return max(line - 1, 0), units

    def from_lsp(self, line: int, character: int) -> tuple[int, int]:
        """The protocol's (line, UTF-16 character) to tbtc's (line, column)."""
        text = self.line(line + 1)
        if text.isascii():
            return line + 1, min(character, len(text)) + 1
        units = 0
        for i, ch in enumerate(text):
            if units >= character:
                return line + 1, i + 1
            units += 2 if ord(ch) > 0xFFFF else 1
        return line + 1, len(text) + 1

    def span_range(self, span: Span | None) -> tuple[tuple[int, int], tuple[int, int]]:
        """A span as the protocol's (start, end); a span without an end covers its word."""
        if span is None:
            return (0, 0), (0, 0)
        start = self.to_lsp(span.line, span.column)
        if span.end_line and (span.end_line, span.end_column) > (span.line, span.column):
            return start, self.to_lsp(span.end_line, span.end_column)
        word = _WORD.match(self.line(span.line), max(span.column - 1, 0))
        width = word.end() - word.start() if word else 1
        return start, self.to_lsp(span.line, span.column + width)


@dataclass(frozen=True, slots=True)
class Token:
    kind: str            # comment, string, number, name, operator, punct
    text: str
    line: int
    column: int


def tokens(text: str) -> list[Token]:
    """Every token but white space, at tbtc positions (a token never spans lines)."""
    out: list[Token] = []
    line, line_start, last = 1, 0, 0
    count, rfind = text.count, text.rfind
    for m in _TOKEN.finditer(text):
        start = m.start()
        newlines = count("\n", last, start)
        if newlines:
            line += newlines
            line_start = rfind("\n", last, start) + 1
        last = start
        out.append(Token(m.lastgroup or "other", m.group(), line, start - line_start + 1))
    return out


def word_at(source: Source, line: int, column: int) -> tuple[str, int] | None:
    """The name or keyword under (or just before) the cursor, and the column it starts at."""
    text = source.line(line)
    for m in _WORD.finditer(text):
        if m.start() + 1 <= column <= m.end() + 1:
            return m.group(), m.start() + 1
    return None


@dataclass(frozen=True, slots=True)
class Def:
    """A definition: a signal, const, param, let, tbt, or a macro's formal parameter."""

    name: str
    kind: str            # signal, const, param, let, tbt, formal
    span: Span           # of the name
    stmt: A.Stmt
    owner: str | None = None      # the let a formal belongs to


@dataclass(frozen=True, slots=True)
class Occurrence:
    """A name written in the file; ``formal_of`` is the let whose parameter it names."""

    name: str
    span: Span
    is_def: bool
    formal_of: str | None = None

    @property
    def key(self) -> tuple[str, str | None]:
        return (self.name, self.formal_of)


class FileIndex:
    """The index of one file: its definitions, the names it writes and its operators.

    ``parts`` holds each statement's index; one of a statement that only moved is kept as
    the index it had and the lines it moved by, and is moved when first asked for (so a
    re-check after a new line at the top does not rebuild what nobody reads)."""

    def __init__(self, path: Path | None, source: Source, module: A.Module) -> None:
        self.path, self.source, self.module = path, source, module
        self.parts: dict[int, tuple[A.Stmt, StmtIndex | _Moved]] = {}
        self._joined: tuple[dict[str, Def], dict[tuple[str, str], Def], list[Occurrence],
                            list[tuple[Span, object, str | None]]] | None = None

    def part(self, key: int) -> StmtIndex:
        stmt, part = self.parts[key]
        if isinstance(part, _Moved):
            part = part.index()
            self.parts[key] = (stmt, part)
        return part

    def _join(self):
        if self._joined is None:
            defs: dict[str, Def] = {}
            formals: dict[tuple[str, str], Def] = {}
            occurrences: list[Occurrence] = []
            nodes: list[tuple[Span, object, str | None]] = []
            for key in self.parts:
                part = self.part(key)
                for d in part.defs:
                    defs.setdefault(d.name, d)
                for d in part.formals:
                    formals[(d.owner or "", d.name)] = d
                occurrences.extend(part.occurrences)
                nodes.extend(part.nodes)
            self._joined = defs, formals, occurrences, nodes
        return self._joined

    @property
    def defs(self) -> dict[str, Def]:
        return self._join()[0]

    @property
    def formals(self) -> dict[tuple[str, str], Def]:     # (let, name)
        return self._join()[1]

    @property
    def occurrences(self) -> list[Occurrence]:
        return self._join()[2]

    @property
    def nodes(self) -> list[tuple[Span, object, str | None]]:     # node, let
        return self._join()[3]

    def occurrence_at(self, line: int, column: int) -> Occurrence | None:
        for occ in self.occurrences:
            s = occ.span
            if s.line == line and s.column <= column <= s.end_column:
                return occ
        return None


def _name_span(file: str, line: int, column: int, name: str) -> Span:
    return Span(file, line, column, line, column + len(name))


_NODE_TYPES = (A.Number, A.Name, A.Call, A.Bool, A.Inf, A.Interval, A.Unary, A.Binary,
               A.Temporal, A.UntilNode, A.TreeCall)
_OPERATOR_NODES = (A.Temporal, A.UntilNode, A.TreeCall, A.Unary, A.Binary)
_FIELDS: dict[type, tuple[str, ...]] = {
    t: tuple(f.name for f in fields(t) if f.name != "span") for t in _NODE_TYPES}


def _children(node: object) -> list[object]:
    out: list[object] = []
    for name in _FIELDS.get(type(node), ()):
        v = getattr(node, name)
        if isinstance(v, tuple):
            out.extend(x for x in v if isinstance(x, _NODE_TYPES))
        elif isinstance(v, _NODE_TYPES):
            out.append(v)
    return out


def _formal_spans(stmt: A.LetStmt, source: Source) -> list[Span]:
    """Where the formals of ``let name(a, b) = ...`` are written (the AST keeps names only):
    the names between the parentheses after the macro's name."""
    if not stmt.formals or stmt.name_span is None:
        return []
    out: list[Span] = []
    line, start = stmt.name_span.line, stmt.name_span.end_column - 1
    while len(out) < len(stmt.formals) and line <= len(source.lines):
        text = source.line(line)
        stop = text.find(")", start)
        for m in _WORD.finditer(text, start, len(text) if stop < 0 else stop):
            out.append(_name_span(stmt.name_span.file, line, m.start() + 1, m.group()))
        if stop >= 0:
            break
        line, start = line + 1, 0
    return out if [s.end_column - s.column for s in out] == [len(f) for f in stmt.formals] \
        else []


@dataclass(frozen=True, slots=True)
class StmtIndex:
    """What one statement defines and names, in the order written."""

    defs: tuple[Def, ...]
    formals: tuple[Def, ...]
    occurrences: tuple[Occurrence, ...]
    nodes: tuple[tuple[Span, object, str | None], ...]


def index_statement(stmt: A.Stmt, source: Source) -> StmtIndex:
    named: list[tuple[str, Span | None, str]] = []
    match stmt:
        case A.SignalStmt(names=names, name_spans=spans):
            named = [(n, s, "signal") for n, s in zip(names, spans or ())]
        case A.ConstStmt() | A.ParamStmt() | A.LetStmt() | A.TbtStmt():
            kind = type(stmt).__name__.removesuffix("Stmt").lower()
            named = [(stmt.name, stmt.name_span, kind)]
    defs = [Def(name, kind, span, stmt) for name, span, kind in named if span is not None]
    occ = [Occurrence(d.name, d.span, True) for d in defs]
    formals: list[Def] = []
    owner = None
    if isinstance(stmt, A.LetStmt) and stmt.formals:
        owner = stmt.name
        for name, span in zip(stmt.formals, _formal_spans(stmt, source)):
            formals.append(Def(name, "formal", span, stmt, owner))
            occ.append(Occurrence(name, span, True, owner))
    nodes: list[tuple[Span, object, str | None]] = []
    for root in _roots(stmt):
        _walk(root, occ, nodes, set(getattr(stmt, "formals", None) or ()), owner)
    occ.sort(key=lambda o: (o.span.line, o.span.column))
    return StmtIndex(tuple(defs), tuple(formals), tuple(occ), tuple(nodes))


def index_module(module: A.Module, source: Source, path: Path | None,
                 known: dict[int, tuple[A.Stmt, StmtIndex]] | None = None,
                 moved: dict[int, tuple[A.Stmt, int, dict[int, object]]] | None = None
                 ) -> FileIndex:
    """The definitions and name occurrences of one parsed file (its imports not followed).

    ``known`` holds the statements indexed before (by ``id``): a statement the incremental
    parser kept is the same object, with the same positions, and is not walked again; one
    it moved (``moved``: the statement it was, by how many lines, and its nodes' new
    objects) has the old one's index, moved."""
    index = FileIndex(path, source, module)
    known, moved = known or {}, moved or {}
    for stmt in module.stmts:
        got = known.get(id(stmt))
        part: StmtIndex | _Moved
        if got is not None and got[0] is stmt:
            part = got[1]
        else:
            was = moved.get(id(stmt))
            old = known.get(id(was[0])) if was is not None else None
            part = _Moved(old[1], stmt, was[1], was[2]) if was is not None and \
                old is not None and old[0] is was[0] else index_statement(stmt, source)
        index.parts[id(stmt)] = (stmt, part)
    return index


class _Moved:
    """The index of a statement that moved by ``lines`` lines, made when first asked for
    (``nodes``: the moved statement's syntax nodes by the ids of the ones they were)."""

    __slots__ = ("was", "stmt", "lines", "maps")

    def __init__(self, was: StmtIndex | _Moved, stmt: A.Stmt, lines: int,
                 nodes: dict[int, object]) -> None:
        if isinstance(was, _Moved):          # moved again before anyone asked
            self.was, self.lines, self.maps = was.was, was.lines + lines, (*was.maps, nodes)
        else:
            self.was, self.lines, self.maps = was, lines, (nodes,)
        self.stmt = stmt

    def index(self) -> StmtIndex:
        node = self._node
        return _moved(self.was, self.stmt, self.lines, node)

    def _node(self, n: object) -> object:
        for m in self.maps:
            n = m[id(n)]
        return n


def _moved(part: StmtIndex, stmt: A.Stmt, lines: int, node) -> StmtIndex:
    """The index of a statement moved by ``lines`` lines (``node``: old node -> new)."""
    def span(s: Span) -> Span:
        return Span(s.file, s.line + lines, s.column, s.end_line + lines if s.end_line else 0,
                    s.end_column)

    return StmtIndex(
        tuple(Def(d.name, d.kind, span(d.span), stmt, d.owner) for d in part.defs),
        tuple(Def(d.name, d.kind, span(d.span), stmt, d.owner) for d in part.formals),
        tuple(Occurrence(o.name, span(o.span), o.is_def, o.formal_of)
              for o in part.occurrences),
        tuple((span(s), node(n), owner) for s, n, owner in part.nodes))


def _roots(stmt: A.Stmt) -> list[object]:
    match stmt:
        case A.SignalStmt(bounds=bounds):
            return list(bounds or ())
        case A.ConstStmt(value=v) | A.ParamStmt(value=v):
            return [v]
        case A.LetStmt(body=b) | A.TbtStmt(body=b):
            return [b]
    return []


def _walk(root: object, occ: list[Occurrence], nodes: list[tuple[Span, object, str | None]],
          formals: set[str], owner: str | None) -> None:
    stack = [root]
    while stack:
        node = stack.pop()
        span = getattr(node, "span", None)
        if isinstance(node, (A.Name, A.Call)) and span is not None:
            name = node.id if isinstance(node, A.Name) else node.name
            local = owner if name in formals else None
            occ.append(Occurrence(
                name, _name_span(span.file, span.line, span.column, name), False, local))
        elif span is not None and isinstance(node, _OPERATOR_NODES):
            nodes.append((span, node, owner))
        stack.extend(_children(node))
