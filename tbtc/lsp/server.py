"""``tbtc lsp``: the language server over stdio (pygls 2 and lsprotocol).

Every handler is guarded: an exception in one is logged (to the editor's log and to
stderr) and answered with nothing, so the server never dies on a document.  Text sync is
incremental (pygls applies the edits).  A change re-checks the document once the changes
already received are applied: a burst of keystrokes costs one check, of the last text
(the check is scheduled on the event loop, which runs it when no message is waiting).
A save re-checks the open documents that import the file.  A message larger than
:data:`~tbtc.lsp.frames.MAX_MESSAGE` is dropped unread and the editor told
(:mod:`tbtc.lsp.frames`).
"""
from __future__ import annotations

import asyncio
import functools
import logging
import os
import sys
from pathlib import Path
from typing import Any, Callable, TypeVar

from lsprotocol import types as T
from pygls.lsp.server import LanguageServer
from pygls.uris import from_fs_path, to_fs_path

from tbtc import __version__
from tbtc.errors import TbtError
from tbtc.lsp import features as F
from tbtc.lsp.analysis import Analysis, Problem, Range, Workspace
from tbtc.lsp.frames import REFUSED, BoundedInput, refusal

__all__ = ["build_server", "serve"]

log = logging.getLogger("tbtc.lsp")
IDLE_S = 3.0          # seconds without a check before the garbage collector's full pass
R = TypeVar("R")

_KINDS = {"signal": T.SymbolKind.Variable, "const": T.SymbolKind.Constant,
          "param": T.SymbolKind.Constant, "let": T.SymbolKind.Function,
          "tbt": T.SymbolKind.Class, "formal": T.SymbolKind.TypeParameter}
_COMPLETION = {"signal": T.CompletionItemKind.Variable, "const": T.CompletionItemKind.Constant,
               "param": T.CompletionItemKind.Constant, "let": T.CompletionItemKind.Function,
               "tbt": T.CompletionItemKind.Class, "formal": T.CompletionItemKind.TypeParameter,
               "function": T.CompletionItemKind.Function,
               "keyword": T.CompletionItemKind.Keyword,
               "operator": T.CompletionItemKind.Operator}


class TbtServer(LanguageServer):
    def __init__(self) -> None:
        super().__init__("tbtc", __version__)
        env = os.environ.get("TBT_PATH", "")
        self.ws = Workspace([d for d in env.split(os.pathsep) if d], freeze_gc=True)
        self.checks = 0                               # checks so far (the idle collection)
        self.uris: dict[Path, str] = {}
        self.pending: dict[str, int | None] = {}      # uri -> version, changed, not checked

    # ---- paths
    def path_of(self, uri: str) -> Path:
        fs = to_fs_path(uri)
        path = Path(os.path.realpath(fs)) if fs else Path.cwd() / (uri.rsplit("/", 1)[-1]
                                                                    or "untitled.tbt")
        self.uris.setdefault(path, uri)
        return path

    def uri_of(self, path: Path) -> str:
        return self.uris.get(path) or from_fs_path(str(path)) or path.as_uri()

    def analysis(self, uri: str) -> Analysis | None:
        """The document's analysis, of its latest text (a request after a change waits for
        the check of the change)."""
        self.flush(uri)
        return self.ws.analyses.get(self.path_of(uri))

    # ---- checking
    def refresh(self, uri: str, version: int | None = None) -> None:
        self.pending.pop(uri, None)
        path = self.path_of(uri)
        self.ws.open(path, self.workspace.get_text_document(uri).source)
        self.publish(self.ws.analyse(path, version))
        self.checks += 1
        try:
            asyncio.get_running_loop().call_later(IDLE_S, self.idle, self.checks)
        except RuntimeError:                 # no loop (a direct call)
            pass

    def idle(self, checks: int) -> None:
        """Collect garbage once no document was checked for :data:`IDLE_S` seconds."""
        if checks == self.checks:
            try:
                self.ws.collect()
            except Exception:                 # noqa: BLE001 - logged; the server stays up
                log.exception("collecting garbage failed")

    def schedule(self, uri: str, version: int | None) -> None:
        """Check ``uri`` after the messages already read (once for a burst of changes)."""
        first = uri not in self.pending
        self.pending[uri] = version
        if not first:
            return
        try:
            asyncio.get_running_loop().call_soon(self.flush, uri)
        except RuntimeError:                 # no loop (a direct call): check now
            self.flush(uri)

    def flush(self, uri: str) -> None:
        if uri not in self.pending:
            return
        version = self.pending.pop(uri)
        try:
            self.refresh(uri, version)
        except Exception:                     # noqa: BLE001 - logged; the server stays up
            log.exception("checking %s failed", uri)

    def publish(self, a: Analysis) -> None:
        self.text_document_publish_diagnostics(T.PublishDiagnosticsParams(
            uri=self.uri_of(a.path), diagnostics=[self.diagnostic(p) for p in a.problems],
            version=a.version))

    def diagnostic(self, p: Problem) -> T.Diagnostic:
        related = [T.DiagnosticRelatedInformation(
            T.Location(self.uri_of(r.path), _range(r.range)), r.message) for r in p.related]
        return T.Diagnostic(range=_range(p.range), message=p.message, source="tbtc",
                            severity=T.DiagnosticSeverity.Error,
                            related_information=related or None)


def _range(r: Range) -> T.Range:
    (l0, c0), (l1, c1) = r
    return T.Range(T.Position(l0, c0), T.Position(l1, c1))


def _guard(fn: Callable[..., R]) -> Callable[..., R | None]:
    """Log an exception of the handler and answer nothing: the server stays up."""
    @functools.wraps(fn)
    def guarded(ls: TbtServer, params: Any) -> R | None:
        try:
            return fn(ls, params)
        except Exception as err:              # noqa: BLE001 - a bug must not end the server
            log.exception("%s failed", fn.__name__)
            try:
                ls.window_log_message(T.LogMessageParams(
                    T.MessageType.Error, f"tbtc: {fn.__name__} failed: "
                                         f"{type(err).__name__}: {err}"))
            except Exception:                 # noqa: BLE001 - the client may be gone
                pass
            return None
    return guarded


def _at(ls: TbtServer, doc: T.TextDocumentIdentifier, pos: T.Position
        ) -> tuple[Analysis, int, int] | None:
    a = ls.analysis(doc.uri)
    if a is None:
        return None
    line, col = a.index.source.from_lsp(pos.line, pos.character)
    return a, line, col


def _loc(ls: TbtServer, loc: F.Location) -> T.Location:
    return T.Location(ls.uri_of(loc.path), _range(loc.range))


def build_server() -> TbtServer:
    """The server with every feature registered."""
    server = TbtServer()
    feature = server.feature

    @feature(REFUSED)
    @_guard
    def refused(ls: TbtServer, params: Any) -> None:
        ls.window_show_message(T.ShowMessageParams(T.MessageType.Error,
                                                   "tbtc: " + refusal(int(params.bytes))))

    @feature(T.TEXT_DOCUMENT_DID_OPEN)
    @_guard
    def did_open(ls: TbtServer, params: T.DidOpenTextDocumentParams) -> None:
        ls.refresh(params.text_document.uri, params.text_document.version)

    @feature(T.TEXT_DOCUMENT_DID_CHANGE)
    @_guard
    def did_change(ls: TbtServer, params: T.DidChangeTextDocumentParams) -> None:
        ls.schedule(params.text_document.uri, params.text_document.version)

    @feature(T.TEXT_DOCUMENT_DID_SAVE)
    @_guard
    def did_save(ls: TbtServer, params: T.DidSaveTextDocumentParams) -> None:
        path = ls.path_of(params.text_document.uri)
        ls.refresh(params.text_document.uri)
        for other in ls.ws.dependents(path):
            if other != path:
                ls.publish(ls.ws.analyse(other, ls.ws.analyses[other].version))

    @feature(T.TEXT_DOCUMENT_DID_CLOSE)
    @_guard
    def did_close(ls: TbtServer, params: T.DidCloseTextDocumentParams) -> None:
        ls.ws.close(ls.path_of(params.text_document.uri))
        ls.text_document_publish_diagnostics(T.PublishDiagnosticsParams(
            uri=params.text_document.uri, diagnostics=[]))

    @feature(T.TEXT_DOCUMENT_HOVER)
    @_guard
    def hover(ls: TbtServer, params: T.HoverParams) -> T.Hover | None:
        at = _at(ls, params.text_document, params.position)
        found = F.hover(*at) if at else None
        if found is None:
            return None
        text, rng = found
        return T.Hover(T.MarkupContent(T.MarkupKind.Markdown, text), _range(rng))

    @feature(T.TEXT_DOCUMENT_DEFINITION)
    @_guard
    def definition(ls: TbtServer, params: T.DefinitionParams) -> T.Location | None:
        at = _at(ls, params.text_document, params.position)
        loc = F.definition(ls.ws, *at) if at else None
        return _loc(ls, loc) if loc else None

    @feature(T.TEXT_DOCUMENT_REFERENCES)
    @_guard
    def references(ls: TbtServer, params: T.ReferenceParams) -> list[T.Location]:
        at = _at(ls, params.text_document, params.position)
        if at is None:
            return []
        return [_loc(ls, x) for x in F.references(ls.ws, *at,
                                                  params.context.include_declaration)]

    @feature(T.TEXT_DOCUMENT_RENAME)
    @_guard
    def rename(ls: TbtServer, params: T.RenameParams) -> T.WorkspaceEdit | None:
        at = _at(ls, params.text_document, params.position)
        try:
            edits = F.rename(ls.ws, *at, params.new_name) if at else None
        except F.RenameRefused as refused:
            ls.window_show_message(T.ShowMessageParams(T.MessageType.Error, str(refused)))
            return None
        if not edits:
            return None
        return T.WorkspaceEdit(changes={
            ls.uri_of(path): [T.TextEdit(_range(r), params.new_name) for r in ranges]
            for path, ranges in edits.items()})

    @feature(T.TEXT_DOCUMENT_FORMATTING)
    @_guard
    def formatting(ls: TbtServer, params: T.DocumentFormattingParams) -> list[T.TextEdit]:
        a = ls.analysis(params.text_document.uri)
        text = F.formatted(a) if a else None
        if a is None or text is None or text == a.index.source.text:
            return []
        lines = a.index.source.lines
        end = a.index.source.to_lsp(len(lines), len(lines[-1]) + 1)
        return [T.TextEdit(_range(((0, 0), end)), text)]

    @feature(T.TEXT_DOCUMENT_COMPLETION, T.CompletionOptions(trigger_characters=["("]))
    @_guard
    def completion(ls: TbtServer, params: T.CompletionParams) -> T.CompletionList:
        a = ls.analysis(params.text_document.uri)
        items = [] if a is None else [
            T.CompletionItem(label, kind=_COMPLETION.get(kind), detail=detail)
            for label, kind, detail in F.completions(a, params.position.line + 1)]
        return T.CompletionList(is_incomplete=False, items=items)

    @feature(T.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    @_guard
    def document_symbol(ls: TbtServer, params: T.DocumentSymbolParams
                        ) -> list[T.DocumentSymbol]:
        a = ls.analysis(params.text_document.uri)
        return [] if a is None else [
            T.DocumentSymbol(name=name, kind=_KINDS.get(kind, T.SymbolKind.Variable),
                             range=_range(whole), selection_range=_range(at), detail=kind)
            for name, kind, whole, at in F.symbols(a)]

    @feature(T.TEXT_DOCUMENT_SEMANTIC_TOKENS_FULL,
             T.SemanticTokensLegend(list(F.TOKEN_TYPES), list(F.TOKEN_MODIFIERS)))
    @_guard
    def semantic_tokens(ls: TbtServer, params: T.SemanticTokensParams) -> T.SemanticTokens:
        a = ls.analysis(params.text_document.uri)
        return T.SemanticTokens(data=[] if a is None else F.semantic_tokens(a))

    return server


def serve() -> int:
    """Run the server on stdin/stdout until the editor says exit."""
    logging.basicConfig(stream=sys.stderr, level=logging.WARNING,
                        format="tbtc lsp: %(levelname)s: %(message)s")
    stdin = BoundedInput(sys.stdin.buffer)
    build_server().start_io(stdin)                     # type: ignore[arg-type]
    if stdin.failure:
        raise TbtError(stdin.failure, None, "`tbtc lsp` is started by an editor, which "
                       "speaks the Language Server Protocol on its stdin")
    return 0
