"""One small function per surface node type: how it lowers to the IR."""
from __future__ import annotations

import math
from functools import singledispatch
from typing import Mapping

from tbtc import ir
from tbtc.elaborate_base import Fail, Kind, Lowering, Value
from tbtc.elaborate_index import lower_index, lower_quant
from tbtc.errors import Diagnostic
from tbtc.syntax import ast as A

__all__ = ["elaborate"]

_LOGIC = {A.BinKind.AND: ir.And, A.BinKind.OR: ir.Or, A.BinKind.IMPLIES: ir.Implies,
          A.BinKind.IFF: ir.Iff}
_CMP = {A.BinKind.LT: ir.Cmp.LT, A.BinKind.LE: ir.Cmp.LE, A.BinKind.GT: ir.Cmp.GT,
        A.BinKind.GE: ir.Cmp.GE, A.BinKind.EQ: ir.Cmp.EQ, A.BinKind.NE: ir.Cmp.NE}
_ARITH = {A.BinKind.ADD: ir.ArithOp.ADD, A.BinKind.SUB: ir.ArithOp.SUB,
          A.BinKind.MUL: ir.ArithOp.MUL, A.BinKind.DIV: ir.ArithOp.DIV,
          A.BinKind.POW: ir.ArithOp.POW}
Scope = Mapping[str, Value]


def elaborate(el: Lowering, node: A.Node, scope: Scope) -> Value:
    """The IR value of a surface node in a macro scope."""
    return _elab(node, el, scope)


def _elab(node, el: Lowering, scope: Scope) -> Value:
    el.step(getattr(node, "span", None))
    shared = el.invariant
    if shared and id(node) in shared:     # a quantifier body's part without its index
        done = shared[id(node)]
        if done is None:
            done = shared[id(node)] = _RULES.get(node.__class__, _rule)(node, el, scope)
        return done
    # the registry read directly: singledispatch's own lookup was a fifth of a check
    return _RULES.get(node.__class__, _rule)(node, el, scope)


@singledispatch
def _rule(node, el: Lowering, scope: Scope) -> Value:
    raise Fail(Diagnostic("this cannot be used here", getattr(node, "span", None)))


@_rule.register
def _(node: A.Number, el, scope):
    if not math.isfinite(node.value):      # 1e999, or 400 digits: beyond float64
        text = node.text or repr(node.value)
        text = text if len(text) <= 24 else f"{text[:20]}… ({len(text)} characters)"
        raise Fail(Diagnostic(f"the number `{text}` is too large for a 64-bit float",
                              node.span, "numbers must be below about 1.8e308; write `inf` "
                              "only as an interval's upper bound"))
    return Value(Kind.EXPR, ir.Num(node.value, node.span))


@_rule.register
def _(node: A.Bool, el, scope):
    return Value(Kind.FORMULA, ir.BoolConst(node.value, node.span))


@_rule.register
def _(node: A.Name, el, scope):
    return el.name(node, scope)


@_rule.register
def _(node: A.Call, el, scope):
    func = ir.Func.by_name(node.name)
    if func is not None and node.name not in scope:
        return _builtin(func, node, el, scope)
    sym = el.symbols.get(node.name)
    if sym is None:
        if node.name in scope:
            raise Fail(Diagnostic(f"`{node.name}` is a macro parameter, not a function",
                                  node.span))
        raise Fail(el._unknown(node.name, node.span, scope))
    if not isinstance(sym.stmt, A.LetStmt) or sym.stmt.formals is None:
        what = "a macro without parameters" if isinstance(sym.stmt, A.LetStmt) else \
            type(sym.stmt).__name__.replace("Stmt", "").lower()
        raise Fail(Diagnostic(f"`{node.name}` is {what}, not something to call", node.span,
                              f"write `{node.name}` without arguments"
                              if isinstance(sym.stmt, A.LetStmt) else None))
    formals = sym.stmt.formals
    if len(node.args) != len(formals):
        raise Fail(Diagnostic(f"macro `{node.name}` takes {len(formals)} argument"
                              f"{'s' if len(formals) != 1 else ''}, given {len(node.args)}",
                              node.span, f"call it as `{node.name}({', '.join(formals)})`",
                              (Diagnostic(f"`{node.name}` is defined here", sym.span),)))
    args = tuple(el.canon(_elab(a, el, scope)) for a in node.args)
    return el.expand(sym.stmt, args, node.span, scope)


def _builtin(func: ir.Func, node: A.Call, el, scope) -> Value:
    n, arity = len(node.args), func.arity
    if (arity > 0 and n != arity) or (arity < 0 and n < -arity):
        want = f"{arity}" if arity > 0 else f"at least {-arity}"
        raise Fail(Diagnostic(f"`{func.fname}` takes {want} argument{'s' if abs(arity) != 1 else ''}"
                              f", given {n}", node.span))
    args = tuple(el.as_expr(_elab(a, el, scope), a.span) for a in node.args)
    return Value(Kind.EXPR, ir.Call(func, args, node.span))


@_rule.register
def _(node: A.Unary, el, scope):
    v = _elab(node.arg, el, scope)
    match node.op:
        case A.UnKind.NEG:
            e = el.as_expr(v, node.arg.span)
            if isinstance(e, ir.Num):
                return Value(Kind.EXPR, ir.Num(-e.value, node.span))
            return Value(Kind.EXPR, ir.Neg(e, node.span))
        case A.UnKind.NOT:
            return Value(Kind.FORMULA, ir.Not(el.as_formula(v, node.arg.span), node.span))
        case A.UnKind.NEXT:
            return Value(Kind.FORMULA, ir.Next(el.as_formula(v, node.arg.span), node.span))
        case A.UnKind.PREVIOUS:
            return Value(Kind.FORMULA, ir.Previous(el.as_formula(v, node.arg.span), node.span))
    raise AssertionError(node.op)


@_rule.register
def _(node: A.Binary, el, scope):
    left, right = _elab(node.left, el, scope), _elab(node.right, el, scope)
    logic = _LOGIC.get(node.op)          # one lookup per node: an enum hashes in Python
    if logic is not None:
        return Value(Kind.FORMULA, logic(el.as_formula(left, node.left.span),
                                         el.as_formula(right, node.right.span), node.span))
    a, b = el.as_expr(left, node.left.span), el.as_expr(right, node.right.span)
    cmp = _CMP.get(node.op)
    if cmp is not None:
        return Value(Kind.FORMULA, ir.Compare(cmp, a, b, node.span))
    return Value(Kind.EXPR, ir.BinOp(_ARITH[node.op], a, b, node.span))


_TEMPORAL = {A.TempKind.ALWAYS: ir.Always, A.TempKind.EVENTUALLY: ir.Eventually,
             A.TempKind.HISTORICALLY: ir.Historically, A.TempKind.ONCE: ir.Once}


@_rule.register
def _(node: A.Temporal, el, scope):
    lo, hi = el.interval(node.interval)
    arg = el.as_formula(_elab(node.arg, el, scope), node.arg.span)
    cls = _TEMPORAL[node.op]
    return Value(Kind.FORMULA, cls(lo, hi, arg, node.span))


@_rule.register
def _(node: A.UntilNode, el, scope):
    lo, hi = el.interval(node.interval)
    left = el.as_formula(_elab(node.left, el, scope), node.left.span)
    right = el.as_formula(_elab(node.right, el, scope), node.right.span)
    cls = ir.Release if node.release else ir.Until
    return Value(Kind.FORMULA, cls(lo, hi, left, right, node.span))


@_rule.register
def _(node: A.SinceNode, el, scope):
    lo, hi = el.interval(node.interval)
    left = el.as_formula(_elab(node.left, el, scope), node.left.span)
    right = el.as_formula(_elab(node.right, el, scope), node.right.span)
    return Value(Kind.FORMULA, ir.Since(lo, hi, left, right, node.span))


@_rule.register
def _(node: A.TreeCall, el, scope):
    if node.kind is A.TreeKind.LEAF:
        v = _elab(node.args[0], el, scope)
        return Value(Kind.TREE, ir.Leaf(el.as_formula(v, node.args[0].span), v.label, node.span))
    kids = tuple(el.as_tree(_elab(a, el, scope), a.span) for a in node.args)
    n = len(kids)
    match node.kind:
        case A.TreeKind.SEQ:
            if n < 2:
                raise Fail(Diagnostic(f"`seq` needs at least two children, it has {n}",
                                      node.span, "a single tree needs no `seq` around it"))
            return Value(Kind.TREE, ir.Sequence(kids, None, node.span))
        case A.TreeKind.FALLBACK:
            if n < 1:
                raise Fail(Diagnostic("`fallback` needs at least one child", node.span))
            return Value(Kind.TREE, ir.Fallback(kids, None, node.span))
        case A.TreeKind.PAR:
            m = el.whole(node.params[0], "the M of `par[M]`", least=1)
            if m > n:
                raise Fail(Diagnostic(f"`par[{m}]` needs at least {m} children, it has {n}",
                                      node.params[0].span, f"M must be between 1 and {n}"))
            return Value(Kind.TREE, ir.Parallel(m, kids, None, node.span))
        case A.TreeKind.TIMEOUT:
            t = el.whole(node.params[0], "the t of `timeout[t]`", least=1)
            return Value(Kind.TREE, ir.Timeout(t, kids[0], None, node.span))
        case A.TreeKind.REPEAT:
            lo, hi = el.interval(A.Interval(node.params[0], node.params[1], node.span),
                                 timed=False)
            return Value(Kind.TREE, ir.Repeat(lo, hi, kids[0], None, node.span))
    raise AssertionError(node.kind)


@_rule.register
def _(node: A.Index, el, scope):
    return lower_index(node, el, scope, _elab)


@_rule.register
def _(node: A.Quant, el, scope):
    return lower_quant(node, el, scope, _elab)


_RULES = dict(_rule.registry)
