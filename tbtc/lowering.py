"""Lowering a spliced program to the IR, statement by statement: the symbol table, one
statement into the elaborator (:func:`lower_statement`), and the spec or the check's error
(:func:`finish`).  :func:`tbtc.check.check_module` lowers every statement in order; the
language server (:mod:`tbtc.lsp.recheck`) lowers only those an edit changed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

from tbtc import ir
from tbtc.elaborate import Elaborator, Fail, Symbol
from tbtc.elaborate_index import array_of, size_of
from tbtc.errors import Diagnostic, TbtCheckError
from tbtc.limits import check_tree_size
from tbtc.syntax import ast as A

__all__ = ["Program", "Lowered", "symbol_table", "lower_statement", "finish"]


@dataclass
class Program:
    """All statements of a file and its imports, in order, with their sources."""

    stmts: list[tuple[A.Stmt, str]] = field(default_factory=list)
    sources: dict[str, str] = field(default_factory=dict)
    diags: list[Diagnostic] = field(default_factory=list)


@dataclass
class Lowered:
    """What the statements lowered so far declare, in order."""

    signals: list[ir.SignalDecl] = field(default_factory=list)
    tbts: list[ir.TreeDecl] = field(default_factory=list)
    params: list[tuple[str, float]] = field(default_factory=list)


def symbol_table(prog: Program) -> tuple[dict[str, Symbol], set[str]]:
    """Every name the program defines (the first definition of each), and the names refused
    (a built-in function's); "defined twice" and the refusals go to ``prog.diags``."""
    diags = prog.diags
    symbols: dict[str, Symbol] = {}
    refused: set[str] = set()
    for stmt, _ in prog.stmts:
        for name, span in _defined_names(stmt):
            if name in symbols and symbols[name].stmt is not stmt:
                first = symbols[name].span
                diags.append(Diagnostic(f"`{name}` is defined twice", span, None,
                                        (Diagnostic(f"`{name}` was first defined here", first),)))
                continue
            if ir.Func.by_name(name) is not None:
                diags.append(Diagnostic(f"`{name}` is a built-in function and cannot be redefined",
                                        span, f"choose another name, e.g. `my_{name}`"))
                refused.add(name)
                continue
            symbols[name] = Symbol(name, stmt, span)
    return symbols, refused


def lower_statement(stmt: A.Stmt, elab: Elaborator, overrides: Mapping[str, float],
                    out: Lowered, diags: list[Diagnostic]) -> bool:
    """Lower one statement into ``elab`` and ``out``; False when it failed (its diagnostic,
    unless one equal to it is there already, goes to ``diags``)."""
    try:
        match stmt:
            case A.ConstStmt(name=name, size=None, value=value):
                elab.define_number(name, elab.number(value, "a const"))
            case A.ConstStmt(name=name):
                elab.define_array(name, array_of(elab, stmt))
            case A.ParamStmt(name=name, value=value):
                v = float(overrides[name]) if name in overrides else elab.number(value, "a param")
                elab.define_number(name, v)
                out.params.append((name, v))
            case A.PeriodStmt():
                v = float(overrides["period"]) if "period" in overrides else \
                    elab.number(stmt.value, "the period") * _PERIOD_UNITS.get(stmt.unit, 0.0)
                if stmt.unit not in _PERIOD_UNITS:
                    raise Fail(Diagnostic(f"unknown time unit `{stmt.unit}`", stmt.span,
                                          "write `period = 0.1 s` or `period = 100 ms`"))
                if not v > 0:
                    raise Fail(Diagnostic(f"the period must be positive, not {v:g} s",
                                          stmt.value.span))
                elab.period = v
                out.params.append(("period", v))
            case A.SignalStmt():
                out.signals.extend(_signals(stmt, elab))
            case A.LetStmt(formals=None):
                elab.value(A.Name(stmt.name, stmt.name_span), {})
            case A.TbtStmt(name=name, body=body):
                tree = elab.as_tree(elab.value(body, {}), body.span)
                too_big = check_tree_size(name, tree, stmt.name_span)
                if too_big is not None:
                    raise Fail(too_big)
                out.tbts.append(ir.TreeDecl(name, tree, stmt.name_span))
                elab.define_tree(name, tree)
    except Fail as fail:
        if isinstance(stmt, A.TbtStmt):      # its users stay silent (Elaborator.name)
            elab.failed.add(stmt.name)
        if fail.diag is not None and fail.diag not in diags:
            diags.append(fail.diag)
        return False
    return True


def finish(prog: Program, elab: Elaborator, out: Lowered, file: str,
           observe: Callable[[Elaborator], None] | None = None) -> ir.Spec:
    """The spec of the lowered statements, or the check's error with every diagnostic."""
    if observe is not None:
        observe(elab)
    if prog.diags:
        err = TbtCheckError(prog.diags)
        err.sources = prog.sources  # type: ignore[attr-defined]
        raise err
    return ir.Spec(tuple(out.signals), tuple(out.tbts), tuple(out.params), file)


def _defined_names(stmt: A.Stmt) -> list[tuple[str, ir.Span | None]]:
    match stmt:
        case A.SignalStmt(names=names, name_spans=spans):
            return list(zip(names, spans or [stmt.span] * len(names)))
        case A.ConstStmt() | A.ParamStmt() | A.LetStmt() | A.TbtStmt():
            return [(stmt.name, stmt.name_span)]
        case A.PeriodStmt():
            return [("period", stmt.span)]
    return []


_PERIOD_UNITS = {None: 1.0, "s": 1.0, "ms": 1e-3}
"""Seconds per unit of the period (no unit: seconds, as ``-D period=...`` gives it)."""


def _signals(stmt: A.SignalStmt, elab: Elaborator) -> list[ir.SignalDecl]:
    typ = ir.SigType(stmt.type)
    lo = hi = None
    if stmt.bounds is not None:
        if typ is ir.SigType.BOOL:
            raise Fail(Diagnostic("a bool signal takes no bounds", stmt.bounds[0].span,
                                  "bool signals are 0 or 1; remove `in [...]`"))
        lo = elab.number(stmt.bounds[0], "a bound")
        hi = elab.number(stmt.bounds[1], "a bound")
        if lo > hi:
            raise Fail(Diagnostic(f"bounds [{_num(lo)}, {_num(hi)}] are reversed",
                                  stmt.bounds[0].span, f"write `in [{_num(hi)}, {_num(lo)}]`"))
    out = []
    spans = stmt.name_spans or [stmt.span] * len(stmt.names)
    for name, span, size in zip(stmt.names, spans, stmt.sizes or [None] * len(stmt.names)):
        elements = [name] if size is None else \
            [ir.element_name(name, k) for k in range(_sized(elab, size, name))]
        for element in elements:
            decl = ir.SignalDecl(element, typ, lo, hi, span)
            elab.define_signal(decl)
            out.append(decl)
    return out


def _sized(elab: Elaborator, size: A.Node, name: str) -> int:
    k = size_of(elab, size, name)
    elab.sizes[name] = k
    return k


def _num(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else repr(v)


