"""The arithmetic of expressions, in one table: what ``+`` and ``sqrt`` mean, on numbers.

``ARITH`` and ``FUNCS`` map each operator and built-in function to its numpy function,
IEEE 754 float64 throughout (``1 / 0 = inf``, ``sqrt(-1) = nan``).  The evaluators apply
them to arrays (:mod:`tbtc.eval.expr`), the online monitors to samples, and the front
end to constants (:func:`fold`), so a folded constant is the value every backend computes.

>>> fold(ARITH[ir.ArithOp.DIV], 1.0, 0.0), fold(FUNCS[ir.Func.HYPOT], 3.0, 4.0)
(inf, 5.0)
"""
from __future__ import annotations

import functools
from typing import Callable

import numpy as np

from tbtc import ir

__all__ = ["ARITH", "FUNCS", "fold"]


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


def fold(fn: Callable[..., np.ndarray], *values: float) -> float:
    """``fn`` (an entry of ``ARITH`` or ``FUNCS``) of numbers, as a float, without warnings."""
    with np.errstate(all="ignore"):
        return float(fn(*[np.float64(v) for v in values]))
