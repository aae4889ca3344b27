"""The language server's answers (tbtc/lsp/features.py) exist for any text and any cursor:
after any edit of any spec, every question at every place is answered without an
exception (the server's guard is for bugs, not for bad documents)."""
from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from budget import examples
from tbtc.lsp import features as F
from tbtc.lsp.analysis import Workspace

from test_lsp_incremental import SPECS, edited

ROOT = Path(__file__).resolve().parents[1]


@settings(max_examples=examples(300, 40), deadline=None)
@given(edited(), st.lists(st.tuples(st.integers(0, 60), st.integers(0, 90)), min_size=1,
                          max_size=8))
def test_every_question_about_any_edited_spec_is_answered(text: str, places) -> None:
    ws = Workspace()
    path = ROOT / "specs" / "edited.tbt"      # its imports resolve as the specs' do
    ws.open(path, text)
    a = ws.analyse(path, 1)
    assert all(p.range[0] <= p.range[1] for p in a.problems)
    F.symbols(a)
    F.formatted(a)
    tokens = F.semantic_tokens(a)
    assert len(tokens) % 5 == 0 and all(x >= 0 for x in tokens)
    for line, character in places:
        at = a.index.source.from_lsp(line, character)
        F.hover(a, *at)
        F.definition(ws, a, *at)
        F.references(ws, a, *at)
        F.completions(a, at[0])
        try:
            F.rename(ws, a, *at, "renamed_name")
        except F.RenameRefused:
            pass


def test_a_spec_with_an_import_resolves_names_into_the_imported_file() -> None:
    ws = Workspace()
    path = (ROOT / "specs" / "gridworld.tbt").resolve()
    ws.open(path, SPECS["gridworld.tbt"])
    a = ws.analyse(path, 1)
    assert a.problems == []
    line = next(i for i, t in enumerate(a.index.source.lines, 1) if "reachGoal = at(" in t)
    col = a.index.source.line(line).index("at(") + 1
    loc = F.definition(ws, a, line, col)
    assert loc is not None and loc.path == (ROOT / "specs" / "lib" / "grid.tbt").resolve()
    text, _ = F.hover(a, line, col)
    assert "let at(cx, cy)" in text and "macro of 2 parameters" in text
