"""A hand-written parser for statements that are well formed: the fast path of :func:`parse`.

lark's LALR parser costs ~80 µs a term (tree building, position propagation, then a
transformer walk); a 10⁵-term chain took seconds.  This parser reads the same
grammar (``grammar/tbt.lark``) by precedence climbing in one pass over a regex
token stream and builds the surface nodes directly, with the spans lark's
``propagate_positions`` gives: a node starts at the start of its first child's
*container* and ends at the end of its last child's, where a parenthesized
expression's container is its outermost pair of parentheses.

It only ever *accepts*.  On anything it does not recognize (a token outside the
grammar, a token out of place, nesting deeper than even the deep thread's stack of
:mod:`tbtc.deep` holds) it returns ``None`` and the caller parses the statement with
lark, whose errors (:mod:`tbtc.syntax.explain`) stay the only ones a user sees.  The test suite
checks that both parsers build the same nodes with the same spans.
"""
from __future__ import annotations

import re
from collections.abc import Callable

from tbtc.deep import call_deep, in_deep_thread, paused_gc
from tbtc.ir import Span
from tbtc.syntax import ast as A

__all__ = ["fast_parse", "KEYWORDS", "PUNCTUATION"]

KEYWORDS = frozenset(
    "import signal real int bool in const param let tbt iff implies or and U until R release "
    "not G "
    "always F eventually X next inf true false seq fallback par parallel timeout repeat "
    "leaf all any sum Y O H S previous once historically since period".split())
"""Every anonymous string of the grammar that NAME would match: always a keyword."""

PUNCTUATION = ("<->", "->", "<=", ">=", "==", "!=", "..", ";", ",", ":", "[", "]", "=", "(", ")",
               "|", "&", "!", "<", ">", "+", "-", "*", "/", "^")
"""The grammar's other anonymous strings, longest first (lark's basic lexer order)."""

_TOKEN = re.compile(
    r"(?P<ws>[ \t\f\r\n]+)|(?P<comment>#[^\n]*)"
    r"|(?P<NUMBER>(?:\d+\.(?!\.)\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<MINMAX>(?:min|max)\b(?=\s*[A-Za-z_]))"
    r"|(?P<NAME>[A-Za-z_][A-Za-z0-9_]*)|(?P<STRING>\"[^\"\n]*\")"
    r"|(?P<punct>" + "|".join(re.escape(p) for p in PUNCTUATION) + ")", re.ASCII)

# spellings of one token: the parser sees the first
_SYNONYM = {"<->": "iff", "->": "implies", "|": "or", "&": "and", "!": "not",
            "until": "U", "release": "R", "always": "G", "eventually": "F", "next": "X",
            "parallel": "par", "since": "S", "historically": "H", "once": "O", "previous": "Y"}

_LOGIC = {"iff": (A.BinKind.IFF, 1, False), "implies": (A.BinKind.IMPLIES, 2, True),
          "or": (A.BinKind.OR, 3, False), "and": (A.BinKind.AND, 4, False)}
_ARITH = {"+": (A.BinKind.ADD, 1, False), "-": (A.BinKind.SUB, 1, False),
          "*": (A.BinKind.MUL, 2, False), "/": (A.BinKind.DIV, 2, False)}
_COMPARE = {"<": A.BinKind.LT, "<=": A.BinKind.LE, ">": A.BinKind.GT, ">=": A.BinKind.GE,
            "==": A.BinKind.EQ, "!=": A.BinKind.NE}
_PREFIX = {"not": A.UnKind.NOT, "X": A.UnKind.NEXT, "Y": A.UnKind.PREVIOUS}
_TEMPORAL = {"G": A.TempKind.ALWAYS, "F": A.TempKind.EVENTUALLY, "H": A.TempKind.HISTORICALLY,
             "O": A.TempKind.ONCE}
_BINARY_TEMPORAL = {"U": A.UntilNode, "S": A.SinceNode,
                    "R": lambda iv, left, right, span: A.UntilNode(iv, left, right, span, True)}
_TREES = {"seq": A.TreeKind.SEQ, "fallback": A.TreeKind.FALLBACK}
_STMT_NAMED = {"const": A.ConstStmt, "param": A.ParamStmt, "tbt": A.TbtStmt}
_QUANT = {"all": A.QuantKind.ALL, "any": A.QuantKind.ANY, "sum": A.QuantKind.SUM}


_PAUSE_GC_AT = 10_000
"""Characters of a statement from which the cyclic garbage collector pauses while it is
parsed (:func:`tbtc.deep.paused_gc`): its passes were 40% of a 10⁵-term chain's parse."""


class _Reject(Exception):
    """The text is not a statement this parser recognizes; lark will say why."""


Tok = tuple[str, str, int, int]   # kind, text, line, column (tokens never span lines)
Pos = tuple[int, int]
Parsed = tuple[object, Pos, Pos]  # a node and its container's start and end


def _tokens(text: str, line: int, col: int) -> list[Tok]:
    """Tokens at absolute positions: ``text`` starts at ``line``:``col`` of its file."""
    out: list[Tok] = []
    line_start = -(col - 1)        # offset of column 1 of the current line
    pos, n = 0, len(text)
    match = _TOKEN.match
    while pos < n:
        m = match(text, pos)
        if m is None:
            raise _Reject
        kind, word = m.lastgroup, m.group()
        if kind == "ws":
            newlines = word.count("\n")
            if newlines:
                line += newlines
                line_start = pos + word.rindex("\n") + 1
        elif kind != "comment":
            if kind == "NAME" and word in KEYWORDS or kind == "punct":
                kind = _SYNONYM.get(word, word)
            out.append((kind, word, line, pos - line_start + 1))
        pos = m.end()
    out.append(("$END", "", line, pos - line_start + 1))
    return out


class _Parser:
    """Precedence climbing over the grammar's levels, one method per level."""

    def __init__(self, toks: list[Tok], file: str) -> None:
        self.toks, self.i, self.file = toks, 0, file

    # ---- tokens
    def peek(self) -> str:
        return self.toks[self.i][0]

    def take(self, kind: str) -> Tok:
        tok = self.toks[self.i]
        if tok[0] != kind:
            raise _Reject
        self.i += 1
        return tok

    def span(self, start: Pos, end: Pos) -> Span:
        return Span(self.file, start[0], start[1], end[0], end[1])

    def tok_span(self, tok: Tok) -> Span:
        return Span(self.file, tok[2], tok[3], tok[2], tok[3] + len(tok[1]))

    @staticmethod
    def start(tok: Tok) -> Pos:
        return tok[2], tok[3]

    @staticmethod
    def end(tok: Tok) -> Pos:
        return tok[2], tok[3] + len(tok[1])

    # ---- statements
    def module(self) -> list[A.Stmt]:
        stmts: list[A.Stmt] = []
        while self.peek() != "$END":
            if self.peek() == ";":
                self.i += 1
            else:
                stmts.append(self.statement())
        return stmts

    def statement(self) -> A.Stmt:
        first = self.toks[self.i]
        self.i += 1
        kind = first[0]
        if kind == "import":
            path = self.take("STRING")
            return A.Import(path[1][1:-1], self.span(self.start(first), self.end(path)))
        if kind == "signal":
            return self.signal(first)
        if kind == "period":
            self.take("=")
            value, _, end = self.expr()
            unit = None
            if self.peek() == "NAME":
                tok = self.take("NAME")
                unit, end = tok[1], self.end(tok)
            return A.PeriodStmt(value, unit, self.span(self.start(first), end))
        name = self.take("NAME")
        if kind == "const" and self.peek() == "[":
            return self.const_array(first, name)
        if kind == "let":
            formals = self.formals() if self.peek() == "(" else None
        elif kind not in _STMT_NAMED:
            raise _Reject
        self.take("=")
        body, _, end = self.expr()
        where = self.span(self.start(first), end)
        if kind == "let":
            return A.LetStmt(name[1], formals, body, self.tok_span(name), where)
        return _STMT_NAMED[kind](name[1], body, self.tok_span(name), where)

    def const_array(self, first: Tok, name: Tok) -> A.ConstStmt:
        self.take("[")
        size = self.expr()[0]
        self.take("]")
        self.take("=")
        open_ = self.take("[")
        items = [self.expr()[0]]
        while self.peek() == ",":
            self.i += 1
            items.append(self.expr()[0])
        end = self.end(self.take("]"))
        return A.ConstStmt(name[1], A.Array(tuple(items), self.span(self.start(open_), end)),
                           self.tok_span(name), self.span(self.start(first), end), size)

    def sig_name(self) -> tuple[Tok, A.Node | None]:
        name = self.take("NAME")
        if self.peek() != "[":
            return name, None
        self.i += 1
        size = self.expr()[0]
        self.take("]")
        return name, size

    def signal(self, first: Tok) -> A.SignalStmt:
        named = [self.sig_name()]
        while self.peek() == ",":
            self.i += 1
            named.append(self.sig_name())
        names = [t for t, _ in named]
        sizes = tuple(size for _, size in named)
        self.take(":")
        sigtype = self.toks[self.i]
        if sigtype[0] not in ("real", "int", "bool"):
            raise _Reject
        self.i += 1
        bounds, end = None, self.end(sigtype)
        if self.peek() == "in":
            self.i += 1
            self.take("[")
            lo = self.expr()[0]
            self.take(",")
            hi = self.expr()[0]
            bounds, end = (lo, hi), self.end(self.take("]"))
        return A.SignalStmt(tuple(t[1] for t in names), sigtype[1], bounds,
                            tuple(self.tok_span(t) for t in names),
                            self.span(self.start(first), end),
                            sizes if any(z is not None for z in sizes) else ())

    def formals(self) -> tuple[str, ...]:
        self.take("(")
        names: list[str] = []
        if self.peek() == "NAME":
            names.append(self.take("NAME")[1])
            while self.peek() == ",":
                self.i += 1
                names.append(self.take("NAME")[1])
        self.take(")")
        return tuple(names)

    # ---- formulas: iff < implies (right) < or < and, over until-level operands
    def expr(self) -> Parsed:
        return self._climb(_LOGIC, self.until, 1)

    def _climb(self, table: dict, operand: Callable[[], Parsed], min_prec: int) -> Parsed:
        """``operand`` (op ``operand``)* by precedence climbing over the operators of
        ``table`` (token -> (kind, precedence, right-associative)) of precedence ≥ min_prec."""
        left = operand()
        while True:
            op = table.get(self.peek())
            if op is None or op[1] < min_prec:
                return left
            kind, prec, right_assoc = op
            self.i += 1
            right = self._climb(table, operand, prec if right_assoc else prec + 1)
            left = (A.Binary(kind, left[0], right[0], self.span(left[1], right[2])),
                    left[1], right[2])

    def until(self) -> Parsed:
        # unary ((U|S) [interval] unary)*, folded to the right: a U b S c = a U (b S c)
        operands, intervals, kinds = [self.unary()], [], []
        while self.peek() in _BINARY_TEMPORAL:
            kinds.append(_BINARY_TEMPORAL[self.peek()])
            self.i += 1
            intervals.append(self.interval() if self.peek() == "[" else None)
            operands.append(self.unary())
        right = operands.pop()
        while operands:
            left = operands.pop()
            right = (kinds.pop()(intervals.pop(), left[0], right[0],
                                 self.span(left[1], right[2])), left[1], right[2])
        return right

    def unary(self) -> Parsed:
        tok = self.toks[self.i]
        kind = tok[0]
        if kind in _PREFIX:
            self.i += 1
            arg = self.unary()
            return (A.Unary(_PREFIX[kind], arg[0], self.span(self.start(tok), arg[2])),
                    self.start(tok), arg[2])
        if kind in _TEMPORAL:
            self.i += 1
            interval = self.interval() if self.peek() == "[" else None
            arg = self.unary()
            return (A.Temporal(_TEMPORAL[kind], interval, arg[0],
                               self.span(self.start(tok), arg[2])), self.start(tok), arg[2])
        left = self.arith()
        op = _COMPARE.get(self.peek())
        if op is None:
            return left
        self.i += 1
        right = self.arith()
        return A.Binary(op, left[0], right[0], self.span(left[1], right[2])), left[1], right[2]

    def interval(self) -> A.Interval:
        first = self.take("[")
        lo = self.time()
        self.take(",")
        hi = self.bound()
        return A.Interval(lo, hi, self.span(self.start(first), self.end(self.take("]"))))

    def bound(self) -> A.Node | A.Timed | A.Inf:
        if self.peek() == "inf":
            tok = self.toks[self.i]
            self.i += 1
            return A.Inf(self.tok_span(tok))
        return self.time()

    def time(self) -> A.Node | A.Timed:
        """``expr [NAME]``: an expression, or a duration with its unit."""
        value, start, end = self.expr()
        if self.peek() != "NAME":
            return value
        unit = self.take("NAME")
        return A.Timed(value, unit[1], self.span(start, self.end(unit)))

    # ---- expressions: + - < * / < unary minus < ^ (right, its exponent a factor)
    def arith(self) -> Parsed:
        return self._climb(_ARITH, self.factor, 1)

    def factor(self) -> Parsed:
        tok = self.toks[self.i]
        if tok[0] == "-":
            self.i += 1
            arg = self.factor()
            return (A.Unary(A.UnKind.NEG, arg[0], self.span(self.start(tok), arg[2])),
                    self.start(tok), arg[2])
        base = self.atom()
        if self.peek() != "^":
            return base
        self.i += 1
        exp = self.factor()
        return (A.Binary(A.BinKind.POW, base[0], exp[0], self.span(base[1], exp[2])),
                base[1], exp[2])

    # ---- atoms
    def atom(self) -> Parsed:
        tok = self.toks[self.i]
        self.i += 1
        kind, start = tok[0], self.start(tok)
        if kind == "NUMBER":
            return A.Number(float(tok[1]), tok[1], self.tok_span(tok)), start, self.end(tok)
        if kind in ("true", "false"):
            return A.Bool(kind == "true", self.tok_span(tok)), start, self.end(tok)
        if kind == "NAME":
            if self.peek() == "[":
                self.i += 1
                index = self.expr()[0]
                end = self.end(self.take("]"))
                return A.Index(tok[1], index, self.span(start, end)), start, end
            if self.peek() != "(":
                return A.Name(tok[1], self.tok_span(tok)), start, self.end(tok)
            args, end = self.args()
            return A.Call(tok[1], args, self.span(start, end)), start, end
        if kind in _QUANT or kind == "MINMAX":
            return self.quantifier(_QUANT.get(kind) or A.QuantKind(tok[1]), start)
        if kind == "(":
            inner = self.expr()
            return inner[0], start, self.end(self.take(")"))
        if kind in _TREES:
            args, end = self.args()
            return A.TreeCall(_TREES[kind], (), args, self.span(start, end)), start, end
        if kind == "par":
            self.take("[")
            count = self.expr()[0]
            self.take("]")
            args, end = self.args()
            return A.TreeCall(A.TreeKind.PAR, (count,), args, self.span(start, end)), start, end
        if kind == "timeout":
            self.take("[")
            limit = self.time()
            self.take("]")
            body, end = self.paren_expr()
            return (A.TreeCall(A.TreeKind.TIMEOUT, (limit,), (body,), self.span(start, end)),
                    start, end)
        if kind == "repeat":
            self.take("[")
            lo = self.expr()[0]
            self.take(",")
            hi = self.bound()
            self.take("]")
            body, end = self.paren_expr()
            return (A.TreeCall(A.TreeKind.REPEAT, (lo, hi), (body,), self.span(start, end)),
                    start, end)
        if kind == "leaf":
            body, end = self.paren_expr()
            return A.TreeCall(A.TreeKind.LEAF, (), (body,), self.span(start, end)), start, end
        raise _Reject

    def quantifier(self, op: A.QuantKind, start: Pos) -> Parsed:
        """``op var in lo..hi: body``, the body parsed at the loosest level (as far right as
        it goes: lark resolves the shift/reduce conflicts after it as shifts)."""
        var = self.take("NAME")
        self.take("in")
        lo = self.arith()[0]
        self.take("..")
        hi = self.arith()[0]
        self.take(":")
        body = self.expr()
        return (A.Quant(op, var[1], lo, hi, body[0], self.span(start, body[2])), start,
                body[2])

    def args(self) -> tuple[tuple[A.Node, ...], Pos]:
        """``( [expr ("," expr)*] )``: the arguments and the end of the ``)``."""
        self.take("(")
        out: list[A.Node] = []
        if self.peek() != ")":
            out.append(self.expr()[0])
            while self.peek() == ",":
                self.i += 1
                out.append(self.expr()[0])
        return tuple(out), self.end(self.take(")"))

    def paren_expr(self) -> tuple[A.Node, Pos]:
        self.take("(")
        body = self.expr()[0]
        return body, self.end(self.take(")"))


def fast_parse(text: str, file: str, line: int = 1, col: int = 1) -> list[A.Stmt] | None:
    """The statements of ``text`` (which starts at ``line``:``col`` of ``file``), or None
    where the text is not well formed (a statement nested deeper than a
    thread's default stack allows is parsed again on the deep thread).

    >>> [type(s).__name__ for s in fast_parse("signal x : real; tbt main = F x > 0", "a.tbt")]
    ['SignalStmt', 'TbtStmt']
    >>> fast_parse("tbt main = x >", "a.tbt") is None
    True
    """
    try:
        with paused_gc(len(text) > _PAUSE_GC_AT):
            return _Parser(_tokens(text, line, col), file).module()
    except _Reject:
        return None
    except RecursionError:
        if in_deep_thread():
            return None
        return call_deep(fast_parse, text, file, line, col)
