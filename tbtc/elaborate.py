"""Elaboration: surface nodes -> IR nodes of a known kind (expression, formula or tree).

A bool signal is both an expression (its 0/1 value) and a formula (the atom
2b - 1); it takes its kind from where it is used.  A formula used where a tree
is expected becomes a leaf, labelled with the ``let`` name it came from.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Mapping

from tbtc import ir
from tbtc.elaborate_base import Fail, Kind, Symbol, Value, const_value, suggest
from tbtc.elaborate_rules import elaborate
from tbtc.errors import Diagnostic
from tbtc.limits import MAX_NODES, too_large
from tbtc.syntax import ast as A

__all__ = ["Elaborator", "Fail", "Symbol", "Value", "Kind", "const_value", "suggest"]

_KEYWORD_OPS = ("always", "eventually", "until", "release", "next", "not", "and", "or", "implies", "iff",
                "seq", "fallback", "par", "parallel", "timeout", "repeat", "leaf", "true", "false")


_UNITS = {"s": 1.0, "ms": 1e-3}
"""Seconds per unit of a duration (LANGUAGE.md §11)."""


class Elaborator:
    """Resolves names against the module's symbols and builds IR values."""

    def __init__(self, symbols: Mapping[str, Symbol]) -> None:
        self.symbols = symbols
        self.numbers: dict[str, float] = {}
        self.signals: dict[str, ir.SignalDecl] = {}
        self.trees: dict[str, ir.Tree] = {}
        self.expanding: list[str] = []
        self.expanding_set: set[str] = set()
        self.lets: dict[str, Value] = {}
        # a macro with the same arguments expands to the same (shared) IR: built once
        self.expansions: dict[tuple[str, tuple[Value, ...]], Value] = {}
        self.tree_refs: dict[str, ir.Tree] = {}
        self.canonical: dict[Value, Value] = {}
        self.failed: set[str] = set()
        self.period: float | None = None        # seconds, from `period = ...` (§11)
        self.steps = 0
        self.over_budget = False
        self.sizes: dict[str, int] = {}
        self.arrays: dict[str, tuple[float, ...]] = {}
        self.quant_factor = 1
        self.invariant: dict[int, Value | None] = {}
        self.macro_costs: dict[str, int] = {}

    def canon(self, v: Value) -> Value:
        """The first-seen argument equal to ``v``: macro arguments are hash-consed, so the
        arguments they build (``m(a + 1)``) have identical children and the expansion memo
        compares them in O(1), not O(size)."""
        return self.canonical.setdefault(v, v)

    def step(self, span) -> None:
        """Count one surface node elaborated; refuse past :data:`MAX_NODES` of them."""
        self.steps += 1
        if self.steps > MAX_NODES:
            if self.over_budget:
                raise Fail(None)
            self.over_budget = True
            raise Fail(too_large("checking it builds more than "
                                 f"{MAX_NODES:,} nodes", MAX_NODES, span,
                                 "macros whose expansions double at every level grow "
                                 "exponentially; give them fewer distinct arguments"))

    # ---- definitions, in statement order
    def define_number(self, name: str, v: float) -> None:
        self.numbers[name] = v

    def define_signal(self, decl: ir.SignalDecl) -> None:
        self.signals[decl.name] = decl

    def define_array(self, name: str, values: tuple[float, ...]) -> None:
        self.sizes[name] = len(values)
        self.arrays[name] = values

    def define_tree(self, name: str, tree: ir.Tree) -> None:
        self.trees[name] = tree

    # ---- numbers (consts, params, bounds, intervals)
    def number(self, node: A.Node, what: str) -> float:
        v = self.value(node, {})
        if v.kind not in (Kind.EXPR, Kind.BOOLSIG) or (v.kind is Kind.BOOLSIG):
            raise Fail(Diagnostic(f"{what} must be a number, found {v.kind.value}", node.span))
        c = const_value(v.node)
        if c is None:
            raise Fail(Diagnostic(f"{what} must be a constant; it cannot depend on signals",
                                  node.span, "use numbers, consts and params only"))
        if not math.isfinite(c):
            raise Fail(Diagnostic(f"{what} evaluates to {c}, not a finite number", node.span))
        return c

    def whole(self, node: A.Node | A.Timed, what: str, least: int = 0,
              timed: bool = True) -> int:
        if isinstance(node, A.Timed):
            if not timed:
                raise Fail(Diagnostic(f"{what} counts repetitions, not time", node.span,
                                      f"remove the unit `{node.unit}`"))
            return self.samples(node, what, least)
        v = self.number(node, what)
        if abs(v - round(v)) > 1e-9:
            raise Fail(Diagnostic(f"{what} must be a whole number of samples, not {v:g}",
                                  node.span, f"write {math.floor(v)} or {math.ceil(v)}"))
        if round(v) < least:
            raise Fail(Diagnostic(f"{what} must be at least {least}, not {round(v)}", node.span))
        return int(round(v))

    def samples(self, node: A.Timed, what: str, least: int = 0) -> int:
        """A duration as a whole number of periods (LANGUAGE.md §11: never rounded)."""
        scale = _UNITS.get(node.unit)
        if scale is None:
            raise Fail(Diagnostic(f"unknown time unit `{node.unit}`", node.span,
                                  "write seconds (`s`) or milliseconds (`ms`), e.g. `2.5 s`"))
        if self.period is None:
            raise Fail(Diagnostic(f"{what} is a time, but the spec has no period", node.span,
                                  "add a statement `period = 0.1 s` before it, or count "
                                  "samples without a unit"))
        seconds = self.number(node.value, what) * scale
        k = seconds / self.period
        if not math.isfinite(k):
            raise Fail(Diagnostic(f"{what} `{seconds:g} s` is more periods of "
                                  f"{self.period:g} s than a number can hold", node.span,
                                  "use a longer period, or a shorter time"))
        if abs(k - round(k)) > 1e-9 * max(1.0, abs(k)):
            raise Fail(Diagnostic(
                f"{what} `{seconds:g} s` is {k:g} periods of {self.period:g} s, not a whole "
                f"number", node.span, f"write a multiple of the period, e.g. "
                f"{math.floor(k) * self.period:g} s or {math.ceil(k) * self.period:g} s"))
        if round(k) < least:
            raise Fail(Diagnostic(f"{what} must be at least {least} samples, not {round(k)}",
                                  node.span))
        return int(round(k))

    def interval(self, iv: A.Interval | None, timed: bool = True) -> tuple[int, int | None]:
        if iv is None:
            return 0, None
        lo = self.whole(iv.lo, "an interval bound", timed=timed)
        if isinstance(iv.hi, A.Inf):
            return lo, None
        hi = self.whole(iv.hi, "an interval bound", timed=timed)
        if lo > hi:
            raise Fail(Diagnostic(f"interval [{lo}, {hi}] is reversed", iv.span,
                                  f"write [{hi}, {lo}]"))
        return lo, hi

    # ---- kinds
    def as_expr(self, v: Value, span) -> ir.Expr:
        if v.kind is Kind.EXPR:
            return v.node
        if v.kind is Kind.BOOLSIG:
            return ir.Var(v.node.name, v.node.span)
        raise Fail(Diagnostic(f"expected an expression, found {v.kind.value}", span,
                              "arithmetic and comparisons take numbers and signals"))

    def as_formula(self, v: Value, span) -> ir.Formula:
        if v.kind is Kind.FORMULA:
            return v.node
        if v.kind is Kind.BOOLSIG:
            return v.node
        if v.kind is Kind.TREE:
            raise Fail(Diagnostic("a tree cannot be used inside a formula", span,
                                  "put tree operators (seq, fallback, par, ...) above formulas"))
        if isinstance(v.node, ir.Var):
            decl = self.signals.get(v.node.name)
            typ = decl.type.value if decl else "real"
            raise Fail(Diagnostic(f"`{v.node.name}` is a {typ} signal, not a formula", span,
                                  f"compare it, e.g. `{v.node.name} > 0`, or declare it "
                                  f"`signal {v.node.name} : bool`"))
        raise Fail(Diagnostic("expected a formula, found an expression", span,
                              "compare it with `<`, `<=`, `>`, `>=`, `==` or `!=`"))

    def as_tree(self, v: Value, span) -> ir.Tree:
        if v.kind is Kind.TREE:
            return v.node
        return ir.Leaf(self.as_formula(v, span), v.label, span)

    # ---- elaboration
    def value(self, node: A.Node, scope: Mapping[str, Value]) -> Value:
        return elaborate(self, node, scope)

    def name(self, node: A.Name, scope: Mapping[str, Value]) -> Value:
        if node.id in scope:
            return scope[node.id]
        sym = self.symbols.get(node.id)
        if sym is None:
            if node.id in self.failed:      # a refused definition, reported there
                raise Fail(None)
            raise Fail(self._unknown(node.id, node.span, scope))
        stmt = sym.stmt
        if node.id in self.sizes:
            k = self.sizes[node.id]
            raise Fail(Diagnostic(f"`{node.id}` is indexed ({k} elements); name one of them",
                                  node.span, f"write `{node.id}[i]` with i in 0..{k - 1}, "
                                  f"e.g. `all i in 0..{k - 1}: ... {node.id}[i] ...`"))
        match stmt:
            case A.SignalStmt():
                decl = self.signals.get(node.id)
                if decl is None:
                    raise Fail(Diagnostic(f"signal `{node.id}` is used before its declaration",
                                          node.span, "move the `signal` statement up"))
                if decl.type is ir.SigType.BOOL:
                    return Value(Kind.BOOLSIG, ir.BoolVar(node.id, node.span))
                return Value(Kind.EXPR, ir.Var(node.id, node.span))
            case A.ConstStmt() | A.ParamStmt():
                if node.id not in self.numbers:
                    raise Fail(Diagnostic(f"`{node.id}` is used before its definition",
                                          node.span, "define consts and params before using them"))
                return Value(Kind.EXPR, ir.Num(self.numbers[node.id], node.span))
            case A.LetStmt(formals=None):
                return self.expand(stmt, (), node.span, scope)
            case A.LetStmt(formals=formals):
                raise Fail(Diagnostic(f"macro `{node.id}` takes {len(formals)} argument"
                                      f"{'s' if len(formals) != 1 else ''}", node.span,
                                      f"call it as `{node.id}({', '.join(formals)})`"))
            case A.TbtStmt():
                if node.id not in self.trees:
                    if node.id in self.failed:          # reported at its own statement
                        raise Fail(None)
                    raise Fail(Diagnostic(f"tree `{node.id}` is used before its definition",
                                          node.span, "define it first, or use a `let`"))
                ref = self.tree_refs.get(node.id)
                if ref is None:
                    ref = self.tree_refs[node.id] = _relabel(self.trees[node.id], node.id)
                return Value(Kind.TREE, ref, node.id)
        raise Fail(Diagnostic(f"`{node.id}` cannot be used here", node.span))

    def expand(self, stmt: A.LetStmt, args: tuple[Value, ...], span, scope) -> Value:
        if stmt.name in self.expanding_set:
            chain = " -> ".join(self.expanding[self.expanding.index(stmt.name):] + [stmt.name])
            raise Fail(Diagnostic(f"macro `{stmt.name}` is recursive: {chain}", span,
                                  "a macro cannot refer to itself, directly or through others"))
        if stmt.name in self.failed:
            raise Fail(None)
        if not args and stmt.name in self.lets:
            return self.lets[stmt.name]
        key = (stmt.name, args)
        if args and key in self.expansions:
            return self.expansions[key]
        formals = stmt.formals or ()
        if len(set(formals)) != len(formals):
            raise Fail(Diagnostic(f"macro `{stmt.name}` names a parameter twice", stmt.name_span))
        self.expanding.append(stmt.name)
        self.expanding_set.add(stmt.name)
        try:
            inner = self.value(stmt.body, dict(zip(formals, args)))
        except Fail:
            if not args:
                self.failed.add(stmt.name)
            raise
        finally:
            self.expanding.pop()
            self.expanding_set.discard(stmt.name)
        out = _labelled(inner, stmt.name)
        if not args:
            self.lets[stmt.name] = out
        else:
            # sound: the body sees only its formals, and a name it resolved stays defined
            self.expansions[key] = out
        return out

    def _unknown(self, name: str, span, scope) -> Diagnostic:
        if name.lower() in _KEYWORD_OPS and name.lower() != name:
            return Diagnostic(f"unknown name `{name}`", span, f"keywords are lower case: "
                              f"did you mean `{name.lower()}`?")
        func = ir.Func.by_name(name)
        if func is not None:
            example = ", ".join(["x", "y"][:abs(func.arity)])
            return Diagnostic(f"`{name}` is a built-in function, not a value", span,
                              f"call it, e.g. `{name}({example})`; a name of your own needs "
                              f"another spelling, e.g. `my_{name}`")
        hint = suggest(name, list(self.symbols) + list(scope), _KEYWORD_OPS + tuple(
            f.fname for f in ir.Func))
        return Diagnostic(f"unknown name `{name}`", span,
                          hint or f"declare it, e.g. `signal {name} : real`")


def _relabel(tree: ir.Tree, label: str) -> ir.Tree:
    return replace(tree, label=label)


def _labelled(v: Value, label: str) -> Value:
    if v.kind is Kind.TREE:
        return Value(Kind.TREE, _relabel(v.node, label), label)
    if v.kind in (Kind.FORMULA, Kind.BOOLSIG):
        return Value(v.kind, v.node, label)
    return v
