"""What elaboration works with: kinds of value, symbols, the failure that abandons a
statement, constant folding, and the interface the per-node rules call.

:mod:`tbtc.elaborate_rules` (one function per surface node) and :mod:`tbtc.elaborate`
(the :class:`~tbtc.elaborate.Elaborator`, which dispatches into the rules) both build on
this module, so neither imports the other's caller.  Constants fold with the arithmetic
table of :mod:`tbtc.arith`, the one the evaluators use.
"""
from __future__ import annotations

import difflib
import enum
from dataclasses import dataclass
from typing import Mapping, Protocol

from tbtc import ir
from tbtc.arith import ARITH, FUNCS, fold
from tbtc.errors import Diagnostic
from tbtc.syntax import ast as A

__all__ = ["Fail", "Symbol", "Kind", "Value", "Lowering", "suggest", "const_value"]


class Fail(Exception):
    """Abandons the current statement with one diagnostic (None: reported already)."""

    def __init__(self, diag: Diagnostic | None) -> None:
        super().__init__(diag.message if diag else "reported")
        self.diag = diag


@dataclass(frozen=True)
class Symbol:
    name: str
    stmt: object
    span: ir.Span | None


class Kind(enum.Enum):
    EXPR = "an expression"
    BOOLSIG = "a bool signal"
    FORMULA = "a formula"
    TREE = "a tree"

    # a member is its only instance: hashed by identity in C (Enum's own __hash__, in
    # Python, was most of hashing a Value, which the macro memo and canon do per argument)
    __hash__ = object.__hash__


@dataclass(frozen=True)
class Value:
    kind: Kind
    node: object
    label: str | None = None


def suggest(name: str, candidates, extra=()) -> str | None:
    names = [c for c in (*candidates, *extra) if c != name]  # never the name itself
    close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
    return f"did you mean `{close[0]}`?" if close else None


def const_value(e: ir.Expr) -> float | None:
    """The value of an expression without signals, else None."""
    match e:
        case ir.Num(value=v):
            return v
        case ir.Var():
            return None
        case ir.Neg(arg=a):
            v = const_value(a)
            return None if v is None else -v
        case ir.BinOp(op=op, left=l, right=r):
            a, b = const_value(l), const_value(r)
            if a is None or b is None:
                return None
            return fold(ARITH[op], a, b)
        case ir.Call(func=f, args=args):
            vals = [const_value(a) for a in args]
            if any(v is None for v in vals):
                return None
            return fold(FUNCS[f], *vals)
    return None


class Lowering(Protocol):
    """What a rule of :mod:`tbtc.elaborate_rules` may ask of the elaborator."""

    symbols: Mapping[str, Symbol]
    signals: Mapping[str, ir.SignalDecl]
    sizes: Mapping[str, int]                   # K of every indexed signal and const
    arrays: Mapping[str, tuple[float, ...]]    # the numbers of every indexed const
    quant_factor: int                          # product of the enclosing quantifiers' ranges
    invariant: dict[int, Value | None]         # a quantifier body's parts built once, by id
    macro_costs: dict[str, int]                # surface nodes of a macro's body, with its calls

    def step(self, span) -> None: ...
    def canon(self, v: Value) -> Value: ...
    def whole(self, node: A.Node, what: str, least: int = 0) -> int: ...
    def interval(self, iv: A.Interval | None) -> tuple[int, int | None]: ...
    def number(self, node: A.Node, what: str) -> float: ...
    def as_expr(self, v: Value, span) -> ir.Expr: ...
    def as_formula(self, v: Value, span) -> ir.Formula: ...
    def as_tree(self, v: Value, span) -> ir.Tree: ...
    def name(self, node: A.Name, scope: Mapping[str, Value]) -> Value: ...
    def expand(self, stmt: A.LetStmt, args: tuple[Value, ...], span, scope) -> Value: ...
    def _unknown(self, name: str, span, scope) -> Diagnostic: ...
