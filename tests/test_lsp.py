"""`tbtc lsp` driven as an editor drives it: a subprocess spoken to in JSON-RPC over its
stdin/stdout (pygls's client), one server for the whole module."""
from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pygls", reason="the language server needs the lsp extra: "
                                    "pip install 'tbtc[lsp]'")
from lsprotocol import types as T  # noqa: E402
from pygls.lsp.client import LanguageClient  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
WAIT = 60.0        # seconds; a generous bound for a loaded machine, not a timing assertion

LIB = "# shared\nsignal x : real in [-1, 11]\nconst lo = 2\nlet high = x > lo\n"
MAIN = ('import "lib.tbt"\n'
        "signal y : real\n"
        "let near(a) = abs(y - a) < 1\n"
        "tbt main = seq(high, G[0, 5] near(3))\n")


class Editor:
    """A client with the diagnostics the server published, by document."""

    def __init__(self, folder: Path) -> None:
        self.loop = asyncio.new_event_loop()
        self.client = LanguageClient("test", "1")
        self.diagnostics: dict[str, T.PublishDiagnosticsParams] = {}
        self.messages: list[str] = []
        self.folder = folder

        @self.client.feature(T.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
        def published(params: T.PublishDiagnosticsParams) -> None:
            self.diagnostics[params.uri] = params

        @self.client.feature(T.WINDOW_SHOW_MESSAGE)
        def shown(params: T.ShowMessageParams) -> None:
            self.messages.append(params.message)

        @self.client.feature(T.WINDOW_LOG_MESSAGE)
        def logged(params: T.LogMessageParams) -> None:
            self.messages.append(params.message)

        self.run(self.client.start_io(sys.executable, "-m", "tbtc", "lsp", cwd=str(folder)))
        self.run(self.client.initialize_async(T.InitializeParams(
            capabilities=T.ClientCapabilities(), root_uri=folder.as_uri())))
        self.client.initialized(T.InitializedParams())

    def run(self, coro):
        return self.loop.run_until_complete(asyncio.wait_for(coro, WAIT))

    def open(self, path: Path, text: str, version: int = 1) -> str:
        uri = path.as_uri()
        self.client.text_document_did_open(T.DidOpenTextDocumentParams(
            T.TextDocumentItem(uri, "tbt", version, text)))
        return uri

    def change(self, uri: str, version: int, rng: T.Range, text: str) -> None:
        self.client.text_document_did_change(T.DidChangeTextDocumentParams(
            T.VersionedTextDocumentIdentifier(version, uri),
            [T.TextDocumentContentChangePartial(rng, text)]))

    def diagnostics_of(self, uri: str, version: int) -> list[T.Diagnostic]:
        async def wait() -> list[T.Diagnostic]:
            while True:
                got = self.diagnostics.get(uri)
                if got is not None and got.version == version:
                    return list(got.diagnostics)
                await asyncio.sleep(0.01)
        return self.run(wait())

    def close(self) -> None:
        self.run(self.client.shutdown_async(None))
        self.client.exit(None)
        self.run(self.client.stop())
        self.loop.close()


@pytest.fixture(scope="module")
def editor(tmp_path_factory) -> Editor:
    folder = tmp_path_factory.mktemp("lsp")
    (folder / "lib.tbt").write_text(LIB)
    (folder / "main.tbt").write_text(MAIN)
    ed = Editor(folder)
    yield ed
    ed.close()


def pos(line: int, character: int) -> T.Position:
    return T.Position(line, character)


def test_an_error_is_published_with_its_range_and_message_and_cleared_when_fixed(
        editor: Editor) -> None:
    path = editor.folder / "broken.tbt"
    text = "signal x : real\ntbt main = G (x > 0 and yy < 1)\n"
    path.write_text(text)
    uri = editor.open(path, text)
    [diag] = editor.diagnostics_of(uri, 1)
    assert diag.message.startswith("unknown name `yy`")
    assert "hint:" in diag.message
    assert (diag.range.start, diag.range.end) == (pos(1, 24), pos(1, 26))
    # type the missing declaration: the edit is a range change (incremental sync)
    editor.change(uri, 2, T.Range(pos(0, 15), pos(0, 15)), "\nsignal yy : real")
    assert editor.diagnostics_of(uri, 2) == []


def test_an_error_in_an_imported_file_is_shown_at_the_import_with_a_link_to_it(
        editor: Editor) -> None:
    (editor.folder / "badlib.tbt").write_text("signal x : real\nlet up = x > nope\n")
    path = editor.folder / "uses_bad.tbt"
    text = '# uses a broken library\nimport "badlib.tbt"\ntbt main = G up\n'
    path.write_text(text)
    uri = editor.open(path, text)
    [diag] = editor.diagnostics_of(uri, 1)
    assert (diag.range.start, diag.range.end) == (pos(1, 0), pos(1, 19))
    assert "badlib.tbt:2:14: unknown name `nope`" in diag.message
    [link] = diag.related_information
    assert link.location.uri == (editor.folder / "badlib.tbt").resolve().as_uri()
    assert link.location.range.start == pos(1, 13)


def test_hover_gives_a_signals_type_and_bounds_and_an_operators_meaning_and_horizon(
        editor: Editor) -> None:
    uri = editor.open(editor.folder / "main.tbt", MAIN)
    assert editor.diagnostics_of(uri, 1) == []
    on_high = editor.run(editor.client.text_document_hover_async(T.HoverParams(
        T.TextDocumentIdentifier(uri), pos(3, 16))))
    assert "let: a formula" in on_high.contents.value
    assert "horizon: 0 samples" in on_high.contents.value
    assert "lib.tbt:4:5" in on_high.contents.value
    on_g = editor.run(editor.client.text_document_hover_async(T.HoverParams(
        T.TextDocumentIdentifier(uri), pos(3, 21))))
    assert "always" in on_g.contents.value and "horizon: 5 samples" in on_g.contents.value
    on_seq = editor.run(editor.client.text_document_hover_async(T.HoverParams(
        T.TextDocumentIdentifier(uri), pos(3, 12))))
    assert on_seq.contents.value.startswith("**seq**: seq(T1, ..., Tn)")


def test_hover_gives_values_kinds_and_horizons_of_every_kind_of_name(editor: Editor) -> None:
    text = ("signal s : int in [0, 9]\nconst k = 2 * 3\nlet e = s + k\n"
            "let f = F[0, k] s > e\ntbt main = seq(f, f)\n")
    path = editor.folder / "kinds.tbt"
    path.write_text(text)
    uri = editor.open(path, text)
    assert editor.diagnostics_of(uri, 1) == []

    def hover(line: int, character: int) -> str:
        return editor.run(editor.client.text_document_hover_async(T.HoverParams(
            T.TextDocumentIdentifier(uri), pos(line, character)))).contents.value

    assert "int signal, bounds [0, 9]" in hover(2, 8)
    assert "const = 6" in hover(3, 13)
    assert "let: an expression" in hover(3, 20)
    assert "let: a formula" in hover(4, 15) and "horizon: 6 samples" in hover(4, 15)
    assert "tree of 3 nodes" in hover(4, 5)
    assert "horizon: 6 samples" in hover(3, 8)          # on F: its formula's horizon


def test_definition_of_a_name_from_an_import_is_in_the_imported_file(editor: Editor) -> None:
    uri = editor.open(editor.folder / "main.tbt", MAIN)
    editor.diagnostics_of(uri, 1)
    got = editor.run(editor.client.text_document_definition_async(T.DefinitionParams(
        T.TextDocumentIdentifier(uri), pos(3, 16))))
    assert got.uri == (editor.folder / "lib.tbt").resolve().as_uri()
    assert (got.range.start, got.range.end) == (pos(3, 4), pos(3, 8))
    hover = editor.run(editor.client.text_document_hover_async(T.HoverParams(
        T.TextDocumentIdentifier((editor.folder / "lib.tbt").as_uri()), pos(1, 7))))
    assert hover is None        # lib.tbt is not open: the server answers for open documents


def test_formatting_returns_what_tbtc_fmt_prints(editor: Editor) -> None:
    text = "signal x:real\ntbt main=G[0,5]  x>0\n"
    path = editor.folder / "messy.tbt"
    path.write_text(text)
    uri = editor.open(path, text)
    editor.diagnostics_of(uri, 1)
    [edit] = editor.run(editor.client.text_document_formatting_async(
        T.DocumentFormattingParams(T.TextDocumentIdentifier(uri), T.FormattingOptions(4, True))))
    printed = subprocess.run([sys.executable, "-m", "tbtc", "fmt", str(path)], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout
    assert edit.new_text == printed
    assert edit.range.start == pos(0, 0)


def test_rename_of_a_let_edits_its_definition_and_uses_across_files(editor: Editor) -> None:
    uri = editor.open(editor.folder / "main.tbt", MAIN)
    editor.diagnostics_of(uri, 1)
    got = editor.run(editor.client.text_document_rename_async(T.RenameParams(
        T.TextDocumentIdentifier(uri), pos(3, 17), "above")))
    lib = (editor.folder / "lib.tbt").resolve().as_uri()
    assert {u: [(e.range.start.line, e.range.start.character, e.new_text) for e in edits]
            for u, edits in got.changes.items()} == {uri: [(3, 15, "above")],
                                                     lib: [(3, 4, "above")]}
    # a macro's parameter renames within its macro only
    got = editor.run(editor.client.text_document_rename_async(T.RenameParams(
        T.TextDocumentIdentifier(uri), pos(2, 9), "b")))
    assert sorted((e.range.start.line, e.range.start.character)
                  for e in got.changes[uri]) == [(2, 9), (2, 22)]


def test_references_completion_symbols_and_semantic_tokens(editor: Editor) -> None:
    uri = editor.open(editor.folder / "main.tbt", MAIN)
    editor.diagnostics_of(uri, 1)
    doc = T.TextDocumentIdentifier(uri)
    refs = editor.run(editor.client.text_document_references_async(T.ReferenceParams(
        context=T.ReferenceContext(include_declaration=True), text_document=doc,
        position=pos(2, 18))))
    assert sorted((r.range.start.line, r.range.start.character) for r in refs) == \
        [(1, 7), (2, 18)]
    items = editor.run(editor.client.text_document_completion_async(T.CompletionParams(
        doc, pos(3, 11))))
    labels = {i.label for i in items.items}
    assert {"high", "x", "lo", "near", "y", "main", "seq", "G", "abs"} <= labels
    syms = editor.run(editor.client.text_document_document_symbol_async(
        T.DocumentSymbolParams(doc)))
    assert [(s.name, s.kind) for s in syms] == [
        ("y", T.SymbolKind.Variable), ("near", T.SymbolKind.Function),
        ("main", T.SymbolKind.Class)]
    toks = editor.run(editor.client.text_document_semantic_tokens_full_async(
        T.SemanticTokensParams(doc))).data
    kinds = decode(list(toks))
    assert kinds[(0, 0)] == ("keyword", 6)                   # import
    assert kinds[(0, 7)] == ("string", 9)                    # "lib.tbt"
    assert kinds[(1, 11)] == ("type", 4)                     # real
    assert kinds[(2, 4)] == ("function", 4)                  # near, a let
    assert kinds[(2, 9)] == ("parameter", 1)                 # its formal a
    assert kinds[(2, 14)] == ("function", 3)                 # abs
    assert kinds[(2, 18)] == ("variable", 1)                 # y
    assert kinds[(2, 25)] == ("operator", 1)                 # <
    assert kinds[(2, 27)] == ("number", 1)
    assert kinds[(3, 21)] == ("keyword", 1)                  # G


def decode(data: list[int]) -> dict[tuple[int, int], tuple[str, int]]:
    legend = ("keyword", "operator", "number", "comment", "string", "variable", "parameter",
              "function", "type", "class")
    out, line, start = {}, 0, 0
    for k in range(0, len(data), 5):
        dl, ds, length, typ, _ = data[k:k + 5]
        line, start = line + dl, (start if dl == 0 else 0) + ds
        out[(line, start)] = (legend[typ], length)
    return out


def test_a_burst_of_edits_is_applied_in_order_and_the_last_text_is_checked(
        editor: Editor) -> None:
    path = editor.folder / "burst.tbt"
    uri = editor.open(path, "signal x : real\ntbt main = G x > 0\n")
    assert editor.diagnostics_of(uri, 1) == []
    end = pos(1, 18)
    for version, typed in enumerate((" and", " z", " < 1"), start=2):    # no wait between
        editor.change(uri, version, T.Range(end, end), typed)
        end = pos(1, end.character + len(typed))
    [diag] = editor.diagnostics_of(uri, 4)
    assert diag.message.startswith("unknown name `z`")
    assert (diag.range.start, diag.range.end) == (pos(1, 23), pos(1, 24))
    hover = editor.run(editor.client.text_document_hover_async(T.HoverParams(
        T.TextDocumentIdentifier(uri), pos(1, 11))))
    assert "horizon: unbounded" in hover.contents.value


def test_a_bad_document_gets_diagnostics_and_the_server_keeps_answering(editor: Editor) -> None:
    path = editor.folder / "bad.tbt"
    uri = editor.open(path, "tbt main = seq(\n")
    [diag] = editor.diagnostics_of(uri, 1)
    assert diag.range.start.line == 0
    assert editor.run(editor.client.text_document_hover_async(T.HoverParams(
        T.TextDocumentIdentifier(uri), pos(5, 5)))) is None
    editor.change(uri, 2, T.Range(pos(0, 0), pos(1, 0)), "\x00 ((( ]] \ud7ff")
    assert len(editor.diagnostics_of(uri, 2)) >= 1
    items = editor.run(editor.client.text_document_completion_async(T.CompletionParams(
        T.TextDocumentIdentifier(uri), pos(0, 3))))
    assert items.items



def test_rename_refuses_a_keyword_a_taken_name_and_a_name_a_parameter_would_capture(
        editor: Editor) -> None:
    uri = editor.open(editor.folder / "main.tbt", MAIN)
    editor.diagnostics_of(uri, 1)
    for new in ("seq", "x", "a", "2b"):                 # keyword, lib's signal, near's formal
        before = len(editor.messages)
        got = editor.run(editor.client.text_document_rename_async(T.RenameParams(
            T.TextDocumentIdentifier(uri), pos(1, 7), new)))
        assert got is None, new

        async def said() -> None:
            while len(editor.messages) == before:
                await asyncio.sleep(0.01)
        editor.run(said())
        assert f"`{new}`" in editor.messages[-1]


def test_references_of_a_name_from_an_import_are_found_in_both_files(editor: Editor) -> None:
    uri = editor.open(editor.folder / "main.tbt", MAIN)
    editor.diagnostics_of(uri, 1)
    refs = editor.run(editor.client.text_document_references_async(T.ReferenceParams(
        context=T.ReferenceContext(include_declaration=True),
        text_document=T.TextDocumentIdentifier(uri), position=pos(3, 16))))     # high
    lib = (editor.folder / "lib.tbt").resolve().as_uri()
    assert sorted((r.uri, r.range.start.line, r.range.start.character) for r in refs) == \
        sorted([(lib, 3, 4), (uri, 3, 15)])


def test_an_edit_above_an_error_moves_it_and_saving_an_import_rechecks_its_importer(
        editor: Editor) -> None:
    uri = editor.open(editor.folder / "moved.tbt",
                      "signal x : real\nlet a = x > 0\ntbt main = seq(a, G zz > 1)\n")
    [diag] = editor.diagnostics_of(uri, 1)
    assert (diag.range.start, diag.range.end) == (pos(2, 20), pos(2, 22))
    editor.change(uri, 2, T.Range(pos(0, 0), pos(0, 0)), "# two lines\n# above\n")
    [diag] = editor.diagnostics_of(uri, 2)                   # the statements below moved
    assert (diag.range.start, diag.range.end) == (pos(4, 20), pos(4, 22))
    assert diag.message.startswith("unknown name `zz`")
    editor.change(uri, 3, T.Range(pos(4, 20), pos(4, 22)), "x")
    assert editor.diagnostics_of(uri, 3) == []

    lib = editor.folder / "lib2.tbt"
    lib.write_text("signal w : real\n")
    user = editor.open(editor.folder / "uses.tbt", 'import "lib2.tbt"\ntbt main = G w > 0\n')
    assert editor.diagnostics_of(user, 1) == []
    lib_uri = editor.open(lib, "signal w : real\n")
    editor.diagnostics_of(lib_uri, 1)
    editor.change(lib_uri, 2, T.Range(pos(0, 7), pos(0, 8)), "v")      # w -> v, then saved
    lib.write_text("signal v : real\n")
    editor.client.text_document_did_save(T.DidSaveTextDocumentParams(
        T.TextDocumentIdentifier(lib_uri)))

    async def rechecked() -> list[T.Diagnostic]:
        while not editor.diagnostics[user].diagnostics:
            await asyncio.sleep(0.01)
        return list(editor.diagnostics[user].diagnostics)
    [diag] = editor.run(rechecked())
    assert diag.message.startswith("unknown name `w`")
    assert (diag.range.start, diag.range.end) == (pos(1, 13), pos(1, 14))
