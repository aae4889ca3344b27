"""Numpy implementations of expressions, shared by every backend that evaluates them."""
from __future__ import annotations

import functools
from typing import Callable, Mapping

import numpy as np

from tbtc import ir
from tbtc.dag import shared
from tbtc.deep import deep_if

__all__ = ["FUNCS", "ARITH", "eval_expr"]


def _min(*xs):
    return functools.reduce(np.minimum, xs)


def _max(*xs):
    return functools.reduce(np.maximum, xs)


def _hypot(*xs):
    return functools.reduce(np.hypot, xs)


FUNCS: dict[ir.Func, Callable[..., np.ndarray]] = {
    ir.Func.ABS: np.abs, ir.Func.MIN: _min, ir.Func.MAX: _max, ir.Func.SQRT: np.sqrt,
    ir.Func.EXP: np.exp, ir.Func.LOG: np.log, ir.Func.SIN: np.sin, ir.Func.COS: np.cos,
    ir.Func.TAN: np.tan, ir.Func.ATAN2: np.arctan2, ir.Func.HYPOT: _hypot,
    ir.Func.DEG: np.degrees, ir.Func.RAD: np.radians,
}

ARITH: dict[ir.ArithOp, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    ir.ArithOp.ADD: np.add, ir.ArithOp.SUB: np.subtract, ir.ArithOp.MUL: np.multiply,
    ir.ArithOp.DIV: np.divide, ir.ArithOp.POW: np.power,
}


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
