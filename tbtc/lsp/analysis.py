"""Checking an open document as the language server does: the checker's diagnostics, the
index of the document and of every file it imports, and what elaboration learnt.

Imports are followed with the checker's own rules (:func:`tbtc.check.resolve_import`:
confined to the document's folder and the include folders).  The checker reads an
imported file from disk; the index reads the editor's text of a file that is open, so
that a rename edits what the editor shows.
"""
from __future__ import annotations

import gc
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from tbtc.check import MAX_SPEC_BYTES, program, resolve_import, search_roots
from tbtc.deep import deep, paused_gc
from tbtc.elaborate import Elaborator
from tbtc.errors import Diagnostic, TbtError
from tbtc.files import FileRefused, read_bounded
from tbtc.lsp.incremental import IncrementalParser
from tbtc.lsp.index import FileIndex, Source, index_module
from tbtc.lsp.recheck import Rechecker
from tbtc.span import Span
from tbtc.syntax import ast as A
from tbtc.syntax.parser import parse

__all__ = ["Range", "Related", "Problem", "Analysis", "Workspace", "span_path"]

Range = tuple[tuple[int, int], tuple[int, int]]


@dataclass(frozen=True)
class Related:
    path: Path
    range: Range
    message: str


@dataclass(frozen=True)
class Problem:
    """One diagnostic of a document, in the protocol's positions."""

    range: Range
    message: str
    related: tuple[Related, ...] = ()


@dataclass
class Analysis:
    """The last check of one document."""

    path: Path
    version: int | None
    index: FileIndex
    files: dict[Path, FileIndex] = field(default_factory=dict)   # itself and its imports
    brought_by: dict[Path, A.Import] = field(default_factory=dict)   # by its own imports
    problems: list[Problem] = field(default_factory=list)
    diagnostics: tuple[Diagnostic, ...] = ()     # the checker's, as `tbtc check` gives them
    elab: Elaborator | None = None
    parsed: bool = True          # False: a syntax error; the index is the last good one


def span_path(span: Span) -> Path:
    """The file a span of the checker is in (it names imports relative to the current folder)."""
    p = Path(span.file)
    return p if p.is_absolute() else Path.cwd() / p


class Workspace:
    """The open documents and the last analysis of each."""

    def __init__(self, include: Iterable[str] = (), freeze_gc: bool = False) -> None:
        self.include = tuple(include)
        self.freeze_gc = freeze_gc
        self.texts: dict[Path, str] = {}
        self.analyses: dict[Path, Analysis] = {}
        self._parsed: dict[Path, tuple[str, FileIndex | None]] = {}
        self._parsers: dict[Path, IncrementalParser] = {}
        self._imported: dict[str, IncrementalParser] = {}      # by the file's shown name
        self._checkers: dict[Path, Rechecker] = {}

    # ---- documents
    def open(self, path: Path, text: str) -> None:
        self.texts[path] = text

    def close(self, path: Path) -> None:
        self.texts.pop(path, None)
        self.analyses.pop(path, None)
        self._parsers.pop(path, None)
        self._checkers.pop(path, None)

    def text_of(self, path: Path) -> str | None:
        """The editor's text of an open file, else the file's on disk (None: unreadable)."""
        if path in self.texts:
            return self.texts[path]
        try:
            return read_bounded(path, MAX_SPEC_BYTES).decode("utf-8")
        except (FileRefused, UnicodeDecodeError):
            return None

    def index_of(self, path: Path) -> FileIndex | None:
        """The index of any file (parsed once per text), None when it does not parse."""
        text = self.text_of(path)
        if text is None:
            return None
        cached = self._parsed.get(path)
        if cached is not None and cached[0] == text:
            return cached[1]
        try:
            index: FileIndex | None = index_module(parse(text, str(path)), Source(text), path)
        except TbtError:
            index = None
        self._parsed[path] = (text, index)
        return index

    # ---- checking
    def roots(self, path: Path) -> tuple[Path, ...]:
        try:
            return search_roots(path.parent, self.include)
        except TbtError:
            return (Path(os.path.realpath(path.parent)),)

    def analyse(self, path: Path, version: int | None = None) -> Analysis:
        """Check the open document ``path`` and index it with its imports.

        A statement with a syntax error is left out of the index (the others stay
        answerable) and only the syntax errors are reported, as ``tbtc check`` does."""
        with paused_gc():       # it builds acyclic trees; the collector would free nothing
            analysis = self._analyse(path, version)
            if self.freeze_gc:
                # what the check keeps (syntax trees, IR, the replay records) lives until
                # an edit replaces it and is freed by reference counting then: frozen, the
                # collector's full passes skip it (one was 130 ms for a 2,000-line spec,
                # every few re-checks); :meth:`collect` runs one when the editor is idle
                gc.freeze()
        return analysis

    def collect(self) -> None:
        """A full pass of the cyclic garbage collector, over what :meth:`analyse` froze too
        (the server calls it when the editor has been idle for a while)."""
        if self.freeze_gc:
            gc.unfreeze()
            gc.collect()
            gc.freeze()

    def _analyse(self, path: Path, version: int | None) -> Analysis:
        text = self.texts[path]
        source = Source(text)
        shown = str(path)
        parser = self._parsers.setdefault(path, IncrementalParser())
        module, syntax = parser.parse_partial(text, shown)
        old = self.analyses.get(path)
        index = index_module(module, source, path, old.index.parts if old else None,
                             parser.moved)
        self._parsed[path] = (text, index)
        analysis = Analysis(path, version, index, parsed=not syntax)
        self._follow_imports(analysis)
        diags: tuple[Diagnostic, ...] = tuple(syntax)
        if not syntax:
            diags, analysis.elab = self._check(path, module, text, parser)
        elif old is not None:
            analysis.elab = old.elab
        analysis.diagnostics = diags
        analysis.problems = [self._problem(d, analysis, source) for d in diags]
        self.analyses[path] = analysis
        return analysis

    @deep     # elaboration recurses as deep as the spec nests
    def _check(self, path: Path, module: A.Module, text: str, parser: IncrementalParser
               ) -> tuple[tuple[Diagnostic, ...], Elaborator | None]:
        """The diagnostics of ``tbtc check`` on the document, and its elaborator; only
        what the edit changed is lowered again (:mod:`tbtc.lsp.recheck`)."""
        keys = dict(parser.keys)

        def parse_file(text: str, shown: str) -> A.Module:
            sub = self._imported.setdefault(shown, IncrementalParser())
            got = sub.parse(text, shown)
            keys.update(sub.keys)
            return got

        try:
            prog = program(module, path.parent, {str(path): text},
                           path if path.exists() else None, self.include, parse_file)
        except TbtError as err:
            return err.diagnostics, None
        checker = self._checkers.setdefault(path, Rechecker())
        elab, _ = checker.lower(prog, lambda stmt: keys.get(id(stmt)))
        return tuple(prog.diags), elab

    def _follow_imports(self, analysis: Analysis) -> None:
        roots = self.roots(analysis.path)
        analysis.files[analysis.path] = analysis.index
        todo: list[tuple[FileIndex, A.Import | None]] = [(analysis.index, None)]
        while todo:
            index, by = todo.pop()
            assert index.path is not None
            for stmt in index.module.stmts:
                if not isinstance(stmt, A.Import):
                    continue
                target = resolve_import(stmt.path, index.path.parent, roots)
                if isinstance(target, str) or target in analysis.files:
                    continue
                sub = self.index_of(target)
                analysis.brought_by[target] = by or stmt
                if sub is not None:
                    analysis.files[target] = sub
                    todo.append((sub, by or stmt))

    def _problem(self, diag: Diagnostic, analysis: Analysis, source: Source) -> Problem:
        """A diagnostic in the document as is; one in an imported file at the import that
        brings it in, naming the place (its related information points there)."""
        span, message = diag.span, diag.message + (f"\nhint: {diag.hint}" if diag.hint else "")
        related = tuple(self._related(n) for n in diag.notes if n.span is not None)
        if span is None or span_path(span) == analysis.path:
            return Problem(source.span_range(span), message, related)
        where = span_path(span)
        here = self._related(Diagnostic(diag.message, span))
        by = analysis.brought_by.get(where)
        at = source.span_range(by.span if by is not None else None)
        return Problem(at, f"{span}: {message}", (here, *related))

    def _related(self, diag: Diagnostic) -> Related:
        assert diag.span is not None
        path = span_path(diag.span)
        text = self.text_of(path)
        rng = Source(text).span_range(diag.span) if text is not None else ((0, 0), (0, 0))
        return Related(path, rng, diag.message)

    def dependents(self, path: Path) -> list[Path]:
        """The open documents whose last analysis read ``path`` (itself included)."""
        return [p for p, a in self.analyses.items() if path in a.files]
