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
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator, Mapping

from tbtc import ir
from tbtc.errors import Diagnostic, TbtError, UsageError
from tbtc.files import FileRefused, read_bounded
from tbtc.syntax import ast as A
from tbtc.syntax.parser import parse
from tbtc.deep import deep, paused_gc
from tbtc.elaborate import Elaborator, Symbol, suggest
from tbtc.lowering import Lowered, Program, finish, lower_statement, symbol_table

__all__ = ["check_text", "check_file", "check_module", "read_spec", "search_roots",
           "resolve_import", "MAX_SPEC_BYTES", "MAX_IMPORT_DEPTH"]


MAX_SPEC_BYTES = 4 << 20          # a spec file, top-level or imported
MAX_IMPORT_DEPTH = 100            # files in one chain of imports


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


def _read_import(stmt: A.Import, target: Path, prog: Program) -> str | None:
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


def _splice(module: A.Module, top: Path, prog: Program, roots: tuple[Path, ...],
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
            parse_file: Callable[[str, str], A.Module] = parse) -> Program:
    """The statements of ``module`` with those of its imports spliced in (each imported
    file's text parsed by ``parse_file``), and the diagnostics of the imports."""
    prog = Program(sources=dict(sources or {}))
    base = base if base is not None else Path.cwd()
    roots = search_roots(base, include)
    top = Path(os.path.realpath(path)) if path is not None else roots[0] / "<string>"
    _splice(module, top, prog, roots, parse_file)
    return prog


def _lower(prog: Program, overrides: dict[str, float], file: str,
           observe: Callable[[Elaborator], None] | None = None) -> ir.Spec:
    symbols, refused = symbol_table(prog)
    _check_overrides(symbols, overrides)
    elab = Elaborator(symbols)
    elab.failed.update(refused)      # reported where it is defined; its uses stay silent
    out = Lowered()
    for stmt, _ in prog.stmts:
        lower_statement(stmt, elab, overrides, out, prog.diags)
    return finish(prog, elab, out, file, observe)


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
