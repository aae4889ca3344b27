"""The language server's incremental parse (tbtc/lsp/incremental.py) is the whole parse:
after any edit of any spec, the same statements with the same spans, or the same syntax
errors; and the index it feeds reuses what did not change."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from budget import examples
from tbtc.errors import TbtSyntaxError
from tbtc.lsp.incremental import IncrementalParser
from tbtc.lsp.index import Source, index_module
from tbtc.syntax.parser import parse

ROOT = Path(__file__).resolve().parents[1]
SPECS = {p.name: p.read_text() for p in sorted((ROOT / "specs").rglob("*.tbt"))}
PIECES = [" ", "\n", "x", "y", "1", "(", ")", "[", "]", ",", ";", "#", "G", "F[0, 3] ",
          " and ", " U ", "seq(", "let q = ", "\ntbt t = x > 0\n", "signal z : real\n",
          "é", "\t"]


def _full(x):
    """A node as nested tuples with every field, spans too (node equality skips spans)."""
    if dataclasses.is_dataclass(x):
        return (type(x).__name__,) + tuple(_full(getattr(x, f.name))
                                           for f in dataclasses.fields(x))
    if isinstance(x, tuple):
        return tuple(_full(y) for y in x)
    return x


def _whole(text: str):
    try:
        return _full(parse(text, "f.tbt").stmts), ()
    except TbtSyntaxError as err:
        return None, tuple(_full(d) for d in err.diagnostics)


@st.composite
def edited(draw) -> tuple[str, str]:
    text = SPECS[draw(st.sampled_from(sorted(SPECS)))]
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(text)))
        if draw(st.booleans()):
            text = text[:at] + draw(st.sampled_from(PIECES)) + text[at:]
        else:
            text = text[:at] + text[at + draw(st.integers(1, 12)):]
    return text


@settings(max_examples=examples(600, 80), deadline=None)
@given(st.sampled_from(sorted(SPECS)), edited())
def test_an_incremental_parse_after_any_edit_is_the_whole_parse(name: str, text: str) -> None:
    inc = IncrementalParser()
    inc.parse_partial(SPECS[name], "f.tbt")            # what the editor had before
    module, diags = inc.parse_partial(text, "f.tbt")
    stmts, errors = _whole(text)
    assert tuple(_full(d) for d in diags) == errors
    if stmts is not None:
        assert _full(module.stmts) == stmts


def test_an_edit_inside_one_statement_reparses_that_statement_only() -> None:
    text = SPECS["reach_avoid.tbt"]
    inc = IncrementalParser()
    first = inc.parse(text, "f.tbt")
    second = inc.parse(text.replace("const goal_x_hi = 8", "const goal_x_hi = 9"), "f.tbt")
    changed = [a for a, b in zip(first.stmts, second.stmts) if a is not b]
    assert len(changed) == 1 and changed[0].name == "goal_x_hi"
    assert inc.reused == len(first.stmts)       # every piece but one, and the leading comment


def test_the_index_of_a_reparsed_module_reuses_the_statements_that_did_not_change() -> None:
    text = SPECS["reach_avoid.tbt"]
    inc = IncrementalParser()
    old = index_module(inc.parse(text, "f.tbt"), Source(text), None)
    new_text = text.replace("let reach = F atGoal", "let reach = F[0, 9] atGoal")
    new = index_module(inc.parse(new_text, "f.tbt"), Source(new_text), None, old.parts)
    fresh = index_module(parse(new_text, "f.tbt"), Source(new_text), None)
    assert new.occurrences == fresh.occurrences
    assert [(d.name, d.kind, d.span) for d in new.defs.values()] == \
        [(d.name, d.kind, d.span) for d in fresh.defs.values()]
    kept = [k for k, (stmt, part) in new.parts.items() if k in old.parts]
    assert len(kept) == len(new.parts) - 1


def test_a_new_line_moves_the_statements_below_it_without_parsing_them_again() -> None:
    text = SPECS["reach_avoid.tbt"]
    inc = IncrementalParser()
    inc.parse(text, "f.tbt")
    at = text.index("let atGoal")
    moved = text[:at] + "\n\n" + text[at:]
    module = inc.parse(moved, "f.tbt")
    assert inc.shifted == len([s for s in module.stmts if s.span.line > 18]) > 3
    assert _full(module.stmts) == _full(parse(moved, "f.tbt").stmts)


def _index(ix) -> tuple:
    """Everything an index answers with, spans and the operator nodes' fields included."""
    return ([(d.name, d.kind, d.span, _full(d.stmt), d.owner) for d in ix.defs.values()],
            sorted((k, d.span) for k, d in ix.formals.items()), ix.occurrences,
            [(s, _full(n), owner) for s, n, owner in ix.nodes])


@st.composite
def sequence(draw) -> tuple[str, list[str]]:
    """A spec and the texts after each of a few edits of it (new lines above most)."""
    text = start = SPECS[draw(st.sampled_from(sorted(SPECS)))]
    out = []
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(text)))
        if draw(st.booleans()):
            text = text[:at] + draw(st.sampled_from(["\n", "\n\n# c\n", *PIECES])) + text[at:]
        else:
            text = text[:at] + text[at + draw(st.integers(1, 12)):]
        out.append(text)
    return start, out


@settings(max_examples=examples(300, 40), deadline=None)
@given(sequence(), st.lists(st.booleans(), min_size=4, max_size=4))
def test_the_index_after_edits_is_the_index_of_the_whole_parse(
        edits: tuple[str, list[str]], asked: list[bool]) -> None:
    """Moved statements keep their index, moved when first asked for (perhaps after
    several moves): what it answers is what indexing the whole parse answers."""
    start, texts = edits
    inc = IncrementalParser()
    old = index_module(inc.parse_partial(start, "f.tbt")[0], Source(start), None)
    for k, (text, ask) in enumerate(zip(texts, asked)):
        module, _ = inc.parse_partial(text, "f.tbt")
        new = index_module(module, Source(text), None, old.parts, inc.moved)
        if ask or k == len(texts) - 1:
            assert _index(new) == _index(index_module(module, Source(text), None))
        old = new
