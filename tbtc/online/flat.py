"""State formulas as straight-line programs: one step per distinct node.

:mod:`tbtc.online.compile` turns a state formula into nested closures and one
nested Python expression.  A formula that shares subformulas (``let a1 = a0 and a0``)
would be expanded by that into one closure or subexpression per *path* — 2^k for
k doubling macros — and one nested more than ~200 deep is refused by Python's
parser.  Here the DAG is listed children first (:func:`tbtc.dag.walk`) and each
node becomes one step over the values of earlier steps: a numpy closure that
runs the list, and the source of a float function with one assignment a node.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from tbtc import ir
from tbtc.dag import walk
from tbtc.online.expr import ARITH, FUNCS, PREDICATE

__all__ = ["flat_state"]

Step = tuple[Callable[..., object], tuple[int, ...]]


def _iff(a, b):
    return np.minimum(np.maximum(-a, b), np.maximum(-b, a))


_LOGIC = {ir.And: np.minimum, ir.Or: np.maximum, ir.Implies: lambda a, b: np.maximum(-a, b),
          ir.Iff: _iff}
_LOGIC_SOURCE = {ir.And: "_fmin({0}, {1})", ir.Or: "_fmax({0}, {1})",
                 ir.Implies: "_fmax(-{0}, {1})",
                 ir.Iff: "_fmin(_fmax(-{0}, {1}), _fmax(-{1}, {0}))"}


def _kids(node: ir.Node) -> tuple[ir.Node, ...]:
    match node:
        case ir.Neg(arg=a) | ir.Not(arg=a):
            return (a,)
        case ir.BinOp(left=l, right=r) | ir.Compare(left=l, right=r) | ir.And(left=l, right=r) \
                | ir.Or(left=l, right=r) | ir.Implies(left=l, right=r) | ir.Iff(left=l, right=r):
            return (l, r)
        case ir.Call(args=args):
            return args
    return ()


def _vector_step(node: ir.Node, key: Callable[[str], object]) -> Callable[..., object]:
    match node:
        case ir.Num(value=v):
            c = np.float64(v)
            return lambda row: c
        case ir.BoolConst(value=v):
            c = math.inf if v else -math.inf
            return lambda row: c
        case ir.Var(name=name):
            i = key(name)
            return lambda row: row[i]
        case ir.BoolVar(name=name):
            i = key(name)
            return lambda row: 2.0 * row[i] - 1.0
        case ir.Neg() | ir.Not():
            return lambda row, a: -a
        case ir.BinOp(op=op):
            g = ARITH[op]
            return lambda row, a, b: g(a, b)
        case ir.Compare(op=op):
            g = PREDICATE[op]
            return lambda row, a, b: g(a, b)
        case ir.Call(func=func):
            g = FUNCS[func]
            return lambda row, *xs: g(*xs)
    g = _LOGIC[type(node)]
    return lambda row, a, b: g(a, b)


def _source_step(node: ir.Node, args: list[str], scope: dict, key: Callable[[str], object],
                 funcs: Mapping, arith: Mapping, predicate: Mapping) -> str:
    def bind(value: object) -> str:
        name = f"_{len(scope)}"
        scope[name] = value
        return name

    match node:
        case ir.Num(value=v):
            return bind(float(v))
        case ir.BoolConst(value=v):
            return bind(math.inf if v else -math.inf)
        case ir.Var(name=name):
            return f"row[{bind(key(name))}]"
        case ir.BoolVar(name=name):
            return f"(2.0 * row[{bind(key(name))}] - 1.0)"
        case ir.Neg() | ir.Not():
            return f"(-{args[0]})"
        case ir.BinOp(op=op):
            return arith[op].format(*args)
        case ir.Compare(op=op):
            return predicate[op].format(*args)
        case ir.Call(func=func):
            return f"{bind(funcs[func])}({', '.join(args)})"
    return _LOGIC_SOURCE[type(node)].format(*args)


def flat_state(atom: ir.Formula, key: Callable[[str], object], funcs: Mapping,
               arith: Mapping, predicate: Mapping) -> tuple[Callable, str, dict]:
    """(numpy closure over a row, source of ``def value(row)`` on floats, its scope).

    The source, like the nested one of :mod:`tbtc.online.compile`, falls back to
    ``_numpy(row)`` where float arithmetic raises; ``funcs``, ``arith`` and
    ``predicate`` are that module's float spellings."""
    order = list(walk(atom))
    slot = {id(node): i for i, node in enumerate(order)}
    steps: list[Step] = [(_vector_step(node, key), tuple(slot[id(c)] for c in _kids(node)))
                         for node in order]

    def vector(row):
        vals: list = []
        push = vals.append
        for f, args in steps:
            push(f(row, *[vals[i] for i in args]))
        return vals[-1]

    scope: dict = {}
    lines = [f"        v{i} = " + _source_step(node, [f"v{slot[id(c)]}" for c in _kids(node)],
                                               scope, key, funcs, arith, predicate)
             for i, node in enumerate(order)]
    source = ("def value(row):\n    try:\n" + "\n".join(lines) +
              f"\n        return v{len(order) - 1}\n"
              "    except (ArithmeticError, ValueError):\n        return _numpy(row)\n")
    return vector, source, scope
