"""Parse .tbt text into the surface syntax tree (:mod:`tbtc.syntax.ast`).

The grammar is ``grammar/tbt.lark`` (shipped in the wheel as ``tbtc/grammar/tbt.lark``).
Every statement starts with a keyword that appears nowhere else, so the text is
cut into statements before parsing: a syntax error in one statement does not
hide the errors of the others, and all are reported together.
"""
from __future__ import annotations

import functools
import re
from importlib import resources
from pathlib import Path

from lark import Lark, Token, Transformer_NonRecursive, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from tbtc.errors import Diagnostic, TbtSyntaxError
from tbtc.ir import Span
from tbtc.limits import MAX_DEPTH, syntax_depth, too_large
from tbtc.syntax import ast as A
from tbtc.syntax.explain import explain_unexpected
from tbtc.syntax.fastparse import fast_parse

__all__ = ["parse", "parse_piece", "grammar_text", "lark_parser", "statement_pieces"]

_STMT_START = re.compile(r'"[^"\n]*"|#[^\n]*|\b(signal|const|param|let|tbt|import|period)\b')
_COMMENT = re.compile(r'"[^"\n]*"|(#[^\n]*)')


def grammar_text() -> str:
    """The grammar, from the installed package data (or the source tree when run from a checkout)."""
    packaged = resources.files("tbtc").joinpath("grammar/tbt.lark")
    if packaged.is_file():
        return packaged.read_text(encoding="utf-8")
    source = Path(__file__).resolve().parents[2] / "grammar" / "tbt.lark"
    return source.read_text(encoding="utf-8")


@functools.cache
def lark_parser() -> Lark:
    return Lark(grammar_text(), parser="lalr", lexer="basic", propagate_positions=True,
                maybe_placeholders=True, start="start")


class _Where(str):
    """The file name, and where in it the statement being parsed starts: lark counts
    lines and columns from the start of the statement's own text, so positions are
    moved by that offset (the first line's columns also by the statement's column)."""

    line0: int = 0
    col0: int = 0

    def at(self, line: int, column: int) -> tuple[int, int]:
        return line + self.line0, column + (self.col0 if line == 1 else 0)


def _where(file: str, line: int, col: int) -> _Where:
    w = _Where(file)
    w.line0, w.col0 = line - 1, col - 1
    return w


def _sp(file: str, meta) -> Span:
    line, col = file.at(meta.line, meta.column) if isinstance(file, _Where) else \
        (meta.line, meta.column)
    end_line, end_col = file.at(meta.end_line, meta.end_column) if isinstance(file, _Where) \
        else (meta.end_line, meta.end_column)
    return Span(str(file), line, col, end_line, end_col)


def _tok_span(file: str, tok: Token) -> Span:
    end_line, end_col = tok.end_line or tok.line, tok.end_column or tok.column
    if isinstance(file, _Where):
        (line, col), (end_line, end_col) = file.at(tok.line, tok.column), \
            file.at(end_line, end_col)
        return Span(str(file), line, col, end_line, end_col)
    return Span(file, tok.line, tok.column, end_line, end_col)


_BIN = {"iff": A.BinKind.IFF, "implies": A.BinKind.IMPLIES, "or_": A.BinKind.OR,
        "and_": A.BinKind.AND, "lt": A.BinKind.LT, "le": A.BinKind.LE, "gt": A.BinKind.GT,
        "ge": A.BinKind.GE, "eq": A.BinKind.EQ, "ne": A.BinKind.NE, "add": A.BinKind.ADD,
        "sub": A.BinKind.SUB, "mul": A.BinKind.MUL, "div": A.BinKind.DIV, "pow": A.BinKind.POW}


@v_args(meta=True)
class _ToAst(Transformer_NonRecursive):
    """Builds surface nodes from the lark tree; one method per grammar alias.

    Non-recursive: a 10⁵-term chain is a 10⁵-deep lark tree (LALR itself is iterative)."""

    def __init__(self, file: str) -> None:
        super().__init__()
        self.file = file

    def __default__(self, data, children, meta):
        kind = _BIN.get(str(data))
        if kind is None:
            raise AssertionError(f"grammar rule without a builder: {data}")
        return A.Binary(kind, children[0], children[1], _sp(self.file, meta))

    # ---- statements
    def start(self, meta, children):
        return [c for c in children if c is not None]

    def import_stmt(self, meta, c):
        return A.Import(c[0][1:-1], _sp(self.file, meta))

    def signal_stmt(self, meta, c):
        names, spans, sizes = c[0]
        return A.SignalStmt(names, c[1], c[2], spans, _sp(self.file, meta), sizes)

    def name_list(self, meta, c):
        sizes = tuple(size for _, size in c)
        return (tuple(str(t) for t, _ in c), tuple(_tok_span(self.file, t) for t, _ in c),
                sizes if any(s is not None for s in sizes) else ())

    def sig_name(self, meta, c):
        return c[0], c[1]

    def sigtype(self, meta, c):
        return str(c[0])

    def bounds(self, meta, c):
        return (c[0], c[1])

    def const_stmt(self, meta, c):
        return A.ConstStmt(str(c[0]), c[1], _tok_span(self.file, c[0]), _sp(self.file, meta))

    def const_array(self, meta, c):
        return A.ConstStmt(str(c[0]), c[2], _tok_span(self.file, c[0]), _sp(self.file, meta),
                           c[1])

    def array(self, meta, c):
        return A.Array(tuple(c), _sp(self.file, meta))

    def param_stmt(self, meta, c):
        return A.ParamStmt(str(c[0]), c[1], _tok_span(self.file, c[0]), _sp(self.file, meta))

    def let_stmt(self, meta, c):
        return A.LetStmt(str(c[0]), c[1], c[2], _tok_span(self.file, c[0]), _sp(self.file, meta))

    def formals(self, meta, c):
        return tuple(str(t) for t in c if t is not None)

    def period_stmt(self, meta, c):
        return A.PeriodStmt(c[0], None if c[1] is None else str(c[1]), _sp(self.file, meta))

    def timed(self, meta, c):
        return A.Timed(c[0], str(c[1]), _sp(self.file, meta))

    def tbt_stmt(self, meta, c):
        return A.TbtStmt(str(c[0]), c[1], _tok_span(self.file, c[0]), _sp(self.file, meta))

    # ---- formulas
    def until(self, meta, c):
        return A.UntilNode(c[1], c[0], c[2], _sp(self.file, meta))

    def release(self, meta, c):
        return A.UntilNode(c[1], c[0], c[2], _sp(self.file, meta), release=True)
    def since(self, meta, c):
        return A.SinceNode(c[1], c[0], c[2], _sp(self.file, meta))

    def previous(self, meta, c):
        return A.Unary(A.UnKind.PREVIOUS, c[0], _sp(self.file, meta))

    def once(self, meta, c):
        return A.Temporal(A.TempKind.ONCE, c[0], c[1], _sp(self.file, meta))

    def historically(self, meta, c):
        return A.Temporal(A.TempKind.HISTORICALLY, c[0], c[1], _sp(self.file, meta))

    def not_(self, meta, c):
        return A.Unary(A.UnKind.NOT, c[0], _sp(self.file, meta))

    def next_(self, meta, c):
        return A.Unary(A.UnKind.NEXT, c[0], _sp(self.file, meta))

    def neg(self, meta, c):
        return A.Unary(A.UnKind.NEG, c[0], _sp(self.file, meta))

    def always(self, meta, c):
        return A.Temporal(A.TempKind.ALWAYS, c[0], c[1], _sp(self.file, meta))

    def eventually(self, meta, c):
        return A.Temporal(A.TempKind.EVENTUALLY, c[0], c[1], _sp(self.file, meta))

    def interval(self, meta, c):
        return A.Interval(c[0], c[1], _sp(self.file, meta))

    def inf(self, meta, c):
        return A.Inf(_sp(self.file, meta))

    # ---- atoms
    def number(self, meta, c):
        return A.Number(float(c[0]), str(c[0]), _sp(self.file, meta))

    def true(self, meta, c):
        return A.Bool(True, _sp(self.file, meta))

    def false(self, meta, c):
        return A.Bool(False, _sp(self.file, meta))

    def name(self, meta, c):
        return A.Name(str(c[0]), _sp(self.file, meta))

    def call(self, meta, c):
        return A.Call(str(c[0]), c[1], _sp(self.file, meta))

    def index(self, meta, c):
        return A.Index(str(c[0]), c[1], _sp(self.file, meta))

    def _quant(self, op, meta, c):
        lo, hi = c[1]
        return A.Quant(op, str(c[0]), lo, hi, c[2], _sp(self.file, meta))

    def q_all(self, meta, c):
        return self._quant(A.QuantKind.ALL, meta, c)

    def q_any(self, meta, c):
        return self._quant(A.QuantKind.ANY, meta, c)

    def q_sum(self, meta, c):
        return self._quant(A.QuantKind.SUM, meta, c)

    def q_minmax(self, meta, c):
        return self._quant(A.QuantKind(str(c[0])), meta, c[1:])

    def range(self, meta, c):
        return c[0], c[1]

    def args(self, meta, c):
        return tuple(x for x in c if x is not None)

    def seq(self, meta, c):
        return A.TreeCall(A.TreeKind.SEQ, (), c[0], _sp(self.file, meta))

    def fallback(self, meta, c):
        return A.TreeCall(A.TreeKind.FALLBACK, (), c[0], _sp(self.file, meta))

    def par(self, meta, c):
        return A.TreeCall(A.TreeKind.PAR, (c[0],), c[1], _sp(self.file, meta))

    def timeout(self, meta, c):
        return A.TreeCall(A.TreeKind.TIMEOUT, (c[0],), (c[1],), _sp(self.file, meta))

    def repeat(self, meta, c):
        return A.TreeCall(A.TreeKind.REPEAT, (c[0], c[1]), (c[2],), _sp(self.file, meta))

    def leaf(self, meta, c):
        return A.TreeCall(A.TreeKind.LEAF, (), (c[0],), _sp(self.file, meta))


class _Lines:
    """Line and column of offsets visited in increasing order, in O(text) for all of them
    (counting from the start of the text for each would be quadratic in a long file)."""

    def __init__(self, text: str) -> None:
        self.text, self.offset, self.line = text, 0, 1

    def at(self, offset: int) -> tuple[int, int]:
        self.line += self.text.count("\n", self.offset, offset)
        self.offset = offset
        return self.line, offset - (self.text.rfind("\n", 0, offset) + 1) + 1


def _chunks(text: str) -> list[tuple[int, int]]:
    starts = [m.start(1) for m in _STMT_START.finditer(text) if m.group(1)]
    if not starts:
        return [(0, len(text))]
    bounds = ([(0, starts[0])] if starts[0] > 0 else []) + \
        [(s, e) for s, e in zip(starts, starts[1:] + [len(text)])]
    return bounds


def _comments(text: str) -> tuple[A.Comment, ...]:
    out = []
    lines = _Lines(text)
    for m in _COMMENT.finditer(text):
        if m.group(1):
            line, _ = lines.at(m.start(1))
            before = text[text.rfind("\n", 0, m.start(1)) + 1:m.start(1)]
            out.append(A.Comment(m.group(1).rstrip(), line, before.strip() == ""))
    return tuple(out)


def _parse_chunk(text: str, start: int, end: int, where: tuple[int, int], file: str,
                 diags: list[Diagnostic]) -> list[A.Stmt]:
    line, col = where
    stmts = fast_parse(text[start:end], file, line, col)
    if stmts is None:
        try:
            tree = lark_parser().parse(text[start:end])
        except UnexpectedInput:
            # errors are explained on the text padded to its place (O(file) per broken
            # statement)
            padded = "\n" * (line - 1) + " " * (col - 1) + text[start:end]
            try:
                lark_parser().parse(padded)
            except UnexpectedInput as err:
                diags.append(explain_unexpected(err, padded, file, lark_parser()))
            return []
        stmts = _ToAst(_where(file, line, col)).transform(tree)
    if end - start <= MAX_DEPTH:
        # every node takes a token of its own and every token a character, so a statement
        # nests at most as deep as its text is long: short ones need no walk
        return stmts
    for stmt in stmts:
        depth, node = syntax_depth(stmt)
        if depth > MAX_DEPTH:
            diags.append(too_large(f"this statement nests {depth:,} levels deep", MAX_DEPTH,
                                   getattr(node, "span", None) or stmt.span,
                                   "split it into macros, or shorten the chain"))
            return []
    return stmts


def statement_pieces(text: str) -> list[tuple[int, int]]:
    """The (start, end) offsets of the pieces :func:`parse` parses one by one: one statement
    each, but a first piece before any statement (comments, white space).  The language
    server re-parses only the pieces an edit changed.

    >>> statement_pieces("# c\\nsignal x : real; tbt main = G x > 0")
    [(0, 4), (4, 21), (21, 39)]
    """
    return _chunks(text)


def parse_piece(piece: str, line: int, column: int, file: str = "<string>"
                ) -> tuple[list[A.Stmt], list[Diagnostic]]:
    """The statements of one piece of :func:`statement_pieces` that starts at ``line``:
    ``column`` of ``file``, and its syntax errors: what :func:`parse` makes of it in the
    whole text, in time of the piece alone."""
    diags: list[Diagnostic] = []
    return _parse_chunk(piece, 0, len(piece), (line, column), file, diags), diags


def parse(text: str, file: str = "<string>") -> A.Module:
    """Parse a whole .tbt file.

    Raises :class:`TbtSyntaxError` carrying one diagnostic per broken statement (a
    statement nested deeper than :data:`tbtc.limits.MAX_DEPTH` is one: "spec too large").

    >>> parse("signal x : real\\ntbt main = G x > 0").stmts[1].name
    'main'
    """
    diags: list[Diagnostic] = []
    stmts: list[A.Stmt] = []
    lines = _Lines(text)
    for start, end in _chunks(text):
        stmts.extend(_parse_chunk(text, start, end, lines.at(start), file, diags))
    if diags:
        raise TbtSyntaxError(diags)
    return A.Module(tuple(stmts), _comments(text), file)


# re-exported for the explain module's users
UNEXPECTED = (UnexpectedToken, UnexpectedCharacters, UnexpectedEOF)
