"""The state of one Python generation, and the atoms' expressions as flat statements.

Generation is one walk of the DAG, children before parents (:func:`tbtc.dag.walk`),
so it takes no recursion however deep the spec nests.  Every expression node
becomes one assignment in ``_atoms`` (``e3 = np.add(e1, e2)``): the generated
source never nests deeper than a call or two, which Python's parser needs (it
refuses expressions nested ~200 deep), and an expression shared by two atoms is
computed once.  Every other node becomes one function of ``(ev, lo, hi)``; the
emitter records how deeply those functions call each other (:attr:`Emitter.depth`),
the depth the generated module recurses at run time.
"""
from __future__ import annotations

import functools
import math

from tbtc import ir

__all__ = ["Emitter", "emit_expr", "float_text"]

_ARITH = {ir.ArithOp.ADD: "np.add", ir.ArithOp.SUB: "np.subtract",
          ir.ArithOp.MUL: "np.multiply", ir.ArithOp.DIV: "np.divide",
          ir.ArithOp.POW: "np.power"}
_FUNCS = {ir.Func.ABS: "np.abs", ir.Func.SQRT: "np.sqrt", ir.Func.EXP: "np.exp",
          ir.Func.LOG: "np.log", ir.Func.SIN: "np.sin", ir.Func.COS: "np.cos",
          ir.Func.TAN: "np.tan", ir.Func.ATAN2: "np.arctan2", ir.Func.DEG: "np.degrees",
          ir.Func.RAD: "np.radians", ir.Func.MIN: "np.minimum", ir.Func.MAX: "np.maximum",
          ir.Func.HYPOT: "np.hypot"}

TABLE_AT = 4
"""A node with more children than this reads them from a module-level tuple (one line)."""


def float_text(v: float) -> str:
    """A float as generated source (the module defines INF and NAN)."""
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INF" if v > 0 else "-INF"
    return repr(float(v))


class Emitter:
    """What the generated module holds so far.

    ``lines``: the body of ``_atoms`` (one assignment per expression node and atom);
    ``atomic``: formulas whose value on [lo, hi] is atom k's value at sample lo (−∞ on
    the empty segment): predicates, bool signals and and/or chains of those, which
    are one more vectorized atom; ``names``: the function of every other node by kind
    ("f" formula, "t" tree, "k" kept tree, or an operator's tail) and value, so equal
    sub-formulas share one; ``tables``: module-level tuples of functions.
    """

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.n_atoms = 0
        self.atom_of: dict[ir.Formula, int] = {}     # predicates, for the NaN rule
        self.atomic: dict[ir.Formula, int] = {}
        self.expr: dict[ir.Expr, str] = {}
        self.defs: list[str] = []
        self.tables: list[str] = []
        self.names: dict[tuple[str, object], str] = {}
        self.depth: dict[str, int] = {}
        self.used: set[str] = set()

    def fresh(self, prefix: str) -> str:
        return f"{prefix}{len(self.defs)}"

    def define(self, name: str, text: str, calls: list[str] | tuple[str, ...] = ()) -> str:
        """Add function ``name`` (source ``text``) that calls the functions ``calls``."""
        self.defs.append(text)
        self.depth[name] = 1 + max((self.depth[c] for c in calls), default=0)
        return name

    def table(self, names: list[str]) -> str:
        """A module-level tuple of the functions ``names``; returns its name."""
        name = f"_T{len(self.tables)}"
        self.tables.append(f"{name} = ({', '.join(names)},)")
        return name

    def atom(self, text: str) -> int:
        """A new atom computed by ``text`` (of earlier atoms and expressions)."""
        k = self.n_atoms
        self.lines.append(f"a{k} = {text}")
        self.n_atoms += 1
        return k

    def fn(self, node: ir.Formula) -> str:
        """The function of formula ``node`` (emitted already); an atom's is made on use."""
        name = self.names.get(("f", node))
        return self.atom_fn(self.atomic[node]) if name is None else name

    def atom_fn(self, k: int) -> str:
        """The function reading atom ``k`` at the segment's start (−∞ on the empty one)."""
        key = ("a", k)
        name = self.names.get(key)
        if name is None:
            name = self.names[key] = self.fresh("f")
            self.define(name, f"def {name}(ev, lo, hi):\n    # atom {k}\n"
                              f"    return -INF if lo > hi else ev.p[{k}][lo]\n")
        return name

    def tree(self, node: ir.Tree) -> str:
        return self.names[("t", node)]


# --------------------------------------------------------------------- expressions
@functools.singledispatch
def emit_expr(node: ir.Expr, em: Emitter) -> str:
    """The source of ``node``'s value: a literal, a column, or the name of its assignment
    (its children have theirs in ``em.expr`` already)."""
    raise TypeError(f"not an expression node: {type(node).__name__}")


def _assign(em: Emitter, text: str) -> str:
    name = f"e{len(em.lines)}"
    em.lines.append(f"{name} = {text}")
    return name


@emit_expr.register
def _(node: ir.Num, em: Emitter) -> str:
    return f"np.float64({float_text(node.value)})"


@emit_expr.register
def _(node: ir.Var, em: Emitter) -> str:
    em.used.add(node.name)
    return f"C[{node.name!r}]"


@emit_expr.register
def _(node: ir.Neg, em: Emitter) -> str:
    return _assign(em, f"np.negative({em.expr[node.arg]})")


@emit_expr.register
def _(node: ir.BinOp, em: Emitter) -> str:
    return _assign(em, f"{_ARITH[node.op]}({em.expr[node.left]}, {em.expr[node.right]})")


@emit_expr.register
def _(node: ir.Call, em: Emitter) -> str:
    args = [em.expr[a] for a in node.args]
    if node.func in (ir.Func.MIN, ir.Func.MAX, ir.Func.HYPOT):
        out = args[0]
        for a in args[1:]:                      # left fold, as functools.reduce
            out = _assign(em, f"{_FUNCS[node.func]}({out}, {a})")
        return out
    return _assign(em, f"{_FUNCS[node.func]}({', '.join(args)})")
