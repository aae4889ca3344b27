"""Predicates compiled once into closures over the newest sample: no dispatch per update.

For a cohort of N > 1 streams a row maps names to ``(N,)`` arrays and the closure
is numpy (one ufunc per expression node).  For one stream the row maps names to
Python floats and the closure is plain float arithmetic (a numpy call on a 1-element
array costs about a microsecond; a float operation, tens of nanoseconds).  The float
closure keeps the float64 semantics of :mod:`tbtc.eval.reference`: + − × are IEEE
either way, ``min``/``max`` propagate NaN as ``np.minimum``/``np.maximum`` do, sqrt is
correctly rounded in both, the other functions are numpy's own on scalars, and
whatever Python would raise on (x / 0, pow overflow or a negative base, sqrt of a
negative) is recomputed by the numpy closure, which returns inf/NaN instead.
"""
from __future__ import annotations

import functools
import math
import operator
from collections.abc import Callable, Mapping

import numpy as np

from tbtc import ir
from tbtc.online.expr import ARITH, FUNCS, PREDICATE

__all__ = ["compile_atom", "is_state"]

Compiled = Callable[[Mapping[str, object]], object]


def _fmin(a: float, b: float) -> float:
    return a if a <= b else b if b < a else math.nan


def _fmax(a: float, b: float) -> float:
    return a if a >= b else b if b > a else math.nan


_SCALAR_ARITH: dict[ir.ArithOp, Callable[[float, float], float]] = {
    ir.ArithOp.ADD: operator.add, ir.ArithOp.SUB: operator.sub, ir.ArithOp.MUL: operator.mul,
    ir.ArithOp.DIV: operator.truediv, ir.ArithOp.POW: math.pow,
}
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
_SCALAR_PREDICATE: dict[ir.Cmp, Callable[[float, float], float]] = {
    ir.Cmp.GT: operator.sub, ir.Cmp.GE: operator.sub,
    ir.Cmp.LT: lambda a, b: b - a, ir.Cmp.LE: lambda a, b: b - a,
    ir.Cmp.EQ: lambda a, b: -abs(a - b), ir.Cmp.NE: lambda a, b: abs(a - b),
}
_NUMPY = (ARITH, FUNCS, PREDICATE)
_SCALAR = (_SCALAR_ARITH, _SCALAR_FUNCS, _SCALAR_PREDICATE)


def _expr(node: ir.Expr, ops: tuple) -> Compiled:
    arith, funcs, _ = ops
    match node:
        case ir.Num(value=v):
            v = float(v) if ops is _SCALAR else np.float64(v)
            return lambda row: v
        case ir.Var(name=name):
            return lambda row: row[name]
        case ir.Neg(arg=arg):
            f = _expr(arg, ops)
            return lambda row: -f(row)
        case ir.BinOp(op=op, left=left, right=right):
            g, a, b = arith[op], _expr(left, ops), _expr(right, ops)
            return lambda row: g(a(row), b(row))
        case ir.Call(func=func, args=args):
            g, parts = funcs[func], tuple(_expr(a, ops) for a in args)
            return lambda row: g(*(p(row) for p in parts))
    raise TypeError(f"not an expression node: {type(node).__name__}")


def _body(atom: ir.Compare | ir.BoolVar, ops: tuple) -> Compiled:
    if isinstance(atom, ir.BoolVar):
        name = atom.name
        return lambda row: 2.0 * row[name] - 1.0
    pred, left, right = ops[2][atom.op], _expr(atom.left, ops), _expr(atom.right, ops)
    return lambda row: pred(left(row), right(row))


_CONNECTIVES = {   # (numpy, float) versions of min and max
    "min": (np.minimum, _fmin), "max": (np.maximum, _fmax),
}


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


def _state(phi: ir.Formula, ops: tuple) -> Compiled:
    """A state formula as one closure: atoms, then not (−), and (min), or (max), ->, <->."""
    lo, hi = (_CONNECTIVES[f][0 if ops is _NUMPY else 1] for f in ("min", "max"))
    match phi:
        case ir.BoolConst(value=v):
            c = math.inf if v else -math.inf
            return lambda row: c
        case ir.BoolVar() | ir.Compare():
            return _body(phi, ops)
        case ir.Not(arg=arg):
            f = _state(arg, ops)
            return lambda row: -f(row)
    a, b = _state(phi.left, ops), _state(phi.right, ops)
    match phi:
        case ir.And():
            return lambda row: lo(a(row), b(row))
        case ir.Or():
            return lambda row: hi(a(row), b(row))
        case ir.Implies():
            return lambda row: hi(-a(row), b(row))
    return lambda row: lo(hi(-a(row), b(row)), hi(-b(row), a(row)))     # iff


def compile_atom(atom: ir.Formula, n: int) -> Compiled:
    """ρ of a state formula (:func:`is_state`: a predicate, or predicates under
    not/and/or/->/<->) on a trace starting at the newest sample: a float (n = 1, a row
    of floats) or an ``(n,)`` array (a row of arrays)."""
    vector = _state(atom, _NUMPY)
    if n > 1:
        def value(row):
            out = np.empty(n)
            out[:] = vector(row)
            return out
        return value
    scalar = _state(atom, _SCALAR)

    def value_1(row):
        try:
            return scalar(row)
        except (ArithmeticError, ValueError):
            with np.errstate(all="ignore"):
                return float(vector(row))
    return value_1
