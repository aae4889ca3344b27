"""Predicates compiled once over the newest sample: no dispatch per update.

For a cohort of N > 1 streams a row maps names to ``(N,)`` arrays and the closure
is numpy (one ufunc per expression node).  For one stream the row holds Python floats
and the state formula becomes one generated Python function of float arithmetic (a
numpy call on a 1-element array costs about a microsecond, a float operation tens of
nanoseconds, a closure call per node about fifty).  The float function keeps the
float64 semantics of :mod:`tbtc.eval.reference`: + − × / are IEEE either way,
``min``/``max`` propagate NaN as ``np.minimum``/``np.maximum`` do, sqrt is correctly
rounded in both, the other functions are numpy's own on scalars, and whatever Python
would raise on (x / 0, pow overflow or a negative base, sqrt of a negative) is
recomputed by the numpy closure, which returns inf/NaN instead.
"""
from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping

import numpy as np

from tbtc import ir
from tbtc.dag import node_fact, shared
from tbtc.deep import SHALLOW
from tbtc.online.expr import ARITH, FUNCS, PREDICATE
from tbtc.online.flat import flat_state
from tbtc.semantics import predicate

__all__ = ["compile_atom", "is_state"]

Compiled = Callable[[Mapping[str, object]], object]
Key = Callable[[str], object]         # a signal's name -> its key in a row


# On a tie these return b, as np.minimum / np.maximum do: min(0.0, -0.0) is -0.0 in both
# engines, so atan2(0, min(x, y)) cannot be 0 here and π in numpy.
def _fmin(a: float, b: float) -> float:
    return a if a < b else b if b <= a else math.nan


def _fmax(a: float, b: float) -> float:
    return a if a > b else b if b >= a else math.nan


def _quiet(f: Callable[..., np.ndarray]) -> Callable[..., np.ndarray]:
    def call(*args):
        with np.errstate(all="ignore"):
            return float(f(*args))
    return call


# one-stream cohorts are stepped outside np.errstate, so numpy calls on floats mute here
_SCALAR_FUNCS: dict[ir.Func, Callable[..., float]] = {
    **{func: _quiet(f) for func, f in FUNCS.items()}, ir.Func.ABS: abs, ir.Func.SQRT: math.sqrt,
    ir.Func.MIN: lambda *a: functools.reduce(_fmin, a),
    ir.Func.MAX: lambda *a: functools.reduce(_fmax, a),
}
_ARITH_SOURCE = {ir.ArithOp.ADD: "({} + {})", ir.ArithOp.SUB: "({} - {})",
                 ir.ArithOp.MUL: "({} * {})", ir.ArithOp.DIV: "({} / {})",
                 ir.ArithOp.POW: "_pow({}, {})"}
# ρ(e1 ~ e2) as a format string of {0} = e1, {1} = e2 (the rule: tbtc.semantics)
_PREDICATE_SOURCE = {op: predicate(op, "{0}", "{1}", sub=lambda a, b: f"({a} - {b})",
                                   absolute=lambda d: f"abs({d})", neg=lambda d: f"(-{d})")
                     for op in ir.Cmp}


def _expr(node: ir.Expr, key: Key) -> Compiled:
    match node:
        case ir.Num(value=v):
            v = np.float64(v)
            return lambda row: v
        case ir.Var(name=name):
            i = key(name)
            return lambda row: row[i]
        case ir.Neg(arg=arg):
            f = _expr(arg, key)
            return lambda row: -f(row)
        case ir.BinOp(op=op, left=left, right=right):
            g, a, b = ARITH[op], _expr(left, key), _expr(right, key)
            return lambda row: g(a(row), b(row))
        case ir.Call(func=func, args=args):
            g, parts = FUNCS[func], tuple(_expr(a, key) for a in args)
            return lambda row: g(*(p(row) for p in parts))
    raise TypeError(f"not an expression node: {type(node).__name__}")


def _body(atom: ir.Compare | ir.BoolVar, key: Key) -> Compiled:
    if isinstance(atom, ir.BoolVar):
        i = key(atom.name)
        return lambda row: 2.0 * row[i] - 1.0
    pred, left, right = PREDICATE[atom.op], _expr(atom.left, key), _expr(atom.right, key)
    return lambda row: pred(left(row), right(row))


@node_fact
def is_state(phi: ir.Formula) -> bool:
    """No temporal operator: ρ on a non-empty trace depends on its first sample only."""
    match phi:
        case ir.BoolConst() | ir.BoolVar() | ir.Compare():
            return True
        case ir.Not(arg=a):
            return is_state(a)
        case ir.And() | ir.Or() | ir.Implies() | ir.Iff():
            return is_state(phi.left) and is_state(phi.right)
    return False


def _state(phi: ir.Formula, key: Key) -> Compiled:
    """A state formula as one closure: atoms, then not (−), and (min), or (max), ->, <->."""
    match phi:
        case ir.BoolConst(value=v):
            c = math.inf if v else -math.inf
            return lambda row: c
        case ir.BoolVar() | ir.Compare():
            return _body(phi, key)
        case ir.Not(arg=arg):
            f = _state(arg, key)
            return lambda row: -f(row)
    a, b = _state(phi.left, key), _state(phi.right, key)
    match phi:
        case ir.And():
            return lambda row: np.minimum(a(row), b(row))
        case ir.Or():
            return lambda row: np.maximum(a(row), b(row))
        case ir.Implies():
            return lambda row: np.maximum(-a(row), b(row))
    return lambda row: np.minimum(np.maximum(-a(row), b(row)),     # iff
                                  np.maximum(-b(row), a(row)))


def _batched(vector: Compiled, n: int) -> Compiled:
    """A state formula's values as a fresh array of the batch's n streams."""
    def value(row):
        out = np.empty(n)
        out[:] = vector(row)
        return out
    return value


def _flat(atom: ir.Formula, n: int, key: Key) -> Compiled:
    """A state formula that shares subformulas or nests deeply: one step per distinct node
    (:mod:`tbtc.online.flat`) instead of one closure or expression per path."""
    vector, source, scope = flat_state(atom, key, _SCALAR_FUNCS, _ARITH_SOURCE,
                                       _PREDICATE_SOURCE)
    if n > 1:
        return _batched(vector, n)

    def numpy(row):
        with np.errstate(all="ignore"):
            return float(vector(row))

    scope.update({"_fmin": _fmin, "_fmax": _fmax, "_pow": math.pow, "_numpy": numpy})
    exec(compile(source, "<tbtc.online.compile>", "exec"), scope)   # noqa: S102 - ours
    return scope["value"]


def _bind(scope: dict, value: object) -> str:
    name = f"_{len(scope)}"
    scope[name] = value
    return name


def _expr_source(node: ir.Expr, scope: dict, key: Key) -> str:
    match node:
        case ir.Num(value=v):
            return _bind(scope, float(v))
        case ir.Var(name=name):
            return f"row[{_bind(scope, key(name))}]"
        case ir.Neg(arg=arg):
            return f"(-{_expr_source(arg, scope, key)})"
        case ir.BinOp(op=op, left=left, right=right):
            return _ARITH_SOURCE[op].format(_expr_source(left, scope, key),
                                            _expr_source(right, scope, key))
        case ir.Call(func=func, args=args):
            parts = ", ".join(_expr_source(a, scope, key) for a in args)
            return f"{_bind(scope, _SCALAR_FUNCS[func])}({parts})"
    raise TypeError(f"not an expression node: {type(node).__name__}")


def _state_source(phi: ir.Formula, scope: dict, key: Key) -> str:
    """The float version of :func:`_state`, as one Python expression over ``row``."""
    match phi:
        case ir.BoolConst(value=v):
            return _bind(scope, math.inf if v else -math.inf)
        case ir.BoolVar(name=name):
            return f"(2.0 * row[{_bind(scope, key(name))}] - 1.0)"
        case ir.Compare(op=op, left=left, right=right):
            return _PREDICATE_SOURCE[op].format(_expr_source(left, scope, key),
                                                _expr_source(right, scope, key))
        case ir.Not(arg=arg):
            return f"(-{_state_source(arg, scope, key)})"
    a, b = _state_source(phi.left, scope, key), _state_source(phi.right, scope, key)
    match phi:
        case ir.And():
            return f"_fmin({a}, {b})"
        case ir.Or():
            return f"_fmax({a}, {b})"
        case ir.Implies():
            return f"_fmax(-{a}, {b})"
    return f"_fmin(_fmax(-{a}, {b}), _fmax(-{b}, {a}))"     # iff


def _scalar(atom: ir.Formula, vector: Compiled, key: Key) -> Compiled:
    """One generated function: the float expression, or the numpy closure where Python
    raises (the numpy one gives inf/NaN) — and for every row where the expression is
    nested too deeply for Python's parser."""
    def numpy(row):
        with np.errstate(all="ignore"):
            return float(vector(row))

    scope: dict = {"_fmin": _fmin, "_fmax": _fmax, "_pow": math.pow, "_numpy": numpy}
    source = ("def value(row):\n    try:\n        return " + _state_source(atom, scope, key) +
              "\n    except (ArithmeticError, ValueError):\n        return _numpy(row)\n")
    try:
        exec(compile(source, "<tbtc.online.compile>", "exec"), scope)   # noqa: S102 - ours
    except (SyntaxError, RecursionError, MemoryError):
        return numpy
    return scope["value"]


def compile_atom(atom: ir.Formula, n: int,
                 index: Mapping[str, int] | None = None) -> Compiled:
    """ρ of a state formula (:func:`is_state`: a predicate, or predicates under
    not/and/or/->/<->) on a trace starting at the newest sample: a float (n = 1, a row
    of floats) or an ``(n,)`` array (a row of arrays).  The row maps signal names to
    values, or with ``index`` is a sequence read at ``index[name]``.  The functions hold
    no state, so a monitor's ``reset()`` reuses them (generating one costs ~50 µs)."""
    return _compiled(atom, n, None if index is None else tuple(index.items()))


@functools.lru_cache(maxsize=4096)
def _compiled(atom: ir.Formula, n: int, index: tuple[tuple[str, int], ...] | None) -> Compiled:
    key: Key = (lambda name: name) if index is None else dict(index).__getitem__
    if shared(atom) or atom.depth > SHALLOW:
        return _flat(atom, n, key)
    vector = _state(atom, key)
    if n > 1:
        return _batched(vector, n)
    return _scalar(atom, vector, key)
