"""Check a parsed module and lower it to the IR: names, imports, macros, kinds, intervals.

* Imports are spliced in at the place of the ``import`` (paths relative to the
  importing file); a file imported twice is read once; cycles and names defined
  twice are errors that name both places.
* Imports are confined: an imported file must end in ``.tbt`` and lie, symlinks
  resolved, inside the spec's root (the folder of the file given to
  :func:`check_file`, or ``base`` for text) or an ``include`` folder; it must be
  a regular file of at most :data:`MAX_SPEC_BYTES`, and a chain of imports may be
  :data:`MAX_IMPORT_DEPTH` files deep.  Only .tbt files are ever read, so no
  message can show a line of another file (``/etc/shadow``, ``/proc/self/environ``).
  The library reads no environment variable: ``TBT_PATH`` is the command line's.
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
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Iterator, Mapping

from tbtc import ir
from tbtc.errors import Diagnostic, TbtCheckError, TbtError, UsageError
from tbtc.files import FileRefused, read_bounded
from tbtc.syntax import ast as A
from tbtc.syntax.parser import parse
from tbtc.deep import deep, paused_gc
from tbtc.elaborate import Elaborator, Fail, Symbol, suggest
from tbtc.elaborate_index import array_of, size_of
from tbtc.limits import check_tree_size

__all__ = ["check_text", "check_file", "check_module", "read_spec", "search_roots",
           "resolve_import", "MAX_SPEC_BYTES", "MAX_IMPORT_DEPTH"]


MAX_SPEC_BYTES = 4 << 20          # a spec file, top-level or imported
MAX_IMPORT_DEPTH = 100            # files in one chain of imports


@dataclass
class _Program:
    """All statements of a file and its imports, in order, with their sources."""

    stmts: list[tuple[A.Stmt, str]] = field(default_factory=list)
    sources: dict[str, str] = field(default_factory=dict)
    diags: list[Diagnostic] = field(default_factory=list)


@dataclass(frozen=True)
class _Frame:
    """A file being spliced: its statements still to read, and the import that opened it."""

    stmts: Iterator[A.Stmt]
    file: str
    path: Path
    opened_by: ir.Span | None


def search_roots(root: Path, include: Iterable[str | os.PathLike[str]] = ()) -> tuple[Path, ...]:
    """The folders imports may read: ``root`` then every ``include`` folder, symlinks resolved."""
    roots = [Path(os.path.realpath(root))]
    for folder in include:
        real = Path(os.path.realpath(folder))
        if not real.is_dir():
            raise UsageError(f"the include folder {str(folder)!r} does not exist or is not a "
                             f"folder", None, "name an existing folder of .tbt files")
        roots.append(real)
    return tuple(dict.fromkeys(roots))


def _inside(path: Path, roots: tuple[Path, ...]) -> bool:
    return any(path.is_relative_to(r) for r in roots)


def _resolve(written: str, folder: Path, roots: tuple[Path, ...]) -> Path | str:
    """The real path of ``import "written"`` in a file of ``folder``, or why there is none.

    A relative path is looked up next to the importing file, then in every include
    folder; the first one that exists inside the roots wins.
    """
    if "\0" in written:
        return "the path holds a NUL character"
    if not written.endswith(".tbt"):
        return "only .tbt files can be imported"
    given = Path(written)
    places = [given] if given.is_absolute() else [folder / given, *(r / given for r in roots)]
    outside = False
    for place in places:
        real = Path(os.path.realpath(place))
        if not _inside(real, roots):
            outside = True
            continue
        if os.path.lexists(place):
            if real.suffix != ".tbt":
                return "it is a symlink to a file that is not a .tbt file"
            return real
    if outside:
        return "it is outside the spec's folder and the include folders"
    return "no such file"


def resolve_import(written: str, folder: Path, roots: tuple[Path, ...]) -> Path | str:
    """Where ``import "written"`` in a file of ``folder`` reads, as the check does, or why
    it reads nothing (the language server follows imports with it)."""
    return _resolve(written, folder, roots)


def _read_import(stmt: A.Import, target: Path, prog: _Program) -> str | None:
    try:
        return read_bounded(target, MAX_SPEC_BYTES).decode("utf-8")
    except FileRefused as err:
        reason = err.reason
    except UnicodeDecodeError:
        reason = "it is not UTF-8 text"
    prog.diags.append(Diagnostic(f"cannot import \"{stmt.path}\": {reason}", stmt.span))
    return None


def _import_hint(reason: str, roots: tuple[Path, ...]) -> str:
    if "outside" in reason or "no such file" in reason:
        where = ", ".join(_shown_path(r) or "." for r in roots)
        return (f"imports are read from {where}; a relative path starts at the importing "
                "file; to import from another folder, add it to the search path with "
                "include=DIR")
    return "import .tbt files only; rename the file or copy its definitions"


def _splice(module: A.Module, top: Path, prog: _Program, roots: tuple[Path, ...],
            parse_file: Callable[[str, str], A.Module] = parse) -> None:
    """Append the statements of ``module`` and of its imports, depth-first, in order.

    Iterative (an explicit stack), so a long chain of imports ends in a message
    at :data:`MAX_IMPORT_DEPTH`, never in Python's recursion limit.
    """
    stack = [_Frame(iter(module.stmts), module.file, top, None)]
    done = {top}
    while stack:
        frame = stack[-1]
        stmt = next(frame.stmts, None)
        if stmt is None:
            stack.pop()
            continue
        if not isinstance(stmt, A.Import):
            prog.stmts.append((stmt, frame.file))
            continue
        target = _resolve(stmt.path, frame.path.parent, roots)
        if isinstance(target, str):
            prog.diags.append(Diagnostic(f"cannot import \"{stmt.path}\": {target}", stmt.span,
                                         _import_hint(target, roots)))
            continue
        chain = [f.path for f in stack]
        if target in chain:
            k = chain.index(target)
            cycle = " -> ".join(p.name for p in chain[k:]) + f" -> {target.name}"
            first = stack[k + 1].opened_by if k + 1 < len(stack) else None
            notes = (Diagnostic("the cycle starts with this import", first),) if first else ()
            prog.diags.append(Diagnostic(f"import cycle: {cycle}", stmt.span,
                                         "move the shared definitions into a third file", notes))
            continue
        if target in done:
            continue
        if len(stack) >= MAX_IMPORT_DEPTH:
            prog.diags.append(Diagnostic(
                f"import chain too deep: more than {MAX_IMPORT_DEPTH} files import one another "
                f"in a chain", stmt.span, "import the shared files from one file instead of "
                "from each other"))
            continue
        done.add(target)
        text = _read_import(stmt, target, prog)
        if text is None:
            continue
        shown = _shown_path(target)
        prog.sources[shown] = text
        try:
            sub = parse_file(text, shown)
        except TbtError as err:
            prog.diags.extend(err.diagnostics)
            continue
        stack.append(_Frame(iter(sub.stmts), shown, target, stmt.span))


def _shown_path(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


@deep     # elaboration recurses as deep as the spec nests
def check_module(module: A.Module, params: Mapping[str, float] | None = None,
                 base: Path | None = None, sources: Mapping[str, str] | None = None,
                 path: Path | None = None,
                 include: Iterable[str | os.PathLike[str]] = (),
                 observe: Callable[[Elaborator], None] | None = None) -> ir.Spec:
    """Lower a parsed module (and everything it imports) to a checked :class:`ir.Spec`.

    Imports may read inside ``base`` (default: the current folder) and the ``include``
    folders only.  ``observe`` is given the elaborator once every statement is lowered,
    also when some failed (the language server reads folded numbers, the kinds of lets
    and the trees from it).
    """
    prog = program(module, base, sources, path, include)
    with paused_gc():        # it builds acyclic IR; the collector's passes were a quarter
        return _lower(prog, dict(params or {}), module.file, observe)


def program(module: A.Module, base: Path | None = None,
            sources: Mapping[str, str] | None = None, path: Path | None = None,
            include: Iterable[str | os.PathLike[str]] = (),
            parse_file: Callable[[str, str], A.Module] = parse) -> _Program:
    """The statements of ``module`` with those of its imports spliced in (each imported
    file's text parsed by ``parse_file``), and the diagnostics of the imports."""
    prog = _Program(sources=dict(sources or {}))
    base = base if base is not None else Path.cwd()
    roots = search_roots(base, include)
    top = Path(os.path.realpath(path)) if path is not None else roots[0] / "<string>"
    _splice(module, top, prog, roots, parse_file)
    return prog


def _lower(prog: _Program, overrides: dict[str, float], file: str,
           observe: Callable[[Elaborator], None] | None = None) -> ir.Spec:
    symbols, refused = symbol_table(prog)
    _check_overrides(symbols, overrides)
    elab = Elaborator(symbols)
    elab.failed.update(refused)      # reported where it is defined; its uses stay silent
    out = Lowered()
    for stmt, _ in prog.stmts:
        lower_statement(stmt, elab, overrides, out, prog.diags)
    return finish(prog, elab, out, file, observe)


@dataclass
class Lowered:
    """What the statements lowered so far declare, in order."""

    signals: list[ir.SignalDecl] = field(default_factory=list)
    tbts: list[ir.TreeDecl] = field(default_factory=list)
    params: list[tuple[str, float]] = field(default_factory=list)


def symbol_table(prog: _Program) -> tuple[dict[str, Symbol], set[str]]:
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


def finish(prog: _Program, elab: Elaborator, out: Lowered, file: str,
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


def _check_overrides(symbols: dict[str, Symbol], overrides: dict[str, float]) -> None:
    for name, value in overrides.items():
        sym = symbols.get(name)
        if sym is None:
            known = [s.name for s in symbols.values() if isinstance(s.stmt, A.ParamStmt)]
            hint = suggest(name, known)
            listing = f"the spec's params are: {', '.join(known)}" if known else \
                "the spec declares no params"
            raise UsageError(f"unknown param `{name}` in an override; {listing}", None, hint)
        if not isinstance(sym.stmt, (A.ParamStmt, A.PeriodStmt)):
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


@deep     # elaboration recurses as deep as the spec nests
def check_text(text: str, file: str = "<string>", params: Mapping[str, float] | None = None,
               base: Path | None = None,
               include: Iterable[str | os.PathLike[str]] = ()) -> ir.Spec:
    """Parse and check .tbt text; imports are relative to, and confined to, ``base``
    (default: the current folder) and the ``include`` folders.

    >>> check_text("signal x : real\\ntbt main = G x > 0").trees
    ['main']
    """
    return _check_source(text, file, params, base, None, include)


def read_spec(path: str | os.PathLike[str]) -> str:
    """The text of a spec file the user named: a regular UTF-8 file of at most
    :data:`MAX_SPEC_BYTES` (so ``/dev/zero`` or a FIFO is refused, not read)."""
    try:
        data = read_bounded(path, MAX_SPEC_BYTES)
    except FileRefused as err:
        raise UsageError(f"{path}: cannot read it: {err.reason}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data[:err.start].count(b"\n") + 1
        raise UsageError(f"{path}: cannot read it: line {line} is not UTF-8 text", None,
                         "save the spec as UTF-8") from None


@deep     # elaboration recurses as deep as the spec nests
def check_file(path: str | os.PathLike[str], params: Mapping[str, float] | None = None,
               include: Iterable[str | os.PathLike[str]] = ()) -> ir.Spec:
    """Parse and check a .tbt file and its imports, which are confined to the file's
    folder and the ``include`` folders.  The file itself may be anywhere."""
    path = Path(path)
    return _check_source(read_spec(path), str(path), params, path.parent, path, include)


def _check_source(text: str, shown: str, params: Mapping[str, float] | None, base: Path | None,
                  path: Path | None, include: Iterable[str | os.PathLike[str]]) -> ir.Spec:
    try:
        module = parse(text, shown)
    except TbtError as err:
        err.sources = {shown: text}  # type: ignore[attr-defined]
        raise
    try:
        return check_module(module, params, base, {shown: text}, path, include)
    except TbtError as err:
        err.sources = {**getattr(err, "sources", {}), shown: text}  # type: ignore[attr-defined]
        raise
