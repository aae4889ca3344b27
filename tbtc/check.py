"""Check a parsed module and lower it to the IR: names, imports, macros, kinds, intervals.

* Imports are spliced in at the place of the ``import`` (paths relative to the
  importing file); a file imported twice is read once; cycles and names defined
  twice are errors that name both places.
* Consts and params are folded to numbers in statement order; params may be
  overridden by name, an unknown override is an error.
* ``let`` macros are expanded at their use: arguments are elaborated in the
  caller's scope before the body is elaborated with the formals bound to them,
  so no name in the body can capture a caller's name (hygiene); recursion is an
  error.  The kind of a macro (expression, formula or tree) is that of its body.
* Every error is collected; the check goes on with the next statement.
* A macro expands once per distinct argument list, so the IR is a DAG of shared
  nodes; specs past the limits of :mod:`tbtc.limits` are refused ("spec too large").
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from tbtc import ir
from tbtc.errors import Diagnostic, TbtCheckError, TbtError, UsageError
from tbtc.syntax import ast as A
from tbtc.syntax.parser import parse
from tbtc.deep import deep
from tbtc.elaborate import Elaborator, Fail, Symbol, suggest
from tbtc.limits import check_tree_size

__all__ = ["check_text", "check_file", "check_module"]


@dataclass
class _Program:
    """All statements of a file and its imports, in order, with their sources."""

    stmts: list[tuple[A.Stmt, str]] = field(default_factory=list)
    sources: dict[str, str] = field(default_factory=dict)
    diags: list[Diagnostic] = field(default_factory=list)


def _splice(module: A.Module, base: Path, prog: _Program, stack: list[tuple[Path, ir.Span | None]],
            done: set[Path]) -> None:
    for stmt in module.stmts:
        if not isinstance(stmt, A.Import):
            prog.stmts.append((stmt, module.file))
            continue
        target = (base / stmt.path).resolve()
        chain = [p for p, _ in stack]
        if target in chain:
            cycle = " -> ".join(p.name for p in chain[chain.index(target):]) + f" -> {target.name}"
            first = stack[chain.index(target) + 1][1] if chain.index(target) + 1 < len(stack) else None
            notes = (Diagnostic("the cycle starts with this import", first),) if first else ()
            prog.diags.append(Diagnostic(f"import cycle: {cycle}", stmt.span,
                                         "move the shared definitions into a third file", notes))
            continue
        if target in done:
            continue
        try:
            text = target.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            reason = getattr(err, "strerror", None) or str(err)
            prog.diags.append(Diagnostic(f"cannot import \"{stmt.path}\": {reason}", stmt.span,
                                         f"the path is relative to {base}"))
            continue
        done.add(target)
        shown = _shown_path(target)
        prog.sources[shown] = text
        try:
            sub = parse(text, shown)
        except TbtError as err:
            prog.diags.extend(err.diagnostics)
            continue
        stack.append((target, stmt.span))
        _splice(sub, target.parent, prog, stack, done)
        stack.pop()


def _shown_path(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


@deep     # elaboration recurses as deep as the spec nests
def check_module(module: A.Module, params: Mapping[str, float] | None = None,
                 base: Path | None = None, sources: Mapping[str, str] | None = None,
                 path: Path | None = None) -> ir.Spec:
    """Lower a parsed module (and everything it imports) to a checked :class:`ir.Spec`."""
    prog = _Program(sources=dict(sources or {}))
    base = base if base is not None else Path.cwd()
    top = (path.resolve() if path is not None else base / "<string>")
    _splice(module, base, prog, [(top, None)], {top})
    spec = _lower(prog, dict(params or {}), module.file)
    return spec


def _lower(prog: _Program, overrides: dict[str, float], file: str) -> ir.Spec:
    diags = prog.diags
    symbols: dict[str, Symbol] = {}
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
                continue
            symbols[name] = Symbol(name, stmt, span)
    _check_overrides(symbols, overrides)

    elab = Elaborator(symbols)
    signals: list[ir.SignalDecl] = []
    tbts: list[ir.TreeDecl] = []
    params: list[tuple[str, float]] = []
    for stmt, _ in prog.stmts:
        try:
            match stmt:
                case A.ConstStmt(name=name, value=value):
                    elab.define_number(name, elab.number(value, "a const"))
                case A.ParamStmt(name=name, value=value):
                    v = float(overrides[name]) if name in overrides else elab.number(value, "a param")
                    elab.define_number(name, v)
                    params.append((name, v))
                case A.SignalStmt():
                    signals.extend(_signals(stmt, elab))
                case A.LetStmt(formals=None):
                    elab.value(A.Name(stmt.name, stmt.name_span), {})
                case A.TbtStmt(name=name, body=body):
                    tree = elab.as_tree(elab.value(body, {}), body.span)
                    too_big = check_tree_size(name, tree, stmt.name_span)
                    if too_big is not None:
                        raise Fail(too_big)
                    tbts.append(ir.TreeDecl(name, tree, stmt.name_span))
                    elab.define_tree(name, tree)
        except Fail as fail:
            if isinstance(stmt, A.TbtStmt):      # its users stay silent (Elaborator.name)
                elab.failed.add(stmt.name)
            if fail.diag is not None and fail.diag not in diags:
                diags.append(fail.diag)
    if diags:
        err = TbtCheckError(diags)
        err.sources = prog.sources  # type: ignore[attr-defined]
        raise err
    return ir.Spec(tuple(signals), tuple(tbts), tuple(params), file)


def _defined_names(stmt: A.Stmt) -> list[tuple[str, ir.Span | None]]:
    match stmt:
        case A.SignalStmt(names=names, name_spans=spans):
            return list(zip(names, spans or [stmt.span] * len(names)))
        case A.ConstStmt() | A.ParamStmt() | A.LetStmt() | A.TbtStmt():
            return [(stmt.name, stmt.name_span)]
    return []


def _check_overrides(symbols: dict[str, Symbol], overrides: dict[str, float]) -> None:
    for name, value in overrides.items():
        sym = symbols.get(name)
        if sym is None:
            known = [s.name for s in symbols.values() if isinstance(s.stmt, A.ParamStmt)]
            hint = suggest(name, known)
            listing = f"the spec's params are: {', '.join(known)}" if known else \
                "the spec declares no params"
            raise UsageError(f"unknown param `{name}` in an override; {listing}", None, hint)
        if not isinstance(sym.stmt, A.ParamStmt):
            raise UsageError(f"`{name}` is not a param and cannot be overridden", sym.span,
                             "declare it with `param` to make it overridable")
        if not isinstance(value, (int, float)) or not math.isfinite(float(value)):
            raise UsageError(f"param `{name}` must be given a finite number, not {value!r}")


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
    for name, span in zip(stmt.names, stmt.name_spans or [stmt.span] * len(stmt.names)):
        decl = ir.SignalDecl(name, typ, lo, hi, span)
        elab.define_signal(decl)
        out.append(decl)
    return out


def _num(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else repr(v)


@deep     # elaboration recurses as deep as the spec nests
def check_text(text: str, file: str = "<string>", params: Mapping[str, float] | None = None,
               base: Path | None = None) -> ir.Spec:
    """Parse and check .tbt text; imports are relative to ``base`` (default: the current folder).

    >>> check_text("signal x : real\\ntbt main = G x > 0").trees
    ['main']
    """
    try:
        module = parse(text, file)
    except TbtError as err:
        err.sources = {file: text}  # type: ignore[attr-defined]
        raise
    try:
        return check_module(module, params, base, {file: text})
    except TbtError as err:
        err.sources = {**getattr(err, "sources", {}), file: text}  # type: ignore[attr-defined]
        raise


@deep     # elaboration recurses as deep as the spec nests
def check_file(path: str | Path, params: Mapping[str, float] | None = None) -> ir.Spec:
    """Parse and check a .tbt file and its imports."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise UsageError(f"{path}: is a directory, not a .tbt file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise UsageError(f"{path}: cannot read it ({getattr(err, 'strerror', None) or err})") from None
    shown = str(path)
    try:
        module = parse(text, shown)
    except TbtError as err:
        err.sources = {shown: text}  # type: ignore[attr-defined]
        raise
    try:
        return check_module(module, params, path.parent, {shown: text}, path)
    except TbtError as err:
        err.sources = {**getattr(err, "sources", {}), shown: text}  # type: ignore[attr-defined]
        raise
