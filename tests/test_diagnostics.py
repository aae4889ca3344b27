"""Rendering diagnostics: the source line and a caret, cut to a window on a long line."""
from __future__ import annotations

import pytest

from tbtc.errors import Diagnostic, TbtSyntaxError
from tbtc.ir import Span
from tbtc.syntax.diagnostics import EXCERPT_WIDTH, render, render_error
from tbtc.syntax.parser import parse


def _excerpt(line: str, col: int, end_col: int = 0) -> tuple[str, str]:
    out = render(Diagnostic("boom", Span("a.tbt", 1, col, 1, end_col)), {"a.tbt": line})
    return out.splitlines()[1][2:], out.splitlines()[2][2:]


def test_a_short_line_is_shown_whole():
    src, caret = _excerpt("tbt main = y > 0", 12, 13)
    assert src == "tbt main = y > 0" and caret == " " * 11 + "^"


@pytest.mark.parametrize("col", [1, 30, 41, 42, 500, 961, 1000])
def test_a_long_line_is_cut_around_the_caret_which_stays_under_its_character(col):
    line = "." * (col - 1) + "@" + "." * (1000 - col)
    src, caret = _excerpt(line, col)
    body = src.strip("…")
    assert len(body) == EXCERPT_WIDTH and "@" in body
    assert src.startswith("…") == (col > 41) and src.endswith("…") == (col < 941)
    at = caret.index("^")
    assert src[at] == "@" and caret == " " * at + "^"


def test_the_underline_is_cut_with_the_line():
    line = "x" * 300
    src, caret = _excerpt(line, 50, 290)
    assert len(caret) <= len(src) and caret.lstrip().startswith("^~")


def test_tabs_before_the_caret_are_kept_in_the_caret_line():
    line = "\t" * 60 + "y" + "z" * 200
    src, caret = _excerpt(line, 61)
    at = caret.index("^")
    assert src[at] == "y" and caret[:at].endswith("\t" * 40)


def test_a_syntax_error_on_a_10k_deep_line_prints_a_short_excerpt():
    text = "signal x : real\ntbt main = " + "seq(" * 10_000 + "x > 0" + ")" * 10_000 + " @\n"
    with pytest.raises(TbtSyntaxError) as info:
        parse(text, "deep.tbt")
    lines = render_error(info.value, {"deep.tbt": text}).splitlines()
    assert lines[0].endswith("unexpected character `@`")
    assert all(len(line) <= EXCERPT_WIDTH + 4 for line in lines)
    assert lines[1][lines[2].index("^")] == "@" and lines[1].startswith("  …")
