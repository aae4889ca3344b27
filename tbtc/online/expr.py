"""The numpy operator tables of expressions, and their interval ranges.

``ARITH`` and ``FUNCS`` (the tables of :mod:`tbtc.eval.expr`) and ``PREDICATE`` give
the float64 semantics of :mod:`tbtc.eval.reference` (compiled into closures by
:mod:`tbtc.online.compile`).
:func:`expr_range` is interval arithmetic over the
box of declared signal bounds: for every sample inside the box the value lies
in ``[lo, hi]`` (sound, not always tight: ``x - x`` gets ``[lo - hi, hi - lo]``).
:func:`atom_range` lifts it to predicates, e.g. ``ρ(e1 > e2) ∈ [lo1 − hi2, hi1 − lo2]``.
"""
from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Callable

import numpy as np

from tbtc import ir
from tbtc.eval.expr import ARITH, FUNCS, PREDICATE
from tbtc.semantics import predicate

__all__ = ["expr_range", "atom_range", "Box", "RangeBox", "ARITH", "FUNCS", "PREDICATE"]

INF = math.inf
Box = Mapping[str, tuple[float, float]]


class RangeBox(dict):
    """A box (signal → declared bounds) that also memoises static ranges of formulas
    (:func:`tbtc.online.bounds.static_range`) by node identity, the nodes kept alive."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.ranges: dict[int, tuple] = {}


# --------------------------------------------------------------------- interval arithmetic
Interval = tuple[float, float]
_WHOLE: Interval = (-INF, INF)


def _hull(*xs: float) -> Interval:
    if any(math.isnan(x) for x in xs):
        return _WHOLE
    return (min(xs), max(xs))


def _monotone(f: Callable[[float], float], iv: Interval) -> Interval:
    with np.errstate(all="ignore"):
        return _hull(float(f(iv[0])), float(f(iv[1])))


def _mul(a: Interval, b: Interval) -> Interval:
    with np.errstate(all="ignore"):
        return _hull(*(float(np.multiply(x, y)) for x in a for y in b))


def _div(a: Interval, b: Interval) -> Interval:
    if b[0] <= 0.0 <= b[1]:
        return _WHOLE
    return _mul(a, (1.0 / b[1], 1.0 / b[0]))


def _abs(a: Interval) -> Interval:
    if a[0] >= 0:
        return a
    if a[1] <= 0:
        return (-a[1], -a[0])
    return (0.0, max(-a[0], a[1]))


def _call(func: ir.Func, args: list[Interval]) -> Interval:
    match func:
        case ir.Func.ABS:
            return _abs(args[0])
        case ir.Func.MIN:
            return (min(a[0] for a in args), min(a[1] for a in args))
        case ir.Func.MAX:
            return (max(a[0] for a in args), max(a[1] for a in args))
        case ir.Func.SQRT | ir.Func.EXP | ir.Func.DEG | ir.Func.RAD:
            if func is ir.Func.SQRT and args[0][0] < 0:
                return _WHOLE          # NaN is possible: claim nothing
            return _monotone(FUNCS[func], args[0])
        case ir.Func.LOG:
            return _monotone(np.log, args[0]) if args[0][0] > 0 else _WHOLE
        case ir.Func.SIN | ir.Func.COS:
            return (-1.0, 1.0)
        case ir.Func.ATAN2:
            return (-math.pi, math.pi)
        case ir.Func.HYPOT:
            return (0.0, math.hypot(*(max(abs(a[0]), abs(a[1])) for a in args)))
    return _WHOLE


@functools.singledispatch
def expr_range(node: ir.Expr, box: Box) -> Interval:
    """``[lo, hi]`` containing the expression's value on every sample inside ``box``."""
    raise TypeError(f"not an expression node: {type(node).__name__}")


@expr_range.register
def _(node: ir.Num, box: Box) -> Interval:
    return (node.value, node.value)


@expr_range.register
def _(node: ir.Var, box: Box) -> Interval:
    return box.get(node.name, _WHOLE)


@expr_range.register
def _(node: ir.Neg, box: Box) -> Interval:
    lo, hi = expr_range(node.arg, box)
    return (-hi, -lo)


@expr_range.register
def _(node: ir.BinOp, box: Box) -> Interval:
    a, b = expr_range(node.left, box), expr_range(node.right, box)
    match node.op:
        case ir.ArithOp.ADD:
            return _hull(a[0] + b[0], a[1] + b[1])
        case ir.ArithOp.SUB:
            return _hull(a[0] - b[1], a[1] - b[0])
        case ir.ArithOp.MUL:
            return _mul(a, b)
        case ir.ArithOp.DIV:
            return _div(a, b)
    return _WHOLE


@expr_range.register
def _(node: ir.Call, box: Box) -> Interval:
    return _call(node.func, [expr_range(a, box) for a in node.args])


def atom_range(atom: ir.Compare | ir.BoolVar, box: Box) -> Interval:
    """``[lo, hi]`` containing ρ of the predicate on every non-empty trace inside ``box``."""
    if isinstance(atom, ir.BoolVar):
        return (-1.0, 1.0)
    return predicate(atom.op, expr_range(atom.left, box), expr_range(atom.right, box),
                     sub=lambda a, b: _hull(a[0] - b[1], a[1] - b[0]), absolute=_abs,
                     neg=lambda d: (-d[1], -d[0]))

