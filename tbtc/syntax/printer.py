"""The canonical pretty-printer.

:func:`format_module` prints a surface module (what ``tbtc fmt`` writes: macros,
consts and comments kept); :func:`print_spec` prints a checked spec by first
turning it back into a surface module (labels become ``let`` statements).
Parentheses are inserted exactly where precedence needs them, so
``parse(format_module(m)) == m`` and ``check(print_spec(s)) == s``.
"""
from __future__ import annotations

from functools import singledispatch

from tbtc import ir
from tbtc.deep import deep
from tbtc.syntax import ast as A

__all__ = ["format_module", "format_node", "print_node", "print_spec", "spec_to_module", "WIDTH"]

WIDTH = 88
_P_UNTIL, _P_UNARY, _P_CMP, _P_SUM, _P_PRODUCT, _P_NEG, _P_POW, _P_ATOM = 5, 6, 7, 8, 9, 10, 11, 12
_RIGHT_ASSOC = {A.BinKind.IMPLIES, A.BinKind.POW}


def _num_text(v: float) -> str:
    if float(v).is_integer() and abs(v) < 1e15:
        return str(int(v))
    return repr(float(v))


def _prec(node) -> int:
    match node:
        case A.Binary(op=op):
            return op.prec
        case A.UntilNode() | A.SinceNode():
            return _P_UNTIL
        case A.Temporal() | A.Unary(op=A.UnKind.NOT | A.UnKind.NEXT | A.UnKind.PREVIOUS):
            return _P_UNARY
        case A.Unary(op=A.UnKind.NEG):
            return _P_NEG
        case A.Quant():             # its body extends to the right: parenthesized as an operand
            return 0
    return _P_ATOM


def _operand_prec(node: A.Binary) -> tuple[int, int]:
    p = node.op.prec
    if node.op in (A.BinKind.LT, A.BinKind.LE, A.BinKind.GT, A.BinKind.GE, A.BinKind.EQ,
                   A.BinKind.NE):
        return _P_SUM, _P_SUM
    if node.op is A.BinKind.POW:
        return _P_ATOM, _P_NEG
    if node.op in _RIGHT_ASSOC:
        return p + 1, p
    return p, p + 1


MAX_INDENT = 160
"""Indentation stops growing here: 10⁴ nested seqs would otherwise print O(depth²) spaces."""


def _deeper(indent: int) -> int:
    return indent + 4 if indent < MAX_INDENT else indent


class _Doc:
    """Text kept as its pieces (strings and smaller docs), with its length and whether it
    breaks lines: a parent measures and wraps its children's text without copying it, and
    the characters are joined once (:func:`_flat`).  Copying the text at every level was
    O(depth × length): 10⁴ nested seqs took seconds."""

    __slots__ = ("parts", "size", "broken")

    def __init__(self, parts: list[str | _Doc]) -> None:
        self.parts = parts
        self.size = sum(_size(p) for p in parts)
        self.broken = any(_broken(p) for p in parts)


def _size(text: str | _Doc) -> int:
    return len(text) if isinstance(text, str) else text.size


def _broken(text: str | _Doc) -> bool:
    return "\n" in text if isinstance(text, str) else text.broken


def _joined(items: list[str | _Doc], sep: str) -> list[str | _Doc]:
    out: list[str | _Doc] = []
    for i, item in enumerate(items):
        if i:
            out.append(sep)
        out.append(item)
    return out


def _flat(text: str | _Doc) -> str:
    """The characters of a doc, in one pass without recursion."""
    if isinstance(text, str):
        return text
    out: list[str] = []
    stack: list[str | _Doc] = [text]
    while stack:
        top = stack.pop()
        if isinstance(top, str):
            out.append(top)
        else:
            stack.extend(reversed(top.parts))
    return "".join(out)


def format_node(node, need: int = 0, indent: int = 0) -> str:
    """One node as text, parenthesised when its precedence is below ``need``."""
    return _flat(_node(node, need, indent))


def _node(node, need: int = 0, indent: int = 0) -> str | _Doc:
    text = _fmt(node, indent)
    return _Doc(["(", text, ")"]) if _prec(node) < need else text


def _interval(iv: A.Interval | None) -> str | _Doc:
    if iv is None:
        return ""
    hi = "inf" if isinstance(iv.hi, A.Inf) else _node(iv.hi)
    return _Doc(["[", _node(iv.lo), ", ", hi, "]"])


@singledispatch
def _fmt(node, indent: int) -> str | _Doc:
    raise TypeError(f"cannot print {node!r}")


@_fmt.register
def _(node: A.Number, indent):
    return node.text or _num_text(node.value)


@_fmt.register
def _(node: A.Name, indent):
    return node.id


@_fmt.register
def _(node: A.Bool, indent):
    return "true" if node.value else "false"


@_fmt.register
def _(node: A.Inf, indent):
    return "inf"


@_fmt.register
def _(node: A.Call, indent):
    return _Doc([f"{node.name}(", *_joined([_node(a, 0, indent) for a in node.args], ", "),
                 ")"])


@_fmt.register
def _(node: A.Index, indent):
    return _Doc([f"{node.name}[", _node(node.index, 0, indent), "]"])


@_fmt.register
def _(node: A.Quant, indent):
    return _Doc([f"{node.op.value} {node.var} in ", _node(node.lo, _P_SUM, indent), "..",
                 _node(node.hi, _P_SUM, indent), ": ", _node(node.body, 0, indent)])


@_fmt.register
def _(node: A.Unary, indent):
    if node.op is A.UnKind.NEG:
        return _Doc(["-", _node(node.arg, _P_NEG, indent)])
    return _Doc([f"{node.op.value} ", _node(node.arg, _P_UNARY, indent)])


@_fmt.register
def _(node: A.Binary, indent):
    # The left spine of operators that need no parentheses on their left operand, as one
    # line: a 10⁵-term chain is formatted once, not once per prefix (O(n²) text).  Each
    # operand is formatted once, at the indent a broken chain would give it; a text of
    # one line is the same at any indent, and one that breaks there cannot fit inline.
    spine, cur = [], node
    while True:
        lp, rp = _operand_prec(cur)
        spine.append((cur, rp))
        if not (isinstance(cur.left, A.Binary) and _prec(cur.left) >= lp):
            break
        cur = cur.left
    inner = _deeper(indent)
    first = _node(cur.left, lp, inner)
    rights = [(c.op, _node(c.right, r, inner)) for c, r in reversed(spine)]
    inline = _Doc([first, *(p for op, t in rights for p in (f" {op.symbol} ", t))])
    if (indent + inline.size <= WIDTH and not inline.broken) or \
            node.op not in (A.BinKind.AND, A.BinKind.OR):
        return inline
    # a long chain of `and` / `or`: one operand per line, the operator first
    k = next((i for i, (c, _) in enumerate(spine) if c.op is not node.op), len(spine))
    if k == len(spine):
        head = first
    else:                               # the chain of this operator ends at spine[k - 1]
        head = _node(spine[k - 1][0].left, _operand_prec(spine[k - 1][0])[0], inner)
    items = [head] + [t for _, t in rights[len(spine) - k:]]
    sep = "\n" + " " * inner + node.op.symbol + " "
    return _Doc(_joined(items, sep))


@_fmt.register
def _(node: A.Temporal, indent):
    return _Doc([node.op.value, _interval(node.interval), " ",
                 _node(node.arg, _P_UNARY, indent)])


@_fmt.register
def _(node: A.UntilNode, indent):
    return _Doc([_node(node.left, _P_UNARY, indent), " R" if node.release else " U",
                 _interval(node.interval), " ",
                 _node(node.right, _P_UNTIL, indent)])


@_fmt.register
def _(node: A.Timed, indent):
    return _Doc([_node(node.value, 0, indent), f" {node.unit}"])


@_fmt.register
def _(node: A.SinceNode, indent):
    return _Doc([_node(node.left, _P_UNARY, indent), " S", _interval(node.interval), " ",
                 _node(node.right, _P_UNTIL, indent)])


@_fmt.register
def _(node: A.TreeCall, indent):
    params = ""
    if node.params:
        params = "[" + ", ".join(format_node(p) for p in node.params) + "]"
    head = node.kind.value + params
    inner = _deeper(indent)
    # each child formatted once (twice per level would be 2^depth): see the Binary rule
    texts = [_node(a, 0, inner) for a in node.args]
    width = len(head) + 2 + sum(_size(t) + 2 for t in texts) - 2
    if indent + width <= WIDTH and not any(_broken(t) for t in texts):
        return _Doc([f"{head}(", *_joined(texts, ", "), ")"])
    return _Doc([f"{head}(\n" + " " * inner, *_joined(texts, ",\n" + " " * inner),
                 "\n" + " " * indent + ")"])


# ------------------------------------------------------------------ statements
def _bounds(b: tuple | None) -> str:
    return "" if b is None else f" in [{format_node(b[0])}, {format_node(b[1])}]"


@singledispatch
def _stmt(stmt) -> str:
    raise TypeError(f"cannot print {stmt!r}")


@_stmt.register
def _(s: A.Import):
    return f'import "{s.path}"'


@_stmt.register
def _(s: A.SignalStmt):
    names = [n if k is None else f"{n}[{format_node(k)}]"
             for n, k in zip(s.names, s.sizes or [None] * len(s.names))]
    return f"signal {', '.join(names)} : {s.type}{_bounds(s.bounds)}"


@_stmt.register
def _(s: A.ConstStmt):
    if s.size is not None and isinstance(s.value, A.Array):
        items = ", ".join(format_node(e) for e in s.value.items)
        return f"const {s.name}[{format_node(s.size)}] = [{items}]"
    return f"const {s.name} = {format_node(s.value)}"


@_stmt.register
def _(s: A.ParamStmt):
    return f"param {s.name} = {format_node(s.value)}"


@_stmt.register
def _(s: A.PeriodStmt):
    return f"period = {format_node(s.value)}" + (f" {s.unit}" if s.unit else "")


@_stmt.register
def _(s: A.LetStmt):
    formals = "" if s.formals is None else f"({', '.join(s.formals)})"
    return f"let {s.name}{formals} = {format_node(s.body, 0, 0)}"


@_stmt.register
def _(s: A.TbtStmt):
    return f"tbt {s.name} = {format_node(s.body, 0, 0)}"


@deep      # the printer recurses once per level of nesting (tbtc.deep)
def format_module(module: A.Module) -> str:
    """Canonical text of a module: one statement per line, comments kept in place.

    Own-line comments stay before the statement they precede; a comment at the end
    of a statement's last line stays there; comments inside a multi-line statement
    move above it.  One blank line is kept wherever the source had blank lines.
    """
    comments = sorted(module.comments, key=lambda c: c.line)
    out: list[str] = []
    last = None          # the source line of what was emitted last

    def emit(text: str, first: int, final: int) -> None:
        nonlocal last
        if last is not None and first > last + 1:
            out.append("")
        out.append(text)
        last = max(final, last or 0)

    ci = 0
    for stmt in module.stmts:
        start = stmt.span.line if stmt.span else (last or 0) + 1
        end = stmt.span.end_line if stmt.span else start
        while ci < len(comments) and (comments[ci].line < end or
                                      comments[ci].line == end and comments[ci].own_line):
            emit(comments[ci].text, comments[ci].line, comments[ci].line)
            ci += 1
        trailing = ""
        if ci < len(comments) and comments[ci].line == end:
            trailing = f"  {comments[ci].text}"
            ci += 1
        emit(_stmt(stmt) + trailing, start, end)
    for c in comments[ci:]:
        emit(c.text, c.line, c.line)
    return "\n".join(out) + "\n" if out else ""


# ------------------------------------------------------------------ IR -> surface
def _num(v: float) -> A.Node:
    if v < 0 or (v == 0 and str(v).startswith("-")):
        return A.Unary(A.UnKind.NEG, A.Number(-v, _num_text(-v)))
    return A.Number(v, _num_text(v))


def _iv(lo: int, hi: int | None) -> A.Interval | None:
    if lo == 0 and hi is None:
        return None
    return A.Interval(A.Number(lo, str(lo)), A.Inf() if hi is None else A.Number(hi, str(hi)))


_ARITH = {ir.ArithOp.ADD: A.BinKind.ADD, ir.ArithOp.SUB: A.BinKind.SUB,
          ir.ArithOp.MUL: A.BinKind.MUL, ir.ArithOp.DIV: A.BinKind.DIV,
          ir.ArithOp.POW: A.BinKind.POW}
_CMP = {ir.Cmp.LT: A.BinKind.LT, ir.Cmp.LE: A.BinKind.LE, ir.Cmp.GT: A.BinKind.GT,
        ir.Cmp.GE: A.BinKind.GE, ir.Cmp.EQ: A.BinKind.EQ, ir.Cmp.NE: A.BinKind.NE}
_LOGIC = {ir.And: A.BinKind.AND, ir.Or: A.BinKind.OR, ir.Implies: A.BinKind.IMPLIES,
          ir.Iff: A.BinKind.IFF}


def _to_ast(node, lets: dict[str, tuple[object, A.LetStmt]], order: list[A.LetStmt]) -> A.Node:
    label = getattr(node, "label", None)
    if label is not None and (label not in lets or lets[label][0] == node):
        if label not in lets:
            body = _unlabelled(node, lets, order)
            stmt = A.LetStmt(label, None, body)
            lets[label] = (node, stmt)
            order.append(stmt)
        return A.Name(label)
    return _unlabelled(node, lets, order)


def _unlabelled(node, lets, order) -> A.Node:
    r = lambda x: _to_ast(x, lets, order)  # noqa: E731
    match node:
        case ir.Num(value=v):
            return _num(v)
        case ir.Var(name=n) | ir.BoolVar(name=n):
            return _signal_ref(n)
        case ir.Neg(arg=a):
            return A.Unary(A.UnKind.NEG, r(a))
        case ir.BinOp(op=op, left=a, right=b):
            return A.Binary(_ARITH[op], r(a), r(b))
        case ir.Call(func=f, args=args):
            return A.Call(f.fname, tuple(r(a) for a in args))
        case ir.BoolConst(value=v):
            return A.Bool(v)
        case ir.Compare(op=op, left=a, right=b):
            return A.Binary(_CMP[op], r(a), r(b))
        case ir.Not(arg=a):
            return A.Unary(A.UnKind.NOT, r(a))
        case ir.Next(arg=a):
            return A.Unary(A.UnKind.NEXT, r(a))
        case ir.And() | ir.Or() | ir.Implies() | ir.Iff():
            return A.Binary(_LOGIC[type(node)], r(node.left), r(node.right))
        case ir.Always(lo=lo, hi=hi, arg=a):
            return A.Temporal(A.TempKind.ALWAYS, _iv(lo, hi), r(a))
        case ir.Eventually(lo=lo, hi=hi, arg=a):
            return A.Temporal(A.TempKind.EVENTUALLY, _iv(lo, hi), r(a))
        case ir.Until(lo=lo, hi=hi, left=a, right=b):
            return A.UntilNode(_iv(lo, hi), r(a), r(b))
        case ir.Release(lo=lo, hi=hi, left=a, right=b):
            return A.UntilNode(_iv(lo, hi), r(a), r(b), release=True)
        case ir.Previous(arg=a):
            return A.Unary(A.UnKind.PREVIOUS, r(a))
        case ir.Once(lo=lo, hi=hi, arg=a):
            return A.Temporal(A.TempKind.ONCE, _iv(lo, hi), r(a))
        case ir.Historically(lo=lo, hi=hi, arg=a):
            return A.Temporal(A.TempKind.HISTORICALLY, _iv(lo, hi), r(a))
        case ir.Since(lo=lo, hi=hi, left=a, right=b):
            return A.SinceNode(_iv(lo, hi), r(a), r(b))
        case ir.Leaf(formula=f):
            return r(f)
        case ir.Sequence(children=cs):
            return A.TreeCall(A.TreeKind.SEQ, (), tuple(r(c) for c in cs))
        case ir.Fallback(children=cs):
            return A.TreeCall(A.TreeKind.FALLBACK, (), tuple(r(c) for c in cs))
        case ir.Parallel(m=m, children=cs):
            return A.TreeCall(A.TreeKind.PAR, (A.Number(m, str(m)),), tuple(r(c) for c in cs))
        case ir.Timeout(t=t, child=c):
            return A.TreeCall(A.TreeKind.TIMEOUT, (A.Number(t, str(t)),), (r(c),))
        case ir.Repeat(lo=lo, hi=hi, child=c):
            hi_node = A.Inf() if hi is None else A.Number(hi, str(hi))
            return A.TreeCall(A.TreeKind.REPEAT, (A.Number(lo, str(lo)), hi_node), (r(c),))
    raise TypeError(f"cannot print {node!r}")


def _signal_ref(name: str) -> A.Node:
    """``hx[3]`` (an element of an indexed signal, tbtc.elaborate_index) or a plain name."""
    base, bracket, rest = name.partition("[")
    if not bracket:
        return A.Name(name)
    k = int(rest[:-1])
    return A.Index(base, A.Number(k, str(k)))


def _signal_stmts(signals: tuple[ir.SignalDecl, ...]) -> list[A.SignalStmt]:
    """One statement per signal, the elements of an indexed one folded into ``hx[K]``."""
    out: list[A.SignalStmt] = []
    for s in signals:
        bounds = None
        if s.lo is not None and s.hi is not None and s.type is not ir.SigType.BOOL:
            bounds = (_num(s.lo), _num(s.hi))
        base, bracket, _ = s.name.partition("[")
        if not bracket:
            out.append(A.SignalStmt((s.name,), s.type.value, bounds))
            continue
        last = out[-1] if out else None
        if last is not None and last.sizes and last.names == (base,) and \
                last.type == s.type.value and last.bounds == bounds:
            k = int(last.sizes[0].value) + 1
            out[-1] = A.SignalStmt((base,), s.type.value, bounds, sizes=(A.Number(k, str(k)),))
        else:
            out.append(A.SignalStmt((base,), s.type.value, bounds, sizes=(A.Number(1, "1"),)))
    return out


def print_node(node: ir.Expr | ir.Formula) -> str:
    """An IR expression or formula as source text.

    >>> print_node(ir.Compare(ir.Cmp.GT, ir.Call(ir.Func.SQRT, (ir.Var("x"),)), ir.Num(0.0)))
    'sqrt(x) > 0'
    """
    return format_node(_unlabelled(node, {}, []))


def spec_to_module(spec: ir.Spec) -> A.Module:
    """A surface module whose check gives back ``spec`` (labels become ``let``s)."""
    stmts: list[A.Stmt] = list(_signal_stmts(spec.signals))
    for name, value in spec.params:
        # intervals are samples in the IR: the period only keeps its value (and -D period=)
        stmts.append(A.PeriodStmt(_num(value), "s") if name == "period" else
                     A.ParamStmt(name, _num(value)))
    lets: dict[str, tuple[object, A.LetStmt]] = {}
    for decl in spec.tbts:
        order: list[A.LetStmt] = []
        body = _unlabelled(decl.tree, lets, order) if decl.tree.label is None else \
            _to_ast(decl.tree, lets, order)
        stmts.extend(order)
        stmts.append(A.TbtStmt(decl.name, body))
    return A.Module(tuple(stmts))


@deep
def print_spec(spec: ir.Spec) -> str:
    """Text that checks back to ``spec``.

    >>> from tbtc.check import check_text
    >>> s = check_text("signal x : real\\ntbt main = G[0, 3] (x > 0 or x < -1)")
    >>> print(print_spec(s), end="")
    signal x : real
    tbt main = G[0, 3] (x > 0 or x < -1)
    """
    return "\n".join(_stmt(s) for s in spec_to_module(spec).stmts) + "\n"
