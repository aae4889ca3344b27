"""Indexed signals and consts, index expressions and bounded quantifiers (LANGUAGE.md §10).

Their meaning is their expansion, so they lower to the IR every backend already reads:

* ``signal hx[K]`` declares the K signals ``hx[0]`` … ``hx[K-1]`` (a name with brackets
  can only come from such a declaration, which is how traces find the 2-D array ``hx``);
* ``hx[e]`` is the signal ``hx[k]`` for the value k of e, which must be a whole number in
  ``0..K-1``; ``gx[e]`` of ``const gx[K] = [...]`` is that number;
* ``all i in a..b: φ`` is ``φ[i:=a] and … and φ[i:=b]`` (left-nested, as the parser nests
  the hand-written chain), ``any`` the same with ``or``, ``sum`` with ``+`` (so the sum is
  added in the hand-written order, bit for bit), ``min``/``max`` the built-in
  ``min(e[i:=a], …, e[i:=b])``.  An empty range is ``true``, ``false``, ``0``; a ``min``
  or ``max`` over it has no value and is an error.

The body is elaborated once per index with the index bound to a number, except its parts
that do not name the index (:func:`_invariant`): those are elaborated once, at the first
index, and the same node is used at every other, so they are one node of the IR (the MILP
encodes them once), not b - a + 1 equal ones.  A quantifier whose expansion would pass
:data:`tbtc.limits.MAX_NODES` (its range times the enclosing ranges times its body's size,
the bodies of the macros with parameters it calls included: they expand once per index) is
refused before anything is built, in microseconds rather than after the elaborator's own
budget of :data:`~tbtc.limits.MAX_NODES` steps (seconds).
"""
from __future__ import annotations

import math
from typing import Callable, Mapping

from tbtc import ir
from tbtc.elaborate_base import Fail, Kind, Lowering, Value, const_value
from tbtc.errors import Diagnostic
from tbtc.limits import MAX_INDEX, MAX_NODES, too_large
from tbtc.syntax import ast as A

__all__ = ["lower_index", "lower_quant", "size_of", "array_of"]

Scope = Mapping[str, Value]
Elab = Callable[[A.Node, Lowering, Scope], Value]


def _whole(el: Lowering, elab: Elab, node: A.Node, scope: Scope, what: str) -> int:
    """The whole number ``node`` stands for, the quantifier indices in ``scope`` included."""
    e = el.as_expr(elab(node, el, scope), node.span)
    v = const_value(e)
    if v is None:
        raise Fail(Diagnostic(f"{what} must be a constant; it cannot depend on signals",
                              node.span, "use numbers, consts, params and quantifier "
                              "indices only"))
    if not math.isfinite(v) or abs(v - round(v)) > 1e-9:
        raise Fail(Diagnostic(f"{what} must be a whole number, not {v:g}", node.span))
    return int(round(v))


def size_of(el: Lowering, node: A.Node, name: str) -> int:
    """K of ``signal name[K]`` or ``const name[K]``: a whole number in 1..MAX_INDEX."""
    k = el.whole(node, f"the size of `{name}`", least=1)
    if k > MAX_INDEX:
        raise Fail(too_large(f"`{name}` has {k:,} elements", MAX_INDEX, node.span,
                             "split it into several indexed signals"))
    return k


def array_of(el: Lowering, stmt: A.ConstStmt) -> tuple[float, ...]:
    """The numbers of ``const name[K] = [e1, ..., eK]``."""
    k = size_of(el, stmt.size, stmt.name)
    if not isinstance(stmt.value, A.Array):
        raise Fail(Diagnostic(f"`{stmt.name}` has {k} elements; its value must be a list",
                              stmt.value.span, f"write `const {stmt.name}[{k}] = [...]` "
                              f"with {k} numbers"))
    items = stmt.value.items
    if len(items) != k:
        raise Fail(Diagnostic(f"`{stmt.name}` has {k} elements but its list has {len(items)}",
                              stmt.value.span, f"give exactly {k} numbers, or write "
                              f"`const {stmt.name}[{len(items)}]`"))
    return tuple(el.number(item, "an element of a const") for item in items)


def lower_index(node: A.Index, el: Lowering, scope: Scope, elab: Elab) -> Value:
    """``name[e]``: an element of an indexed signal or const."""
    sym = el.symbols.get(node.name)
    size = el.sizes.get(node.name)
    if node.name in scope or sym is None or size is None:
        if sym is None and node.name not in scope:
            raise Fail(el._unknown(node.name, node.span, scope))
        raise Fail(Diagnostic(f"`{node.name}` is not indexed and cannot be written "
                              f"`{node.name}[...]`", node.span, f"declare it "
                              f"`signal {node.name}[K] : ...` or `const {node.name}[K] = "
                              "[...]`"))
    k = _whole(el, elab, node.index, scope, f"the index of `{node.name}`")
    if not 0 <= k < size:
        bound = [f"{n} = {_num(scope[n])}" for n in _names(node.index) if n in scope]
        raise Fail(Diagnostic(f"index {k} is out of range: `{node.name}` has {size} "
                              f"element{'s' if size != 1 else ''} (0..{size - 1})",
                              node.index.span, f"it is {k} where {', '.join(bound)}; "
                              "check the quantifier's range" if bound else None))
    if isinstance(sym.stmt, A.ConstStmt):
        return Value(Kind.EXPR, ir.Num(el.arrays[node.name][k], node.span))
    decl = el.signals[ir.element_name(node.name, k)]
    if decl.type is ir.SigType.BOOL:
        return Value(Kind.BOOLSIG, ir.BoolVar(decl.name, node.span))
    return Value(Kind.EXPR, ir.Var(decl.name, node.span))


def _names(node: object) -> list[str]:
    """The names an index expression reads, in order (small: no depth concern)."""
    if isinstance(node, A.Name):
        return [node.id]
    out: list[str] = []
    for name in getattr(node, "__dataclass_fields__", ()):
        v = getattr(node, name)
        for x in (v if isinstance(v, tuple) else (v,)):
            if isinstance(x, (A.Name, A.Binary, A.Unary, A.Call, A.Index)):
                out += [n for n in _names(x) if n not in out]
    return out


def _num(v: Value) -> str:
    c = const_value(v.node) if v.kind is Kind.EXPR else None
    return "?" if c is None else f"{c:g}"


def lower_quant(node: A.Quant, el: Lowering, scope: Scope, elab: Elab) -> Value:
    """A bounded quantifier, expanded (see the module docstring)."""
    what = f"a bound of `{node.op.value} {node.var} in ...`"
    lo = _whole(el, elab, node.lo, scope, what)
    hi = _whole(el, elab, node.hi, scope, what)
    count = max(0, hi - lo + 1)
    if count == 0:
        return _empty(node, lo, hi)
    factor = el.quant_factor * count
    if factor > MAX_NODES or factor * _cost(node.body, el, MAX_NODES) > MAX_NODES:
        raise Fail(too_large(f"`{node.op.value} {node.var} in {lo}..{hi}` expands to more "
                             f"than {MAX_NODES:,} nodes", MAX_NODES, node.span,
                             "quantify over fewer elements, or nest fewer quantifiers"))
    outer = el.quant_factor, el.invariant
    el.quant_factor, el.invariant = factor, _invariant(node.body, node.var)
    try:
        parts = [elab(node.body, el, {**scope, node.var: Value(Kind.EXPR, ir.Num(float(k)))})
                 for k in range(lo, hi + 1)]
    finally:
        el.quant_factor, el.invariant = outer
    span = node.body.span
    if node.op.is_formula:
        formulas = [el.as_formula(p, span) for p in parts]
        join = ir.And if node.op is A.QuantKind.ALL else ir.Or
        out: ir.Node = formulas[0]
        for f in formulas[1:]:
            out = join(out, f, node.span)
        return Value(Kind.FORMULA, out)
    exprs = [el.as_expr(p, span) for p in parts]
    if node.op is A.QuantKind.SUM:
        out = exprs[0]
        for e in exprs[1:]:
            out = ir.BinOp(ir.ArithOp.ADD, out, e, node.span)
    elif len(exprs) == 1:
        out = exprs[0]
    else:
        func = ir.Func.MIN if node.op is A.QuantKind.MIN else ir.Func.MAX
        out = ir.Call(func, tuple(exprs), node.span)
    return Value(Kind.EXPR, out)


def _invariant(body: A.Node, var: str) -> dict[int, Value | None]:
    """The maximal subterms of ``body`` that do not name ``var``, by ``id``, for the
    elaborator to build once (:func:`tbtc.elaborate_rules.elaborate` memoizes them while
    this quantifier expands).

    Only a name can bring the index in: a macro's body sees its parameters only, so a call
    whose arguments do not name ``var`` does not depend on it.  Inside an inner quantifier
    the inner one's own table applies, so a part that names an inner index is never shared
    across the outer one's values.
    """
    mentions: dict[int, bool] = {}
    stack: list[tuple[object, bool]] = [(body, False)]
    while stack:
        node, done = stack.pop()
        kids = _subterms(node)
        if not done:
            stack.append((node, True))
            stack.extend((k, False) for k in kids)
            continue
        mentions[id(node)] = (isinstance(node, A.Name) and node.id == var) or \
            (isinstance(node, (A.Call, A.Index)) and node.name == var) or \
            any(mentions[id(k)] for k in kids)
    out: dict[int, Value | None] = {}
    stack2: list[object] = [body]
    while stack2:
        node = stack2.pop()
        if not mentions[id(node)]:
            out[id(node)] = None
        else:
            stack2.extend(_subterms(node))
    return out


def _subterms(node: object) -> list[object]:
    out = []
    for name in getattr(node, "__dataclass_fields__", ()):
        v = getattr(node, name)
        for x in (v if isinstance(v, tuple) else (v,)):
            if hasattr(x, "__dataclass_fields__") and not isinstance(x, ir.Span):
                out.append(x)
    return out


def _cost(root: object, el: Lowering, cap: int) -> int:
    """Surface nodes one instance of ``root`` elaborates, counted up to ``cap + 1``: its own
    and those of every macro with parameters it calls (one without parameters is built once
    for the whole spec, so it counts as one node)."""
    count = 0
    stack: list[object] = [root]
    while stack and count <= cap:
        node = stack.pop()
        count += 1
        if isinstance(node, A.Call):
            sym = el.symbols.get(node.name)
            if sym is not None and isinstance(sym.stmt, A.LetStmt) and sym.stmt.formals:
                count += _macro_cost(sym.stmt, el, cap)
        stack.extend(_subterms(node))
    return count


def _macro_cost(stmt: A.LetStmt, el: Lowering, cap: int) -> int:
    memo = el.macro_costs
    if stmt.name not in memo:
        memo[stmt.name] = 0          # a recursive macro is an error of its own, reported later
        memo[stmt.name] = _cost(stmt.body, el, cap)
    return memo[stmt.name]


def _empty(node: A.Quant, lo: int, hi: int) -> Value:
    match node.op:
        case A.QuantKind.ALL:
            return Value(Kind.FORMULA, ir.BoolConst(True, node.span))
        case A.QuantKind.ANY:
            return Value(Kind.FORMULA, ir.BoolConst(False, node.span))
        case A.QuantKind.SUM:
            return Value(Kind.EXPR, ir.Num(0.0, node.span))
    raise Fail(Diagnostic(f"`{node.op.value} {node.var} in {lo}..{hi}` ranges over no index, "
                          f"so it has no value", node.span,
                          "make the range non-empty (a..b with a <= b), or use `sum`"))
