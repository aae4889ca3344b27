"""Expressions and predicates on numpy vectors, from the one table of :mod:`tbtc.arith`."""
from __future__ import annotations

import functools
from typing import Callable, Mapping

import numpy as np

from tbtc import ir
from tbtc.arith import ARITH, FUNCS
from tbtc.dag import shared
from tbtc.deep import deep_if
from tbtc.semantics import predicate

__all__ = ["FUNCS", "ARITH", "PREDICATE", "eval_expr", "atom_values"]


# ρ(e1 ~ e2) from a = e1, b = e2, on numpy vectors (the rule: tbtc.semantics)
PREDICATE: dict[ir.Cmp, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    op: functools.partial(predicate, op, sub=np.subtract, absolute=np.abs, neg=np.negative)
    for op in ir.Cmp}


def eval_expr(e: ir.Expr, columns: Mapping[str, np.ndarray], length: int) -> np.ndarray:
    """The expression at every sample, as a float64 array of ``length``."""
    with np.errstate(all="ignore"):
        value = deep_if(e.depth, _eval, e, columns, shared(e), {})
        return np.broadcast_to(np.asarray(value, dtype=np.float64), (length,)).copy()


def _eval(e: ir.Expr, columns: Mapping[str, np.ndarray], sh: frozenset[int], memo: dict):
    if id(e) in sh:                 # a shared node (an expression macro used twice): once
        if id(e) not in memo:
            memo[id(e)] = _value(e, columns, sh, memo)
        return memo[id(e)]
    return _value(e, columns, sh, memo)


def _value(e: ir.Expr, columns: Mapping[str, np.ndarray], sh: frozenset[int], memo: dict):
    match e:
        case ir.Num(value=v):
            return np.float64(v)
        case ir.Var(name=name):
            return np.asarray(columns[name], dtype=np.float64)
        case ir.Neg(arg=a):
            return -_eval(a, columns, sh, memo)
        case ir.BinOp(op=op, left=l, right=r):
            return ARITH[op](_eval(l, columns, sh, memo), _eval(r, columns, sh, memo))
        case ir.Call(func=f, args=args):
            return FUNCS[f](*[_eval(a, columns, sh, memo) for a in args])
    raise TypeError(f"not an expression: {type(e).__name__}")


def atom_values(atom: ir.BoolVar | ir.Compare, columns: Mapping[str, np.ndarray],
                length: int) -> np.ndarray:
    """ρ of a predicate (a comparison or a bool signal) at every sample, float64 of ``length``.

    >>> x_below_1 = ir.Compare(ir.Cmp.LT, ir.Var("x"), ir.Num(1.0))
    >>> atom_values(x_below_1, {"x": np.array([0.5, 3.0])}, 2)
    array([ 0.5, -2. ])
    """
    with np.errstate(all="ignore"):
        match atom:
            case ir.BoolVar(name=name):
                return 2.0 * np.asarray(columns[name][:length], dtype=np.float64) - 1.0
            case ir.Compare(op=op, left=left, right=right):
                return PREDICATE[op](eval_expr(left, columns, length),
                                     eval_expr(right, columns, length))
    raise TypeError(f"not a predicate: {atom!r}")
